"""The dataset card: what ``pourbench data describe`` prints and plots.

Besides counts and distributions, the card carries a *realism* section
(:func:`realism_stats`): how predictable the per-trial outcomes are from the static
features, how similar trials of one cup x container x material combination are to
each other compared with other combinations, how often trials spill and how close the
poured volume lands to its target.  It is meant for a reader judging whether a
(synthetic) lab behaves like a real one, e.g. whether ``z`` alone already gives away
the trajectory.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pandas as pd

from .._utils import atomic_path
from ..data import SPLITS, PourDataset, default_fold, split
from ._dtw import dtw_pairs

SPILL_THRESHOLD_ML = 0.5  # below this a "spill" is sensor-level dribble, not a spill
RATIO_TOLERANCE = 0.10  # poured/target within +-10 % counts as on target
FORCE_POINTS = 10  # samples of the first-half force used as features
N_FOLDS = 5
PAIR_CAP = 3000  # DTW pairs per family: enough for a stable median, a second or so of DTW
# the force drop a container must show before (f - f_empty) / (f_init - f_empty) means
# anything: ~0.5 g, far below any real pour's content
_WEIGHT_GUARD_LBF = 1e-3
_FEATURE_SETS = ("z", "z+subject", "z+force")
_TARGETS = ("peak_deg", "duration_s", "poured_ml")


def card_stats(ds: PourDataset) -> tuple[dict, np.ndarray, np.ndarray]:
    """Everything the card prints.

    Returns
    -------
    stats : dict
        Counts, distributions, per-material medians, default split sizes and, under
        ``"realism"``, the output of :func:`realism_stats`.
    seconds : ndarray, shape (n,)
        Trial durations (s).
    peak : ndarray, shape (n,)
        Peak rotation angle of each trial (deg).
    """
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
    stats["realism"] = realism_stats(ds)
    return stats, seconds, peak


def _describe(x):
    q = np.percentile(x, [0, 25, 50, 75, 100])
    return {"min": q[0], "q25": q[1], "median": q[2], "q75": q[3], "max": q[4], "mean": float(np.mean(x))}


def format_card(ds: PourDataset, stats: dict) -> str:
    """The card as text (markdown-ish), from :func:`card_stats`' ``stats``."""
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
    if "realism" in stats:
        lines += [""] + _format_realism(stats["realism"])
    return "\n".join(lines)


def plot_card(ds: PourDataset, seconds, peak, out_png) -> Path:
    """Write the card's figure: examples and distributions on top, realism below.

    The realism row reuses what :func:`card_stats` computed for the same dataset (the
    last result is kept), so plotting after ``card_stats`` costs no second fit.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    fig = plt.figure(figsize=(13, 10.5), layout="constrained")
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
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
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
        for edge in (1 - RATIO_TOLERANCE, 1 + RATIO_TOLERANCE):
            ax.axvline(edge, color="k", lw=0.8, ls="--")
    else:
        ax.text(0.5, 0.5, "n/a (no target/poured volumes)", ha="center", va="center", transform=ax.transAxes)
    ax.set(xlabel="poured / target volume", ylabel="trials", title="pouring accuracy")


# -- realism -----------------------------------------------------------------------------

def realism_stats(ds: PourDataset, seed: int = 0) -> dict:
    """How realistic the lab looks: predictability, trajectory similarity, accuracy.

    Items that need a ground-truth column the dataset lacks (real data has no
    ``v_target_ml``, ``v_poured_ml``, ``v_spilled_ml``) are ``None``.

    Parameters
    ----------
    ds : PourDataset
    seed : int
        Seeds the regressor and the choice of sampled DTW pairs.

    Returns
    -------
    dict
        ``r2``: ``{target: {feature_set: R^2 or None}}`` for targets ``peak_deg``
        (max theta), ``duration_s`` and ``poured_ml`` and feature sets ``z``,
        ``z+subject`` (one-hot subject) and ``z+force`` (the first half of the force,
        normalised by the content's weight, at 10 points); out-of-fold predictions of
        a histogram gradient-boosting regressor under 5-fold ``GroupKFold`` over the
        cup x container x material combinations, R^2 pooled over all folds.
        ``n_groups``, ``n_folds``: the cross-validation's size.
        ``dtw``: median DTW of theta (deg) between two trials of the same combination
        (``same_median``), of different combinations (``different_median``) and from
        each trial to its nearest-z trial of another combination
        (``nearest_z_median``); ``nearest_z_closer_fraction``, the fraction of trials
        whose nearest-z other-combination trial is closer than the median of their
        same-combination partners; the pair counts behind each.
        ``spill_fraction``: fraction of trials spilling over 0.5 mL.
        ``ratio``: quantiles of ``v_poured_ml / v_target_ml`` (``median, q25, q75,
        q05, q95``), ``within_10pct`` and ``n``.
    """
    return _realism_cached(ds, seed)[0]


# the last few realism results (summary and plot arrays): ``describe`` calls card_stats
# and then plot_card on the same dataset, and plot_card's signature has no stats to reuse
_REALISM_CACHE: OrderedDict[tuple, tuple[dict, dict]] = OrderedDict()
_REALISM_CACHE_SIZE = 4


def _realism_cached(ds: PourDataset, seed: int) -> tuple[dict, dict]:
    key = (_realism_key(ds), seed)
    if key in _REALISM_CACHE:
        _REALISM_CACHE.move_to_end(key)
    else:
        _REALISM_CACHE[key] = _compute_realism(ds, seed)
        while len(_REALISM_CACHE) > _REALISM_CACHE_SIZE:
            _REALISM_CACHE.popitem(last=False)
    summary, details = _REALISM_CACHE[key]
    # a copy: callers (the card's JSON, tests) may edit the dict they get
    return copy.deepcopy(summary), details


def _realism_key(ds: PourDataset) -> str:
    """A hash of everything the realism section reads (hashed here, not with the
    dataset's own hash, so that the cache stays right whatever that one covers)."""
    h = hashlib.sha256(repr(float(ds.dt)).encode())
    for arr in (ds.theta, ds.force, ds.lengths, ds.context):
        h.update(repr(arr.shape).encode() + np.ascontiguousarray(arr).tobytes())
    for col in ("subject", "cup", "container", "material"):
        h.update("\x1f".join(map(str, ds.meta[col])).encode())
    for col in ("v_target_ml", "v_poured_ml", "v_spilled_ml"):
        if col in ds.meta:
            h.update(col.encode() + np.ascontiguousarray(_meta_column(ds, col)).tobytes())
    return h.hexdigest()


def _compute_realism(ds: PourDataset, seed: int) -> tuple[dict, dict]:
    groups = combination_codes(ds)
    peak = np.array([t.max() for t in ds.theta_list()])
    targets = {"peak_deg": peak, "duration_s": ds.lengths * ds.dt,
               "poured_ml": _meta_column(ds, "v_poured_ml")}
    features = {"z": ds.context,
                "z+subject": np.column_stack([ds.context, _one_hot(ds.meta["subject"])]),
                "z+force": np.column_stack([ds.context, first_half_force(ds)])}
    n_groups = int(np.unique(groups).size)
    r2, oof = {}, {}
    for target in _TARGETS:
        y = targets[target]
        r2[target] = {}
        for name in _FEATURE_SETS:
            score, pred = (None, None) if y is None else cross_validated_r2(features[name], y, groups, seed)
            r2[target][name] = score
            oof[target, name] = pred
    dtw_summary, dtw_arrays = dtw_structure(ds, groups, seed)
    spill, ratio_summary, ratio = _volume_stats(ds)
    summary = {"r2": r2, "n_groups": n_groups, "n_folds": min(N_FOLDS, n_groups) if n_groups >= 2 else 0,
               "dtw": dtw_summary, "spill_fraction": spill, "ratio": ratio_summary}
    details = {"peak_observed": peak, "peak_oof_from_z": oof["peak_deg", "z"],
               "poured_over_target": ratio, **dtw_arrays}
    return summary, details


def combination_codes(ds: PourDataset) -> np.ndarray:
    """An integer per trial naming its cup x container x material combination."""
    keys = ds.meta[["cup", "container", "material"]].astype(str).agg("\x1f".join, axis=1)
    return pd.factorize(keys, sort=True)[0].astype(np.int64)


def first_half_force(ds: PourDataset, n_points: int = FORCE_POINTS) -> np.ndarray:
    """The force over steps ``[0, L/2)`` of each trial at ``n_points`` even samples.

    Normalised as ``(f - f_empty) / (f_init - f_empty)``: 1 = full, 0 = empty, so that
    containers and materials of different weight compare.  Content lighter than
    ``_WEIGHT_GUARD_LBF`` gets that weight as denominator instead of blowing up.
    """
    out = np.empty((len(ds), n_points))
    for i, f in enumerate(ds.force_list()):
        half = max(f.size // 2, 1)
        at = np.linspace(0.0, half - 1, n_points)
        out[i] = np.interp(at, np.arange(half), f[:half])
    f_init, f_empty = ds.context[:, 0], ds.context[:, 1]
    weight = f_init - f_empty
    weight = np.where(np.abs(weight) < _WEIGHT_GUARD_LBF, np.where(weight < 0, -1.0, 1.0) * _WEIGHT_GUARD_LBF,
                      weight)
    return (out - f_empty[:, None]) / weight[:, None]


def cross_validated_r2(X, y, groups, seed: int = 0) -> tuple[float | None, np.ndarray | None]:
    """Pooled out-of-fold R^2 of a gradient-boosting regressor, folds by group.

    Rows with a non-finite target are left out (their prediction is NaN).  Fixed,
    untuned settings: the point is to measure how much the features say, and a strong
    default regressor keeps the number about the data rather than the model.

    Returns
    -------
    r2 : float or None
        ``None`` when fewer than two groups (no held-out group possible).
    oof : ndarray, shape (n,), or None
        The out-of-fold predictions.
    """
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.metrics import r2_score
    from sklearn.model_selection import GroupKFold
    from threadpoolctl import threadpool_limits

    X, y, groups = np.asarray(X, float), np.asarray(y, float), np.asarray(groups)
    rows = np.flatnonzero(np.isfinite(y))
    n_groups = np.unique(groups[rows]).size
    if n_groups < 2:
        return None, None
    oof = np.full(y.size, np.nan)
    # one OpenMP thread: on ~1000 rows the parallel histograms gain little, and when the
    # cores are shared OpenMP's waiting threads slowed a 4 s card section to 130 s
    with threadpool_limits(1, user_api="openmp"):
        for train, test in GroupKFold(n_splits=min(N_FOLDS, n_groups)).split(rows, groups=groups[rows]):
            model = HistGradientBoostingRegressor(max_iter=200, learning_rate=0.05, early_stopping=False,
                                                  random_state=seed)
            model.fit(X[rows[train]], y[rows[train]])
            oof[rows[test]] = model.predict(X[rows[test]])
    return float(r2_score(y[rows], oof[rows])), oof


def dtw_structure(ds: PourDataset, groups, seed: int = 0, pair_cap: int = PAIR_CAP) -> tuple[dict, dict]:
    """DTW of theta within combinations, across them, and to the nearest-z neighbour.

    If a trial's nearest neighbour in standardised ``z`` among *other* combinations
    is about as close in DTW as its own combination's trials, ``z`` pins down the
    trajectory and the combination adds nothing -- a sign of a lab too simple.

    Returns
    -------
    summary : dict
        Medians, pair counts and ``nearest_z_closer_fraction`` (see
        :func:`realism_stats`); ``None`` where no pair of that kind exists.
    arrays : dict
        ``dtw_same``, ``dtw_different``, ``dtw_nearest_z``: the DTW values.
    """

    groups = np.asarray(groups)
    n = groups.size
    rng = np.random.default_rng(seed)

    same = [pair for g in np.unique(groups)
            for pair in itertools.combinations(np.flatnonzero(groups == g), 2)]
    same = np.array(same, np.int64).reshape(-1, 2)
    if len(same) > pair_cap:
        same = same[np.sort(rng.choice(len(same), pair_cap, replace=False))]

    different = np.empty((0, 2), np.int64)
    if np.unique(groups).size > 1:
        # rejection sampling: most random pairs straddle combinations when there are many
        for _ in range(50):
            draw = rng.integers(0, n, size=(2 * pair_cap, 2))
            draw = draw[groups[draw[:, 0]] != groups[draw[:, 1]]]
            different = np.concatenate([different, draw])[:pair_cap]
            if len(different) >= pair_cap:
                break

    nearest = _nearest_z_other_combination(ds.context, groups)
    has_nearest = nearest >= 0
    nearest_pairs = np.column_stack([np.flatnonzero(has_nearest), nearest[has_nearest]])

    all_pairs = np.concatenate([same, different, nearest_pairs])
    values = dtw_pairs(ds.theta_list(), all_pairs) if len(all_pairs) else np.empty(0)
    d_same, d_diff, d_near = np.split(values, [len(same), len(same) + len(different)])

    # each trial's median DTW to its (sampled) same-combination partners
    partner_median = np.full(n, np.nan)
    if len(same):
        both_ways = pd.DataFrame({"trial": np.concatenate([same[:, 0], same[:, 1]]),
                                  "dtw": np.concatenate([d_same, d_same])})
        med = both_ways.groupby("trial")["dtw"].median()
        partner_median[med.index.to_numpy()] = med.to_numpy()
    near_by_trial = np.full(n, np.nan)
    near_by_trial[nearest_pairs[:, 0]] = d_near
    comparable = np.isfinite(partner_median) & np.isfinite(near_by_trial)

    summary = {
        "same_median": _median_or_none(d_same), "n_same_pairs": int(len(same)),
        "different_median": _median_or_none(d_diff), "n_different_pairs": int(len(different)),
        "nearest_z_median": _median_or_none(d_near), "n_nearest_z": int(len(nearest_pairs)),
        "nearest_z_closer_fraction": (float(np.mean(near_by_trial[comparable] < partner_median[comparable]))
                                      if comparable.any() else None),
        "n_compared": int(comparable.sum()),
    }
    return summary, {"dtw_same": d_same, "dtw_different": d_diff, "dtw_nearest_z": d_near}


def _nearest_z_other_combination(context, groups) -> np.ndarray:
    """Index of each trial's nearest trial in standardised z among other combinations
    (-1 when there is none)."""
    from scipy.spatial.distance import cdist

    z = np.asarray(context, float)
    scale = z.std(axis=0)
    # a constant feature (one material's density, say) carries no distance
    z = (z - z.mean(axis=0)) / np.where(scale > 0, scale, 1.0)
    dist = cdist(z, z)
    dist[groups[:, None] == groups[None, :]] = np.inf
    nearest = np.argmin(dist, axis=1)
    return np.where(np.isfinite(dist[np.arange(len(z)), nearest]), nearest, -1)


def _volume_stats(ds: PourDataset) -> tuple[float | None, dict | None, np.ndarray | None]:
    spilled = _meta_column(ds, "v_spilled_ml")
    spill = None
    if spilled is not None and np.isfinite(spilled).any():
        spill = float(np.mean(spilled[np.isfinite(spilled)] > SPILL_THRESHOLD_ML))
    poured, target = _meta_column(ds, "v_poured_ml"), _meta_column(ds, "v_target_ml")
    if poured is None or target is None:
        return spill, None, None
    ok = np.isfinite(poured) & np.isfinite(target) & (target > 0)
    if not ok.any():
        return spill, None, None
    ratio = poured[ok] / target[ok]
    q05, q25, q50, q75, q95 = np.percentile(ratio, [5, 25, 50, 75, 95])
    summary = {"median": float(q50), "q25": float(q25), "q75": float(q75), "q05": float(q05),
               "q95": float(q95), "within_10pct": float(np.mean(np.abs(ratio - 1) <= RATIO_TOLERANCE)),
               "n": int(ratio.size)}
    return spill, summary, ratio


def _meta_column(ds: PourDataset, name: str) -> np.ndarray | None:
    if name not in ds.meta:
        return None
    return pd.to_numeric(ds.meta[name], errors="coerce").to_numpy(float)


def _one_hot(values) -> np.ndarray:
    return pd.get_dummies(pd.Series(values).astype(str)).to_numpy(float)


def _median_or_none(x) -> float | None:
    return float(np.median(x)) if len(x) else None


def _fmt(x, spec: str = ".2f") -> str:
    return "n/a" if x is None else format(x, spec)


def _format_realism(r: dict) -> list[str]:
    """The card's "## Realism" block, one line per number with what it means."""
    r2, dtw, ratio = r["r2"], r["dtw"], r["ratio"]
    lines = ["## Realism", "",
             f"R^2 pooled over out-of-fold predictions, gradient boosting, {r['n_folds']}-fold GroupKFold "
             f"over {r['n_groups']} cup x container x material combinations "
             "(1 = the features fix the target, <= 0 = they say nothing on unseen combinations):"]
    described = {"peak_deg": "peak angle", "duration_s": "duration", "poured_ml": "poured volume"}
    for target, label in described.items():
        s = r2[target]
        lines.append(f"  R^2 of {label} from z: {_fmt(s['z'])} (z + subject: {_fmt(s['z+subject'])}; "
                     f"z + first-half force: {_fmt(s['z+force'])})")
    lines += ["",
              "DTW of theta (deg), medians (same << different = combinations shape the pour):",
              f"  same combination: {_fmt(dtw['same_median'])} ({dtw['n_same_pairs']} pairs)",
              f"  different combinations: {_fmt(dtw['different_median'])} ({dtw['n_different_pairs']} pairs)",
              f"  nearest z in another combination: {_fmt(dtw['nearest_z_median'])} "
              f"({dtw['n_nearest_z']} trials)",
              "  nearest-z other-combination trial closer than the median same-combination partner: "
              + (f"{dtw['nearest_z_closer_fraction']:.2f} of {dtw['n_compared']} trials "
                 "(high = z alone finds a look-alike pour)" if dtw["nearest_z_closer_fraction"] is not None
                 else "n/a (no trial has both a same-combination partner and another combination)"),
              ""]
    spill = r["spill_fraction"]
    lines.append(f"spilling trials (> {SPILL_THRESHOLD_ML} mL): "
                 + ("n/a (no v_spilled_ml)" if spill is None else f"{spill:.1%}"))
    if ratio is None:
        lines.append("poured / target volume: n/a (no v_poured_ml / v_target_ml)")
    else:
        lines += [f"poured / target volume ({ratio['n']} trials): median {ratio['median']:.3f}, "
                  f"IQR {ratio['q25']:.3f}-{ratio['q75']:.3f}, 5-95 % {ratio['q05']:.3f}-{ratio['q95']:.3f}",
                  f"  within +-{RATIO_TOLERANCE:.0%} of target: {ratio['within_10pct']:.1%} "
                  "(how accurately the subjects hit the requested amount)"]
    return lines
