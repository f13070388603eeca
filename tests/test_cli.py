"""The command line as a user meets it: one-line errors (exit 2) before any work, method
parameters and variants, a run file saved with the results, compare, per-job locks."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from pourbench import __version__
from pourbench.cli import main
from pourbench.data import load, save
from pourbench.cli import name_list
from pourbench.eval import JobRecord, build_config, read_job
from pourbench.eval.records._records import write_job
from tests.fakes import run_config


@pytest.fixture(scope="module")
def data(bench_dataset, tmp_path_factory):
    return save(bench_dataset, tmp_path_factory.mktemp("cli") / "d.npz")


def _exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors
        return exc.code


@pytest.mark.parametrize("argv, message", [
    (["run", "--methods", "lstmx"], "unknown method 'lstmx'; accepted: "),
    (["run", "--splits", "cupx"], "unknown split 'cupx'; accepted: cup, container"),
    (["run", "--preset", "fast"], "unknown preset 'fast'; accepted: default, paper, smoke"),
    (["run", "--methods", "dmp", "--set", "dmp.n_basiss=30"], "unknown parameter 'n_basiss' of method 'dmp'"),
    (["run", "--methods", "dmp", "--set", "n_basis=30"], "expected METHOD.PARAM=VALUE"),
    (["run", "--methods", "dmp", "--set", "fpca.n_components=3"], "'fpca' is not among the methods"),
    (["run", "--seeds", "0"], "seeds must be a whole number >= 1"),
    (["run", "--jobs", "0"], "--jobs must be >= 1"),
    (["run", "--folds", "some"], "unknown fold mode 'some'; accepted: default, all, or a number K >= 1"),
    (["run", "--folds", "0"], "unknown fold mode 0"),
    (["run", "--device", "tpu"], "unknown device 'tpu'; accepted: cpu, cuda"),
    (["robustness", "--lab-seeds", "1"], "at least two different lab draws"),
    (["robustness", "--lab-seeds", "1,x"], "--lab-seeds: expected comma-separated whole numbers"),
    (["robustness", "--config", "no/such.toml"], "no/such.toml"),
    (["robustness", "--jobs", "0"], "--jobs must be >= 1"),
    (["figures", "no/such/dir"], "no such results directory"),
    # values a method declares it does not accept: named with what is accepted, before any work
    (["run", "--methods", "fpca", "--set", "fpca.n_components=-2"],
     "method 'fpca': parameter n_components=-2 is not accepted; accepted: an integer in [1, 100]"),
    (["run", "--methods", "fpca", "--set", "fpca.n_components=1000"], "n_components=1000 is not accepted"),
    (["run", "--methods", "mean", "--set", "mean.barycenter=3"],
     "parameter barycenter=3 is not accepted; accepted: true or false"),
    (["run", "--methods", "dmp", "--set", "dmp.n_basis=-3"], "parameter n_basis=-3 is not accepted"),
    (["run", "--methods", "dmp", "--set", "dmp.n_basis=100000"], "parameter n_basis=100000 is not accepted"),
    (["run", "--methods", "dmp", "--set", 'dmp.weights_fit="bogus"'],
     "parameter weights_fit='bogus' is not accepted; accepted: one of 'lsq', 'lwr'"),
    (["run", "--methods", "lstm", "--set", "lstm.epochs={vel = -1}"], "parameter epochs={'vel': -1} is not accepted"),
    (["compare", "no/such/a", "no/such/b"], "no such results directory"),
    # an empty list never means "everything"
    (["run", "--methods", ""], "--methods '' names nothing"),
    (["run", "--methods", ","], "--methods ',' names nothing"),
    (["run", "--splits", ""], "--splits '' names nothing"),
    (["robustness", "--methods", ","], "--methods ',' names nothing"),
    # a --set value that looks like TOML and is not
    (["run", "--methods", "dmp", "--set", "dmp.n_basis=[1,"], "--set value '[1,' is not valid TOML"),
    (["run", "--methods", "dmp", "--set", 'dmp.weights_fit="lsq'], "is not valid TOML"),
    # numbers out of range, before any work
    (["data", "generate", "--out", "x.npz", "--n-trials", "0"], "--n-trials must be >= 1, got 0"),
    (["data", "generate", "--out", "x.npz", "--n-trials", "-5"], "--n-trials must be >= 1, got -5"),
    (["data", "generate", "--out", "x.npz", "--seed", "-1"], "--seed must be >= 0, got -1"),
    (["run", "--lab-seed", "-1", "--methods", "mean"], "lab seed must be a whole number >= 0"),
    (["robustness", "--metric", "bogus"], "unknown metric 'bogus'; accepted: w1, w1_ratio"),
    (["robustness", "--lab-seeds", "0,0"], "at least two different lab draws"),
    (["robustness", "--lab-seeds", "0,-1"], "a lab seed is a whole number >= 0"),
])
def test_usage_errors_are_one_line_and_exit_2_before_any_work(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("pourbench: error: ") and message in err and err.count("\n") == 1, err
    assert "Traceback" not in err
    # found before any work: a run that had started would have written its dataset.npz
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("argv, message", [
    (["run", "--methods", "mean", "--out", "{file}"], "--out {file}: is a file, not a directory"),
    (["run", "--methods", "mean", "--out", "{file}/sub"], "is a file, so no directory can be made under it"),
    (["run", "--methods", "mean", "--out", "{ro}/r"], "{ro} is not writable"),
    (["run", "--methods", "mean", "--out", "ok", "--figures", "{file}"], "--figures {file}: is a file"),
    (["figures", "{results}", "--out", "{ro}/figs"], "{ro} is not writable"),
    (["data", "generate", "--out", "{file}/x.npz"], "is a file, so no directory can be made under it"),
    (["data", "describe", "--plot", "{file}/card.png"], "--plot {file}/card.png"),
    (["data", "describe", "--json", "{ro}"], "--json {ro}: is a directory, not a file"),
    (["data", "ingest", "{results}", "--out", "{file}/x.npz"], "is a file, so no directory"),
])
def test_output_places_are_checked_before_any_work(argv, message, tmp_path, capsys, monkeypatch):
    if os.geteuid() == 0 and "{ro}" in " ".join(argv) + message:
        pytest.skip("root writes into read-only folders")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("x")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    results = tmp_path / "res"
    (results / "jobs").mkdir(parents=True)
    write_job(JobRecord(key="k", status="ok", method="m", split="cup", fold=["f"], seed=0, env="physics",
                        preset="default", metrics={"w1_ratio": 0.5}), results / "jobs" / "m__cup__f__s0__k.json")
    places = {"file": "afile", "ro": str(ro), "results": str(results)}
    argv = [a.format(**places) for a in argv]
    try:
        assert _exit_code(argv) == 2
    finally:
        ro.chmod(0o755)
    err = capsys.readouterr().err
    assert err.startswith("pourbench: error: ") and message.format(**places) in err and err.count("\n") == 1, err
    assert not (tmp_path / "ok").exists() and not (tmp_path / "results").exists()


def test_repeated_names_run_once_with_a_note(capsys):
    cfg_methods = name_list("mean,knn,mean", "--methods")
    assert cfg_methods == ["mean", "knn"]
    assert "pourbench: note: --methods lists mean more than once; each runs once" in capsys.readouterr().err
    assert name_list(None, "--splits") is None


def test_a_plugin_that_cannot_be_imported_is_a_usage_error(monkeypatch, capsys, tmp_path):
    from pourbench.methods import BUILTINS, get_method_class

    def broken(name):
        if name == "broken":
            raise ImportError("No module named 'broken_pkg'")
        return get_method_class(name)

    # the registry as a run file's check sees it: one installed plugin whose import fails
    for module in ("_runfile", "_runconfig"):
        monkeypatch.setattr(f"pourbench.eval.harness.{module}.available_methods", lambda: list(BUILTINS) + ["broken"])
    monkeypatch.setattr("pourbench.eval.harness._runconfig.get_method_class", broken)
    assert main(["run", "--no-reference", "--methods", "broken", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "method 'broken' (a plugin) cannot be imported: No module named 'broken_pkg'" in err
    assert err.count("\n") == 1 and not (tmp_path / "r").exists()


#: usage errors of four commands, each found before any import of torch
USAGE_ERRORS = [["run", "--methods", ","], ["run", "--methods", "dmp", "--set", "dmp.n_basis=[1,"],
                ["data", "generate", "--out", "x.npz", "--n-trials", "0"], ["robustness", "--metric", "bogus"]]

# one fresh interpreter for the four (each start is ~2.5 s of imports): it runs main on each
# argv in turn and reports its exit code, its stderr and whether torch is loaded after it
_USAGE_SCRIPT = """
import contextlib, io, json, logging, sys
import pourbench.eval.harness._jobs  # what a job's worker process imports first
job = sorted(m for m in sys.modules if m.split(".")[0] in ("pourbench", "matplotlib", "seaborn", "torch"))
from pourbench.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    logging.getLogger("pourbench").handlers.clear()  # main's handler writes to the stderr of its time
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse's own errors
            rc = exc.code
    out.append({"rc": rc, "stderr": err.getvalue(), "torch": "torch" in sys.modules})
print(json.dumps({"job": job, "usage": out}))
"""


def test_usage_errors_import_no_torch(tmp_path):
    """A usage error imports no torch, and a job's worker (the same interpreter, first)
    imports the harness, the metrics and the records, not the report, the card, the
    figures or torch (``pourbench.eval`` imports its names on first use)."""
    done = subprocess.run([sys.executable, "-c", _USAGE_SCRIPT, json.dumps(USAGE_ERRORS)], cwd=tmp_path,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    child = json.loads(done.stdout)
    job = child["job"]
    assert "pourbench.eval.metrics._dtw" in job and "pourbench.eval.records._records" in job, job
    assert not [m for m in job if m.startswith(("pourbench.eval.report", "pourbench.eval.card", "matplotlib",
                                                "seaborn", "torch"))], job
    for argv, got in zip(USAGE_ERRORS, child["usage"], strict=True):
        assert got["rc"] == 2 and not got["torch"], (argv, got)
        assert got["stderr"].count("\n") == 1 and "Traceback" not in got["stderr"], (argv, got)


def test_a_record_with_a_non_numeric_metric_is_named_and_left_out(data, tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "--no-reference",
                 "--methods", "mean,knn", "--splits", "cup", "--no-tune", "--data", str(data), "--out",
                 str(out), "--quiet"]) == 0
    p = next(out.glob("jobs/knn__*.json"))
    rec = json.loads(p.read_text())
    rec["metrics"]["w1_ratio"] = "abc"
    p.write_text(json.dumps(rec))
    capsys.readouterr()
    assert main(["figures", str(out), "--out", str(tmp_path / "figs")]) == 0
    err = capsys.readouterr().err
    assert f"corrupt result file {p}: metric 'w1_ratio' is 'abc', not a number; left out" in err
    assert main(["compare", str(out), str(out)]) == 0
    assert "not a number; left out" in capsys.readouterr().err
    # the run sets it aside and computes it again
    assert main(["run", "--no-reference",
                 "--methods", "mean,knn", "--splits", "cup", "--no-tune", "--data", str(data), "--out",
                 str(out), "--quiet"]) == 0
    assert "1 corrupt result file(s) were recomputed" in capsys.readouterr().out
    assert read_job(p).metrics["w1_ratio"] != "abc"


def test_compare_names_every_differing_cell_and_the_reference_by_its_path(data, tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "--no-reference",
                 "--methods", "mean", "--splits", "cup", "--no-tune", "--data", str(data), "--out",
                 str(out), "--quiet"]) == 0
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    p = next(copy.glob("jobs/mean__*.json"))
    rec = json.loads(p.read_text())
    before = rec["metrics"]["paired_dtw"]
    rec["metrics"]["paired_dtw"] = before + 1.0
    p.write_text(json.dumps(rec))
    capsys.readouterr()
    assert main(["compare", str(copy), str(out)]) == 1
    text = capsys.readouterr().out
    assert f"| mean | cup | cup3 | 0 | paired_dtw | {before + 1.0:.6g} | {before:.6g} | 1 |" in text
    assert "does not reproduce: mean NOT reproduced (promised exact to 1e-09 relative; paired_dtw differs by 1)" in text
    # no job in common: a line that says so, not a traceback; and the reference is named by its path
    other = tmp_path / "other"
    assert main(["run", "--no-reference",
                 "--methods", "knn", "--splits", "cup", "--no-tune", "--data", str(data), "--out",
                 str(other), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["compare", str(other), str(out)]) == 1
    text = capsys.readouterr().out
    assert f"no job in common with {out}" in text and f"of {out} are missing from {other}" in text


def test_a_variant_may_not_take_a_methods_name(tmp_path, capsys):
    run_file = tmp_path / "run.toml"
    run_file.write_text('[methods.knn]\nmethod = "mean"\n')
    assert main(["run", "--no-reference", "--config", str(run_file), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "variant 'knn' (mean) may not take the name of the method 'knn'" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()


def test_a_file_that_is_not_a_dataset_is_a_usage_error(tmp_path, capsys):
    bad = tmp_path / "notes.npz"
    bad.write_text("not a zip file")
    assert main(["run", "--no-reference", "--methods", "knn", "--data", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "not an .npz archive" in err and str(bad) in err and err.count("\n") == 1
    assert main(["data", "describe", str(bad)]) == 2
    assert main(["run", "--no-reference", "--data", str(tmp_path / "missing.npz")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"pourbench {__version__}"


def test_set_values_are_toml_and_reach_the_method():
    cfg = build_config(methods=["dmp", "lstm"], sets=["dmp.n_basis=30", "dmp.weights_fit=lsq",
                                                      "lstm.epochs={vel = 500}"])
    assert cfg.params == {"dmp": {"n_basis": 30, "weights_fit": "lsq"}, "lstm": {"epochs": {"vel": 500}}}


def test_quiet_keeps_the_warning_that_the_run_files_data_changed(data, tmp_path, caplog):
    run_file = tmp_path / "run.toml"
    run_file.write_text(f'splits = ["cup"]\ntune = false\nreference = false\n\n'
                        f'[data]\nfile = "{Path(data).resolve()}"\nhash = "0000000000000000"\n\n[methods.knn]\n')
    with caplog.at_level("WARNING"):  # main() sets the pourbench logger's own level
        assert main(["run", "--config", str(run_file), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    assert "recorded dataset hash 0000000000000000" in caplog.text and "(the data changed)" in caplog.text


def test_run_file_with_variants_is_run_saved_and_compared(data, tmp_path, capsys):
    run_file = tmp_path / "run.toml"
    run_file.write_text('splits = ["cup"]\ntune = false\n\n[methods.fpca-3]\nmethod = "fpca"\nn_components = 3\n\n'
                        '[methods.fpca-8]\nmethod = "fpca"\nn_components = 8\n')
    out = tmp_path / "r"
    assert main(["run", "--no-reference",
                 "--config", str(run_file), "--data", str(data), "--out", str(out), "--quiet"]) == 0
    recs = {r.method: r for r in map(read_job, (out / "jobs").glob("*.json"))}
    assert set(recs) == {"fpca-3", "fpca-8"}
    assert recs["fpca-3"].params == {"n_components": 3} and recs["fpca-8"].config["method"] == "fpca"
    assert recs["fpca-3"].metrics["w1_ratio"] != recs["fpca-8"].metrics["w1_ratio"]
    # the saved run file says how the directory was made (the data, the environment that
    # judged), and reads back to the same request on the same data
    again = build_config(run_file=out / "run.toml")
    assert again.data == str(Path(data).resolve()) and again.env == "physics"
    assert again.data_hash == load(data).content_hash()
    asked = build_config(run_file=run_file, data=str(Path(data).resolve()), reference=False)
    assert again.reference is False  # the run left the reference out, and says so
    assert dataclasses.replace(again, env="auto", data_hash=None) == asked
    # compare: identical copies reproduce; a value moved beyond its tolerance does not
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    capsys.readouterr()
    assert main(["compare", str(copy), str(out)]) == 0
    assert capsys.readouterr().out.strip().endswith(
        "(fpca-3, fpca-8: 28 values, 28 exactly, within 1e-09 relative)")
    p = next(copy.glob("jobs/fpca-3__*.json"))
    rec = json.loads(p.read_text())
    rec["metrics"]["w1_ratio"] += 0.2
    p.write_text(json.dumps(rec))
    assert main(["compare", str(copy), str(out)]) == 1
    assert "does not reproduce: fpca-3 NOT reproduced (promised exact to 1e-09 relative; w1_ratio differs by 0.2)" \
        in capsys.readouterr().out


def _relabel(run_dir, method):
    """The run's job files as if another registered method had written them."""
    for p in (run_dir / "jobs").glob("*.json"):
        rec = json.loads(p.read_text())
        rec["method"], rec["config"]["method"] = method, method
        p.write_text(json.dumps(rec))


def test_compare_holds_each_method_to_its_promise_across_cpus(data, tmp_path, capsys):
    """Methods without torch promise the same values (1e-9 relative: LAPACK); torch methods
    (tag values_across_cpus="tolerance") each metric within the registry's tolerance."""
    from pourbench.eval import compare_results

    out = tmp_path / "r"
    assert main(["run", "--no-reference",
                 "--methods", "mean", "--splits", "cup", "--no-tune", "--data", str(data), "--out",
                 str(out), "--quiet"]) == 0

    def moved(method, by):
        ref, run = tmp_path / f"ref-{method}-{by}", tmp_path / f"run-{method}-{by}"
        shutil.copytree(out, ref)
        _relabel(ref, method)
        shutil.copytree(ref, run)
        p = next((run / "jobs").glob("*.json"))
        rec = json.loads(p.read_text())
        rec["metrics"]["w1_ratio"] *= 1 + by
        p.write_text(json.dumps(rec))
        return compare_results(run, ref)

    assert moved("mean", 1e-12).reproduces  # LAPACK's last bits
    c = moved("mean", 1e-6)
    assert not c.reproduces and c.methods.promise.tolist() == ["exact"] and "mean NOT reproduced" in c.summary_line()
    # phase-bc's w1_ratio tolerance is 0.05 (absolute): a 1e-3 relative move is kept, 50 % is not
    c = moved("phase-bc", 1e-3)
    assert c.reproduces and c.methods.promise.tolist() == ["tolerance"]
    assert "within each metric's tolerance" in c.summary_line()
    c = moved("phase-bc", 0.5)
    assert not c.reproduces and "phase-bc NOT reproduced (promised within its tolerances; w1_ratio" in c.summary_line()
    assert "| phase-bc | tolerance | 14 | 13 | NOT reproduced |" in c.to_markdown()
    # a job whose worker ran numpy's AVX-512 kernels is named: the exact promise assumes the AVX2 ones
    native = tmp_path / "native"
    shutil.copytree(out, native)
    p = next((native / "jobs").glob("*.json"))
    rec = json.loads(p.read_text())
    assert rec["extra"]["cpu"]["numpy_avx512"] is False  # this test process pinned numpy, or has no AVX-512
    rec["extra"]["cpu"]["numpy_avx512"] = True
    p.write_text(json.dumps(rec))
    c = compare_results(native, out)
    assert c.reproduces and any("mean in" in d and "ran numpy's AVX-512 kernels" in d for d in c.differences)


def test_unknown_run_file_keys_are_refused(tmp_path, capsys):
    f = tmp_path / "r.toml"
    f.write_text("split = ['cup']\n")
    assert main(["run", "--no-reference", "--config", str(f)]) == 2
    assert "unknown key(s) split; accepted: methods, splits" in capsys.readouterr().err


def test_two_runs_on_one_directory_compute_each_job_once(data, tmp_path, monkeypatch):
    from tests.fakes import Spy, register

    register(monkeypatch, "spy")
    monkeypatch.setattr(Spy, "fits", 0)
    kw = dict(methods=["spy"], splits=["cup", "material"], data=data, out_dir=tmp_path / "r", progress=False,
              tune=False)
    reports = []
    threads = [threading.Thread(target=lambda: reports.append(run_config(**kw))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(r.ok for r in reports) and Spy.fits == 2  # two jobs, each fitted once
    # the counts are true: between them the runs computed each job once, and each says
    # which of its jobs the other computed
    assert sum(len(r.done) for r in reports) == 2
    assert sorted(len(r.done) + len(r.taken) + len(r.skipped) for r in reports) == [2, 2]


def test_a_resume_with_nothing_to_do_rebuilds_neither_dataset_nor_figures(bench_dataset, tmp_path, monkeypatch):
    from pourbench.lab import lab_fingerprint

    assert lab_fingerprint(0) == lab_fingerprint(0) != lab_fingerprint(1)
    assert lab_fingerprint(0, n_trials=100) != lab_fingerprint(0)
    built = []

    def small_lab(seed=0, **kw):  # stands in for the 1,138-trial lab (25 s)
        built.append(seed)
        return bench_dataset

    monkeypatch.setattr("pourbench.eval.harness._run.synthetic_dataset", small_lab)
    kw = dict(methods=["knn"], splits=["cup"], out_dir=tmp_path / "r", progress=False, tune=False,
              figures_dir=tmp_path / "figs")
    run_config(**kw)
    png = tmp_path / "figs" / "heatmap_w1_ratio.png"
    stamp = png.stat().st_mtime_ns
    again = run_config(**kw)
    assert built == [0] and len(again.skipped) == 1 and png.stat().st_mtime_ns == stamp
    # a new job changes what the figures show: they are drawn again
    run_config(**{**kw, "methods": ["knn", "mean"]})
    assert png.stat().st_mtime_ns != stamp and built == [0]


def test_a_npy_that_is_not_an_array_is_a_usage_error(tmp_path, capsys):
    bad = tmp_path / "notes.npy"
    bad.write_text("just text")
    assert main(["run", "--no-reference", "--methods", "knn", "--data", str(bad), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pourbench: error: ") and str(bad) in err and err.count("\n") == 1
