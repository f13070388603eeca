"""Where a run's jobs compute: this process, local loky workers or a Dask cluster, each job
under supervision (a worker that dies takes no other job with it); and the progress bar
that names the jobs running now."""

from __future__ import annotations

import contextlib
import threading
from pathlib import Path

from ..records._records import read_job
from ._jobs import record_death, run_job, running_marker

def finished(path: Path) -> bool:
    """Whether ``path`` holds a readable finished (ok) record."""
    try:
        return read_job(path).ok
    except ValueError:
        return False


def _short_job_name(marker: Path) -> str:
    """``lstm__cup__c1__s0__<key>.running`` as ``lstm cup s0``."""
    parts = marker.name.split("__")
    return " ".join(parts[:2] + parts[3:4]) if len(parts) >= 4 else marker.stem


@contextlib.contextmanager
def running_jobs_bar(out: Path, total: int, progress: bool, poll_s: float = 1.0):
    """The jobs' progress bar, naming the jobs running now (their running markers in
    ``OUT/locks/``, listed every ``poll_s`` by a daemon thread: one directory listing a
    second, whichever process runs the jobs)."""
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc="jobs", disable=not progress, unit="job")
    done = threading.Event()

    def watch():
        shown = None
        while not done.wait(poll_s):
            names = sorted(_short_job_name(m) for m in (out / "locks").glob("*.running"))
            text = ("running: " + ", ".join(names[:4]) + (f" +{len(names) - 4}" if len(names) > 4 else "")
                    if names else "")
            if text != shown:
                bar.set_postfix_str(text)
                shown = text

    watcher = threading.Thread(target=watch, name="pourbench-progress", daemon=True)
    if progress:
        watcher.start()
    try:
        yield bar
    finally:
        done.set()
        if progress:
            watcher.join()
        bar.close()


def execute(specs, jobs, backend, scheduler, wait=True, isolate=False):
    """The jobs' statuses as they finish.  ``isolate``: even with ``jobs=1`` the jobs run in
    a worker process, so that a method that ends its process ends only its job."""
    if not specs:
        return
    if backend == "dask":
        yield from _execute_dask(specs, jobs, scheduler, wait)
        return
    if backend != "loky":
        raise ValueError(f"unknown backend {backend!r} (loky or dask)")
    if jobs == 1 and not isolate:
        for s in specs:
            yield run_job(s, wait)
        return
    yield from _execute_loky(specs, jobs, wait)


def _ended_for_timeout(spec):
    """The status of a job whose worker ended itself past ``--job-timeout`` (its failed
    record written, its marker saying so), else None."""
    marker = running_marker(spec)
    try:
        if marker.read_text() != "timeout":
            return None
    except FileNotFoundError:
        return None
    marker.unlink()
    return {"path": str(spec.path), "status": "failed", "error": read_job(spec.path).error}


def _alone(specs, wait):
    """Each job in turn on one loky worker; one that kills its worker gets a failed record
    naming the death (or the timeout its worker ended it for), and the next job gets a new
    worker."""
    from joblib.executor import get_memmapping_executor
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    for s in specs:
        try:
            # joblib's executor, not loky's bare one: a later Parallel of this process (a run
            # on several workers, the figures) takes the pool over only if it is joblib's
            yield get_memmapping_executor(1).submit(run_job, s, wait).result()
        except TerminatedWorkerError as exc:
            timed_out = _ended_for_timeout(s)
            if timed_out is not None:
                yield timed_out
                continue
            codes = str(exc).split("The exit codes of the workers are", 1)[-1].strip().split("\n")[0].strip(" .")
            yield record_death(s, f"exit codes {codes}" if codes else "killed")


def _execute_loky(specs, jobs, wait=True):
    """The jobs on ``jobs`` loky workers, surviving a worker that dies (a method that calls
    ``os._exit``, a signal, the OOM killer): the jobs it was running are those whose
    :func:`~pourbench.eval.harness._jobs.running_marker` is left; each is run again alone
    (:func:`_alone`), then the pool goes on with the rest.  Nothing is rerun that
    finished.  ``jobs=1`` (a run with a method that is not built in) runs each job alone."""
    from joblib import Parallel, delayed
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    if jobs == 1:
        yield from _alone(specs, wait)
        return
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
            if finished(s.path):  # done, its result lost with the pool
                yield {"path": str(s.path), "status": "ok", "error": None}
            else:
                rest.append(s)
        for s in list(rest):
            timed_out = _ended_for_timeout(s)
            if timed_out is not None:
                rest.remove(s)
                yield timed_out
        # the jobs running when the worker died (every job left, if none says so)
        suspects = [s for s in rest if running_marker(s).exists()] or rest
        yield from _alone(suspects, wait)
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
