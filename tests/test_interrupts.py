"""A run killed (kill -9, or its parent) leaves only complete records, and a rerun gives the
uninterrupted results (files of their own so that pytest-xdist runs them beside the other
harness tests; Ctrl-C: test_ctrl_c.py)."""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from pourbench.cli import main
from pourbench.eval import read_job
from tests.fakes import SPLITS3


@pytest.mark.parametrize("when", ["h1", "first_job", "mid_run"])
def test_kill_9_then_rerun_gives_the_uninterrupted_results(bench_data, reference_run, tmp_path, when):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "pourbench.cli", "run", "--no-reference", "--no-tune", "--methods", "mean,knn",
           "--splits", ",".join(SPLITS3), "--data", str(bench_data), "--out", str(out), "--jobs", "1", "--quiet"]

    def n_jobs():
        return len(list((out / "jobs").glob("*.json")))

    def ready():
        if when == "h1":  # while the test-vs-test DTW matrices are being computed
            return len(list((out / "cache").glob("*.npy"))) >= 1
        return n_jobs() >= (1 if when == "first_job" else 4)

    # A run that wrote its sixth job before the kill landed is not this scenario: it is run
    # again, up to three times.  After the fourth job only 0.2 s are left on an idle machine
    # (3.96 s to 4.17 s, 2026-12-24), and a polling test short of CPU can miss that
    for _ in range(3):
        shutil.rmtree(out, ignore_errors=True)
        proc = subprocess.Popen(cmd, start_new_session=True)
        deadline = time.time() + 120
        while time.time() < deadline and not ready():
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        if n_jobs() < 6:
            break
    assert n_jobs() < 6, "three runs in a row finished before their kill landed"
    # the rerun in this process (the killed run had to be a process of its own; its rerun is
    # the same command, main's exit code, without a second interpreter's imports)
    assert main(cmd[3:]) == 0
    jobs = sorted(p.name for p in (out / "jobs").iterdir())
    assert jobs == sorted(p.name for p in (reference_run / "jobs").iterdir()) and len(jobs) == 6
    for p in (out / "jobs").iterdir():
        read_job(p)  # every file is a complete result
    assert (out / "summary.csv").read_text() == (reference_run / "summary.csv").read_text()


def test_workers_end_soon_after_their_run_is_killed(bench_data, tmp_path):
    import psutil

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "pourbench.cli", "run", "--no-reference", "--no-tune", "--methods", "mean,knn,dmp",
           "--splits", ",".join(SPLITS3), "--data", str(bench_data), "--out", str(out), "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True)
    parent = psutil.Process(proc.pid)
    deadline = time.time() + 120
    workers = []
    while time.time() < deadline and not (workers and list((out / "jobs").glob("*.json"))):
        workers = parent.children(recursive=True)
        time.sleep(0.05)
    assert workers, "the run started no worker processes"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _, alive = psutil.wait_procs(workers, timeout=5)
    assert not alive, [p.cmdline()[:3] for p in alive]
