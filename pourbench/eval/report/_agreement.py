"""Do the conclusions survive another draw of the lab?  ``pourbench robustness``.

The same protocol is run on several synthetic labs (``synthetic_dataset(seed=k)``: other
subjects' habits, other trials' hidden conditions, same design), each into its own
results directory, and the rankings of the methods are compared: per split, Kendall's
tau between every two lab draws of the methods' order by a metric (each method's mean
over seeds and folds), its median over splits, and the ordered pairs of methods that
hold on every draw.

It also checks the intervals of the single-draw report: a pair of methods whose order
flips between draws should be a pair that the draw's intervals did not resolve (the
W1-ratio's bootstrap intervals overlap, or the per-trial metric's paired test is not
significant, as in the report's *orderings per split*).  A flipped pair that some draw
resolved means that draw's intervals understate the lab-to-lab variation.
"""

from __future__ import annotations

import itertools
from collections import defaultdict

import numpy as np
from scipy import stats

from ...data import SPLITS
from ..records._records import JobRecord, contenders, with_metric
from ..metrics._registry import METRICS
from ._stats import resolved_pairs, w1_intervals


def cell_means(records: list[JobRecord], metric: str) -> dict:
    """``(method, split) -> mean of metric`` over seeds and folds."""
    acc = defaultdict(list)
    for r in with_metric(contenders(records), metric):
        acc[r.method, r.split].append(r.metrics[metric])
    return {k: float(np.mean(v)) for k, v in acc.items()}


def rank_agreement(runs: dict, metric: str = "w1_ratio") -> dict:
    """``runs``: lab seed -> records.  Returns per split the Kendall tau of every pair of
    lab seeds (and their mean), the median over splits of those means, and per split the
    pairs ``(better, worse)`` ordered the same way on every draw."""
    means = {seed: cell_means(recs, metric) for seed, recs in runs.items()}
    seeds = sorted(means)
    by_draw = {k: _resolved_pairs(runs[k], metric) for k in seeds}  # once per draw, every split
    per_split, holds = {}, {}
    for sp in SPLITS:
        methods = sorted(set.intersection(*({m for (m, s) in means[k] if s == sp} for k in seeds)))
        if len(methods) < 2:
            continue
        taus = {}
        for a, b in itertools.combinations(seeds, 2):
            taus[f"{a}-{b}"] = float(stats.kendalltau([means[a][m, sp] for m in methods],
                                                      [means[b][m, sp] for m in methods]).statistic)
        per_split[sp] = {"taus": taus, "mean_tau": float(np.mean(list(taus.values()))) if taus else float("nan"),
                         "means": {k: {m: means[k][m, sp] for m in methods} for k in seeds}}
        holds[sp] = [(x, y) for x, y in itertools.permutations(methods, 2)
                     if all(means[k][x, sp] < means[k][y, sp] for k in seeds)]
        resolved = {k: None if by_draw[k] is None else by_draw[k].get(sp, set()) for k in seeds}
        flipped = [(x, y) for x, y in itertools.combinations(methods, 2)
                   if (x, y) not in holds[sp] and (y, x) not in holds[sp]]
        per_split[sp]["flipped"] = flipped
        per_split[sp]["flipped_but_resolved"] = [
            (x, y) for x, y in flipped if resolved[seeds[0]] is not None
            and any(frozenset((x, y)) in resolved[k] for k in seeds)]
        per_split[sp]["intervals"] = resolved[seeds[0]] is not None
    med = float(np.median([v["mean_tau"] for v in per_split.values()])) if per_split else float("nan")
    return {"metric": metric, "lab_seeds": seeds, "per_split": per_split, "median_tau": med, "holds": holds}


def _resolved_pairs(records: list[JobRecord], metric: str) -> dict | None:
    """``split -> pairs`` (frozensets) one draw resolves, by the report's criterion
    (:func:`~pourbench.eval.report._stats.resolved_pairs`); ``None`` where the metric has no
    intervals."""
    if METRICS[metric].interval == "w1_bootstrap":
        if not w1_intervals(records):
            return None
    elif not METRICS[metric].paired_test:
        return None
    return resolved_pairs(records, metric)


def robustness_markdown(result: dict) -> str:
    lines = [f"# rank agreement over lab draws {', '.join(map(str, result['lab_seeds']))} ({result['metric']})", "",
             f"Median over splits of Kendall's tau between draws: **{result['median_tau']:.2f}**", "",
             "Per split: the pairs of methods ordered the same way on every draw (the conclusions that hold), "
             "and the pairs whose order flips between draws.  A flipped pair marked `*` was resolved by one "
             "draw's intervals (see the report's *orderings per split*): there that draw's intervals "
             "understate the lab-to-lab variation.", "",
             "| split | tau per pair of draws | orderings that hold | flipped pairs | flipped but resolved by a draw |",
             "|---|---|---|---|---|"]
    for sp, v in result["per_split"].items():
        taus = ", ".join(f"{k}: {t:.2f}" for k, t in v["taus"].items())
        flipped = v.get("flipped", [])
        n_pairs = len(result["holds"][sp]) + len(flipped)
        wrong = set(v.get("flipped_but_resolved", []))
        names = ", ".join(f"{a} / {b}" + ("*" if (a, b) in wrong else "") for a, b in flipped) or "—"
        marked = f"{len(wrong)} of {len(flipped)}" if v.get("intervals") else "no intervals"
        lines.append(f"| {sp} | {taus} | {len(result['holds'][sp])} of {n_pairs} | {names} | {marked} |")
    return "\n".join(lines) + "\n"


def plot_rank_agreement(result: dict, path) -> None:
    """Per split, each method's rank on every lab draw (a line per method across the
    draws): crossing lines are orderings that do not survive another draw."""
    from ..._manifest import claim
    from ..._plotting import colormap, figure, save_png

    splits = list(result["per_split"])
    seeds = result["lab_seeds"]
    methods = sorted({m for v in result["per_split"].values() for m in v["means"][seeds[0]]})
    colours = dict(zip(methods, colormap("tab10")(np.linspace(0, 1, 10))[:len(methods)] if len(methods) <= 10
                       else colormap("tab20")(np.linspace(0, 1, len(methods)))))
    fig = figure(figsize=(2.1 * len(splits) + 1.5, 3.8))
    axes = fig.subplots(1, len(splits), sharey=True, squeeze=False)
    for ax, sp in zip(axes[0], splits):
        v = result["per_split"][sp]
        here = list(v["means"][seeds[0]])
        ranks = {k: dict(zip(here, stats.rankdata([v["means"][k][m] for m in here]))) for k in seeds}
        for m in here:
            ax.plot(range(len(seeds)), [ranks[k][m] for k in seeds], "-o", color=colours[m], ms=3, lw=1.2,
                    label=m)
        ax.set_xticks(range(len(seeds)), [f"lab {k}" for k in seeds], fontsize=7)
        ax.set_title(f"{sp}\ntau {v['mean_tau']:.2f}", fontsize=8)
        ax.set_xlim(-0.3, len(seeds) - 0.7)
    axes[0][0].invert_yaxis()
    axes[0][0].set_ylabel(f"rank by {result['metric']} (1 = best)")
    handles, labels = axes[0][-1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=7, frameon=False)
    fig.suptitle(f"rank agreement between lab draws: median Kendall tau {result['median_tau']:.2f}", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1 - 1.3 / fig.get_figwidth(), 1))
    save_png(fig, claim(path), dpi=110)


