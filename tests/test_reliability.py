"""The harness under faults: diverging, misbehaving and never-stopping methods, plugins
that raise, determinism."""

import numpy as np
import pandas as pd
import pytest

from pourbench.data import save
from tests.fakes import run_config

SPLIT = ["cup+container+material"]


@pytest.fixture(scope="module")
def data(bench_dataset, tmp_path_factory):
    return save(bench_dataset, tmp_path_factory.mktemp("d") / "d.npz")


def _short_trial(ds):
    ds.lengths[1] = 2


def _lengths_count_padding(ds):
    ds.lengths[:] = ds.theta.shape[1]


def _one_material(ds):
    ds.context[:, 7] = 1.0


#: every way a method or a dataset can misbehave, and what the run must make of it: one line
#: a case.  (method, an edit of the data, run options, exit code, the method's record status,
#: then: a fragment of its error; or the metric values of an ok record ("invalid": how many of
#: its test trials are); or, without a record, a fragment of the command's stderr)
CASES = [
    ("diverges", None, {}, 1, "failed", "non-finite omega"),
    ("raisesinfit", None, {}, 1, "failed", "RuntimeError: plugin exploded inside fit"),
    ("exitsinfit", None, {}, 1, "failed", "SystemExit: the method called sys.exit(0)"),
    ("interruptsinfit", None, {}, 1, "failed", "MethodInterrupt: the method raised KeyboardInterrupt"),
    ("hangsinfit", None, {"--job-timeout": "1"}, 1, "failed", "JobTimeout: the job ran past --job-timeout 1 s"),
    ("floatstop", None, {}, 1, "failed", "returned stop of dtype float64 at step 0; expected booleans"),
    ("stringstop", None, {}, 1, "failed", "returned stop of dtype <U5 at step 0; expected booleans"),
    ("complexomega", None, {}, 1, "failed", "returned omega of dtype complex128 at step 0; expected real numbers"),
    ("emptyplan", None, {}, 1, "failed", "plan returned 8 plans for 8 contexts, empty for trial(s) [0, 1, 2, 3, 4]"),
    # cut at T_max and recorded as such
    ("neverstops", None, {}, 0, "ok", {"stopped": 0.0, "cut": 1.0, "invalid": 0}),
    # beyond the physically possible: every trial invalid, scored as a failed pour (nothing poured)
    ("hugeomega", None, {}, 0, "ok", {"invalid": 8, "success": 0.0, "pour_error_pct": 100.0}),
    # data that no lab records: refused before any job, or noted
    ("neverstops", _short_trial, {}, 2, None, "trial T0001, field 'lengths': 2 steps (0.0333 s) is outside"),
    ("neverstops", _lengths_count_padding, {}, 2, None, "padding counted as data, so its length must be"),
    ("neverstops", _one_material, {}, 0, "ok", "context column 'rho' is constant (1) over all 360 trials"),
]


@pytest.mark.parametrize("method, edit, options, exit_code, status, expected", CASES,
                         ids=[c[0] + (f"-{c[1].__name__.strip('_')}" if c[1] else "") for c in CASES])
def test_a_misbehaving_method_or_dataset_has_its_documented_outcome(bench_dataset, data, tmp_path, monkeypatch, capsys,
                                                                    method, edit, options, exit_code, status,
                                                                    expected):
    """Through the command line, beside a healthy method: the exit code, the culprit's
    record and its cause; the healthy job recorded and the report written whatever the
    culprit did (and nothing written for data refused)."""
    import copy
    import json

    from pourbench.cli import main
    from tests.fakes import register

    register(monkeypatch, method)
    if edit is not None:
        ds = copy.deepcopy(bench_dataset)
        edit(ds)
        data = save(ds, tmp_path / "edited.npz")
    out = tmp_path / "r"
    argv = ["run", "--methods", f"mean,{method}", "--splits", SPLIT[0], "--data", str(data), "--out", str(out),
            "--jobs", "1", "--no-tune", "--no-reference", "--quiet", *[x for kv in options.items() for x in kv]]
    assert main(argv) == exit_code
    if status is None:
        assert expected in capsys.readouterr().err and not out.exists()
        return
    recs = {r["method"]: r for r in (json.loads(p.read_text()) for p in (out / "jobs").glob("*.json"))}
    assert recs["mean"]["status"] == "ok" and recs[method]["status"] == status
    assert (out / "summary.csv").exists()
    report = (out / "report.md").read_text()
    if isinstance(expected, str) and status == "ok":  # a note on the data
        assert expected in capsys.readouterr().err
    elif status == "failed":
        assert expected in recs[method]["error"], recs[method]["error"]
        assert f"{method} / {SPLIT[0]}" in report
    else:
        got = {**recs[method]["metrics"], "invalid": len(recs[method]["extra"]["invalid_trials"])}
        assert {k: got[k] for k in expected} == expected
        # a method with invalid trials is marked where it is ranked (every table of the report)
        assert (report.count(f"| {method} [invalid trials] |") >= 4) == bool(got["invalid"]), report


def test_same_seed_same_summary(data, tmp_path):
    kw = dict(methods=["mean", "knn", "dmp"], splits=SPLIT + ["cup+material"], data=data, progress=False, tune=False)
    run_config(out_dir=tmp_path / "a", **kw)
    run_config(out_dir=tmp_path / "b", **kw)
    assert (tmp_path / "a" / "summary.csv").read_text() == (tmp_path / "b" / "summary.csv").read_text()


def test_stale_results_are_not_mixed_in(data, tmp_path):
    run_config(methods=["mean"], splits=SPLIT, data=data, out_dir=tmp_path, progress=False, tune=False)
    # a result from another configuration (here: another version's key) sits beside it
    job = next((tmp_path / "jobs").glob("*.json"))
    stale = job.with_name(job.name.replace(job.name.split("__")[-1], "0123456789abcdef.json"))
    stale.write_text(job.read_text().replace('"key": "', '"key": "0123456789abcdef", "old": "'))
    run_config(methods=["mean"], splits=SPLIT, data=data, out_dir=tmp_path, progress=False, tune=False)
    df = pd.read_csv(tmp_path / "summary.csv")
    assert df.key.nunique() == 1 and df.key.iloc[0] != "0123456789abcdef"


@pytest.mark.parametrize("mutate,field", [
    (lambda a: a.__setitem__((0, 2, 1), np.nan), "force"),
    (lambda a: a.__setitem__((1, 1, 0), np.inf), "theta"),
])
def test_bad_dataset_rejected_before_any_job(bench_dataset, tmp_path, mutate, field):
    from pourbench.data import PourDataError

    ds = bench_dataset
    arr = ds.as_array()
    mutate(arr)
    np.save(tmp_path / "bad.npy", arr)
    with pytest.raises(PourDataError, match=field):
        run_config(methods=["mean"], splits=SPLIT, data=tmp_path / "bad.npy", out_dir=tmp_path / "r",
                      progress=False, tune=False)
    assert not (tmp_path / "r" / "jobs").exists()


def test_physics_on_a_dataset_without_ground_truth_is_rejected_before_work(bench_dataset, tmp_path):
    ds = bench_dataset
    np.save(tmp_path / "plain.npy", ds.as_array())  # no metadata: the physics cannot run
    with pytest.raises(ValueError, match="ground truth"):
        run_config(methods=["mean"], splits=SPLIT, data=tmp_path / "plain.npy", out_dir=tmp_path / "r",
                   progress=False, tune=False, env="physics")
    assert not (tmp_path / "r").exists()


def _plugin_on_path(tmp_path, name, fit_body):
    """A plugin package installed only by ``PYTHONPATH`` (a dist-info beside the module),
    so that the run's worker processes find it through the entry point like any plugin."""
    from tests.fakes import install_entry_point

    root = install_entry_point(tmp_path / "site", f"{name}-plugin", "0.0.1", name, f"{name}_plugin:Plugin")
    (root / f"{name}_plugin.py").write_text(
        "import os\nimport sys\n\nimport numpy as np\n\nfrom pourbench.methods import TrajectoryGenerator\n\n\n"
        f"class Plugin(TrajectoryGenerator):\n    name = {name!r}\n\n"
        f"    def fit(self, train, seed=0):\n        {fit_body}\n        return self\n\n"
        "    def reset(self, contexts):\n        self.n = contexts.n\n\n"
        "    def step(self, theta, f):\n        return np.zeros(self.n), np.ones(self.n, bool)\n")
    return root


ENDINGS = {  # plugin name -> (its fit's body, the cause its failed record must name)
    "killer": ("os._exit(3)", "the process running this job died (exit codes {EXIT(3)})"),
    "quitter": ("sys.exit(0)", "the method called sys.exit(0)"),
}


def test_plugins_that_end_their_worker_fail_alone_and_the_run_finishes(data, tmp_path):
    """With two workers, one plugin that kills its worker and one that calls sys.exit in the
    same run: each culprit gets a failed record naming its cause, the jobs beside them are
    recorded, the run exits 1 with its report; a resume with ``--jobs 1`` (the culprits'
    jobs computed again, each in a worker of its own: they are not built in) finishes the
    same way."""
    import json
    import os
    import subprocess
    import sys

    sites = [_plugin_on_path(tmp_path / name, name, body) for name, (body, _) in ENDINGS.items()]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, sites), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "pourbench.cli", "run", "--no-reference", "--no-tune", "--methods",
           "mean,knn," + ",".join(ENDINGS), "--splits", SPLIT[0], "--data", str(data), "--out", str(out), "--quiet"]
    for jobs in ("2", "1"):  # the run, then a resume
        proc = subprocess.run([*cmd, "--jobs", jobs], env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 1, proc.stderr[-2000:]
        recs = {r["method"]: r for r in (json.loads(p.read_text()) for p in (out / "jobs").glob("*.json"))}
        assert recs["mean"]["status"] == recs["knn"]["status"] == "ok"
        report = (out / "report.md").read_text()
        for name, (_, fragment) in ENDINGS.items():
            assert recs[name]["status"] == "failed" and fragment in recs[name]["error"], recs[name]["error"]
            assert f"{name} / {SPLIT[0]}" in report
