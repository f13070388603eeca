"""The dataset card's figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..._plotting import figure, save_png
from ...data import PourDataset
from ..metrics._outcome import SUCCESS_TOLERANCE
from ._card import _realism_cached
from ._format import _fmt


def plot_card(ds: PourDataset, seconds, peak, out_png) -> Path:
    """Write the card's figure: examples and distributions on top, realism below.

    The realism row reuses what :func:`card_stats` computed for the same dataset (the
    last result is kept), so plotting after ``card_stats`` costs no second fit.
    """
    fig = figure(figsize=(13, 10.5), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[2, 1])
    axes = top.subplots(2, 2)
    rng = np.random.default_rng(0)
    colors = {"water": "tab:blue", "beans": "tab:brown", "ice": "tab:cyan"}
    for m in colors:
        idx = np.flatnonzero(ds.meta["material"] == m)
        for i in rng.choice(idx, min(3, idx.size), replace=False) if idx.size else []:
            t = np.arange(ds.lengths[i]) * ds.dt
            axes[0, 0].plot(t, ds.theta[i, : ds.lengths[i]], color=colors[m], lw=1)
            axes[0, 1].plot(t, ds.force[i, : ds.lengths[i]], color=colors[m], lw=1, label=m)
    axes[0, 0].set(xlabel="time (s)", ylabel="theta (deg)", title="example trials")
    axes[0, 1].set(xlabel="time (s)", ylabel="force (lbf)")
    handles, labels = axes[0, 1].get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    axes[0, 1].legend(uniq.values(), uniq.keys())
    axes[1, 0].hist(seconds, bins=30, color="gray")
    axes[1, 0].set(xlabel="trial length (s)", ylabel="trials")
    for m in colors:
        k = (ds.meta["material"] == m).to_numpy()
        if k.any():
            axes[1, 1].hist(peak[k], bins=30, alpha=0.6, color=colors[m], label=m)
    axes[1, 1].set(xlabel="peak angle (deg)", ylabel="trials")
    axes[1, 1].legend()
    _plot_realism(bottom.subplots(1, 3), *_realism_cached(ds, seed=0))
    save_png(fig, out_png, dpi=110)
    return Path(out_png)



def _plot_realism(axes, summary: dict, details: dict) -> None:
    """The realism row: predicted vs observed peak, DTW families, poured/target."""
    ax = axes[0]
    observed, predicted = details["peak_observed"], details["peak_oof_from_z"]
    if predicted is not None:
        ax.scatter(observed, predicted, s=4, alpha=0.4, color="tab:purple")
        lo, hi = np.nanmin([observed.min(), predicted.min()]), np.nanmax([observed.max(), predicted.max()])
        ax.plot([lo, hi], [lo, hi], color="k", lw=0.8)
        ax.set_title(f"peak angle from z (out-of-fold), R^2 {_fmt(summary['r2']['peak_deg']['z'])}")
    else:
        ax.text(0.5, 0.5, "n/a", ha="center", va="center", transform=ax.transAxes)
        ax.set_title("peak angle from z (out-of-fold)")
    ax.set(xlabel="observed peak (deg)", ylabel="predicted peak (deg)")

    ax = axes[1]
    families = (("same combination", details["dtw_same"], "tab:green"),
                ("different combination", details["dtw_different"], "tab:gray"),
                ("nearest z, other combination", details["dtw_nearest_z"], "tab:red"))
    present = [v for _, v, _ in families if v.size]
    if present:
        pooled = np.concatenate(present)
        # DTW is heavily right-skewed (a few very different pours): log bins keep the
        # bulk readable; zeros (identical copies) rule log bins out
        log_scale = pooled.min() > 0 and pooled.max() > 10 * pooled.min()
        bins = (np.geomspace(pooled.min(), pooled.max(), 41) if log_scale
                else np.histogram_bin_edges(pooled, bins=40))
        for label, values, color in families:
            if values.size:
                ax.hist(values, bins=bins, density=True, histtype="step", lw=1.5, color=color, label=label)
        if log_scale:
            ax.set_xscale("log")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "n/a", ha="center", va="center", transform=ax.transAxes)
    ax.set(xlabel="DTW of theta (deg)", ylabel="density", title="trajectory similarity")

    ax = axes[2]
    ratio = details["poured_over_target"]
    if ratio is not None and ratio.size:
        ax.hist(ratio, bins=40, color="tab:olive")
        for edge in (1 - SUCCESS_TOLERANCE, 1 + SUCCESS_TOLERANCE):
            ax.axvline(edge, color="k", lw=0.8, ls="--")
    else:
        ax.text(0.5, 0.5, "n/a (no target/poured volumes)", ha="center", va="center", transform=ax.transAxes)
    ax.set(xlabel="poured / target volume", ylabel="trials", title="pouring accuracy")
