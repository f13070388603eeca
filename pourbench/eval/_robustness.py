"""Do the conclusions survive another draw of the lab?  ``pourbench robustness``.

The same protocol is run on several synthetic labs (``synthetic_dataset(seed=k)``: other
subjects' habits, other trials' hidden conditions, same design), each into its own
results directory, and the rankings of the methods are compared: per split, Kendall's
tau between every two lab draws of the methods' order by a metric (each method's mean
over seeds and folds), its median over splits, and the ordered pairs of methods that
hold on every draw.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

from ..data import SPLITS
from ._records import JobRecord


def cell_means(records: list[JobRecord], metric: str) -> dict:
    """``(method, split) -> mean of metric`` over seeds and folds."""
    acc = defaultdict(list)
    for r in records:
        acc[r.method, r.split].append(r.metrics[metric])
    return {k: float(np.mean(v)) for k, v in acc.items()}


def rank_agreement(runs: dict, metric: str = "w1_ratio") -> dict:
    """``runs``: lab seed -> records.  Returns per split the Kendall tau of every pair of
    lab seeds (and their mean), the median over splits of those means, and per split the
    pairs ``(better, worse)`` ordered the same way on every draw."""
    means = {seed: cell_means(recs, metric) for seed, recs in runs.items()}
    seeds = sorted(means)
    per_split, holds = {}, {}
    for sp in SPLITS:
        methods = sorted(set.intersection(*({m for (m, s) in means[k] if s == sp} for k in seeds)))
        if len(methods) < 2:
            continue
        taus = {}
        for a, b in itertools.combinations(seeds, 2):
            taus[f"{a}-{b}"] = float(stats.kendalltau([means[a][m, sp] for m in methods],
                                                      [means[b][m, sp] for m in methods]).statistic)
        per_split[sp] = {"taus": taus, "mean_tau": float(np.mean(list(taus.values()))) if taus else float("nan")}
        holds[sp] = [(x, y) for x, y in itertools.permutations(methods, 2)
                     if all(means[k][x, sp] < means[k][y, sp] for k in seeds)]
    med = float(np.median([v["mean_tau"] for v in per_split.values()])) if per_split else float("nan")
    return {"metric": metric, "lab_seeds": seeds, "per_split": per_split, "median_tau": med, "holds": holds}


def robustness_markdown(result: dict) -> str:
    lines = [f"# rank agreement over lab draws {', '.join(map(str, result['lab_seeds']))} ({result['metric']})", "",
             f"Median over splits of Kendall's tau between draws: **{result['median_tau']:.2f}**", "",
             "| split | tau per pair of draws | conclusions that hold on every draw (better < worse) |",
             "|---|---|---|"]
    for sp, v in result["per_split"].items():
        taus = ", ".join(f"{k}: {t:.2f}" for k, t in v["taus"].items())
        held = ", ".join(f"{a} < {b}" for a, b in result["holds"][sp]) or "—"
        lines.append(f"| {sp} | {taus} | {held} |")
    return "\n".join(lines) + "\n"


def run_robustness(lab_seeds, out_dir, metric: str = "w1_ratio", **run_kwargs) -> dict:
    """Run the benchmark once per lab seed into ``out_dir/lab-<seed>`` (resumable) and
    write ``out_dir/robustness.md``; returns :func:`rank_agreement`'s result."""
    from .._utils import atomic_write_text
    from ._harness import run_benchmark
    from ._records import job_files, load_records

    out = Path(out_dir)
    runs = {}
    for seed in lab_seeds:
        d = out / f"lab-{seed}"
        run_benchmark(out_dir=d, data_seed=seed, **run_kwargs)
        runs[seed] = load_records(job_files(d))[0]
    result = rank_agreement(runs, metric)
    atomic_write_text(out / "robustness.md", robustness_markdown(result))
    return result
