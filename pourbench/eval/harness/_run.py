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

from ..._manifest import claim
from ..._utils import atomic_write_text, is_leftover_temporary
from ...data import PourDataError, PourDataset, data_notes, load, save, split, training_notes
from ...lab import lab_fingerprint, synthetic_dataset
from ...methods import register_class
from ._against import against_config, check_reference, reference_labels
from ..records._records import read_job
from ..report._figures import figures_up_to_date, make_figures, paper_figures
from ..report._report import write_outputs
from ._caches import demo_dtw_matrix, register_dataset
from ._jobs import PARENT_PID_VARIABLE
from ._executors import execute, finished, running_jobs_bar
from ._judge import resolve_env
from ._reference import REFERENCE
from ._plan import MIN_TEST_TRIALS, longest_first, plan_jobs, runnable_folds
from ._runconfig import RunConfig

log = logging.getLogger("pourbench")
DEFAULT_OUT = Path("results") / "local" / "default"  # git-ignored: a run never writes a committed folder by default
RUN_OUTPUTS = ("run.toml", "summary.csv", "report.md")  # what a run writes at the top of its folder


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
        save(fresh, claim(ds_path))
    atomic_write_text(claim(key_path), key + "\n")
    return ds_path, load(ds_path, limits=limits)


def _triage(specs, force: bool, reuse: tuple, report: RunReport, reference_only=frozenset()) -> tuple[list, list]:
    """Which jobs to compute (``pending``) and every record path of the run (``paths``):
    a finished record in this folder or in a ``reuse`` folder is taken; a corrupt one is
    named, removed and recomputed; ``force`` recomputes everything.  A record of a newer
    schema or pourbench version than this one is not corrupt, only unreadable here: it is
    never removed or overwritten (``force`` neither), its job is left out of the run, and
    a note (``report.notes``) names both.  A job of a label in ``reference_only`` (``--against``:
    the reference's methods) is taken from ``reuse`` or left out with a note, never computed."""
    from ..records._records import NewerRecordError
    from ..records._selection import is_newer_version

    pending, paths = [], []
    for spec in specs:
        rec, newer = None, None
        if spec.path.exists():
            try:
                rec = read_job(spec.path)
            except NewerRecordError as exc:
                newer = str(exc)
            except ValueError as exc:
                if not force:  # force removes the run's records alike, without a word
                    report.corrupt.append(str(exc))
                    log.warning("%s; recomputing", exc)
                spec.path.unlink()
            if rec is not None and is_newer_version(rec.version):
                newer = (f"result file {spec.path} was written by pourbench {rec.version}, newer than this one "
                         "(upgrade pourbench)")
        if newer is not None:
            report.notes.append(f"{newer}; left in place, and its job ({spec.name} / {spec.split} / "
                                f"{'-'.join(spec.fold)} / seed {spec.seed}) left out of this run")
            continue
        if force and rec is not None:
            spec.path.unlink()  # recomputed, not taken from the lock's finished record
            rec = None
        if rec is not None and rec.ok:
            report.skipped.append(str(spec.path))
            paths.append(spec.path)
            continue
        other = None if force else next((Path(d) / "jobs" / spec.path.name for d in reuse
                                         if finished(Path(d) / "jobs" / spec.path.name)), None)
        if other is not None:
            report.reused.append(str(other))
            paths.append(other)
            continue
        if spec.name in reference_only:
            report.notes.append(f"{spec.name} / {spec.split} / {'-'.join(spec.fold)} / seed {spec.seed} has no "
                                f"finished record in {', '.join(map(str, reuse))}: left out (only the new methods' "
                                "jobs are computed)")
            continue
        pending.append(spec)
        paths.append(spec.path)
    return pending, paths


def run_benchmark(config: RunConfig | None = None, data: str | PathLike | None = None,
                  out_dir: str | PathLike | None = None, jobs: int = 1, backend: str = "loky",
                  scheduler: str | None = None, force: bool = False, progress: bool = True,
                  data_seed: int | None = None, figures_dir: str | PathLike | None = None,
                  reuse: tuple = (), job_timeout: float | None = None, methods: dict | None = None,
                  against: str | PathLike | None = None) -> RunReport:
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
    :attr:`RunReport.reused`; nothing is copied).  ``job_timeout``: seconds after which a
    job is ended and recorded as failed (``JobTimeout``; loky backend).  A run with a
    method that is not built in runs its jobs in worker processes even with ``jobs=1``, so
    that a method that ends its process ends only its job.

    ``methods``: name -> class of methods that are neither built in nor installed (a class of
    a script or notebook), run under that name with the checks an entry point's class gets
    (added to ``config``'s methods; without a ``config``, they alone).  ``against``: a
    reference results folder (:mod:`~pourbench.eval.harness._against`): its methods'
    records are referred to and never computed, only the new methods' jobs run; without a
    ``config``, its protocol (:func:`~pourbench.eval.against_config`).
    """
    for name, cls in (methods or {}).items():
        register_class(name, cls)
    reference_only = frozenset()
    if against is not None:
        reference_only = frozenset(reference_labels(against)) | {REFERENCE}  # the human reference's too
        reuse = (*reuse, str(against))
        config = config if config is not None else against_config(against, list(methods or {}))
    if config is None:
        config = RunConfig(methods=list(methods)) if methods else RunConfig()
    elif methods:
        config = dataclasses.replace(config, methods=list(dict.fromkeys([*config.methods, *methods])))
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
    if against is not None:
        check_reference(against, dataset_hash)
    if config.data_hash is not None and data is not None and config.data_hash != dataset_hash:
        log.warning("the run file recorded dataset hash %s for %s; it now has %s (the data changed)",
                    config.data_hash, data, dataset_hash)
    config = dataclasses.replace(config, env=resolve_env(config.env, ds), lab_seed=data_seed,
                                 data=str(ds_path) if data is not None else None)
    notes = _check_dataset(ds, config.splits, config.folds)
    for name in RUN_OUTPUTS:  # a file of the user's in their place stops the run before any work
        claim(out / name)
    config.write(out, ds)
    register_dataset(str(ds_path), ds)
    threads = job_threads(jobs)
    specs = plan_jobs(ds, ds_path, dataset_hash, config, out, threads)
    if job_timeout:
        specs = [dataclasses.replace(s, timeout_s=float(job_timeout)) for s in specs]
    isolate = any(s.third_party for s in specs)
    report = RunReport(out, notes=notes)
    # a process killed mid-write leaves its temporary file (never a result): clear them, and nothing else
    for leftover in list((out / "jobs").glob(".*")) + list((out / "cache").glob(".*")):
        if is_leftover_temporary(leftover):
            leftover.unlink(missing_ok=True)
    pending, paths = _triage(specs, force, reuse, report, reference_only)
    # h1 once per (split, fold), with every core, before the jobs fan out
    t1 = time.perf_counter()
    for sp, fold in sorted({(s.split, s.fold) for s in pending}):
        demo_dtw_matrix(out, ds, sp, fold, dataset_hash, n_jobs=os.cpu_count())
    phases["test_dtw_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    os.environ[PARENT_PID_VARIABLE] = str(os.getpid())  # workers end when this process dies
    with running_jobs_bar(out, len(pending), progress) as bar:
        # first pass: jobs another run on this directory holds are left to it; then wait for those
        by_path = {str(s.path): s for s in pending}
        busy = []
        for wait, batch in ((False, longest_first(pending, ds)), (True, busy)):
            for res in execute(batch, jobs, backend, scheduler, wait, isolate):
                if res["status"] == "busy":
                    busy.append(by_path[res["path"]])
                    continue
                if res["status"] == "taken":
                    report.taken.append(res["path"])
                else:
                    (report.failed if res["status"] != "ok" else report.done).append(res)
                bar.update()
    phases["jobs_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    records = write_outputs(out, paths, config.verdict)
    if figures_dir is not None and records and not figures_up_to_date(records, figures_dir):
        make_figures(records, figures_dir, n_jobs=jobs if backend == "loky" else 1)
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

    Returns the notes: the data's (:func:`~pourbench.data.data_notes`), the folds that will
    be skipped, and each training set too small to trust (:func:`~pourbench.data.training_notes`).
    """
    notes = data_notes(ds)  # what no recording looks like, short of an error (a constant context column)
    for sp in splits:
        kept, skipped = runnable_folds(ds, sp, fold_mode)
        notes += skipped
        if not kept:
            raise PourDataError(f"split {sp!r} has no fold with at least {MIN_TEST_TRIALS} test trials and "
                                "some training trials", file=ds.source, field=sp)
        for fold in kept:
            notes += training_notes(split(ds, sp, fold)[0], sp, fold)
    return notes
