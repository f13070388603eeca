"""The dataset card's outliers: trials far from the others, or at the edge of a limit.

Values outside :class:`~pourbench.data.DataLimits` never get this far (loading refuses
them); this is for values that are possible but suspicious -- one trial ten times longer
than the rest, a cup diameter typed in cm among mm, a tilt pinned at 180 deg.
"""

from __future__ import annotations

import numpy as np

from ...data import CONTEXT_FIELDS, DEFAULT_LIMITS, DataLimits, PourDataset

OUTLIER_Z = 6.0  # robust z beyond which a trial's value is flagged (3.5 is the textbook cut; 6 is "clearly off")
EDGE_FRACTION = 0.01  # within 1 % of a finite limit bound counts as "at the edge"
# robust z of Iglewicz & Hoaglin: 0.6745 * (x - median) / MAD; with MAD = 0 (over half the
# trials share one value, as a material's density does) the mean absolute deviation,
# scaled by 1.2533, stands in
_MAD_SCALE, _MEAN_AD_SCALE = 0.6745, 1.253314


def robust_z(x) -> np.ndarray:
    """Robust z-scores of ``x`` (zeros where all values agree)."""
    x = np.asarray(x, float)
    dev = x - np.median(x)
    mad = np.median(np.abs(dev))
    if mad > 0:
        return _MAD_SCALE * dev / mad
    mean_ad = np.mean(np.abs(dev))
    return dev / (_MEAN_AD_SCALE * mean_ad) if mean_ad > 0 else np.zeros_like(x)


def outlier_stats(ds: PourDataset, limits: DataLimits | None = None, z_threshold: float = OUTLIER_Z) -> dict:
    """Per-trial values far from the other trials' or at the edge of a limit.

    Parameters
    ----------
    ds : PourDataset
    limits : DataLimits, optional
        The limits the data was loaded with (default :data:`~pourbench.data.DEFAULT_LIMITS`).
    z_threshold : float
        Flag ``|robust z| > z_threshold`` (see :func:`robust_z`).

    Returns
    -------
    dict
        ``z_threshold``, ``edge_fraction`` and ``items``: one dict per flag with
        ``trial``, ``field``, ``value``, ``z`` (``None`` for an edge) and ``reason``.
        Robust z is taken over the trials of ``peak_deg`` (max theta), ``duration_s``,
        ``max_force_lbf`` and each static feature; the edges are checked on each
        trial's min and max of theta and force and on its static features, a value
        within 1 % of a finite bound (of the bound's size) counting as at the edge.
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    ids = ds.trial_ids
    thetas, forces = ds.theta_list(), ds.force_list()
    items = []
    per_trial = {"peak_deg": np.array([t.max() for t in thetas]), "duration_s": ds.lengths * ds.dt,
                 "max_force_lbf": np.array([f.max() for f in forces]),
                 **{c: ds.context[:, j] for j, c in enumerate(CONTEXT_FIELDS)}}
    for field, x in per_trial.items():
        z = robust_z(x)
        for i in np.flatnonzero(np.abs(z) > z_threshold):
            items.append({"trial": ids[i], "field": field, "value": float(x[i]), "z": float(z[i]),
                          "reason": f"robust z {z[i]:+.1f}"})
    extremes = {"theta": (np.array([t.min() for t in thetas]), per_trial["peak_deg"]),
                "force": (np.array([f.min() for f in forces]), per_trial["max_force_lbf"]),
                **{c: (ds.context[:, j],) for j, c in enumerate(CONTEXT_FIELDS)}}
    for field, series in extremes.items():
        name = DataLimits.FIELD_LIMITS[field]
        for bound, side in zip(getattr(limits, name), ("lower", "upper")):
            if not np.isfinite(bound):
                continue
            for x in series:
                for i in np.flatnonzero(np.abs(x - bound) <= EDGE_FRACTION * abs(bound)):
                    items.append({"trial": ids[i], "field": field, "value": float(x[i]), "z": None,
                                  "reason": f"at the {side} edge of {name} = {limits.bounds_text(name)}"})
    unique = list({(d["trial"], d["field"], d["reason"]): d for d in items}.values())  # min = max at an edge
    return {"z_threshold": z_threshold, "edge_fraction": EDGE_FRACTION, "items": unique}
