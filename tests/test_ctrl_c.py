"""Ctrl-C at any moment of a run is one line and exit 130, keeps only complete records, and
a rerun gives the uninterrupted results."""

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
def test_ctrl_c_is_one_line_exit_130_and_a_rerun_gives_the_uninterrupted_results(bench_data, reference_run,
                                                                                  tmp_path, when):
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "pourbench.cli", "run", "--no-reference", "--no-tune", "--methods", "mean,knn",
           "--splits", ",".join(SPLITS3), "--data", str(bench_data), "--out", str(out), "--jobs", "1", "--quiet"]
    # SIGINT's default disposition in the child, as a shell gives a job it starts: a test
    # process that ignores SIGINT (an earlier test's library may leave it so) would pass the
    # ignore on through exec, and the run would never see the Ctrl-C
    def ready():
        if when == "h1":  # before the first job: while the test-vs-test DTW matrices are computed
            return len(list((out / "cache").glob("*.npy"))) >= 1
        return len(list((out / "jobs").glob("*.json"))) >= (1 if when == "first_job" else 3)

    # A run that finished (exit 0) before the Ctrl-C landed is not this scenario: it is run
    # again, up to three times.  After the third job about a second is left on an idle
    # machine (3.81 s to the exit at 4.84 s, 2026-12-24), and a polling test short of CPU can
    # miss that (it did once at -n 3)
    for _ in range(3):
        shutil.rmtree(out, ignore_errors=True)
        proc = subprocess.Popen(cmd, start_new_session=True, stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        deadline = time.time() + 120
        while time.time() < deadline and not ready():
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C sends to the foreground process group
        err = proc.communicate(timeout=60)[1]
        if proc.returncode != 0:
            break
    assert proc.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("pourbench: interrupted: ") and "run again to resume" in lines[0]
    for p in (out / "jobs").glob("*"):
        read_job(p)  # every file left is a complete result
    assert main(cmd[3:]) == 0  # the rerun in this process: see test_interrupts.py
    assert (out / "summary.csv").read_text() == (reference_run / "summary.csv").read_text()


def test_ctrl_c_while_the_report_is_written_keeps_every_record(bench_data, reference_run, tmp_path, monkeypatch,
                                                              capsys):
    from pourbench.eval import write_outputs

    def interrupted(out_dir, paths, verdict=None):
        write_outputs(out_dir, paths, verdict)  # summary.csv and report.md written ...
        raise KeyboardInterrupt  # ... and Ctrl-C before the figures

    out = tmp_path / "r"
    argv = ["run", "--no-reference",
            "--no-tune", "--methods", "mean,knn", "--splits", ",".join(SPLITS3), "--data", str(bench_data),
            "--out", str(out), "--jobs", "1", "--quiet", "--figures", str(tmp_path / "figs")]
    monkeypatch.setattr("pourbench.eval.harness._run.write_outputs", interrupted)
    assert main(argv) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"pourbench: interrupted: 6 finished job(s) are kept in {out}; run again to resume"]
    monkeypatch.undo()
    assert main(argv) == 0
    assert (out / "summary.csv").read_text() == (reference_run / "summary.csv").read_text()
    assert (tmp_path / "figs" / "heatmap_w1_ratio.png").exists()
