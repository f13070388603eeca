"""Recordings without the lab's ground truth, the learned judge, the paper's protocol and
what a run says it ran on."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pourbench.cli import main
from pourbench.data import load, save
from pourbench.eval import METRICS, JobRecord, UsageError, build_config, job_files, load_records, run_benchmark
from pourbench.eval.harness._judge import JUDGE_SEED, resolve_env
from pourbench.eval.harness._tuning import choose
from pourbench.eval.metrics._outcome import GROUND_TRUTH_FIELDS, has_ground_truth
from pourbench.eval.report._verdict import check_verdict_rule, verdict_markdown, verdict_of
from pourbench.methods import network_seeds
from pourbench.testing import conformance_dataset

ROOT = Path(__file__).resolve().parents[1]
NEEDS_TRUTH = [m.name for m in METRICS.values() if m.needs_ground_truth]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """The conformance dataset as a lab records it (no ground truth), saved as .npz."""
    path = tmp_path_factory.mktemp("rec") / "recording.npz"
    save(conformance_dataset().recorded(), path)
    return path


@pytest.fixture(scope="module")
def recorded_run(recording, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out"
    # the judges train with the short full-batch preset (the protocol's is "default")
    cfg = build_config(methods=["mean", "knn"], splits=["material"], data=str(recording), preset="smoke")
    report = run_benchmark(cfg, out_dir=out, jobs=1, progress=False)
    return out, report


def test_recordings_are_judged_by_one_shared_frc_and_outcomes_are_not_available(recorded_run):
    out, report = recorded_run
    assert report.ok and len(report.done) == 2
    records, failed = load_records(job_files(out))
    assert not failed
    for r in records:
        assert r.env == "frc"
        assert r.extra["judge"]["env"] == "frc" and r.extra["judge"]["frc_seed"] == JUDGE_SEED
        assert sorted(r.extra["not_available"]) == sorted(NEEDS_TRUTH)
        for name in NEEDS_TRUTH:
            assert r.metrics[name] is None and name not in r.per_trial
        for name in ("w1_ratio", "jsd", "ks", "stopped", "paired_dtw"):
            assert np.isfinite(r.metrics[name])
    # one judge for every method: the same network, hence the same training error
    assert len({r.extra["judge"]["frc_training_mse_lbf2"] for r in records}) == 1
    assert len(list((out / "cache").glob("frc-judge-*.joblib"))) == 1
    # mean is tuned (two candidates) in an frc of the inner fold's own, by W1 and stopped
    tuning = next(r for r in records if r.method == "mean").extra["tuning"]
    assert tuning["env"] == "frc" and tuning["objective"] == "mean rank of w1_ratio and stopped"
    assert len(list((out / "cache").glob("frc-inner-*.joblib"))) == 1
    summary = pd.read_csv(out / "summary.csv")
    assert not set(NEEDS_TRUTH) & set(summary.metric) and {"w1_ratio", "jsd", "ks"} <= set(summary.metric)
    text = (out / "report.md").read_text()
    pour = text.split("## pour_error_pct (%)")[1].split("##")[0]
    assert "| mean | n/a |" in pour and "Not available: pour_error_ml, pour_error_pct, spill_ml, success" in text
    assert "learned force environment" in text


def test_run_toml_records_the_data_file_and_its_hash(recorded_run, recording):
    out, _ = recorded_run
    text = (out / "run.toml").read_text()
    assert f'file = "{recording}"' in text and f'hash = "{load(recording).content_hash()}"' in text
    assert 'env = "frc"' in text and "lab_seed" not in text
    again = build_config(run_file=out / "run.toml")  # a run file that says where its data is
    assert again.data == str(recording) and again.data_hash == load(recording).content_hash()


def test_physics_on_recordings_is_a_usage_error_before_anything_is_written(recording, tmp_path, capsys):
    with pytest.raises(UsageError, match="--env frc"):
        resolve_env("physics", load(recording))
    assert resolve_env("auto", load(recording)) == "frc"
    assert not has_ground_truth(load(recording)) and has_ground_truth(conformance_dataset())
    out = tmp_path / "never"
    code = main(["run", "--no-reference",
                 "--data", str(recording), "--env", "physics", "--methods", "mean", "--out", str(out),
                 "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("pourbench: error:")
    assert "ground truth" in err[0] and "--env frc" in err[0]
    assert not out.exists()


def test_the_judge_never_is_a_methods_own_frc():
    judge = network_seeds(JUDGE_SEED)["frc"]
    assert judge not in {network_seeds(s)["frc"] for s in range(2000)}


def test_choose_ranks_stopped_higher_is_better():
    table = [{"w1_ratio": 0.2, "stopped": 0.5}, {"w1_ratio": 0.3, "stopped": 1.0}, {"w1_ratio": 0.25, "stopped": 0.9}]
    # ranks w1 (0, 2, 1) and -stopped (2, 0, 1): means 1, 1, 1 -> the lowest w1 wins the tie
    assert choose(table, ("w1_ratio", "stopped")) == 0
    table[0]["stopped"] = 0.1
    table[2]["w1_ratio"] = 0.21  # row 2: ranks (1, 1); row 0: (0, 2); row 1: (2, 0)
    assert choose(table, ("w1_ratio", "stopped")) == 0
    table[1]["w1_ratio"] = 0.1  # row 1 best on both
    assert choose(table, ("w1_ratio", "stopped")) == 1


def test_lab_seed_is_a_run_option_recorded_in_run_toml(tmp_path):
    cfg = build_config(methods=["mean"], lab_seed=2)
    assert cfg.lab_seed == 2 and "lab_seed = 2" in cfg.to_toml()
    assert build_config(methods=["mean"]).lab_seed == 0
    with pytest.raises(UsageError, match="no meaning with --data"):
        build_config(methods=["mean"], lab_seed=1, data="x.npz")
    with pytest.raises(UsageError, match="lab seed must be"):
        build_config(methods=["mean"], lab_seed=-1)
    f = tmp_path / "run.toml"
    f.write_text('lab_seed = 3\n[methods.mean]\n')
    assert build_config(run_file=f).lab_seed == 3


def _verdict_rec(method, split, seed, w1, interval):
    """A job whose recorded W1 replicates give ``interval`` (their median at ``w1``)."""
    lo, hi = interval
    reps = np.interp(np.linspace(0, 1, 400), [0, 0.025, 0.5, 0.975, 1], [lo - 0.01, lo, w1, hi, hi + 0.01])
    return JobRecord(key=f"{method}{split}{seed}", status="ok", method=method, split=split, fold=["f"], seed=seed,
                     env="frc", preset="default", metrics={"w1_ratio": w1},
                     extra={"bootstrap": {"w1_ratio": {"replicates": reps.tolist()}}})


RULE = {"method": "lstm", "success_below": 0.5, "failure_above": 1.0,
        "paper": {"cup": "success", "material": "success", "cup+material": "failure"}}


def test_verdict_rule_known_answers():
    assert verdict_of(0.1, 0.49, RULE) == "success"
    assert verdict_of(0.1, 0.5, RULE) == "inconclusive"  # the bound is not below 0.5: straddles it
    assert verdict_of(0.5, 1.0, RULE) == "acceptable"  # within [0.5, 1.0]
    assert verdict_of(0.6, 0.9, RULE) == "acceptable"
    assert verdict_of(0.9, 1.4, RULE) == "inconclusive"
    assert verdict_of(0.1, 3.0, RULE) == "inconclusive"
    assert verdict_of(1.01, 3.0, RULE) == "failure"
    # 0.5.0's rule, kept to redraw its table: a straddling interval was "acceptable"
    old = {**RULE, "straddling": "acceptable"}
    assert verdict_of(0.9, 1.4, old) == "acceptable" and verdict_of(0.1, 0.49, old) == "success"
    assert "straddling must be one of" in " ".join(check_verdict_rule({**RULE, "straddling": "maybe"}))
    assert check_verdict_rule(RULE) == []
    bad = {**RULE, "success_below": 2.0, "paper": {"cup": "great", "bowl": "success"}, "extra": 1}
    problems = " ".join(check_verdict_rule(bad))
    for fragment in ("unknown key(s) extra", "must not exceed", "'great'", "unknown split 'bowl'"):
        assert fragment in problems


def test_verdict_table_puts_the_rule_beside_the_paper():
    recs = [_verdict_rec("lstm", "cup", 0, 0.3, (0.2, 0.4)), _verdict_rec("lstm", "material", 0, 0.8, (0.6, 1.2)),
            _verdict_rec("lstm", "cup+material", 0, 2.0, (1.5, 2.5)), _verdict_rec("dmp", "cup", 0, 1.5, (1.2, 1.9)),
            _verdict_rec("lstm", "container", 0, 0.7, (0.55, 0.9))]
    rule = {**RULE, "paper": {**RULE["paper"], "container": "acceptable"}}
    text = "\n".join(verdict_markdown(recs, rule))
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in text.splitlines() if line.startswith("| ") and not line.startswith("| split")}
    assert rows["cup"][:4] == ["success", "0.3 [0.2, 0.4]", "success", "yes"]
    assert rows["cup"][4] == "success"  # the one seed's own interval
    assert rows["cup"][5] == "1.5 [1.2, 1.9] failure"
    # an inconclusive cell never agrees with the paper, even where the paper said "success"
    assert rows["material"][2:4] == ["inconclusive", "cannot tell"]
    assert rows["container"][2:4] == ["acceptable", "yes"]
    assert rows["cup+material"][2:4] == ["failure", "yes"]
    assert "agrees with the paper's verdict on 3 of 4 splits (1 inconclusive)" in text
    assert "by eye" in text


def test_paper_protocol_is_a_valid_run_file_with_its_rule():
    cfg = build_config(run_file=ROOT / "protocols" / "paper.toml")
    assert cfg.methods == ["lstm", "dmp", "gmr", "fpca"] and cfg.env == "frc" and cfg.seeds == 3
    assert cfg.preset == "default" and len(cfg.splits) == 7
    assert check_verdict_rule(cfg.verdict) == [] and cfg.verdict["method"] == "lstm"
    assert set(cfg.verdict["paper"]) == set(cfg.splits)
    # what a run writes back is the same protocol
    f = ROOT / "protocols" / "paper.toml"
    back = build_config(run_file=f)
    assert back.verdict == cfg.verdict
    tmp = Path(f).parent / ".paper-roundtrip.toml"
    try:
        tmp.write_text(cfg.to_toml())
        assert build_config(run_file=tmp).verdict == cfg.verdict
    finally:
        tmp.unlink(missing_ok=True)


def test_ground_truth_fields_are_what_the_outcome_needs():
    assert "v_poured_ml" in GROUND_TRUTH_FIELDS and "capacity_ml" in GROUND_TRUTH_FIELDS
    assert not has_ground_truth(conformance_dataset().recorded())


def test_report_of_a_lab_run_keeps_every_metric(tmp_path):
    # a record with every metric has nothing marked n/a (the physics runs stay as they were)
    from pourbench.eval import report_markdown, summary_frame

    rec = JobRecord(key="k", status="ok", method="m", split="cup", fold=["f"], seed=0, env="physics",
                    preset="default", metrics={name: 0.5 for name in METRICS})
    text = report_markdown(summary_frame([rec]), [], None)
    assert "n/a" not in text and "Not available" not in text
    assert json.loads(rec.to_json())["metrics"]["pour_error_pct"] == 0.5


def test_the_example_recording_runs_end_to_end_from_raw_streams(tmp_path, capsys):
    """examples/recordings/raw (gzipped raw streams, no ground truth) through the command line."""
    raw = ROOT / "examples" / "recordings" / "raw"
    assert not has_ground_truth(load(raw))
    out = tmp_path / "example"
    code = main(["run", "--no-reference",
                 "--data", str(raw), "--methods", "mean,dmp", "--splits", "cup,cup+container+material",
                 "--preset", "smoke", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    records, failed = load_records(job_files(out))
    assert not failed and {(r.method, r.split) for r in records} == {
        (m, s) for m in ("mean", "dmp") for s in ("cup", "cup+container+material")}
    for r in records:
        assert r.env == "frc" and all(np.isfinite(r.metrics[k]) for k in ("w1_ratio", "jsd", "ks"))
        assert all(r.metrics[k] is None for k in NEEDS_TRUTH)
    # seven training trials hold no inner fold of six: nothing is tuned, and the record says why
    tuning = next(r for r in records if r.method == "dmp" and r.split == "cup+container+material").extra["tuning"]
    assert tuning["searched"] is False and "not tuned" in tuning["reason"]
    assert "| dmp | n/a | n/a |" in (out / "report.md").read_text()


def test_run_checks_the_data_limits_and_widens_them_on_request(tmp_path, capsys):
    ds = conformance_dataset().recorded()
    ds.theta[0, 5] = 200.0  # a rig that tilts past upside down
    bad = save(ds, tmp_path / "tilted.npz")
    out = tmp_path / "r"
    args = ["run", "--data", str(bad), "--methods", "mean", "--splits", "material", "--no-tune", "--out", str(out),
            "--quiet"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "field 'theta'" in err[0] and "theta_deg" in err[0] and not out.exists()
    assert main(args + ["--limit", "theta_deg=-30,270"]) == 0
    assert "[limits]\ntheta_deg = [-30.0, 270.0]" in (out / "run.toml").read_text()
    # the run file's [limits] reads back, and a bad limit name is a usage error
    assert build_config(run_file=out / "run.toml").data_limits().theta_deg == (-30.0, 270.0)
    with pytest.raises(UsageError, match="theta_degrees"):
        build_config(methods=["mean"], limits=["theta_degrees=0,1"])
