"""The benchmark harness: jobs (method x split x fold x seed), cache, resume, parallelism.

Every job writes one JSON file atomically into ``OUT/jobs/``; its name carries a key
that hashes the method's full config, the split, fold, seed, environment, the dataset's
hash and the package version, so a rerun skips what is done, recomputes what is
missing or corrupt, and never mixes results of another config or dataset into the
summary.  The test-vs-test DTW matrix of each (split, fold) is computed once, by the
parent, and cached in ``OUT/cache/``.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from os import PathLike as _OsPathLike
from pathlib import Path

import numpy as np
from filelock import FileLock, Timeout

from .. import __version__
from .._utils import atomic_path, atomic_write_text, retain_freed_memory
from ..data import (SPLITS, PourDataError, PourDataset, default_fold, folds, lab_fingerprint, load, save, split,
                    synthetic_dataset)
from ..methods import get_method, get_method_class, rollout
from ..sim import PhysicsEnv, PourParams
from ._dtw import dtw_matrix
from ._figures import figures_up_to_date, make_figures
from ._outcome import out_of_range, outcome
from ._records import UNITS, JobRecord, read_job, write_job
from ._report import write_outputs
from ._scores import bootstrap_w1_ratio, histogram, matrix_scores
from ._tuning import TUNING_BUDGET, TUNING_SEED, candidates, select_checkpoint, tune

DEFAULT_METHODS = ("lstm", "lstm-robust", "force-servo", "dmp", "gmr", "gmr-ds", "fpca", "promp", "knn", "mean")
MIN_TEST_TRIALS = 3  # a fold with fewer test trials is skipped (with a note)
N_EXAMPLES = 6
PathLike = str | _OsPathLike


@dataclass(frozen=True)
class JobSpec:
    method: str
    params: dict
    config: dict
    split: str
    fold: tuple
    seed: int
    env: str
    preset: str
    dataset_path: str
    dataset_hash: str
    out_dir: str
    threads: int = 1
    tune: bool = False
    label: str = ""  # the name results are reported under (a variant's); the method's name if empty

    @property
    def name(self) -> str:
        return self.label or self.method

    def key(self) -> str:
        ident = {"config": self.config, "split": self.split, "fold": list(self.fold), "seed": self.seed,
                 "env": self.env, "preset": self.preset, "dataset": self.dataset_hash, "version": __version__}
        if self.tune:  # what is searched is part of what determines the result
            ident["tuning"] = {"budget": TUNING_BUDGET, "candidates": candidates(self.method, self.params)}
        return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def path(self) -> Path:
        fold = "-".join(self.fold)
        return Path(self.out_dir) / "jobs" / f"{self.name}__{self.split}__{fold}__s{self.seed}__{self.key()}.json"


def _cache_path(out_dir, kind, split_name, fold, dataset_hash, suffix):
    return Path(out_dir) / "cache" / f"{kind}__{split_name}__{'-'.join(fold)}__{dataset_hash}{suffix}"


_DATASETS: dict = {}


def _dataset(path):
    if path not in _DATASETS:
        _DATASETS[path] = load(path)
    return _DATASETS[path]


def demo_dtw_matrix(out_dir: PathLike, dataset: PourDataset, split_name: str, fold: Sequence[str],
                    dataset_hash: str, n_jobs: int | None = None) -> np.ndarray:
    """DTW between every pair of test trials of (split, fold), cached on disk."""
    p = _cache_path(out_dir, "h1", split_name, fold, dataset_hash, ".npy")
    if p.exists():
        try:
            return np.load(p, allow_pickle=False)
        except Exception:
            p.unlink()
    _, test = split(dataset, split_name, fold)
    D = dtw_matrix(test.theta_list(), n_jobs=n_jobs)
    with atomic_path(p, suffix=".npy") as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, D)
    return D


def force_model(out_dir: PathLike, train: PourDataset, split_name: str, fold: Sequence[str], seed: int, preset: str,
                dataset_hash: str, progress: bool = False):
    """The ``frc`` network of (split, fold, seed), trained once and cached."""
    import joblib

    from ..methods import ForceModel  # torch: imported only when the learned environment is asked for

    p = _cache_path(out_dir, f"frc-{preset}-s{seed}", split_name, fold, dataset_hash, ".joblib")
    if p.exists():
        try:
            return joblib.load(p)
        except Exception:
            p.unlink()
    model = ForceModel(preset=preset, progress=progress).fit(train, seed=seed)
    with atomic_path(p, suffix=".joblib") as tmp:
        joblib.dump(model, tmp)
    return model


def tuned_params(spec: JobSpec, train: PourDataset) -> tuple[dict, dict]:
    """The job's tuned parameters: chosen once per (method config, split, fold) with
    :data:`~pourbench.eval._tuning.TUNING_SEED` and shared by every seed (the seeds
    measure the spread of the fit given its configuration), cached in ``OUT/cache/``."""
    ident = json.dumps({"config": spec.config, "tuning": candidates(spec.method, spec.params),
                        "budget": TUNING_BUDGET, "version": __version__}, sort_keys=True)
    digest = hashlib.sha256(ident.encode()).hexdigest()[:12]
    p = _cache_path(spec.out_dir, f"tune-{spec.name}-{digest}", spec.split, spec.fold, spec.dataset_hash, ".json")
    p.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(p) + ".lock"):
        if p.exists():
            try:
                got = json.loads(p.read_text())
                return got["params"], {**got["record"], "cached": True}
            except (ValueError, KeyError):
                p.unlink()
        params, record = tune(spec.method, spec.params, train, spec.split, TUNING_SEED)
        atomic_write_text(p, json.dumps({"params": params, "record": record}, default=float))
    return params, record


def is_checkpointed(method_name: str) -> bool:
    """Whether the method keeps training checkpoints (the LSTMs), picked by :func:`select_checkpoint`."""
    return hasattr(get_method_class(method_name), "use_checkpoint")


def _configure_worker(n):
    """Threads and allocator of the process that runs a job (the caller's own with ``jobs=1``)."""
    import numba
    import torch

    retain_freed_memory()
    torch.set_num_threads(max(1, n))
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))


def _summarise(scores, paired, out, lengths, demo_lengths):
    return {**scores, "paired_dtw": float(np.median(paired)),
            "pour_error_ml": float(np.median(np.abs(out["pour_error_ml"]))),
            "pour_error_pct": float(np.median(np.abs(out["pour_error_pct"]))),
            "spill_ml": float(np.mean(out["spill_ml"])), "success": float(np.mean(out["success"])),
            "stopped": float(np.mean(out["stopped"])), "stopped_tilted": float(np.mean(out["stopped_tilted"])),
            "cut": float(np.mean(out["cut"])), "out_of_range": float(np.mean(out["out_of_range"])),
            "length_ratio": float(np.median(lengths / demo_lengths))}


def run_job(spec: JobSpec, wait: bool = True) -> dict:
    """Fit, roll out and score one job; write its record atomically; return a short status.

    Holds a lock on the job (``OUT/locks/``, an OS file lock: the kernel releases it when
    its process dies, so a killed run leaves no stale lock) while it runs.  A job locked by
    another run on the same results directory is, with ``wait=False``, left to it (status
    ``"busy"``); with ``wait=True`` this run waits and then takes the finished record
    instead of computing the job again.
    """
    lock = FileLock(Path(spec.out_dir) / "locks" / (spec.path.stem + ".lock"), timeout=-1 if wait else 0)
    Path(lock.lock_file).parent.mkdir(parents=True, exist_ok=True)
    try:
        lock.acquire()
    except Timeout:
        return {"path": str(spec.path), "status": "busy", "error": None}
    try:
        if spec.path.exists():
            try:
                done = read_job(spec.path)
            except ValueError:
                done = None
            if done is not None and done.ok:
                return {"path": str(spec.path), "status": "ok", "error": None}
        return _run_job(spec)
    finally:
        lock.release()


def _run_job(spec: JobSpec) -> dict:
    t_start = time.perf_counter()
    record = JobRecord(key=spec.key(), status="ok", method=spec.name, split=spec.split, fold=list(spec.fold),
                       seed=spec.seed, env=spec.env, preset=spec.preset, params=spec.params, config=spec.config,
                       dataset_hash=spec.dataset_hash, version=__version__, units=dict(UNITS))
    try:
        _configure_worker(spec.threads)
        ds = _dataset(spec.dataset_path)
        train, test = split(ds, spec.split, spec.fold)
        D_test = demo_dtw_matrix(spec.out_dir, ds, spec.split, spec.fold, spec.dataset_hash, spec.threads)
        t0 = time.perf_counter()
        params, tuning = dict(spec.params), None
        checkpointed = spec.tune and is_checkpointed(spec.method)
        if spec.tune and not checkpointed:
            # chosen on the training trials only; the lab's ground truth serves the validation
            # rollouts (as a robot would), never the fit
            params, tuning = tuned_params(spec, train)
        tune_s = time.perf_counter() - t0
        method = get_method(spec.method, **params)
        t0 = time.perf_counter()
        if checkpointed:
            # early stopping: trained on the inner fold's training trials, the checkpoint
            # chosen closed loop on the held-out training elements
            tuning = select_checkpoint(method, train, spec.split, spec.seed)
        else:
            # methods see what a real lab records, never the synthetic lab's ground truth
            method.fit(train.recorded(), seed=spec.seed)
        fit_s = time.perf_counter() - t0
        if spec.env == "physics":
            env = PhysicsEnv(test, noise=True, seed=spec.seed)
        elif spec.env == "frc":
            frc = force_model(spec.out_dir, train, spec.split, spec.fold, spec.seed, spec.preset,
                              spec.dataset_hash)
            env = frc.force_env(test.context)
        else:
            raise ValueError(f"unknown environment {spec.env!r}")
        t0 = time.perf_counter()
        r = rollout(method, env, test.context, test.theta[:, 0], t_max=ds.t_max)
        rollout_s = time.perf_counter() - t0
        if not np.isfinite(r.theta).all():
            raise FloatingPointError("generated trajectories contain NaN or inf")
        gen = r.theta_list()
        t0 = time.perf_counter()
        D2 = dtw_matrix(gen, test.theta_list(), n_jobs=spec.threads)
        scores, h1, edges = matrix_scores(D_test, D2)
        w1_interval = bootstrap_w1_ratio(D_test, D2, seed=spec.seed)
        paired = np.diag(D2)
        scoring_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        out = outcome(test, r.theta, r.lengths, r.stopped)
        train_max = float(max(t.max() for t in train.theta_list()))
        out["out_of_range"] = out_of_range(r.theta, r.lengths, train_max)
        outcome_s = time.perf_counter() - t0
        metrics = _summarise(scores, paired, out, r.lengths, test.lengths)
        bad = [k for k, v in metrics.items() if not np.isfinite(v)]
        if bad:
            raise FloatingPointError(f"non-finite metrics: {bad}")
        ex = np.arange(min(N_EXAMPLES, len(test)))
        record.metrics = metrics
        record.n_train, record.n_test = len(train), len(test)
        record.histogram = {"edges": edges.tolist(), "h1": histogram(h1, edges).tolist(),
                            "h2": histogram(D2.ravel(), edges).tolist(),
                            "h2_overflow": float(np.mean(D2.ravel() > edges[-1]))}
        record.per_trial = {"trial_id": test.trial_ids, "paired_dtw": np.round(paired, 5).tolist(),
                            **{k: np.round(np.asarray(v, float), 4).tolist() for k, v in out.items()},
                            "length": r.lengths.tolist()}
        record.examples = {"trial_id": [test.trial_ids[i] for i in ex],
                           "generated": [np.round(gen[i], 2).tolist() for i in ex],
                           "demo": [np.round(test.theta[i, : test.lengths[i]], 2).tolist() for i in ex]}
        record.extra = {"training_errors": getattr(method, "training_errors_", None), "fitted_params": params,
                        "tuning": tuning, "device": params.get("device", "cpu"),
                        "intervals": {"w1_ratio": list(w1_interval)},
                        "n_fit": int(tuning["n_inner_train"]) if checkpointed else len(train)}
        record.timing = {"tune_s": tune_s, "fit_s": fit_s, "rollout_s": rollout_s, "dtw_scores_s": scoring_s,
                         "outcome_s": outcome_s}
    except Exception as exc:
        record.status, record.metrics = "failed", None
        record.error, record.traceback = f"{type(exc).__name__}: {exc}", traceback.format_exc()
    record.wall_s = time.perf_counter() - t_start
    write_job(record, spec.path)
    return {"path": str(spec.path), "status": record.status, "error": record.error}


@dataclass
class RunReport:
    out_dir: Path
    done: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    corrupt: list = field(default_factory=list)
    notes: list = field(default_factory=list)  # folds skipped, and why
    wall_s: float = 0.0
    phases: dict = field(default_factory=dict)  # the parent's own steps, seconds

    @property
    def ok(self) -> bool:
        return not self.failed


def spread_folds(candidates: list[tuple], first: tuple, k: int) -> list[tuple]:
    """``k`` of ``candidates``, ``first`` first, then each time the fold that holds out the
    most elements not held out yet (ties: sorted order): deterministic, spread over the
    elements."""
    pool = sorted(candidates)
    chosen = [first] if first in pool else []
    pool = [f for f in pool if f not in chosen]
    while pool and len(chosen) < k:
        seen = [set(f[i] for f in chosen) for i in range(len(pool[0]))]
        # max keeps the first of equal scores: the earliest in sorted order
        best = max(pool, key=lambda f: sum(v not in seen[i] for i, v in enumerate(f)))
        chosen.append(best)
        pool.remove(best)
    return chosen[:k]


def runnable_folds(dataset: PourDataset, split_name: str, fold_mode) -> tuple[list[tuple], list[str]]:
    """The folds of ``split_name`` to run, and a note for each one skipped.

    ``fold_mode`` is ``"default"`` (the paper's held-out elements), ``"all"``, or a number
    K: K folds spread over the elements (:func:`spread_folds`, the default fold first).  A
    fold whose test set would hold fewer than :data:`MIN_TEST_TRIALS` trials, or that
    leaves no training trial, is skipped.
    """
    if fold_mode == "default":
        candidates = [default_fold(split_name, dataset)]
    else:
        candidates = folds(split_name, dataset)
    kept, notes = [], []
    for fold in candidates:
        try:
            split(dataset, split_name, fold, min_test=MIN_TEST_TRIALS)
        except PourDataError as exc:
            if fold_mode in ("default", "all"):
                notes.append(f"skipped {split_name} fold {'+'.join(fold)}: {exc.args[0].split(': ', 1)[-1]}")
            continue
        kept.append(tuple(fold))
    if fold_mode not in ("default", "all"):
        kept = spread_folds(kept, tuple(default_fold(split_name, dataset)), int(fold_mode))
    return kept, notes


def plan_jobs(dataset: PourDataset, dataset_path: PathLike, dataset_hash: str, methods: Sequence[str],
              splits: Sequence[str], fold_mode: str, seeds: int, preset: str, env: str, out_dir: PathLike,
              threads: int, method_params: dict | None = None, tune: bool = False,
              variants: dict | None = None, device: str = "cpu") -> list[JobSpec]:
    """One :class:`JobSpec` per (method, split, fold, seed), in that order.

    ``methods`` are labels: a method's name, or a variant's (``variants`` maps it to the
    method); ``method_params`` are keyed by label.  A stochastic method (its class's
    ``stochastic``) runs with seeds ``0 .. seeds - 1``, a deterministic one with seed 0.
    ``device`` is where the LSTMs train.
    """
    specs = []
    fold_lists = {sp: runnable_folds(dataset, sp, fold_mode)[0] for sp in splits}
    for label in methods:
        name = (variants or {}).get(label, label)
        params = dict((method_params or {}).get(label, {}))
        if is_checkpointed(name):
            params.setdefault("preset", preset)
            params.setdefault("train_frc", False)
            params.setdefault("progress", False)
            if device != "cpu":
                params.setdefault("device", device)
        method = get_method(name, **params)
        config = method.config()
        for sp in splits:
            for fold in fold_lists[sp]:
                for seed in range(seeds if method.stochastic else 1):
                    specs.append(JobSpec(name, params, config, sp, tuple(fold), seed, env, preset,
                                         str(dataset_path), dataset_hash, str(out_dir), threads, tune,
                                         label if label != name else ""))
    return specs


def run_benchmark(methods: Sequence[str] = DEFAULT_METHODS, splits: Sequence[str] = SPLITS, fold_mode: str = "default",
                  seeds: int = 3, preset: str = "default", env: str = "physics", data: PathLike | None = None,
                  out_dir: PathLike | None = None, jobs: int = 1, backend: str = "loky", scheduler: str | None = None,
                  force: bool = False, progress: bool = True, method_params: dict | None = None, data_seed: int = 0,
                  figures_dir: PathLike | None = None, tune: bool = True,
                  variants: dict | None = None, device: str = "cpu") -> RunReport:
    """Run (or resume) a benchmark; see ``pourbench run --help``.

    Writes the job records into ``out_dir/jobs/``, ``summary.csv`` and ``report.md``
    into ``out_dir``, and the figures into ``figures_dir`` when given.  With ``tune``, each
    job chooses its method's hyperparameters by the inner validation of
    :mod:`pourbench.eval._tuning` on its training trials (what was chosen is in the record).
    Stochastic methods run with ``seeds`` seeds, deterministic ones once; ``device``
    (``"cpu"`` or ``"cuda"``) is where the LSTMs train (CPU results are the reference).
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    phases = {}
    out = Path(out_dir or "results/default")
    out.mkdir(parents=True, exist_ok=True)
    for sp in splits:
        if sp not in SPLITS:
            raise ValueError(f"unknown split {sp!r}; choose from {', '.join(SPLITS)}")
    if data is None:
        # the synthetic lab is deterministic: a saved copy made by the same lab code and
        # arguments stands in for regenerating it
        ds_path = (out / "dataset.npz").resolve()
        key_path = out / "dataset.key"
        key = lab_fingerprint(seed=data_seed)
        ds = None
        if ds_path.exists() and key_path.exists() and key_path.read_text().strip() == key:
            try:
                ds = load(ds_path)
            except PourDataError:
                ds = None
        if ds is None:
            fresh = synthetic_dataset(seed=data_seed)
            try:
                same = ds_path.exists() and load(ds_path).content_hash() == fresh.content_hash()
            except PourDataError:
                same = False
            if not same:
                save(fresh, ds_path)
            atomic_write_text(key_path, key + "\n")
            ds = load(ds_path)
    else:
        ds_path = Path(data).resolve()
        ds = load(ds_path)
    phases["dataset_s"] = time.perf_counter() - t0
    notes = _check_dataset(ds, splits, fold_mode)
    dataset_hash = ds.content_hash()
    _DATASETS[str(ds_path)] = ds
    threads = max(1, (os.cpu_count() or 1) // max(1, jobs))
    specs = plan_jobs(ds, ds_path, dataset_hash, methods, splits, fold_mode, seeds, preset, env, out,
                      threads, method_params, tune, variants, device)
    report = RunReport(out, notes=notes)
    # a process killed mid-write leaves its temporary file (never a result): clear them
    for leftover in list((out / "jobs").glob(".*")) + list((out / "cache").glob(".*")):
        leftover.unlink(missing_ok=True)
    pending = []
    for spec in specs:
        if force and spec.path.exists():
            spec.path.unlink()  # recomputed, not taken from the lock's finished record
        if spec.path.exists():
            try:
                rec = read_job(spec.path)
            except ValueError as exc:
                report.corrupt.append(str(exc))
                print(f"pourbench: {exc}; recomputing", flush=True)
                spec.path.unlink()
                pending.append(spec)
                continue
            if rec.ok:
                report.skipped.append(str(spec.path))
                continue
        pending.append(spec)
    # h1 once per (split, fold), with every core, before the jobs fan out
    t1 = time.perf_counter()
    for sp, fold in sorted({(s.split, s.fold) for s in pending}):
        demo_dtw_matrix(out, ds, sp, fold, dataset_hash, n_jobs=os.cpu_count())
    phases["test_dtw_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    bar = tqdm(total=len(pending), desc="jobs", disable=not progress, unit="job")
    # first pass: jobs another run on this directory holds are left to it; then wait for those
    by_path = {str(s.path): s for s in pending}
    busy = []
    for wait, batch in ((False, longest_first(pending, ds)), (True, busy)):
        for res in _execute(batch, jobs, backend, scheduler, wait):
            if res["status"] == "busy":
                busy.append(by_path[res["path"]])
                continue
            (report.failed if res["status"] != "ok" else report.done).append(res)
            bar.set_postfix_str(Path(res["path"]).name.split("__s")[0], refresh=False)
            bar.update()
    bar.close()
    phases["jobs_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    records = write_outputs(out, [s.path for s in specs])
    if figures_dir is not None and records and not figures_up_to_date(records, figures_dir):
        make_figures(records, figures_dir)
    phases["report_figures_s"] = time.perf_counter() - t1
    report.wall_s = time.perf_counter() - t0
    report.phases = phases
    return report


def _check_dataset(ds, splits, fold_mode) -> list:
    """Everything that would make jobs fail for the data's sake, before any work starts.

    Returns the notes of the folds that will be skipped.
    """
    PourParams.from_table(ds.meta)  # ground truth for the physics environment
    for col in ("v_poured_ml",):
        if col not in ds.meta.columns:
            raise PourDataError("outcome metrics need the demonstrations' poured volume", file=ds.source,
                                field=col)
    notes = []
    for sp in splits:
        kept, skipped = runnable_folds(ds, sp, fold_mode)
        notes += skipped
        if not kept:
            raise PourDataError(f"split {sp!r} has no fold with at least {MIN_TEST_TRIALS} test trials and "
                                "some training trials", file=ds.source, field=sp)
    return notes


def longest_first(specs: list[JobSpec], ds: PourDataset) -> list[JobSpec]:
    """Jobs in the order that keeps every worker busy to the end (longest processing time
    first): the LSTMs' by the time steps they train on (their fits are most of a default
    run's CPU time), then the rest by the DTW cells of their test-vs-generated matrix.
    """
    sizes = {}
    for s in specs:
        if (s.split, s.fold) not in sizes:
            train, test = split(ds, s.split, s.fold)
            sizes[s.split, s.fold] = (float(train.lengths.sum()), float(test.lengths.sum()) ** 2)

    lstm = {s.method: is_checkpointed(s.method) for s in specs}

    def key(s):
        train_steps, test_cells = sizes[s.split, s.fold]
        return (not lstm[s.method], -(train_steps if lstm[s.method] else test_cells))

    return sorted(specs, key=key)


def _execute(specs, jobs, backend, scheduler, wait=True):
    if not specs:
        return
    if backend == "dask":
        yield from _execute_dask(specs, jobs, scheduler, wait)
        return
    if backend != "loky":
        raise ValueError(f"unknown backend {backend!r} (loky or dask)")
    if jobs == 1:
        for s in specs:
            yield run_job(s, wait)
        return
    from joblib import Parallel, delayed

    yield from Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")(
        delayed(run_job)(s, wait) for s in specs)


def _execute_dask(specs, jobs, scheduler, wait=True):
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        futures = client.map(run_job, specs, wait=wait, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
