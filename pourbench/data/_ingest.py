"""Raw lab streams and their ingest into trials, exactly as the paper prepares its data.

A raw trial is what the lab records:

* a 6-axis force/torque sensor at 1 kHz (``fx, fy, fz`` in N, ``tx, ty, tz`` in N m, in
  the sensor frame), in four segments: ``empty`` (0.5 s, empty cup held level),
  ``initial`` (0.5 s, filled cup level, right before the trial), ``pour`` (the motion)
  and ``final`` (0.5 s, level, right after);
* a 6-DoF motion tracker at 60 Hz during the pour (``x, y, z`` in mm, ``yaw, pitch,
  roll`` in degrees, intrinsic Z-Y-X), on the same clock as the ``pour`` segment.

Ingest: ``f = sqrt(fx^2 + fy^2 + fz^2)``; ``f_empty``, ``f_init``, ``f_final`` are the
force of the mean of the 500 samples of their segment; the 1 kHz force is brought to the
tracker's clock by averaging the samples within half a tracker period either side of each
tracker time; ``theta`` is the tilt of the cup axis about the pouring axis, computed from
the tracker's full orientation (yaw removed).  Forces are reported in lbf.

CSV export layout of a raw directory (also what a real lab provides)::

    RAW_DIR/trials.csv          one row per trial: trial_id, subject, cup, container,
                                material, d_cup, h_cup, d_ctn, h_ctn, rho
                                (mm, mm, mm, mm, relative density) [+ any other columns,
                                kept as metadata]
    RAW_DIR/ft/<trial_id>.csv   t, segment, fx, fy, fz, tx, ty, tz
    RAW_DIR/tracker/<trial_id>.csv   t, x, y, z, yaw, pitch, roll
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..units import N_PER_LBF
from .._utils import atomic_dir
from ._schema import DT, PourDataError, PourDataset, fill_identities

FT_COLUMNS = ("fx", "fy", "fz", "tx", "ty", "tz")
TRACKER_COLUMNS = ("x", "y", "z", "yaw", "pitch", "roll")
SEGMENTS = ("empty", "initial", "pour", "final")
STATIC_COLUMNS = ("d_cup", "h_cup", "d_ctn", "h_ctn", "rho")
FT_RATE = 1000.0
LEVEL_SAMPLES = 500


@dataclass
class RawTrial:
    """One trial's raw streams (see the module docstring for units and frames)."""

    trial_id: str
    ft: dict  # segment -> (k, 6) array; 'pour' sampled at 1 kHz from t = 0
    tracker_t: np.ndarray  # (m,) s
    tracker: np.ndarray  # (m, 6)
    info: dict = field(default_factory=dict)  # static features, identities, ground truth


def tilt_from_orientation(yaw, pitch, roll):
    """Tilt (deg) of the cup axis about the pouring axis, from Z-Y-X Euler angles.

    The cup axis is ``R e_z`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)``; removing yaw leaves
    ``(sin p cos r, -sin r, cos p cos r)``, whose angle in the pouring plane is the tilt.
    """
    p, r = np.radians(pitch), np.radians(roll)
    return np.degrees(np.arctan2(np.sin(r), np.cos(p) * np.cos(r)))


def roll_for_tilt(theta, pitch):
    """Inverse of :func:`tilt_from_orientation` for a given pitch (used by the lab)."""
    t, p = np.radians(theta), np.radians(pitch)
    return np.degrees(np.arctan2(np.sin(t) * np.cos(p), np.cos(t)))


def _magnitude_lbf(ft):
    return np.sqrt((np.asarray(ft)[:, :3] ** 2).sum(axis=1)) / N_PER_LBF


def ingest_trial(raw: RawTrial, file=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Turn one raw trial into ``(theta (T,), force (T,), statics (3,) f_init, f_empty, f_final)``."""
    where = dict(file=file, trial=raw.trial_id)
    for seg in SEGMENTS:
        arr = raw.ft.get(seg)
        if arr is None or len(arr) == 0:
            raise PourDataError(f"force/torque segment {seg!r} is missing", field="segment", **where)
        if not np.isfinite(arr).all():
            raise PourDataError(f"non-finite force/torque sample in segment {seg!r}", field="fx..tz", **where)
    if raw.tracker.shape[0] < 2 or not np.isfinite(raw.tracker).all() or not np.isfinite(raw.tracker_t).all():
        raise PourDataError("tracker stream is empty or has non-finite samples", field="tracker", **where)
    levels = {}
    for seg in ("empty", "initial", "final"):
        block = raw.ft[seg][-LEVEL_SAMPLES:] if seg == "initial" else raw.ft[seg][:LEVEL_SAMPLES]
        levels[seg] = float(np.linalg.norm(block[:, :3].mean(axis=0))) / N_PER_LBF
    f_pour = _magnitude_lbf(raw.ft["pour"])
    # bring 1 kHz to the tracker's clock: mean over +-half a tracker period
    t = raw.tracker_t
    period = np.median(np.diff(t))
    lo = np.clip(np.ceil((t - period / 2) * FT_RATE).astype(np.int64), 0, f_pour.size)
    hi = np.clip(np.ceil((t + period / 2) * FT_RATE).astype(np.int64), 0, f_pour.size)
    if np.any(hi <= lo):
        raise PourDataError("tracker samples fall outside the force/torque recording",
                            field="t", **where)
    csum = np.concatenate([[0.0], np.cumsum(f_pour)])
    force = (csum[hi] - csum[lo]) / (hi - lo)
    theta = tilt_from_orientation(raw.tracker[:, 3], raw.tracker[:, 4], raw.tracker[:, 5])
    return theta, force, np.array([levels["initial"], levels["empty"], levels["final"]])


def ingest(raws: list[RawTrial], meta: pd.DataFrame | None = None, source="<memory>") -> PourDataset:
    """Ingest raw trials into a :class:`PourDataset`; metadata from each ``raw.info``."""
    thetas, forces, ctx, rows = [], [], [], []
    for raw in raws:
        th, f, lev = ingest_trial(raw, file=source)
        thetas.append(th)
        forces.append(f)
        statics = []
        for col in STATIC_COLUMNS:
            if col not in raw.info:
                raise PourDataError("missing static feature", file=source, trial=raw.trial_id, field=col)
            statics.append(float(raw.info[col]))
        ctx.append(np.concatenate([lev, statics]))
        rows.append({"trial_id": raw.trial_id, **{k: v for k, v in raw.info.items() if k not in STATIC_COLUMNS}})
    lengths = np.array([len(t) for t in thetas])
    T = int(lengths.max())
    theta = np.zeros((len(raws), T))
    force = np.zeros((len(raws), T))
    for i, (a, b) in enumerate(zip(thetas, forces)):
        theta[i, : a.size] = a
        force[i, : b.size] = b
    meta = pd.DataFrame(rows) if meta is None else meta
    meta = fill_identities(meta, np.array(ctx))
    return PourDataset(theta, force, lengths, np.array(ctx), meta, DT, source)


# -- CSV export and import ---------------------------------------------------------------

def write_raw_dir(raws: list[RawTrial], out_dir) -> Path:
    """Write raw trials in the documented CSV layout (atomically: a temp dir, then rename)."""
    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        (tmp / "ft").mkdir()
        (tmp / "tracker").mkdir()
        for raw in raws:
            parts = []
            for seg in SEGMENTS:
                a = raw.ft[seg]
                if seg == "pour":
                    t = np.arange(len(a)) / FT_RATE
                elif seg == "initial":
                    t = (np.arange(len(a)) - len(a)) / FT_RATE - 1.0
                elif seg == "final":
                    t = raw.tracker_t[-1] + 1.0 + np.arange(len(a)) / FT_RATE
                else:
                    t = (np.arange(len(a)) - len(a)) / FT_RATE - 10.0
                df = pd.DataFrame(a, columns=FT_COLUMNS)
                df.insert(0, "segment", seg)
                df.insert(0, "t", t)
                parts.append(df)
            pd.concat(parts).to_csv(tmp / "ft" / f"{raw.trial_id}.csv", index=False, float_format="%.6g")
            tr = pd.DataFrame(raw.tracker, columns=TRACKER_COLUMNS)
            tr.insert(0, "t", raw.tracker_t)
            tr.to_csv(tmp / "tracker" / f"{raw.trial_id}.csv", index=False, float_format="%.6g")
        pd.DataFrame([{"trial_id": r.trial_id, **r.info} for r in raws]).to_csv(tmp / "trials.csv", index=False)
    return out_dir


def _read_csv(path: Path, columns, trial):
    if not path.exists():
        raise PourDataError("file not found", file=path, trial=trial)
    df = pd.read_csv(path)
    for c in columns:
        if c not in df.columns:
            raise PourDataError("missing column", file=path, trial=trial, field=c)
    return df


def read_raw_dir(raw_dir) -> list[RawTrial]:
    """Read a raw directory in the documented CSV layout."""
    raw_dir = Path(raw_dir)
    index = _read_csv(raw_dir / "trials.csv", ("trial_id",) + STATIC_COLUMNS, None)
    raws = []
    for _, row in index.iterrows():
        tid = str(row["trial_id"])
        ft_path = raw_dir / "ft" / f"{tid}.csv"
        ft = _read_csv(ft_path, ("t", "segment") + FT_COLUMNS, tid)
        bad = ~np.isfinite(ft[list(FT_COLUMNS)].to_numpy(float))
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise PourDataError(f"non-finite value at row {r + 2}", file=ft_path, trial=tid, field=FT_COLUMNS[c])
        segs = {s: g[list(FT_COLUMNS)].to_numpy(float) for s, g in ft.groupby("segment", sort=False)}
        tr_path = raw_dir / "tracker" / f"{tid}.csv"
        tr = _read_csv(tr_path, ("t",) + TRACKER_COLUMNS, tid)
        arr = tr[list(TRACKER_COLUMNS)].to_numpy(float)
        bad = ~np.isfinite(arr)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise PourDataError(f"non-finite value at row {r + 2}", file=tr_path, trial=tid, field=TRACKER_COLUMNS[c])
        info = {k: row[k] for k in index.columns if k != "trial_id"}
        raws.append(RawTrial(tid, segs, tr["t"].to_numpy(float), arr, info))
    return raws


def ingest_dir(raw_dir) -> PourDataset:
    """Read and ingest a raw CSV directory."""
    raws = read_raw_dir(raw_dir)
    return ingest(raws, source=str(raw_dir))
