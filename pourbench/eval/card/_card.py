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

import numpy as np
import pandas as pd

from ...data import SPLITS, DataLimits, PourDataset, default_fold, split
from ..metrics._outcome import SPILL_TOLERANCE_ML, SUCCESS_TOLERANCE
from ..metrics._dtw import dtw_pairs
from ._outliers import outlier_stats

FORCE_POINTS = 10  # samples of the first-half force used as features
N_FOLDS = 5
PAIR_CAP = 3000  # DTW pairs per family: enough for a stable median, a second or so of DTW
# the force drop a container must show before (f - f_empty) / (f_init - f_empty) means
# anything: ~0.5 g, far below any real pour's content
_WEIGHT_GUARD_LBF = 1e-3
_FEATURE_SETS = ("z", "z+subject", "z+force")
_TARGETS = ("peak_deg", "duration_s", "poured_ml")


def _describe(x):
    q = np.percentile(x, [0, 25, 50, 75, 100])
    return {"min": q[0], "q25": q[1], "median": q[2], "q75": q[3], "max": q[4], "mean": float(np.mean(x))}


def flow_onsets(ds: PourDataset) -> np.ndarray:
    """Per trial, the angle (deg) where the force has stayed down by 30 % of the poured
    weight for 10 steps (the inertial dip of the first swing is shorter than that); NaN
    where it never does.  Shape (n,)."""
    onset = []
    for th, f, ctx in zip(ds.theta_list(), ds.force_list(), ds.context):
        down = (ctx[0] - f) > 0.3 * max(ctx[0] - ctx[2], 1e-6)
        run = np.convolve(down, np.ones(10), "valid") == 10
        k = np.flatnonzero(run)
        onset.append(th[k[0]] if k.size else np.nan)
    return np.array(onset, float)


def card_stats(ds: PourDataset, limits: DataLimits | None = None) -> tuple[dict, np.ndarray, np.ndarray]:
    """Everything the card prints.

    Parameters
    ----------
    ds : PourDataset
    limits : DataLimits, optional
        The limits the data was loaded with, for the outliers' "at the edge" (default:
        the defaults).

    Returns
    -------
    stats : dict
        Counts, distributions, under ``"outliers"`` the output of
        :func:`outlier_stats`, per-material medians, default split sizes and, under
        ``"realism"``, the output of :func:`realism_stats`.
    seconds : ndarray, shape (n,)
        Trial durations (s).
    peak : ndarray, shape (n,)
        Peak rotation angle of each trial (deg).
    """
    seconds = ds.lengths * ds.dt
    peak = np.array([t.max() for t in ds.theta_list()])
    onset = flow_onsets(ds)
    stats = {
        "n_trials": len(ds),
        "counts": {c: ds.meta[c].value_counts().sort_index().to_dict()
                   for c in ("subject", "cup", "container", "material")},
        "length_s": _describe(seconds),
        "peak_deg": _describe(peak),
        "outliers": outlier_stats(ds, limits),
        "by_material": {},
        "splits": {},
    }
    for m in sorted(ds.meta["material"].unique()):
        k = (ds.meta["material"] == m).to_numpy()
        stats["by_material"][m] = {"n": int(k.sum()), "length_s": float(np.median(seconds[k])),
                                   "peak_deg": float(np.median(peak[k])),
                                   "onset_deg": float(np.nanmedian(onset[k]))}
    for name in SPLITS:
        try:
            tr, te = split(ds, name)
            stats["splits"][name] = {"fold": default_fold(name, ds), "train": len(tr), "test": len(te)}
        except ValueError as exc:
            stats["splits"][name] = {"error": str(exc)}
    stats["realism"] = realism_stats(ds)
    return stats, seconds, peak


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
        ``spill_fraction``: fraction of trials that spill (over ``SPILL_TOLERANCE_ML``, the success metric's).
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
    spill, ratio_summary, ratio = volume_stats(ds)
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


def volume_stats(ds: PourDataset) -> tuple[float | None, dict | None, np.ndarray | None]:
    """The volume items of :func:`realism_stats`: ``spill_fraction`` (over
    ``SPILL_TOLERANCE_ML``), the ``ratio`` summary of ``v_poured_ml / v_target_ml`` (trials
    with a positive target), and the ratios themselves; ``None`` where a column is missing."""
    spilled = _meta_column(ds, "v_spilled_ml")
    spill = None
    if spilled is not None and np.isfinite(spilled).any():
        spill = float(np.mean(spilled[np.isfinite(spilled)] > SPILL_TOLERANCE_ML))
    poured, target = _meta_column(ds, "v_poured_ml"), _meta_column(ds, "v_target_ml")
    if poured is None or target is None:
        return spill, None, None
    ok = np.isfinite(poured) & np.isfinite(target) & (target > 0)
    if not ok.any():
        return spill, None, None
    ratio = poured[ok] / target[ok]
    q05, q25, q50, q75, q95 = np.percentile(ratio, [5, 25, 50, 75, 95])
    summary = {"median": float(q50), "q25": float(q25), "q75": float(q75), "q05": float(q05),
               "q95": float(q95), "within_10pct": float(np.mean(np.abs(ratio - 1) <= SUCCESS_TOLERANCE)),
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


