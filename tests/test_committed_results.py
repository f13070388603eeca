"""The committed results hold what the protocol promises of them (read from the files)."""

from pathlib import Path

import pytest

from pourbench.eval import load_records, metric_intervals
from pourbench.eval.records._records import REFERENCE
from pourbench.eval.report._report import REPORT_METRICS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module", params=["default", "paper"])
def committed(request):
    ok, failed = load_records(sorted((ROOT / "results" / request.param / "jobs").glob("*.json")))
    assert ok and not failed
    return request.param, ok


def test_every_committed_estimate_lies_inside_its_interval(committed):
    name, records = committed
    for metric in REPORT_METRICS:
        cells = metric_intervals(records, metric)
        assert cells, (name, metric)
        outside = {k: v for k, v in cells.items() if not v[1] <= v[0] <= v[2]}
        assert not outside, (name, metric, outside)


def test_the_human_reference_is_a_row_of_every_committed_table(committed):
    name, records = committed
    assert {r.split for r in records if r.method == REFERENCE} == {r.split for r in records}
    report = (ROOT / "results" / name / "report.md").read_text()
    for metric in REPORT_METRICS:
        table = report.split(f"## {metric} (")[1].split("\n## ")[0]
        assert f"\n| {REFERENCE} |" in table, (name, metric)


def test_every_split_of_the_paper_run_has_one_judge_shared_by_every_method(committed):
    """One frc per (split, fold), shared by every method (docs/protocol.md): every record judged
    in it names the same training and held-out errors, and the judge trained in the compiled
    kernel.  A judge trained in torch differs by CPU: the 0.6.0 run's jobs recomputed on
    another machine had judges of their own (two per split)."""
    name, records = committed
    judged = [r for r in records if r.extra.get("judge", {}).get("env") == "frc"]
    if name != "paper":
        assert not judged
        return
    judges = {}
    for r in judged:
        j = r.extra["judge"]
        judges.setdefault((r.split, tuple(r.fold)), set()).add(
            (j.get("frc_kernel"), j["frc_seed"], j["frc_training_mse_lbf2"], j["frc_test_mse_lbf2"]))
    assert len(judges) == 7 and {r.method for r in judged} == {"lstm", "dmp", "gmr", "fpca"}
    assert all(len(seen) == 1 and next(iter(seen))[0] == "compiled" for seen in judges.values()), judges
