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
from pourbench.eval import job_files, load_records, metric_intervals
from pourbench.eval.report._stats import holm

POLICY = "phase-bc"
CONTROLS = {"phase-bc-blind": "(a) force-blind twin", "phase-bc-shuffled": "(b) shuffled force"}
VARIANTS = {"phase-bc-raw": "raw-force variant"}
ORDER = [*CONTROLS, POLICY, *VARIANTS]
LABELS = {**CONTROLS, POLICY: "(c) as it is", **VARIANTS}
ALPHA = 0.05
BASELINES = ("dmp", "knn", "force-servo")


def target_rows(records) -> list[dict]:
    """Issue 33's targets per split, from a draw's records of ``phase-bc`` and the baselines:
    the cell values are means over seeds of the per-job metric (median |pour error| %, W1-ratio)."""
    def mean(method, sp, metric):
        v = [abs(r.metrics[metric]) for r in records if r.method == method and r.split == sp]
        return float(np.mean(v)) if v else float("nan")

    rows = []
    for sp in SPLITS:
        w1 = sorted(r.metrics["w1_ratio"] for r in records if r.method == POLICY and r.split == sp)
        stopped = [r.metrics["stopped"] for r in records if r.method == POLICY and r.split == sp]
        if not w1:
            continue
        pe = {m: mean(m, sp, "pour_error_pct") for m in (POLICY, *BASELINES)}
        w = {m: mean(m, sp, "w1_ratio") for m in (POLICY, *BASELINES)}
        rows.append({"split": sp, "least_stopped": min(stopped), "pour_error": pe, "w1_ratio": w,
                     "seeds_w1": w1, "pour_error_le_dmp": pe[POLICY] <= pe["dmp"],
                     "pour_error_ratio_servo": pe[POLICY] / pe["force-servo"],
                     "w1_le_knn_lt_servo": w[POLICY] <= w["knn"] and w[POLICY] < w["force-servo"],
                     "worst_seed_ok": w1[-1] <= max(3 * w1[0], w1[0] + 0.2)})
    return rows


def targets_markdown(rows) -> list[str]:
    lines = ["Issue 33's targets (means over seeds of each job's value):", "",
             "| split | least stopped (seed) | median pour error %: phase-bc / dmp / force-servo | <= dmp | "
             "/ servo's | W1-ratio: phase-bc / knn / force-servo | <= knn and < servo | W1 per seed | "
             "worst <= max(3x best, best + 0.2) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        pe, w = r["pour_error"], r["w1_ratio"]
        lines.append(f"| {r['split']} | {r['least_stopped']:.3g} | {pe[POLICY]:.3g} / {pe['dmp']:.3g} / "
                     f"{pe['force-servo']:.3g} | {'yes' if r['pour_error_le_dmp'] else 'no'} | "
                     f"{r['pour_error_ratio_servo']:.2f} | {w[POLICY]:.3g} / {w['knn']:.3g} / {w['force-servo']:.3g} | "
                     f"{'yes' if r['w1_le_knn_lt_servo'] else 'no'} | "
                     f"{' / '.join(f'{x:.3g}' for x in r['seeds_w1'])} | "
                     f"{'yes' if r['worst_seed_ok'] else 'no'} |")
    n = len(rows)
    lines += ["", f"Stopped >= 0.95 on every seed: {sum(r['least_stopped'] >= 0.95 for r in rows)} of {n}; "
              f"median pour error <= dmp's: {sum(r['pour_error_le_dmp'] for r in rows)} of {n}; within 2x "
              f"force-servo's: {sum(r['pour_error_ratio_servo'] <= 2 for r in rows)} of {n}; W1-ratio <= knn's and "
              f"< force-servo's: {sum(r['w1_le_knn_lt_servo'] for r in rows)} of {n}; worst seed within bounds: "
              f"{sum(r['worst_seed_ok'] for r in rows)} of {n}.", ""]
    return lines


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
            if not base or not other:
                continue
            ids = sorted(set(base) & set(other))
            diff = np.array([other[i] - base[i] for i in ids])
            diff = diff[np.isfinite(diff)]
            p = float(wilcoxon(diff, alternative="greater").pvalue) if np.any(diff != 0) else 1.0
            tests.append({"split": sp, "control": control, "n_trials": len(diff),
                          "median_difference": float(np.median(diff)) if diff.size else float("nan"), "p": p})
    for t, adj in zip(tests, holm([t["p"] for t in tests]) if tests else []):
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


def draw_markdown(name: str, lab_seed, c: dict, tests) -> list[str]:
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
        every = list({r.key: r for r in records}.values())
        records = [r for r in every if r.method in ORDER]
        failed = [r for r in failed if r.method in ORDER]
        if failed:
            lines.append(f"{len(failed)} failed jobs in {run}: " + ", ".join(f"{r.method} {r.split} s{r.seed}"
                                                                            for r in failed))
        tests = control_tests(records)
        c = cells(records)
        lines += draw_markdown(run.name, lab_seed, c, tests)
        targets = target_rows(every)
        lines += targets_markdown(targets)
        summary.append({"run": str(run), "lab_seed": lab_seed, "tests": tests, "targets": targets,
                        "cells": {f"{m}|{sp}": v for (m, sp), v in c.items()}})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (("controls.json", json.dumps(summary, indent=1)), ("controls.md", "\n".join(lines))):
        tmp = out / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(out / name)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
