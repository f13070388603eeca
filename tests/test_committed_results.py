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
