"""The harness under faults: diverging, misbehaving and never-stopping methods, plugins
that raise, determinism."""

import numpy as np
import pandas as pd
import pytest

from pourbench.data import save
from pourbench.eval import read_job
from tests.fakes import run_config

SPLIT = ["cup+container+material"]


@pytest.fixture(scope="module")
def data(bench_dataset, tmp_path_factory):
    return save(bench_dataset, tmp_path_factory.mktemp("d") / "d.npz")


@pytest.fixture
def fake_methods(monkeypatch):
    from tests.fakes import register

    register(monkeypatch, "diverges", "neverstops", "raisesinfit", "exitsinfit", "floatstop", "complexomega",
             "emptyplan")


def test_faulty_methods_are_isolated(data, tmp_path, fake_methods):
    rep = run_config(methods=["diverges", "neverstops", "raisesinfit", "exitsinfit", "mean"], splits=SPLIT,
                     data=data, out_dir=tmp_path, progress=False, tune=False)
    failed = {read_job(f["path"]).method: f["error"] for f in rep.failed}
    assert set(failed) == {"diverges", "raisesinfit", "exitsinfit"}
    assert "non-finite" in failed["diverges"]
    assert "plugin exploded inside fit" in failed["raisesinfit"]
    # a method that calls sys.exit ends its job, not the run: a failed record that says so
    assert "the method called sys.exit(0)" in failed["exitsinfit"] and not rep.ok
    df = pd.read_csv(tmp_path / "summary.csv")
    never = df[(df.method == "neverstops")].set_index("metric").value
    assert never["stopped"] == 0.0 and never["cut"] == 1.0  # cut at T_max and recorded as such
    assert set(df.method) == {"neverstops", "mean"} and (df.method == "mean").sum() == 14


@pytest.mark.parametrize("method, fragment", [
    ("floatstop", "returned stop of dtype float64 at step 0; expected booleans"),
    ("complexomega", "returned omega of dtype complex128 at step 0; expected real numbers"),
    ("emptyplan", "emptyplan.plan returned 8 plans for 8 contexts, empty for trial(s) [0, 1, 2, 3, 4]"),
])
def test_a_rollout_is_checked_like_an_input(data, tmp_path, fake_methods, method, fragment):
    """Nothing a method returns is cast into a valid-looking rollout: a failed record that
    names the method and what it returned."""
    rep = run_config(methods=[method], splits=SPLIT, data=data, out_dir=tmp_path, progress=False, tune=False)
    assert not rep.ok and [read_job(f["path"]).method for f in rep.failed] == [method]
    assert fragment in rep.failed[0]["error"]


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
    root = tmp_path / "site"
    (root / f"{name}_plugin-0.0.1.dist-info").mkdir(parents=True)
    (root / f"{name}_plugin-0.0.1.dist-info" / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}-plugin\nVersion: 0.0.1\n")
    (root / f"{name}_plugin-0.0.1.dist-info" / "entry_points.txt").write_text(
        f"[pourbench.methods]\n{name} = {name}_plugin:Plugin\n")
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
    recorded, the run exits 1 with its report, and a resume finishes the same way."""
    import json
    import os
    import subprocess
    import sys

    sites = [_plugin_on_path(tmp_path / name, name, body) for name, (body, _) in ENDINGS.items()]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, sites), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "pourbench.cli", "run", "--no-reference", "--no-tune", "--methods",
           "mean,knn," + ",".join(ENDINGS), "--splits", SPLIT[0], "--data", str(data), "--out", str(out),
           "--jobs", "2", "--quiet"]
    for _ in range(2):  # the run, then a resume
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 1, proc.stderr[-2000:]
        recs = {r["method"]: r for r in (json.loads(p.read_text()) for p in (out / "jobs").glob("*.json"))}
        assert recs["mean"]["status"] == recs["knn"]["status"] == "ok"
        report = (out / "report.md").read_text()
        for name, (_, fragment) in ENDINGS.items():
            assert recs[name]["status"] == "failed" and fragment in recs[name]["error"], recs[name]["error"]
            assert f"{name} / {SPLIT[0]}" in report
