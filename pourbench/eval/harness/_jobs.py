"""One job under supervision: fit, roll out, score, write its record.

Every job writes one JSON file atomically into ``OUT/jobs/`` named by its key
(:meth:`~pourbench.eval.harness._plan.JobSpec.key`).  What jobs share (the dataset, the
test-vs-test DTW matrix, the tuning's choice) is in :mod:`._caches`; the learned frc
environment is cached by :mod:`._judge`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
import traceback
from pathlib import Path

import numpy as np
from filelock import FileLock, Timeout

from ... import __version__
from ..._cpu import cpu_paths
from ..._utils import retain_freed_memory
from ...data import split
from ...methods import get_method, get_method_class, register_class, rollout
from ..metrics._bootstrap import N_BOOT, resample_counts, resample_key, w1_ratio_replicates
from ..metrics._dtw import dtw_matrix
from ..metrics._outcome import has_ground_truth, out_of_range, outcome, rollout_ending
from ..metrics._registry import not_available, summarise, units
from ..metrics._scores import h2_distances, h2_every_pair, histogram, matrix_scores
from ..records._records import JobRecord, read_job, write_job
from ._caches import cached_dataset, demo_dtw_matrix, tuned_params
from ._judge import judge_environment, validation_for
from ._plan import JobSpec
from ._reference import REFERENCE, reference_rollout
from ._tuning import horizon_steps, select_checkpoint

N_EXAMPLES = 6

PARENT_PID_VARIABLE = "POURBENCH_PARENT_PID"
_watching = False


def exit_with_parent(poll_s: float = 0.5) -> bool:
    """In a worker process, end it soon after the run that started it dies (a kill -9 of
    the parent leaves loky and local-Dask workers orphaned, finishing queued jobs).

    The run puts its pid in ``POURBENCH_PARENT_PID``; a daemon thread checks every
    ``poll_s`` that it lives and exits the worker when it does not (or when the worker was
    reparented).  Nothing happens in the run's own process (``jobs=1``).  Returns whether
    the watch started."""
    global _watching
    parent = os.environ.get(PARENT_PID_VARIABLE, "")
    if _watching or not parent.isdigit() or int(parent) == os.getpid():
        return False
    parent, first_ppid = int(parent), os.getppid()

    def watch():
        while True:
            time.sleep(poll_s)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                pass
            if first_ppid == parent and os.getppid() != parent:  # reparented: the run is gone
                os._exit(1)

    threading.Thread(target=watch, name="pourbench-exit-with-parent", daemon=True).start()
    _watching = True
    return True


def _configure_worker(n):
    """Threads and allocator of the process that runs a job (the caller's own with ``jobs=1``),
    and the watch that ends it with its run."""
    import sys

    import numba

    exit_with_parent()
    retain_freed_memory()
    n = max(1, n)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)
    else:
        # not imported just to set its threads (2.5 s of a run of classical methods): torch
        # sizes its pool from these when a method imports it (checked in test_harness.py)
        os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = str(n)
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))


class JobTimeout(BaseException):
    """A job ran past ``--job-timeout``.  Not an ``Exception``: a method's own ``except
    Exception`` must not swallow it."""


class MethodInterrupt(Exception):
    """A ``KeyboardInterrupt`` that the method raised itself (no Ctrl-C reached the process)."""


#: seconds a job that ignores its timeout (stuck in C code) is given before its worker is ended
HARD_KILL_GRACE_S = 30.0
_sigint = {"seen": False}


def _note_sigint(signum, frame):
    _sigint["seen"] = True
    raise KeyboardInterrupt


def _on_alarm(signum, frame):
    raise JobTimeout


@contextlib.contextmanager
def supervised(spec: JobSpec, in_worker: bool):
    """Within one job: tell a user's Ctrl-C (re-raised) from a ``KeyboardInterrupt`` the
    method raises (:class:`MethodInterrupt`, the job's failure), and end the job at
    ``spec.timeout_s`` (:class:`JobTimeout`, from ``SIGALRM``).  A job stuck where Python
    cannot interrupt it (in C code) is ended ``HARD_KILL_GRACE_S`` later by its worker's
    death, with a failed record written first (only in a worker: never the run's own
    process).  Signals reach only the main thread: elsewhere (a Dask worker's threads)
    neither is watched and a ``KeyboardInterrupt`` counts as the method's."""
    main = threading.current_thread() is threading.main_thread()
    previous_int = previous_alarm = None
    hard = None
    _sigint["seen"] = False
    if main and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous_int = signal.signal(signal.SIGINT, _note_sigint)
    if spec.timeout_s and main:
        previous_alarm = signal.signal(signal.SIGALRM, _on_alarm)
        signal.setitimer(signal.ITIMER_REAL, spec.timeout_s)
        if in_worker:
            hard = threading.Timer(spec.timeout_s + HARD_KILL_GRACE_S, _end_stuck_worker, (spec,))
            hard.daemon = True
            hard.start()
    try:
        yield
    except KeyboardInterrupt:
        if _sigint["seen"] or not main:
            raise
        raise MethodInterrupt("the method raised KeyboardInterrupt (no Ctrl-C reached the process)") from None
    finally:
        if previous_alarm is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous_alarm)
        if hard is not None:
            hard.cancel()
        if previous_int is not None:
            signal.signal(signal.SIGINT, previous_int)


def _end_stuck_worker(spec: JobSpec) -> None:
    record_death(spec, f"over --job-timeout {spec.timeout_s:g} s and stuck where it could not be interrupted",
                 error_type="JobTimeout", keep_marker="timeout")
    os._exit(124)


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
    marker = running_marker(spec)
    try:
        if spec.path.exists():
            try:
                done = read_job(spec.path)
            except ValueError:
                done = None
            if done is not None and done.ok:  # another run on this folder computed it meanwhile
                return {"path": str(spec.path), "status": "taken", "error": None}
        # left behind only if the process dies in the job: the run then knows which job it was
        marker.write_text(str(os.getpid()))
        result = _run_job(spec, in_worker=os.environ.get(PARENT_PID_VARIABLE, "") not in ("", str(os.getpid())))
        marker.unlink(missing_ok=True)
        return result
    finally:
        lock.release()


def running_marker(spec: JobSpec) -> Path:
    """The file a job's process holds while it computes the job (``OUT/locks/<job>.running``)."""
    return Path(spec.out_dir) / "locks" / (spec.path.stem + ".running")


def record_death(spec: JobSpec, cause: str, error_type: str = "WorkerDied", keep_marker: str = "") -> dict:
    """Write the failed record of a job whose process died while it ran (the worker's
    exit, a signal, the OOM killer): the run goes on and the report lists it.
    ``keep_marker``: the text left in the job's running marker instead of removing it (a
    worker that ends itself tells the run why)."""
    record = _new_record(spec)
    record.status, record.metrics = "failed", None
    record.error = (f"WorkerDied: the process running this job died ({cause})" if error_type == "WorkerDied"
                    else f"{error_type}: {cause}")
    write_job(record, spec.path)
    if keep_marker:
        running_marker(spec).write_text(keep_marker)
    else:
        running_marker(spec).unlink(missing_ok=True)
    return {"path": str(spec.path), "status": record.status, "error": record.error}


def _new_record(spec: JobSpec) -> JobRecord:
    return JobRecord(key=spec.key(), status="ok", method=spec.name, split=spec.split, fold=list(spec.fold),
                     seed=spec.seed, env=spec.env, preset=spec.preset, params=spec.params, config=spec.config,
                     dataset_hash=spec.dataset_hash, version=__version__, units=units())


def _rounded(values, digits: int = 6) -> list:
    """Replicates for the record: 6 significant digits (the intervals' third is what is shown), NaN as None."""
    return [None if not np.isfinite(v) else float(f"{v:.{digits}g}") for v in np.asarray(values, float)]


def _run_job(spec: JobSpec, in_worker: bool = False) -> dict:
    """Compute the job under supervision (:func:`supervised`) and write its record: the
    method's failure, whatever it raises, is the job's failed record naming the cause."""
    t_start = time.perf_counter()
    record = _new_record(spec)
    try:
        with supervised(spec, in_worker):
            _fill_record(spec, record)
    except (Exception, SystemExit, JobTimeout) as exc:  # a method's sys.exit ends its job, never the run
        record.status, record.metrics = "failed", None
        record.error = _failure(exc, spec)
        record.traceback = traceback.format_exc()
    record.wall_s = time.perf_counter() - t_start
    write_job(record, spec.path)
    return {"path": str(spec.path), "status": record.status, "error": record.error}


def _failure(exc: BaseException, spec: JobSpec) -> str:
    """The failed record's one-line cause."""
    if isinstance(exc, SystemExit):
        return f"SystemExit: the method called sys.exit({exc.code!r})"
    if isinstance(exc, JobTimeout):
        return f"JobTimeout: the job ran past --job-timeout {spec.timeout_s:g} s"
    return f"{type(exc).__name__}: {exc}"


def _fill_record(spec: JobSpec, record: JobRecord) -> None:
    """The job's phases in order (tune, fit, roll out, score, outcome) into ``record``.

    One function on purpose: each phase is timed where it runs (``record.timing``), and
    every phase's failure must end in the same failed record rather than a traceback.
    """
    _configure_worker(spec.threads)
    if spec.method_class is not None:  # a script's or notebook's class, known here by what the run sent
        register_class(spec.method, spec.method_class)
    ds = cached_dataset(spec.dataset_path)
    ground_truth = has_ground_truth(ds)
    train, test = split(ds, spec.split, spec.fold)
    D_test = demo_dtw_matrix(spec.out_dir, ds, spec.split, spec.fold, spec.dataset_hash, spec.threads)
    horizon = horizon_steps(spec.horizon_s, ds.dt)
    waited = {}
    if spec.method == REFERENCE:  # the lab pours the test trials again: nothing to tune or fit
        params, tuning, method, checkpointed = {}, None, None, False
        tune_s = fit_s = judge_s = 0.0
        t0 = time.perf_counter()
        r, judge = reference_rollout(spec, ds, test, horizon)
        rollout_s = time.perf_counter() - t0
    else:
        t0 = time.perf_counter()
        params, tuning = dict(spec.params), None
        checkpointed = spec.tune and get_method_class(spec.method).get_tag("checkpoint_selection")
        if spec.tune and not checkpointed:
            # chosen on the training trials only; the lab's ground truth serves the validation
            # rollouts (as a robot would), never the fit
            params, tuning = tuned_params(spec, train, waited)
        tune_s = time.perf_counter() - t0 - waited.get("tune_wait_s", 0.0)
        method = get_method(spec.method, **params)
        t0 = time.perf_counter()
        if checkpointed:
            # early stopping: trained on the inner fold's training trials, the checkpoint
            # chosen closed loop on the held-out training elements
            tuning = select_checkpoint(method, train, spec.split, spec.seed, validation_for(spec, ground_truth))
        else:
            # methods see what a real lab records, never the synthetic lab's ground truth
            method.fit(train.recorded(), seed=spec.seed)
        fit_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        env, judge = judge_environment(spec, train, test)
        judge_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        r = rollout(method, env, test.context, test.theta[:, 0], t_max=horizon)
        rollout_s = time.perf_counter() - t0
    if not np.isfinite(r.theta).all():
        raise FloatingPointError("generated trajectories contain NaN or inf")
    gen = r.theta_list()
    t0 = time.perf_counter()
    D2 = dtw_matrix(gen, test.theta_list(), n_jobs=spec.threads)
    scores, h1, edges = matrix_scores(D_test, D2)
    paired = np.diag(D2)
    scoring_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the same trial resamples for every job of the (split, fold): the report resamples
    # seeds and trials together from these (pourbench.eval.metrics._intervals)
    counts = resample_counts(len(test), N_BOOT, resample_key(spec.split, spec.fold))
    w1_boot = w1_ratio_replicates(D_test, D2, counts)
    bootstrap_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    train_max = float(max(t.max() for t in train.theta_list()))
    if ground_truth:  # the generated rotations replayed in the ground-truth physics
        out = outcome(test, r.theta, r.lengths, r.stopped)
        out["out_of_range"] = out_of_range(r.theta, r.lengths, train_max)
    else:  # recordings: how much a rollout pours is not known, so it is not reported
        out = rollout_ending(r.theta, r.lengths, r.stopped, train_max)
    # not a metric of its own (the committed records predate it): the trials' ids, and a mark
    # wherever the method is ranked
    invalid = np.asarray(out.pop("invalid"), bool)
    outcome_s = time.perf_counter() - t0
    metrics = summarise(scores, {"paired_dtw": paired, **out, "length_ratio": r.lengths / test.lengths})
    bad = [k for k, v in metrics.items() if v is not None and not np.isfinite(v)]
    if bad:
        raise FloatingPointError(f"non-finite metrics: {bad}")
    ex = np.arange(min(N_EXAMPLES, len(test)))
    record.metrics = metrics
    record.n_train, record.n_test = len(train), len(test)
    h2, h2_paper = h2_distances(D2), h2_every_pair(D2)
    # h2: the scored one (pairs of distinct trials); h2_every_pair: the paper's (its figures)
    record.histogram = {"edges": edges.tolist(), "h1": histogram(h1, edges).tolist(),
                        "h2": histogram(h2, edges).tolist(), "h2_overflow": float(np.mean(h2 > edges[-1])),
                        "h2_every_pair": histogram(h2_paper, edges).tolist(),
                        "h2_every_pair_overflow": float(np.mean(h2_paper > edges[-1]))}
    record.per_trial = {"trial_id": test.trial_ids, "paired_dtw": np.round(paired, 5).tolist(),
                        **{k: np.round(np.asarray(v, float), 4).tolist() for k, v in out.items()},
                        "length": r.lengths.tolist()}
    record.examples = {"trial_id": [test.trial_ids[i] for i in ex],
                       "generated": [np.round(gen[i], 2).tolist() for i in ex],
                       "demo": [np.round(test.theta[i, : test.lengths[i]], 2).tolist() for i in ex]}
    record.extra = {"training_errors": getattr(method, "training_errors_", None), "fitted_params": params,
                    "horizon_steps": horizon,
                    "tuning": tuning, "device": params.get("device", "cpu"),
                    "bootstrap": {"w1_ratio": {"replicates": _rounded(w1_boot)}},
                    "judge": judge,
                    "invalid_trials": [test.trial_ids[i] for i in np.flatnonzero(invalid)],
                    "not_available": not_available(metrics),
                    "n_fit": int(tuning["n_inner_train"]) if checkpointed else len(train),
                    # the kernels this worker ran (compare: the exact promise assumes the AVX2 ones)
                    "cpu": {k: v for k, v in cpu_paths().items() if k != "env"}}
    record.timing = {"tune_s": tune_s, "fit_s": fit_s, "rollout_s": rollout_s, "dtw_scores_s": scoring_s,
                     "bootstrap_s": bootstrap_s,
                     "outcome_s": outcome_s}
    if waited.get("tune_wait_s", 0.0) > 0.01:  # idle, not work: the time breakdown shows it apart
        record.timing["tune_wait_s"] = waited["tune_wait_s"]
    if spec.env != "physics":
        record.timing["judge_s"] = judge_s
