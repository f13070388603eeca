"""The human reference: the lab demonstrates each test trial again (a row of every table,
never ranked), and the run's horizon is the protocol's constant."""

import numpy as np
import pytest

from pourbench.eval import build_config, rank_test, report_markdown, summary_frame
from pourbench.eval.harness._plan import plan_jobs
from pourbench.eval.harness._tuning import HORIZON_S, horizon_steps
from pourbench.eval.records._records import REFERENCE
from pourbench.lab import demonstrate_again
from tests.fakes import fake_record


@pytest.fixture(scope="module")
def again(small_dataset):
    before = small_dataset.content_hash()
    redo, info = demonstrate_again(small_dataset, seed=0)
    assert small_dataset.content_hash() == before  # the dataset is not touched
    return redo, info


def test_the_same_trial_is_poured_again_with_fresh_style_and_noise(small_dataset, again):
    redo, info = again
    assert list(redo.trial_ids) == list(small_dataset.trial_ids)
    for col in ("subject", "cup", "container", "material", "v_init_ml", "v_target_ml", "session", "rho_true",
                "catch_radius_mm"):
        assert (redo.meta[col].to_numpy() == small_dataset.meta[col].to_numpy()).all(), col
    # a new performance: every trajectory differs, and the per-trial hidden conditions are redrawn
    assert all(not np.array_equal(a, b) for a, b in zip(redo.theta_list(), small_dataset.theta_list()))
    assert not np.array_equal(redo.meta["drop_mm"], small_dataset.meta["drop_mm"])
    # within the lab's protocol, or counted
    seconds = redo.lengths * redo.dt
    assert info["outside_protocol"] == int(((seconds < 3.0) | (seconds > 12.05)).sum())
    # the same subjects pour about as much as they did (their own amount error), not anything
    ratio = redo.meta["v_poured_ml"].to_numpy() / small_dataset.meta["v_poured_ml"].to_numpy()
    assert 0.6 < np.median(ratio) < 1.4


def test_a_redo_is_determined_by_its_seed(small_dataset, again):
    redo, _ = again
    same, _ = demonstrate_again(small_dataset, seed=0)
    other, _ = demonstrate_again(small_dataset, seed=1)
    np.testing.assert_array_equal(same.theta, redo.theta)
    assert not np.array_equal(other.theta[:, :50], redo.theta[:, :50])


def test_recordings_cannot_be_demonstrated_again(small_dataset):
    with pytest.raises(ValueError, match="v2 lab"):
        demonstrate_again(small_dataset.recorded(), 0)


def test_reference_jobs_are_planned_on_lab_data_only(small_dataset, tmp_path):
    cfg = build_config(methods=["mean", "knn"], splits=["material"], seeds=2)
    specs = plan_jobs(small_dataset, "d.npz", "h", cfg, tmp_path, 1)
    ref = [s for s in specs if s.method == REFERENCE]
    assert [s.seed for s in ref] == [0, 1] and all(not s.tune for s in ref)
    assert len({s.key() for s in specs}) == len(specs)
    no_ref = build_config(methods=["mean"], splits=["material"], reference=False)
    assert not any(s.method == REFERENCE for s in plan_jobs(small_dataset, "d.npz", "h", no_ref, tmp_path, 1))
    assert not any(s.method == REFERENCE for s in plan_jobs(small_dataset.recorded(), "d.npz", "h", cfg, tmp_path, 1))


def test_the_horizon_is_the_protocols_constant(small_dataset, tmp_path):
    assert HORIZON_S == 12.0 and horizon_steps(12.0, 1 / 60) == 721
    cfg = build_config(methods=["mean"], splits=["cup"])
    assert "horizon_s = 12.0" in cfg.to_toml()
    (tmp_path / "run.toml").write_text('horizon_s = 9.5\n[methods.mean]\n')
    short = build_config(run_file=tmp_path / "run.toml")
    assert short.horizon_s == 9.5
    a = plan_jobs(small_dataset, "d.npz", "h", cfg, tmp_path, 1)[0]
    b = plan_jobs(small_dataset, "d.npz", "h", short, tmp_path, 1)[0]
    assert a.horizon_s == 12.0 and b.horizon_s == 9.5 and a.key() != b.key()
    (tmp_path / "bad.toml").write_text('horizon_s = -1\n[methods.mean]\n')
    with pytest.raises(ValueError, match="horizon_s must be"):
        build_config(run_file=tmp_path / "bad.toml")


def test_the_reference_is_a_row_of_the_tables_and_never_ranked():
    recs = []
    for sp in ("cup", "material"):
        recs += [fake_record("a", sp, 0, 0.2, [1.0, 2.0, 3.0]), fake_record("b", sp, 0, 0.4, [2.0, 3.0, 4.0]),
                 fake_record(REFERENCE, sp, 0, 0.05, [0.5, 0.6, 0.7])]
    res = rank_test(recs, "w1_ratio")
    assert res["methods"] == ["a", "b"]
    text = report_markdown(summary_frame(recs), [], recs)
    table = text.split("## w1_ratio")[1].split("##")[0]
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ")][1:]
    assert rows == ["a", "b", REFERENCE]  # last: a row, not a contender
    assert REFERENCE not in text.split("## significance")[1]


def test_a_cell_with_a_failed_seed_says_how_many_jobs_it_averages():
    import dataclasses

    recs = [fake_record("a", "cup", s, 0.2 + 0.1 * s, [1.0, 2.0, 3.0]) for s in (0, 1)]
    recs += [fake_record("b", "cup", s, 0.4, [2.0, 3.0, 4.0]) for s in (0, 1, 2)]
    failed = [dataclasses.replace(fake_record("a", "cup", 2, 0.0, [1.0]), status="failed", metrics={}, per_trial={},
                                  error="ValueError: boom")]
    text = report_markdown(summary_frame(recs), failed, recs)
    row = {line.split("|")[1].strip(): line for line in text.split("## w1_ratio")[1].split("##")[0].splitlines()
           if line.startswith("| ")}
    assert row["a"].endswith("(2 of 3 jobs) |") and "jobs)" not in row["b"]
    assert "`(k of n jobs)`" in text and "a / cup / f / seed 2: ValueError: boom" in text
    assert "jobs)" not in report_markdown(summary_frame(recs), [], recs)


def test_a_run_scores_the_reference_like_a_method(bench_data, tmp_path):
    """Through the harness: the redo's rows are scored as a method's rollout (DTW to the
    original demonstrations, the outcome replayed), one job per seed, beside the methods."""
    from pourbench.eval import read_job
    from tests.fakes import harness_run

    rep = harness_run(bench_data, tmp_path / "r", methods=["mean"], splits=["cup+container+material"], seeds=2,
                      reference=True)
    assert rep.ok, rep.failed
    recs = [read_job(p) for p in (tmp_path / "r" / "jobs").glob("*.json")]
    ref = sorted((r for r in recs if r.method == REFERENCE), key=lambda r: r.seed)
    assert [r.seed for r in ref] == [0, 1] and all(r.extra["judge"]["env"] == "lab" for r in ref)
    # the redo stops on its own and within the horizon; each seed is another redo
    assert all(r.metrics["stopped"] == 1.0 and r.metrics["cut"] == 0.0 for r in ref)
    assert ref[0].metrics["w1_ratio"] != ref[1].metrics["w1_ratio"]
    assert all(r.metrics["pour_error_pct"] > 0 for r in ref)
    assert max(ref[0].per_trial["length"]) <= horizon_steps(HORIZON_S, 1 / 60)
    report = (tmp_path / "r" / "report.md").read_text()
    assert f"| {REFERENCE} |" in report
