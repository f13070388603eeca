import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pourbench.data import save
from pourbench.eval import read_job

from tests.fakes import SPLITS3, harness_run as _run


def test_run_writes_summary_and_report(bench_data, reference_run, tmp_path):
    rep = _run(bench_data, tmp_path / "r", figures_dir=tmp_path / "figs", jobs=2)
    assert rep.ok and len(rep.done) == 6
    # two loky workers give what the jobs computed one after another in this process gave
    assert (tmp_path / "r" / "summary.csv").read_text() == (reference_run / "summary.csv").read_text()
    df = pd.read_csv(tmp_path / "r" / "summary.csv")
    assert {"method", "split", "fold", "seed", "metric", "value", "unit"} <= set(df.columns)
    for m in ("w1", "w1_ratio", "jsd", "ks", "paired_dtw", "pour_error_ml", "pour_error_pct", "spill_ml",
              "success", "stopped", "stopped_tilted", "cut", "out_of_range"):
        assert (df.metric == m).sum() == 6
    report = (tmp_path / "r" / "report.md").read_text()
    assert "| knn |" in report and "w1_ratio" in report
    # every cell of every metric table carries an interval
    from pourbench.eval.report._report import REPORT_METRICS

    tables = [b for b in report.split("\n## ")[1:] if b.split(" ", 1)[0] in REPORT_METRICS]
    assert len(tables) == len(REPORT_METRICS)
    for block in tables:
        rows = [ln for ln in block.splitlines() if ln.startswith("| ") and not ln.startswith("| method")]
        cells = [c for row in rows for c in row.split("|")[2:-1]]
        assert len(cells) == 2 * 3 and all(" [" in c and c.strip().endswith("]") for c in cells), block
    # figures go where they are asked for, never a second copy in the results directory
    assert (tmp_path / "figs" / "heatmap_w1_ratio.png").exists()
    assert not list((tmp_path / "r").rglob("*.png"))
    # knn replays a demonstration: its paired DTW is below mean's on average
    pivot = df[df.metric == "paired_dtw"].pivot_table(index="split", columns="method", values="value")
    assert (pivot["knn"] < pivot["mean"]).mean() >= 2 / 3


def test_resume_skips_finished_and_recomputes_corrupt(bench_data, reference_run, tmp_path):
    import shutil

    out = tmp_path / "r"
    shutil.copytree(reference_run, out)  # the run _run(bench_data, out) makes
    first = (out / "summary.csv").read_text()
    files = sorted((out / "jobs").glob("*.json"))
    files[0].write_text(files[0].read_text()[:100])  # truncated
    rep = _run(bench_data, out)
    assert len(rep.done) == 1 and len(rep.skipped) == 5 and len(rep.corrupt) == 1
    assert (out / "summary.csv").read_text() == first


def test_failing_job_is_recorded_and_others_complete(bench_data, tmp_path, monkeypatch):
    from tests.fakes import register

    register(monkeypatch, "wrongshape")
    rep = _run(bench_data, tmp_path / "r", methods=["wrongshape", "mean"], splits=SPLITS3[:1])
    assert not rep.ok and len(rep.failed) == 1 and len(rep.done) == 1
    rec = read_job(Path(rep.failed[0]["path"]))
    assert rec.status == "failed" and "shapes" in rec.error and "Traceback" in rec.traceback
    assert "wrongshape" in (tmp_path / "r" / "report.md").read_text()


def test_dask_local_cluster_equals_local_run(bench_data, reference_run, tmp_path):
    """Two Dask workers give what the jobs computed one after another in this process gave
    (two loky workers: test_run_writes_summary_and_report)."""
    b = _run(bench_data, tmp_path / "dask", jobs=2, backend="dask")
    assert b.ok and len(b.done) == 6
    assert (reference_run / "summary.csv").read_text() == (tmp_path / "dask" / "summary.csv").read_text()


def test_folds_with_too_few_test_trials_are_skipped_or_fail_before_work(small_dataset, tmp_path):
    from pourbench.data import PourDataError, split
    from pourbench.eval.harness._plan import MIN_TEST_TRIALS, runnable_folds

    ds = small_dataset
    m = ds.meta
    default = ((m.cup == "cup3") & (m.container == "ctn4") & (m.material == "beans")).to_numpy()
    ds = ds.subset(~default | (np.cumsum(default) <= 2))  # the default 3-way fold keeps 2 test trials
    kept, notes = runnable_folds(ds, "cup+container+material", "all")
    assert ("cup3", "ctn4", "beans") not in kept and any("cup3+ctn4+beans" in n for n in notes)
    assert all(len(split(ds, "cup+container+material", f)[1]) >= MIN_TEST_TRIALS for f in kept)
    assert len(kept) + len(notes) == 6 * 10 * 3
    p = save(ds, tmp_path / "d.npz")
    with pytest.raises(PourDataError, match="at least 3 test trials"):
        _run(p, tmp_path / "r", splits=["cup+container+material"])
    assert not (tmp_path / "r" / "jobs").exists()


def test_figures_regenerate_from_results_alone(bench_data, tmp_path):
    from pourbench.cli import main

    _run(bench_data, tmp_path / "r", splits=SPLITS3[:1])
    assert main(["figures", str(tmp_path / "r"), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "grid__knn.png").exists()
    assert (tmp_path / "figs" / "histograms" / "mean__cup+container+material.png").exists()
    # drawn by two worker processes beside this one, the same files byte for byte
    assert main(["figures", str(tmp_path / "r"), "--out", str(tmp_path / "alone"), "--jobs", "1"]) == 0
    drawn = {p.relative_to(tmp_path / "figs"): p.read_bytes() for p in (tmp_path / "figs").rglob("*.png")}
    assert drawn == {p.relative_to(tmp_path / "alone"): p.read_bytes() for p in (tmp_path / "alone").rglob("*.png")}
    # a directory without job files is a usage error, not a traceback
    (tmp_path / "empty").mkdir()
    assert main(["figures", str(tmp_path / "empty"), "--out", str(tmp_path / "none")]) == 2
    assert not (tmp_path / "none").exists()


def test_outcome_of_replayed_demonstrations_is_their_own(bench_data):
    from pourbench.data import load, split
    from pourbench.eval import outcome

    _, test = split(load(bench_data), "cup+material")
    out = outcome(test, test.theta, test.lengths, np.ones(len(test), bool))
    spilled = out["spill_ml"] > 1e-6
    # replaying a demonstration pours what it poured: within 2 % for nearly all trials
    assert np.mean(np.abs(out["pour_error_pct"]) < 2.0) > 0.9
    # a demonstration that spilled is never a success; the others all are
    assert not out["success"][spilled].any() and out["success"][~spilled].mean() > 0.95
    # the outcome of a trial does not depend on the rest of its batch
    one = outcome(test.subset([0]), test.theta[:1], test.lengths[:1], np.ones(1, bool))
    assert one["poured_ml"][0] == out["poured_ml"][0]


def test_learned_force_environment_run(bench_data, tmp_path):
    # with the human reference beside the methods: its records (the lab's redo) are judged by no frc
    rep = _run(bench_data, tmp_path / "frc", splits=SPLITS3[:1], env="frc", preset="smoke", seeds=1, reference=True)
    assert rep.ok, rep.failed
    df = pd.read_csv(tmp_path / "frc" / "summary.csv")
    assert set(df.env) == {"frc"} and (df.metric == "pour_error_pct").sum() == 3
    # the frc network is trained once per (split, fold, seed) and shared by the methods
    assert len(list((tmp_path / "frc" / "cache").glob("frc-*.joblib"))) == 1
    # the judge is checked where it judges: its error on the held-out trials, recomputed here
    import joblib

    from pourbench.data import load, split

    rec = read_job(next((tmp_path / "frc" / "jobs").glob("mean__*.json")))
    frc = joblib.load(next((tmp_path / "frc" / "cache").glob("frc-judge-*.joblib")))
    _, test = split(load(bench_data), rec.split, rec.fold)
    judge = rec.extra["judge"]
    assert judge["frc_tested_on"] == len(test) == rec.n_test
    assert judge["frc_test_mse_lbf2"] == pytest.approx(frc.error(test.recorded()))
    assert judge["frc_test_mse_lbf2"] != judge["frc_training_mse_lbf2"]
    report = (tmp_path / "frc" / "report.md").read_text()
    assert "held-out error" in report and f"{judge['frc_test_mse_lbf2']:.3g}" in report
    assert "trained with seed 7919001" in report


def test_jobs_runlongest_first(bench_data):
    from pourbench.data import load, split
    from pourbench.eval.harness._plan import longest_first, plan_jobs

    ds = load(bench_data)
    from pourbench.eval import RunConfig

    specs = plan_jobs(ds, bench_data, ds.content_hash(),
                      RunConfig(["mean", "lstm"], reference=False, splits=list(SPLITS3), seeds=1,
                                preset="smoke"), "/tmp/unused", 1)
    order = longest_first(specs, ds)
    assert sorted(order, key=id) == sorted(specs, key=id)
    assert [s.method for s in order] == ["lstm"] * 3 + ["mean"] * 3
    sizes = {s.split: split(ds, s.split, s.fold) for s in specs}
    train_steps = [sizes[s.split][0].lengths.sum() for s in order[:3]]
    test_steps = [sizes[s.split][1].lengths.sum() for s in order[3:]]
    assert train_steps == sorted(train_steps, reverse=True)
    assert test_steps == sorted(test_steps, reverse=True)


def test_every_seed_0_job_starts_before_the_seeds_that_wait_for_its_tuning(bench_data):
    # the tuning of a (method, split, fold) is made once, by whichever of its seeds comes
    # first; seeds side by side would leave a worker waiting on its lock
    from pourbench.data import load
    from pourbench.eval import RunConfig
    from pourbench.eval.harness._plan import longest_first, plan_jobs

    ds = load(bench_data)
    specs = plan_jobs(ds, bench_data, ds.content_hash(),
                      RunConfig(["gmr", "mean", "lstm"], reference=False, splits=list(SPLITS3), seeds=3,
                                preset="smoke"), "/tmp/unused", 1)
    order = longest_first(specs, ds)
    assert sorted(order, key=id) == sorted(specs, key=id)
    heavy = [s for s in order if s.method == "lstm"]
    assert order[:len(heavy)] == heavy
    for group in (heavy, order[len(heavy):]):
        seeds = [s.seed for s in group]
        assert seeds == sorted(seeds, key=lambda k: k > 0), seeds
    first = {}
    for i, s in enumerate(order):
        first.setdefault((s.method, s.split), i)
        assert first[s.method, s.split] <= i and order[first[s.method, s.split]].seed == 0


def test_retained_freed_memory_is_reused():
    # a large block: mmap'd and handed back on free by default; from the heap, and kept, after
    code = """if True:
        import ctypes
        from pourbench._utils import retain_freed_memory
        class MallInfo2(ctypes.Structure):
            _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd",
                                                       "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]
        libc = ctypes.CDLL(None)
        libc.mallinfo2.restype = MallInfo2
        libc.malloc.restype = ctypes.c_void_p
        libc.free.argtypes = [ctypes.c_void_p]
        def probe():
            p = libc.malloc(64 << 20)
            mmapped = libc.mallinfo2().hblkhd
            libc.free(p)
            return mmapped, libc.mallinfo2().fordblks
        print(*probe(), retain_freed_memory(), *probe())
    """
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if res.returncode != 0 and "mallinfo2" in res.stderr:
        pytest.skip("no glibc >= 2.33")
    mmapped0, kept0, accepted, mmapped1, kept1 = res.stdout.split()
    if accepted != "True":
        pytest.skip("the allocator refused the settings")
    size = 64 << 20
    assert int(mmapped0) >= size and int(kept0) < size  # default: mapped, returned on free
    assert int(mmapped1) < size and int(kept1) >= size  # retained: from the heap, kept after free


def test_profile_writes_a_time_breakdown_that_adds_up(bench_data, tmp_path, capsys):
    import json

    from pourbench.cli import main

    out = tmp_path / "r"
    assert main(["run", "--no-reference",
                 "--no-tune", "--data", str(bench_data), "--methods", "mean,knn", "--splits", ",".join(SPLITS3),
                 "--out", str(out), "--jobs", "1", "--profile", "--quiet"]) == 0
    table = (out / "time_breakdown.md").read_text()
    assert (out / "profile.txt").exists() and table in capsys.readouterr().out
    rows = {line.split("|")[1].strip(): [float(c) for c in line.split("|")[2:-2]]
            for line in table.splitlines() if line.startswith("| ") and not line.startswith("| method")}
    walls = {"mean": 0.0, "knn": 0.0}
    for p in (out / "jobs").glob("*.json"):
        rec = json.loads(p.read_text())
        walls[rec["method"]] += rec["wall_s"]
        assert set(rec["timing"]) == {"tune_s", "fit_s", "rollout_s", "dtw_scores_s", "bootstrap_s", "outcome_s"}
    for name, wall in walls.items():
        assert rows[name][-1] == pytest.approx(wall, abs=0.06)  # total column
        assert sum(rows[name][:-1]) == pytest.approx(wall, abs=0.04)  # phases + other
    assert rows["all"][-1] == pytest.approx(sum(walls.values()), abs=0.06)
    assert "Parent process" in table and "jobs" in table


def test_methods_never_see_the_labs_ground_truth(bench_data, tmp_path, monkeypatch):
    from dataclasses import fields

    from pourbench.data import load
    from pourbench.data import RECORDED_META
    from pourbench.sim import HIDDEN_FIELDS
    from tests import fakes

    fakes.register(monkeypatch, "spy")
    rep = _run(bench_data, tmp_path / "r", methods=["spy"], splits=["cup"])
    assert rep.ok
    train = fakes.Spy.seen["train"]
    full = load(bench_data)
    assert set(full.meta.columns) > set(RECORDED_META) | set(HIDDEN_FIELDS) | {"v_poured_ml", "v_init_ml"}
    # what fit receives holds the streams, z and the identities only
    assert list(train.meta.columns) == list(RECORDED_META)
    ctx = fakes.Spy.seen["contexts"]
    assert {f.name for f in fields(ctx)} == {"z", "theta_1", "f_1", "t_max", "dt"}
    assert ctx.z.shape[1] == 8


def test_stochastic_methods_run_every_seed_deterministic_ones_once(bench_data):
    from pourbench.data import load
    from pourbench.eval.harness._plan import plan_jobs

    ds = load(bench_data)
    from pourbench.eval import RunConfig

    specs = plan_jobs(ds, bench_data, ds.content_hash(),
                      RunConfig(["mean", "gmr", "lstm"], reference=False, splits=list(SPLITS3[:1]), seeds=3,
                                preset="smoke"),
                      "/tmp/unused", 1)
    seeds = {m: sorted(s.seed for s in specs if s.method == m) for m in ("mean", "gmr", "lstm")}
    assert seeds == {"mean": [0], "gmr": [0, 1, 2], "lstm": [0, 1, 2]}
    assert len({s.path for s in specs}) == len(specs)  # one record per (method, split, fold, seed)


def test_tuning_is_chosen_once_and_shared_by_the_seeds(bench_data, tmp_path):
    rep = _run(bench_data, tmp_path / "t", methods=["gmr"], splits=SPLITS3[:1], seeds=2, tune=True)
    assert rep.ok, rep.failed
    recs = sorted((read_job(p) for p in (tmp_path / "t" / "jobs").glob("*.json")), key=lambda r: r.seed)
    assert [r.seed for r in recs] == [0, 1]
    assert recs[0].extra["fitted_params"] == recs[1].extra["fitted_params"]
    assert recs[1].extra["tuning"]["cached"] and recs[0].extra["tuning"]["table"] == recs[1].extra["tuning"]["table"]
    assert recs[0].metrics != recs[1].metrics  # the seed still changes the fit


def test_waiting_for_another_process_tuning_the_job_is_timed_apart_from_tuning(bench_data, tmp_path):
    import threading
    import time

    from filelock import FileLock

    from pourbench.data import load, split
    from pourbench.eval import RunConfig
    from pourbench.eval.harness._caches import tuned_params
    from pourbench.eval.harness._plan import plan_jobs

    ds = load(bench_data)
    spec = plan_jobs(ds, bench_data, ds.content_hash(), RunConfig(["fpca"], reference=False, splits=SPLITS3[:1]),
                     tmp_path, 1)[0]
    train, _ = split(ds, spec.split, spec.fold)
    first = {}
    params, record = tuned_params(spec, train, first)
    assert record["searched"] and first["tune_wait_s"] < 0.5
    (lock_path,) = (tmp_path / "cache").rglob("tune-*.lock")
    held, release = threading.Event(), threading.Event()

    def other_process_tuning():
        with FileLock(str(lock_path)):
            held.set()
            release.wait(5)

    other = threading.Thread(target=other_process_tuning)
    other.start()
    held.wait(5)
    threading.Timer(1.0, release.set).start()
    waited = {}
    t0 = time.perf_counter()
    again, cached = tuned_params(spec, train, waited)
    other.join()
    assert again == params and cached["cached"]
    assert 0.9 <= waited["tune_wait_s"] <= time.perf_counter() - t0


def test_k_folds_start_with_the_default_and_spread_over_the_elements(bench_data):
    from pourbench.data import default_fold, load
    from pourbench.eval.harness._plan import runnable_folds

    ds = load(bench_data)
    three, _ = runnable_folds(ds, "cup", 3)
    assert three[0] == tuple(default_fold("cup", ds)) and len(set(three)) == 3
    two_way, _ = runnable_folds(ds, "cup+material", 3)
    cups, mats = {f[0] for f in two_way}, {f[1] for f in two_way}
    assert len(cups) == 3 and len(mats) == min(3, len(set(ds.meta.material)))  # no element held out twice early
    assert runnable_folds(ds, "cup", 3) == (three, [])  # deterministic
    everything, _ = runnable_folds(ds, "cup", "all")
    assert set(runnable_folds(ds, "cup", 99)[0]) == set(everything)


def test_robustness_runs_each_lab_draw_resumably_and_ranks_them(bench_dataset, tmp_path):
    from pourbench.eval import RunConfig, run_robustness

    # two small "lab draws" (halves of one small lab) instead of two full synthetic labs,
    # whose generation is tested elsewhere
    halves = {k: save(bench_dataset.subset(np.arange(k, len(bench_dataset), 2)), tmp_path / f"half{k}.npz")
              for k in (0, 1)}
    kw = dict(config=RunConfig(["mean", "knn"], reference=False, splits=["material", "cup+material"], tune=False),
              progress=False,
              datasets=halves)
    both = run_robustness([0, 1], tmp_path, figures_dir=tmp_path / "figs", **kw)
    assert list(both) == ["w1_ratio", "pour_error_pct"]
    res = both["w1_ratio"]
    for seed in (0, 1):
        assert len(list((tmp_path / f"lab-{seed}" / "jobs").glob("*.json"))) == 4
    assert set(res["per_split"]) == {"material", "cup+material"}
    # two methods: tau is +1 or -1 per split; the median is the median of those
    taus = [t for sp in res["per_split"].values() for t in sp["taus"].values()]
    assert set(taus) <= {-1.0, 1.0} and res["median_tau"] == pytest.approx(float(np.median(taus)))
    text = (tmp_path / "robustness.md").read_text()
    assert "(w1_ratio)" in text and "(pour_error_pct)" in text and "| cup+material |" in text
    assert (tmp_path / "figs" / "robustness_w1_ratio.png").stat().st_size > 10_000
    assert not list(tmp_path.glob("lab-*/**/*.png"))  # figures only where asked for
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("jobs/*.json")}
    run_robustness([0, 1], tmp_path, **kw)  # resumes: no job is recomputed
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("jobs/*.json")} == stamps


def test_data_without_the_default_element_hold_out_another_and_say_which(bench_dataset):
    from pourbench.eval import report_markdown, summary_frame
    from pourbench.eval.harness._plan import runnable_folds
    from tests.fakes import fake_record

    ds = bench_dataset.subset(np.flatnonzero(bench_dataset.meta["cup"].astype(str).to_numpy() != "cup3"))
    kept, notes = runnable_folds(ds, "cup", "default")
    assert kept and kept[0] != ("cup3",)
    assert any(f"holding out {kept[0][0]} instead" in n and "cup3" in n for n in notes), notes
    assert runnable_folds(bench_dataset, "cup", "default")[1] == []  # the default fold: no note
    # the report names a fold that is not the paper's, and says nothing for the default one
    rec, other = (fake_record("a", "cup", 0, 0.2, [1.0, 2.0], fold=(f,)) for f in ("cup3", "cup1"))
    assert "Held out other elements than the default (cup: cup3): cup cup1." in report_markdown(
        summary_frame([other]), [], [other])
    assert "Held out other elements" not in report_markdown(summary_frame([rec]), [], [rec])


def test_the_progress_bar_names_the_jobs_running_now(tmp_path):
    import time

    from pourbench.eval.harness._executors import running_jobs_bar

    locks = tmp_path / "locks"
    locks.mkdir()
    (locks / "lstm__cup__cup3__s1__0123456789abcdef.running").write_text("1")
    (locks / "dmp__material__beans__s0__0123456789abcdef.running").write_text("1")
    with running_jobs_bar(tmp_path, 3, True, poll_s=0.02) as bar:
        deadline = time.monotonic() + 5
        while not bar.postfix and time.monotonic() < deadline:
            time.sleep(0.02)
        assert bar.postfix == "running: dmp material s0, lstm cup s1"
        for marker in locks.glob("*.running"):
            marker.unlink()  # the jobs finished
        deadline = time.monotonic() + 5
        while bar.postfix and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not bar.postfix
