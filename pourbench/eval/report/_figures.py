"""Figures from result files alone: the paper's h1/h2 histograms and more."""

from __future__ import annotations

import hashlib
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd

from ..._plotting import subplots
from ..._manifest import claim, overwrite_allowed, overwriting
from ..._utils import atomic_write_text
from ...data import SPLITS
from ._stats import metric_intervals, rank_test
from ..records._records import INVALID_MARK, REFERENCE, JobRecord, label_by_config, reported_label

SPLIT_TITLES = {
    "cup": "unseen cup", "container": "unseen container", "material": "unseen material",
    "cup+container": "unseen cup and container", "container+material": "unseen container and material",
    "cup+material": "unseen cup and material", "cup+container+material": "unseen cup, container and material",
}


def _file_label(label: str) -> str:
    """A label as it names a figure's file: without the invalid-trials mark (the figure says
    it), so that a method's figures keep their names whatever its rollouts did."""
    return label.removesuffix(f" {INVALID_MARK}")


def _seaborn():
    import seaborn as sns

    sns.set_theme(style="whitegrid", context="paper", font_scale=1.0)
    return sns


def method_colors(methods):
    import seaborn as sns

    base = sorted(set(methods))
    pal = sns.color_palette("tab10", max(10, len(base)))
    return {m: pal[i] for i, m in enumerate(base)}


def _save(fig, path):
    from ..._plotting import save_png

    save_png(fig, claim(path), dpi=150, bbox_inches="tight")


def _hist_axes(ax, rec, color, every_pair: bool = False):
    """h1 and h2 of one job: the scored h2 (pairs of distinct trials), or with
    ``every_pair`` the paper's (every generated-demonstration pair, self-pairs included;
    a record written before 0.6.0 has only the latter, as ``h2``)."""
    h = rec.histogram
    edges = np.asarray(h["edges"])
    centers = (edges[:-1] + edges[1:]) / 2
    width = edges[1] - edges[0]
    key = "h2_every_pair" if every_pair and "h2_every_pair" in h else "h2"
    label = "h2: generated vs demo, every pair" if every_pair else "h2: generated vs other demos"
    ax.bar(centers, h["h1"], width=width, color="0.6", alpha=0.7, label="h1: demo vs demo")
    ax.step(edges, np.r_[h[key], h[key][-1]], where="post", color=color, lw=1.6, label=label)
    m = rec.metrics
    ax.text(0.98, 0.95, f"W1/med {m['w1_ratio']:.2f}\nJSD {m['jsd']:.2f}  KS {m['ks']:.2f}",
            transform=ax.transAxes, ha="right", va="top", fontsize=7)
    overflow = h.get(f"{key}_overflow", 0)
    if overflow > 0:
        ax.text(0.98, 0.55, f"{100 * overflow:.0f}% of h2\nbeyond axis (last bin)",
                transform=ax.transAxes, ha="right", va="top", fontsize=6, color=color)
    ax.set_xlabel("DTW distance (deg)")
    ax.set_ylabel("normalised count")


def _first_seed(records):
    """One record per (method, split): the default fold's seed 0 (else the first)."""
    out = {}
    for r in sorted(records, key=lambda r: (r.seed, r.fold_name)):
        out.setdefault((r.method, r.split), r)
    return out


DIGEST_FILE = ".records_digest"


def records_digest(records: list[JobRecord]) -> str:
    """What the figures depend on: the records (a key fixes a record's content) and the
    code that draws them (this module and the statistics of ``_stats``)."""
    h = hashlib.sha256()
    for src in sorted(Path(__file__).parent.glob("*.py")):
        h.update(src.read_bytes())
    for key in sorted(r.key for r in records):
        h.update(key.encode())
    return h.hexdigest()[:16]


def figures_up_to_date(records: list[JobRecord], out_dir: str | PathLike) -> bool:
    """Whether ``out_dir`` already holds the figures of exactly these records."""
    p = Path(out_dir) / DIGEST_FILE
    return p.exists() and p.read_text().strip() == records_digest(records)


def make_figures(records: list[JobRecord], out_dir: str | PathLike, n_jobs: int = 1) -> list[Path]:
    """Write every figure of the finished ``records`` into ``out_dir``; returns the paths.

    Long on purpose: one pass that draws each figure in turn (a block each: the paper's
    histograms per method, the heatmap, the examples, the pour-error boxes, the forest and
    CD plots) from the same chosen records, methods and colours, so that every figure of
    one folder agrees with the others.

    ``n_jobs`` > 1: the histograms are drawn by that many worker processes (joblib's loky
    pool: a run's job workers, where they are still alive) while this process draws the
    other figures; the same files either way.

    ``out_dir/.records_digest`` records what they were drawn from (see
    :func:`figures_up_to_date`)."""
    if not records:
        raise ValueError("no finished job records to draw")
    records = label_by_config(records)  # one label per configuration: never averaged together
    sns = _seaborn()
    out_dir = Path(out_dir)
    chosen = _first_seed(records)
    methods = sorted({m for m, _ in chosen})
    splits = [s for s in SPLITS if any(sp == s for _, sp in chosen)]
    colors = method_colors(methods)
    written = []
    # the paper's figures, one per split per method and a grid per method: 8 of the folder's ~12
    # figures per method, drawn by workers while this process draws the others
    per_method = [(m, {sp: chosen[m, sp] for sp in splits if (m, sp) in chosen}, colors[m], splits, out_dir,
                   overwrite_allowed()) for m in methods]
    pending, histograms = [], []
    if n_jobs > 1:
        from joblib import Parallel, delayed

        # joblib's pool (the harness's jobs ran on it): its generator dispatches in a thread
        # of its own, so this process draws the other figures meanwhile
        pending = Parallel(n_jobs=n_jobs, backend="loky", return_as="generator")(
            delayed(_method_histograms)(*args) for args in per_method)
    else:
        for args in per_method:
            histograms += _method_histograms(*args)
    # score heatmap
    rows = [{"method": r.method, "split": r.split, "w1_ratio": r.metrics["w1_ratio"]} for r in records]
    table = pd.DataFrame(rows).groupby(["method", "split"]).w1_ratio.mean().unstack()[splits]
    fig, ax = subplots(figsize=(1.2 * len(splits) + 2, 0.45 * len(methods) + 1.5))
    sns.heatmap(table, annot=True, fmt=".2f", cmap="viridis_r", ax=ax, cbar_kws={"label": "W1 / median(h1)"})
    ax.set_xticks(np.arange(len(splits)) + 0.5, [SPLIT_TITLES[s].replace("unseen ", "") for s in splits],
                  rotation=30, ha="right")
    ax.set(xlabel="unseen", ylabel="", title="histogram distance (lower is better)")
    p = out_dir / "heatmap_w1_ratio.png"
    _save(fig, p)
    written.append(p)
    # example trajectories
    fig, axes = subplots(len(methods), len(splits), figsize=(2.1 * len(splits), 1.6 * len(methods)),
                             squeeze=False, sharey=True)
    for i, m in enumerate(methods):
        for j, sp in enumerate(splits):
            ax = axes[i, j]
            rec = chosen.get((m, sp))
            if rec is not None:
                for k, (g, d) in enumerate(zip(rec.examples["generated"], rec.examples["demo"])):
                    if k >= 3:
                        break
                    ax.plot(np.arange(len(d)) / 60, d, color="0.5", lw=0.8)
                    ax.plot(np.arange(len(g)) / 60, g, color=colors[m], lw=1.0)
            if i == 0:
                ax.set_title(SPLIT_TITLES[sp].replace("unseen ", ""), fontsize=7)
            if j == 0:
                ax.set_ylabel(f"{m}\ntheta (deg)", fontsize=7)
            ax.tick_params(labelsize=6)
    fig.suptitle("generated (colour) vs test demonstrations (grey); time in s")
    fig.tight_layout()
    p = out_dir / "examples.png"
    _save(fig, p)
    written.append(p)
    # pour-error box plots (where the data's ground truth lets the outcome be measured)
    rows = [{"method": m, "split": sp, "pour error (%)": v} for (m, sp), rec in chosen.items()
            if "pour_error_pct" in (rec.per_trial or {}) for v in rec.per_trial["pour_error_pct"]]
    if rows:
        df = pd.DataFrame(rows)
        fig, ax = subplots(figsize=(1.3 * len(splits) + 2, 3.6))
        sns.boxplot(df, x="split", y="pour error (%)", hue="method", order=splits, hue_order=methods, palette=colors,
                    ax=ax, fliersize=1, linewidth=0.7)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylim(-110, 150)
        ax.set_xticks(np.arange(len(splits)), [SPLIT_TITLES[s].replace("unseen ", "") for s in splits],
                      rotation=30, ha="right")
        ax.set(xlabel="unseen", title="poured minus demonstrated volume (physics env)")
        ax.legend(fontsize=6, ncols=2)
        p = out_dir / "pour_error_boxplot.png"
        _save(fig, p)
        written.append(p)
    # every cell's 95 % interval (the report's), one panel per split
    for metric in ("w1_ratio", "pour_error_pct"):
        p = out_dir / f"forest_{metric}.png"
        if plot_forest(records, metric, p, colors):
            written.append(p)
    # critical-difference diagrams over the (split, fold) blocks (docs: pourbench.eval.report._stats)
    for metric in ("w1_ratio", "pour_error_pct"):
        res = rank_test(records, metric)
        if len(res["avg_rank"]) >= 2:
            p = out_dir / f"cd_{metric}.png"
            p.parent.mkdir(parents=True, exist_ok=True)
            plot_critical_difference(res, p, metric)
            written.append(p)
    for paths in pending:
        histograms += paths
    written = histograms + written
    atomic_write_text(claim(out_dir / DIGEST_FILE), records_digest(records) + "\n")
    return written


def _method_histograms(m: str, by_split: dict, color, splits: list[str], out_dir: Path,
                       overwrite: bool) -> list[Path]:
    """Method ``m``'s histogram figures: one per split and the grid of all (in a worker, or here)."""
    with overwriting(overwrite):  # the caller's --overwrite, in whichever process draws
        _seaborn()
        written = []
        fig_grid, axes = subplots(2, 4, figsize=(13, 5.6))
        for ax in axes.ravel()[len(splits):]:
            ax.axis("off")
        for ax, sp in zip(axes.ravel(), splits):
            rec = by_split.get(sp)
            if rec is None:
                ax.axis("off")
                continue
            _hist_axes(ax, rec, color)
            ax.set_title(SPLIT_TITLES[sp], fontsize=8)
            fig, a = subplots(figsize=(3.4, 2.4))
            _hist_axes(a, rec, color)
            a.set_title(f"{m}: generalising on an {SPLIT_TITLES[sp]}", fontsize=8)
            a.legend(fontsize=6, loc="center right")
            p = out_dir / "histograms" / f"{_file_label(m)}__{sp}.png"
            _save(fig, p)
            written.append(p)
        axes.ravel()[0].legend(fontsize=6)
        fig_grid.suptitle(f"{m}: DTW histograms, h1 (demos) vs h2 (generated vs other demos)")
        fig_grid.tight_layout()
        p = out_dir / f"grid__{_file_label(m)}.png"
        _save(fig_grid, p)
        written.append(p)
    return written


def plot_forest(records: list[JobRecord], metric: str, path, colors: dict | None = None) -> bool:
    """A forest plot: per split, each method's value with the report's 95 % interval
    (W1-ratio: the jobs' bootstrap; per-trial metrics: the bootstrap over test trials).
    W1-ratio on a log axis (it spans orders of magnitude).  Returns False (and draws
    nothing) where no cell has an interval."""
    cells = metric_intervals(label_by_config(records), metric)
    if not cells:
        return False
    _seaborn()
    splits = [s for s in SPLITS if any(sp == s for _, sp in cells)]
    methods = sorted({m for m, _ in cells})
    colors = colors or method_colors(methods)
    fig, axes = subplots(1, len(splits), figsize=(2.0 * len(splits) + 1.2, 0.3 * len(methods) + 1.3),
                             sharey=True, squeeze=False)
    for ax, sp in zip(axes[0], splits):
        for i, m in enumerate(methods):
            if (m, sp) not in cells:
                continue
            est, lo, hi = cells[m, sp]
            # the W1 bootstrap is biased upward: an interval may not contain its estimate
            ax.plot([lo, hi], [i, i], color=colors[m], lw=2, solid_capstyle="butt")
            ax.plot([est], [i], "o", color="k", ms=3)
        if metric == "w1_ratio":
            ax.set_xscale("log")
        ax.set_title(SPLIT_TITLES[sp].replace("unseen ", ""), fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].set_yticks(range(len(methods)), methods)
    axes[0][0].invert_yaxis()
    label = "W1-ratio (log)" if metric == "w1_ratio" else metric
    fig.suptitle(f"{label}: value (dot) and 95 % interval (bar) per split; lower is better", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    return True


def plot_critical_difference(result: dict, path, title: str) -> None:
    """A critical-difference diagram (average ranks on an axis, cliques as bars)."""
    from ..._plotting import save_png, subplots

    methods, avg, cd = result["methods"], np.asarray(result["avg_rank"]), result["cd"]
    k = len(methods)
    order = np.argsort(avg, kind="stable")
    fig, ax = subplots(figsize=(8, 1.2 + 0.28 * k))
    ax.set_xlim(1, k)
    ax.set_ylim(0, k + 2)
    ax.invert_xaxis()
    ax.set_yticks([])
    ax.spines[["left", "right", "bottom"]].set_visible(False)
    ax.xaxis.set_ticks_position("top")
    for pos, i in enumerate(order):
        y = k - pos
        ax.plot([avg[i], avg[i]], [k + 1, y], color="0.4", lw=0.8)
        ax.text(avg[i], y, f" {methods[i]} ({avg[i]:.2f})", va="center", ha="right", fontsize=8)
    for j, clique in enumerate(result["cliques"]):
        r = [avg[methods.index(m)] for m in clique]
        ax.plot([min(r), max(r)], [k + 1.4 + 0.25 * j] * 2, color="k", lw=3)
    if np.isfinite(cd):
        ax.plot([k, k - cd], [0.4, 0.4], color="tab:red", lw=2)
        ax.text(k - cd / 2, 0.55, f"CD = {cd:.2f}", ha="center", fontsize=8, color="tab:red")
    ax.set_title(f"{title}: average rank over {result['n_blocks']} (split, fold) blocks, Friedman p = "
                 f"{result['friedman_p']:.2g}", fontsize=9)
    fig.tight_layout()
    save_png(fig, claim(path), dpi=110)


def paper_figures(records: list[JobRecord], out_dir: str | PathLike, method: str = "lstm") -> list[Path]:
    """The paper's figures, one per split (``<out_dir>/paper__<split>.png``): the normalised
    h1 and h2 of ``method`` (the paper's) in the first panel, each other method of the
    records in a panel of its own, all drawn from seed 0 of the default fold (the
    histograms the paper shows are one system's; the report's intervals carry the seeds).
    h2 is the paper's (every generated-demonstration pair, each generation's own
    demonstration included), as each figure's legend says; the scores printed in the
    panels are the report's (h2 without self-pairs).
    """
    _seaborn()
    records = label_by_config(records)
    chosen = _first_seed(records)
    method = reported_label({m for m, _ in chosen}, method)
    others = sorted({m for m, _ in chosen} - {method})
    colors = method_colors([method] + others)
    out_dir = Path(out_dir)
    written = []
    for sp in SPLITS:
        panels = [m for m in [method] + others if (m, sp) in chosen]
        if not panels:
            continue
        fig, axes = subplots(1, len(panels), figsize=(3.0 * len(panels), 2.5), squeeze=False, sharey=True)
        for ax, m in zip(axes[0], panels):
            _hist_axes(ax, chosen[m, sp], colors[m], every_pair=True)
            ax.set_title(f"{m} (the paper's)" if m == method else f"{m} (reference)" if m == REFERENCE
                         else f"{m} (baseline)", fontsize=8,
                         fontweight="bold" if m == method else "normal")
            if ax is not axes[0, 0]:
                ax.set_ylabel("")
        axes[0, 0].legend(fontsize=6, loc="center right")
        fig.suptitle(f"Generalizing on an {SPLIT_TITLES[sp]} (h2 as in the paper: every pair; scores: h2 "
                     "without self-pairs)", fontsize=9)
        fig.tight_layout()
        p = out_dir / f"paper__{sp.replace('+', '_')}.png"
        _save(fig, p)
        written.append(p)
    return written
