"""The plugin author's path: a class of a script or notebook, ranked beside a reference
folder's methods with one command, nothing recomputed for them."""

import json

import pytest

from pourbench.cli import main
from pourbench.data import save
from pourbench.methods import MeanGenerator

SPLIT = "cup+container+material"


class TimidMean(MeanGenerator):
    """A new method for the test: the mean trajectory, tilted half as far."""

    name = "timid"

    def plan(self, contexts):
        return [0.5 * p for p in super().plan(contexts)]


@pytest.fixture(scope="module")
def reference(bench_dataset, tmp_path_factory):
    """A small committed-style folder: two methods (and the human reference) on one split."""
    root = tmp_path_factory.mktemp("ref")
    data = save(bench_dataset, root / "d.npz")
    assert main(["run", "--methods", "mean,knn", "--splits", SPLIT, "--data", str(data), "--out", str(root / "ref"),
                 "--jobs", "1", "--no-tune", "--quiet"]) == 0
    return root / "ref"


def _records(folder):
    return {p.name: json.loads(p.read_text()) for p in (folder / "jobs").glob("*.json")}


def test_a_class_of_a_test_file_is_ranked_beside_the_reference(reference, tmp_path):
    before = {p.name: p.stat().st_mtime_ns for p in (reference / "jobs").glob("*.json")}
    out = tmp_path / "mine"
    assert main(["run", "--methods", f"{__name__}:TimidMean", "--against", str(reference), "--out", str(out),
                 "--jobs", "1", "--quiet"]) == 0
    mine = _records(out)
    assert {r["method"] for r in mine.values()} == {"timid"}  # only the new method's jobs were computed
    assert {p.name: p.stat().st_mtime_ns for p in (reference / "jobs").glob("*.json")} == before
    report = (out / "report.md").read_text()
    for label in ("timid", "mean", "knn", "demonstrated-again"):
        assert f"| {label} |" in report, label
    # ranked among them: each split's ordering places it among the reused methods
    orderings = report.split("## orderings per split", 1)[1].split("\n## ", 1)[0]
    line = next(row for row in orderings.splitlines() if row.startswith(f"| {SPLIT} |"))
    assert all(label in line for label in ("timid", "mean", "knn")), line


def test_a_notebook_class_runs_from_python_beside_the_reference(reference, tmp_path):
    from pourbench.eval import run_benchmark

    class Bolder(MeanGenerator):  # defined here, importable by no module path: sent to the workers as it is
        name = "bolder"

        def plan(self, contexts):
            return [1.2 * p for p in super().plan(contexts)]

    rep = run_benchmark(methods={"bolder": Bolder}, against=reference, out_dir=tmp_path / "nb", progress=False)
    assert rep.ok and {json.loads((tmp_path / "nb" / "jobs" / p).read_text())["method"]
                       for p in [d["path"].rsplit("/", 1)[-1] for d in rep.done]} == {"bolder"}
    assert len(rep.reused) == len(list((reference / "jobs").glob("*.json")))
    assert "| bolder |" in (tmp_path / "nb" / "report.md").read_text()


def test_a_reference_of_another_dataset_is_refused_naming_both(reference, tmp_path, capsys):
    import shutil

    other = tmp_path / "other"
    shutil.copytree(reference, other)
    text = (other / "run.toml").read_text()
    (other / "run.toml").write_text(text.replace('hash = "', 'hash = "0000', 1))
    assert main(["run", "--methods", f"{__name__}:TimidMean", "--against", str(other), "--out", str(tmp_path / "x"),
                 "--jobs", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--against {other} holds results of dataset 0000" in err and "this run's data is" in err


def test_a_session_runs_one_job_at_a_time_then_two(reference, tmp_path):
    """A notebook's class runs each job on a worker of its own (--jobs 1); a later run of the
    same session on two workers takes the pool over (it was an AttributeError of joblib's)."""
    from pourbench.eval import run_benchmark

    for jobs in (1, 2):
        rep = run_benchmark(methods={"timid": TimidMean}, against=reference, out_dir=tmp_path / f"j{jobs}",
                            jobs=jobs, progress=False)
        assert rep.ok and len(rep.done) == 1, jobs
