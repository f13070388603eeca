"""The dataset card: what ``pourbench data describe`` prints and plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._schema import PourDataset
from ._splits import SPLITS, default_fold, split


def card_stats(ds: PourDataset) -> dict:
    seconds = ds.lengths * ds.dt
    peak = np.array([t.max() for t in ds.theta_list()])
    # flow onset: the angle where the force has stayed down by 30 % of the poured weight
    # for 10 steps (the inertial dip of the first swing is shorter than that)
    onset = []
    for th, f, ctx in zip(ds.theta_list(), ds.force_list(), ds.context):
        down = (ctx[0] - f) > 0.3 * max(ctx[0] - ctx[2], 1e-6)
        run = np.convolve(down, np.ones(10), "valid") == 10
        k = np.flatnonzero(run)
        onset.append(th[k[0]] if k.size else np.nan)
    stats = {
        "n_trials": len(ds),
        "counts": {c: ds.meta[c].value_counts().sort_index().to_dict()
                   for c in ("subject", "cup", "container", "material")},
        "length_s": _describe(seconds),
        "peak_deg": _describe(peak),
        "by_material": {},
        "splits": {},
    }
    for m in sorted(ds.meta["material"].unique()):
        k = (ds.meta["material"] == m).to_numpy()
        stats["by_material"][m] = {"n": int(k.sum()), "length_s": float(np.median(seconds[k])),
                                   "peak_deg": float(np.median(peak[k])),
                                   "onset_deg": float(np.nanmedian(np.array(onset)[k]))}
    for name in SPLITS:
        try:
            tr, te = split(ds, name)
            stats["splits"][name] = {"fold": default_fold(name, ds), "train": len(tr), "test": len(te)}
        except ValueError as exc:
            stats["splits"][name] = {"error": str(exc)}
    return stats, seconds, peak


def _describe(x):
    q = np.percentile(x, [0, 25, 50, 75, 100])
    return {"min": q[0], "q25": q[1], "median": q[2], "q75": q[3], "max": q[4], "mean": float(np.mean(x))}


def format_card(ds: PourDataset, stats: dict) -> str:
    lines = [f"# Dataset card: {ds.source}", "", f"trials: {stats['n_trials']}   sampling: {1 / ds.dt:.0f} Hz", ""]
    for key, counts in stats["counts"].items():
        lines.append(f"{key} ({len(counts)}): " + ", ".join(f"{k}={v}" for k, v in counts.items()))
    for key, unit in (("length_s", "s"), ("peak_deg", "deg")):
        d = stats[key]
        lines.append(f"{key}: min {d['min']:.2f}  q25 {d['q25']:.2f}  median {d['median']:.2f}  "
                     f"q75 {d['q75']:.2f}  max {d['max']:.2f} {unit}")
    lines += ["", "per material (medians): n, length s, peak deg, angle when 30 % had left (deg)"]
    for m, d in stats["by_material"].items():
        lines.append(f"  {m:8s} {d['n']:5d} {d['length_s']:7.2f} {d['peak_deg']:8.1f} {d['onset_deg']:8.1f}")
    lines += ["", "default splits: held-out elements, train, test"]
    for name, d in stats["splits"].items():
        if "error" in d:
            lines.append(f"  {name:24s} {d['error']}")
        else:
            lines.append(f"  {name:24s} {'+'.join(d['fold']):22s} {d['train']:5d} {d['test']:5d}")
    return "\n".join(lines)


def plot_card(ds: PourDataset, seconds, peak, out_png) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._utils import atomic_path

    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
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
    fig.tight_layout()
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return Path(out_png)
