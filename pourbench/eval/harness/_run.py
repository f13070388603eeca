"""Running a benchmark: the dataset, the plan, the jobs on local processes or a Dask
cluster, and the outputs; resumable, and never mixing results of another config."""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

from ..._utils import atomic_write_text
from ...data import PourDataError, PourDataset, load, save
from ...lab import lab_fingerprint, synthetic_dataset
from ..records import read_job
from ..report import figures_up_to_date, make_figures, paper_figures, write_outputs
from ._jobs import PARENT_PID_VARIABLE, demo_dtw_matrix, record_death, register_dataset, run_job, running_marker
from ._judge import resolve_env
from ._plan import MIN_TEST_TRIALS, longest_first, plan_jobs, runnable_folds
from ._runfile import RunConfig

log = logging.getLogger("pourbench")
DEFAULT_OUT = Path("results") / "local" / "default"  # git-ignored: a run never writes a committed folder by default


@dataclass
class RunReport:
    """What a run did: the jobs it computed (``done``), took finished from this folder or
    another (``skipped``, ``reused``), took from another run on this folder that computed
    them while this one waited (``taken``), that failed, and the corrupt records it
    recomputed."""

    out_dir: Path
    done: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    reused: list = field(default_factory=list)  # finished records of another results folder
    taken: list = field(default_factory=list)  # computed by another run on this folder while this one waited
    failed: list = field(default_factory=list)
    corrupt: list = field(default_factory=list)
    notes: list = field(default_factory=list)  # folds skipped, and why
    wall_s: float = 0.0
    phases: dict = field(default_factory=dict)  # the parent's own steps, seconds

    @property
    def ok(self) -> bool:
        return not self.failed

    def record_paths(self) -> list[str]:
        """Every finished record of the run, wherever it lies."""
        return [d["path"] for d in self.done] + list(self.skipped) + list(self.reused) + list(self.taken)


def materialise_dataset(out: Path, data: str | PathLike | None, data_seed: int = 0,
                        limits=None) -> tuple[Path, PourDataset]:
    """The run's dataset file and dataset: ``data`` when given (checked against ``limits``,
    a :class:`~pourbench.data.DataLimits`; default the documented ones), else the synthetic
    lab's draw ``data_seed`` saved as ``out/dataset.npz``.  The lab is deterministic: a
    saved copy made by the same lab code and arguments (``out/dataset.key``) stands in for
    regenerating it."""
    from ...data import DataLimits

    limits = limits if limits is not None else DataLimits()
    if data is not None:
        path = Path(data).resolve()
        return path, load(path, limits=limits)
    out.mkdir(parents=True, exist_ok=True)
    ds_path = (out / "dataset.npz").resolve()
    key_path = out / "dataset.key"
    key = lab_fingerprint(seed=data_seed)
    if ds_path.exists() and key_path.exists() and key_path.read_text().strip() == key:
        try:
            return ds_path, load(ds_path, limits=limits)
        except PourDataError:
            pass
    fresh = synthetic_dataset(seed=data_seed)
    try:
        same = ds_path.exists() and load(ds_path, limits=None).content_hash() == fresh.content_hash()
    except PourDataError:
        same = False
    if not same:
        save(fresh, ds_path)
    atomic_write_text(key_path, key + "\n")
    return ds_path, load(ds_path, limits=limits)


def _finished(path: Path) -> bool:
    try:
        return read_job(path).ok
    except ValueError:
        return False


def _triage(specs, force: bool, reuse: tuple, report: RunReport) -> tuple[list, list]:
    """Which jobs to compute (``pending``) and every record path of the run (``paths``):
    a finished record in this folder or in a ``reuse`` folder is taken; a corrupt one is
    named, removed and recomputed; ``force`` recomputes everything."""
    pending, paths = [], []
    for spec in specs:
        if force and spec.path.exists():
            spec.path.unlink()  # recomputed, not taken from the lock's finished record
        if spec.path.exists():
            try:
                rec = read_job(spec.path)
            except ValueError as exc:
                report.corrupt.append(str(exc))
                log.warning("%s; recomputing", exc)
                spec.path.unlink()
                rec = None
            if rec is not None and rec.ok:
                report.skipped.append(str(spec.path))
                paths.append(spec.path)
                continue
        other = None if force else next((Path(d) / "jobs" / spec.path.name for d in reuse
                                         if _finished(Path(d) / "jobs" / spec.path.name)), None)
        if other is not None:
            report.reused.append(str(other))
            paths.append(other)
            continue
        pending.append(spec)
        paths.append(spec.path)
    return pending, paths


def run_benchmark(config: RunConfig | None = None, data: str | PathLike | None = None,
                  out_dir: str | PathLike | None = None, jobs: int = 1, backend: str = "loky",
                  scheduler: str | None = None, force: bool = False, progress: bool = True,
                  data_seed: int | None = None, figures_dir: str | PathLike | None = None,
                  reuse: tuple = ()) -> RunReport:
    """Run (or resume) the benchmark ``config`` asks for (default: :class:`RunConfig`'s
    defaults, every built-in on every split); see ``pourbench run --help``.

    ``data``: a dataset path (default: ``config.data``, else the synthetic lab's draw
    ``data_seed``, default ``config.lab_seed``).  The environment ``auto`` becomes the
    physics where the data has the lab's ground truth, else the learned ``frc``
    (:mod:`~pourbench.eval.harness._judge`).

    Writes ``run.toml`` (the config, with its data source and content hash) and the job
    records into ``out_dir/jobs/`` (default ``results/local/default``),
    ``summary.csv`` and ``report.md`` into ``out_dir``, and the figures into
    ``figures_dir`` when given.  ``reuse``: other results folders whose finished records
    of the same jobs (same key) are taken instead of computing them again (counted in
    :attr:`RunReport.reused`; nothing is copied).
    """
    from tqdm.auto import tqdm

    config = config if config is not None else RunConfig()
    config.check()
    t0 = time.perf_counter()
    phases = {}
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT
    data = data if data is not None else config.data
    data_seed = data_seed if data_seed is not None else config.lab_seed
    # recorded data is read and checked before anything is written
    ds_path, ds = materialise_dataset(out, data, data_seed, config.data_limits())
    phases["dataset_s"] = time.perf_counter() - t0
    dataset_hash = ds.content_hash()
    if config.data_hash is not None and data is not None and config.data_hash != dataset_hash:
        log.warning("the run file recorded dataset hash %s for %s; it now has %s (the data changed)",
                    config.data_hash, data, dataset_hash)
    config = dataclasses.replace(config, env=resolve_env(config.env, ds), lab_seed=data_seed,
                                 data=str(ds_path) if data is not None else None)
    notes = _check_dataset(ds, config.splits, config.folds)
    out.mkdir(parents=True, exist_ok=True)
    config.write(out, ds)
    register_dataset(str(ds_path), ds)
    threads = job_threads(jobs)
    specs = plan_jobs(ds, ds_path, dataset_hash, config, out, threads)
    report = RunReport(out, notes=notes)
    # a process killed mid-write leaves its temporary file (never a result): clear them
    for leftover in list((out / "jobs").glob(".*")) + list((out / "cache").glob(".*")):
        leftover.unlink(missing_ok=True)
    pending, paths = _triage(specs, force, reuse, report)
    # h1 once per (split, fold), with every core, before the jobs fan out
    t1 = time.perf_counter()
    for sp, fold in sorted({(s.split, s.fold) for s in pending}):
        demo_dtw_matrix(out, ds, sp, fold, dataset_hash, n_jobs=os.cpu_count())
    phases["test_dtw_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    os.environ[PARENT_PID_VARIABLE] = str(os.getpid())  # workers end when this process dies
    bar = tqdm(total=len(pending), desc="jobs", disable=not progress, unit="job")
    # first pass: jobs another run on this directory holds are left to it; then wait for those
    by_path = {str(s.path): s for s in pending}
    busy = []
    for wait, batch in ((False, longest_first(pending, ds)), (True, busy)):
        for res in _execute(batch, jobs, backend, scheduler, wait):
            if res["status"] == "busy":
                busy.append(by_path[res["path"]])
                continue
            if res["status"] == "taken":
                report.taken.append(res["path"])
            else:
                (report.failed if res["status"] != "ok" else report.done).append(res)
            bar.set_postfix_str(Path(res["path"]).name.split("__s")[0], refresh=False)
            bar.update()
    bar.close()
    phases["jobs_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    records = write_outputs(out, paths, config.verdict)
    if figures_dir is not None and records and not figures_up_to_date(records, figures_dir):
        make_figures(records, figures_dir)
        if config.verdict:
            paper_figures(records, figures_dir, config.verdict["method"])
    phases["report_figures_s"] = time.perf_counter() - t1
    report.wall_s = time.perf_counter() - t0
    report.phases = phases
    return report


def job_threads(jobs: int) -> int:
    """Threads per job: the cores shared among ``jobs`` workers, at most ``OMP_NUM_THREADS``
    where it is set (a machine shared with other work, or a test runner that runs several
    processes: oversubscribed torch threads spin and can slow a job several times)."""
    threads = max(1, (os.cpu_count() or 1) // max(1, jobs))
    cap = os.environ.get("OMP_NUM_THREADS", "")
    return min(threads, int(cap)) if cap.isdigit() and int(cap) >= 1 else threads


def _check_dataset(ds, splits, fold_mode) -> list:
    """Everything that would make jobs fail for the data's sake, before any work starts.

    Returns the notes of the folds that will be skipped.
    """
    notes = []
    for sp in splits:
        kept, skipped = runnable_folds(ds, sp, fold_mode)
        notes += skipped
        if not kept:
            raise PourDataError(f"split {sp!r} has no fold with at least {MIN_TEST_TRIALS} test trials and "
                                "some training trials", file=ds.source, field=sp)
    return notes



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
    yield from _execute_loky(specs, jobs, wait)


def _execute_loky(specs, jobs, wait=True):
    """The jobs on ``jobs`` loky workers, surviving a worker that dies (a method that calls
    ``os._exit``, a signal, the OOM killer): the jobs it was running are those whose
    :func:`~pourbench.eval.harness._jobs.running_marker` is left; each is run again alone,
    and one that kills its worker alone too gets a failed record naming the death; then
    the pool goes on with the rest.  Nothing is rerun that finished."""
    from joblib import Parallel, delayed
    from joblib.externals.loky import get_reusable_executor
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    pending = list(specs)
    while pending:
        seen = set()
        try:
            for res in Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")(
                    delayed(run_job)(s, wait) for s in pending):
                seen.add(res["path"])
                yield res
            return
        except TerminatedWorkerError:
            pass
        rest = []
        for s in pending:
            if str(s.path) in seen:
                continue
            if _finished(s.path):  # done, its result lost with the pool
                yield {"path": str(s.path), "status": "ok", "error": None}
            else:
                rest.append(s)
        # the jobs running when the worker died (every job left, if none says so)
        suspects = [s for s in rest if running_marker(s).exists()] or rest
        for s in suspects:
            try:
                yield get_reusable_executor(max_workers=1).submit(run_job, s, wait).result()
            except TerminatedWorkerError as exc:
                codes = str(exc).split("The exit codes of the workers are", 1)[-1].strip().split("\n")[0].strip(" .")
                yield record_death(s, f"exit codes {codes}" if codes else "killed")
        pending = [s for s in rest if s not in suspects]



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
