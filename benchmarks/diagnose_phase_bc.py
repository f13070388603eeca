"""Does ``phase-bc`` pour *by* the force?  The controls of ``make diagnosis`` (issue 33).

Reads the runs of ``protocols/phase_bc_controls.toml`` (one per lab draw: draw 0, the
reported one, and the fresh draw; never the development draw) and writes
``controls.md`` and ``controls.json``: per split and method the stopped share, the median
|pour error| % and the W1-ratio with the report's 95 % intervals (seeds and test trials
resampled together), and the tests that the protocol file pre-registered: for each split
and each control (the force-blind twin, the shuffled force), a one-sided Wilcoxon
signed-rank test of the test trials' |pour error| % (each averaged over the seeds),
control minus the policy as it is, with Holm's step-down over the draw's 14 tests.

    python benchmarks/diagnose_phase_bc.py RUN[,REUSED...] [RUN[,REUSED...] ...] [--out results/phase_bc]

Each argument is one draw: its run's folder, then the folders it took finished records
from (``pourbench run --reuse``: the policy's own jobs are the default run's).
"""

from __future__ import annotations

import argparse
import json
import tomllib
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from pourbench.data import SPLITS
from pourbench.eval.records import job_files, load_records
from pourbench.eval.report import holm, metric_intervals

POLICY = "phase-bc"
CONTROLS = {"phase-bc-blind": "(a) force-blind twin", "phase-bc-shuffled": "(b) shuffled force"}
VARIANTS = {"phase-bc-raw": "raw-force variant"}
ORDER = [*CONTROLS, POLICY, *VARIANTS]
LABELS = {**CONTROLS, POLICY: "(c) as it is", **VARIANTS}
ALPHA = 0.05


def trial_errors(records, method: str, split_name: str) -> dict:
    """``trial_id -> |pour error| %`` averaged over the cell's seeds (NaN where a seed's is)."""
    per = defaultdict(list)
    for r in records:
        if r.method == method and r.split == split_name:
            for tid, e in zip(r.per_trial["trial_id"], r.per_trial["pour_error_pct"]):
                per[tid].append(np.nan if e is None else abs(e))
    return {tid: float(np.mean(v)) for tid, v in per.items()}


def control_tests(records) -> list[dict]:
    """The pre-registered tests of one draw: one per (split, control), Holm over all of them."""
    tests = []
    for sp in SPLITS:
        base = trial_errors(records, POLICY, sp)
        for control in CONTROLS:
            other = trial_errors(records, control, sp)
            ids = sorted(set(base) & set(other))
            diff = np.array([other[i] - base[i] for i in ids])
            diff = diff[np.isfinite(diff)]
            p = float(wilcoxon(diff, alternative="greater").pvalue) if np.any(diff != 0) else 1.0
            tests.append({"split": sp, "control": control, "n_trials": len(diff),
                          "median_difference": float(np.median(diff)) if diff.size else float("nan"), "p": p})
    for t, adj in zip(tests, holm([t["p"] for t in tests])):
        t["p_holm"] = float(adj)
        t["worse"] = bool(adj < ALPHA)
    return tests


def cells(records) -> dict:
    """``(method, split) -> {metric: (value, low, high)}`` and the stopped share."""
    out = defaultdict(dict)
    for metric in ("pour_error_pct", "w1_ratio"):
        for key, v in metric_intervals(records, metric).items():
            out[key][metric] = v
    for key, v in metric_intervals(records, "stopped").items():
        out[key]["stopped"] = v
    return out


def _fmt(v) -> str:
    return "-" if v is None else f"{v[0]:.3g} [{v[1]:.3g}, {v[2]:.3g}]"


def draw_markdown(name: str, lab_seed, records, tests) -> list[str]:
    c = cells(records)
    lines = [f"## Lab draw {lab_seed} (`{name}`)", "",
             "Median |pour error| % and W1-ratio: mean over 3 seeds, 95 % interval (seeds and test trials "
             "resampled together); stopped: share of test rollouts.", "",
             "| split | method | median pour error % | W1-ratio | stopped |", "|---|---|---|---|---|"]
    for sp in SPLITS:
        for m in ORDER:
            if (m, sp) in c:
                v = c[m, sp]
                lines.append(f"| {sp} | {LABELS[m]} | {_fmt(v.get('pour_error_pct'))} | {_fmt(v.get('w1_ratio'))} | "
                             f"{_fmt(v.get('stopped'))} |")
    lines += ["", "Pre-registered tests (protocols/phase_bc_controls.toml): one-sided Wilcoxon, control's "
              "|pour error| % minus (c)'s per test trial (mean over seeds), Holm over the 14 tests.", "",
              "| split | control | trials | median difference, pp | p | p (Holm) | control worse at 0.05 |",
              "|---|---|---|---|---|---|---|"]
    for t in tests:
        lines.append(f"| {t['split']} | {CONTROLS[t['control']]} | {t['n_trials']} | {t['median_difference']:.2f} | "
                     f"{t['p']:.2g} | {t['p_holm']:.2g} | {'yes' if t['worse'] else 'no'} |")
    for control, label in CONTROLS.items():
        n = sum(t["worse"] for t in tests if t["control"] == control)
        lines.append(f"\n{label}: significantly worse than (c) on {n} of {len(SPLITS)} splits.")
    return lines + [""]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", help="per draw: the run's folder of protocols/phase_bc_controls.toml, "
                    "then (comma-separated) the folders it reused records from")
    ap.add_argument("--out", default="results/phase_bc")
    args = ap.parse_args(argv)
    lines = ["# phase-bc: controls that change one thing", "",
             "Generated by `make diagnosis` (`benchmarks/diagnose_phase_bc.py`) from the runs of "
             "`protocols/phase_bc_controls.toml`, whose header states the tests before the runs.", ""]
    summary = []
    for arg in args.runs:
        run, *reused = [Path(d) for d in arg.split(",")]
        lab_seed = tomllib.loads((run / "run.toml").read_text()).get("lab_seed")
        records, failed = [], []
        for folder in [run, *reused]:
            ok, bad = load_records(job_files(folder))
            records += ok
            failed += bad
        records = list({r.key: r for r in records if r.method in ORDER}.values())
        failed = [r for r in failed if r.method in ORDER]
        if failed:
            lines.append(f"{len(failed)} failed jobs in {run}: " + ", ".join(f"{r.method} {r.split} s{r.seed}"
                                                                            for r in failed))
        tests = control_tests(records)
        lines += draw_markdown(run.name, lab_seed, records, tests)
        summary.append({"run": str(run), "lab_seed": lab_seed, "tests": tests,
                        "cells": {f"{m}|{sp}": v for (m, sp), v in cells(records).items()}})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (("controls.json", json.dumps(summary, indent=1)), ("controls.md", "\n".join(lines))):
        tmp = out / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(out / name)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
