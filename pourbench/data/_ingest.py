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

(a stream file may be gzipped, ``<trial_id>.csv.gz``).

What reading a raw directory checks (each problem is a :class:`PourDataError` naming
the file, the trial, the row as a spreadsheet shows it and the column): every file
parses as CSV with the header's number of fields in every row, has its columns and at
least one data row, and holds finite numbers where numbers belong; trial ids are unique;
each ``ft`` file holds the four segments, once each and in the order ``empty, initial,
pour, final``; timestamps increase strictly through the whole ``ft`` file and through the
tracker file; the ``pour`` segment is on its 1 kHz grid from ``t = 0`` (ingest reads its
k-th sample as ``t = k / 1000`` s); values lie within :class:`DataLimits`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .. import _libm as libm
from ..units import FT_HZ, N_PER_LBF
from .._utils import atomic_dir
from ._csv import CsvTable, read_csv_checked
from ._limits import DEFAULT_LIMITS, DataLimits, check_limits
from ._schema import DT, PourDataError, PourDataset, fill_identities

FT_COLUMNS = ("fx", "fy", "fz", "tx", "ty", "tz")
TRACKER_COLUMNS = ("x", "y", "z", "yaw", "pitch", "roll")
SEGMENTS = ("empty", "initial", "pour", "final")
STATIC_COLUMNS = ("d_cup", "h_cup", "d_ctn", "h_ctn", "rho")
FT_RATE = float(FT_HZ)  # the sensor's rate (units.FT_HZ), as the float the time arithmetic takes
LEVEL_SAMPLES = 500
# the limit (DataLimits) each raw column is checked against
_RAW_LIMITS = {"ft": {**dict.fromkeys(FT_COLUMNS[:3], "ft_force_n"), **dict.fromkeys(FT_COLUMNS[3:], "ft_torque_nm")},
               "tracker": dict.fromkeys(("yaw", "pitch", "roll"), "tracker_angle_deg"),
               "trials": {c: DataLimits.FIELD_LIMITS[c] for c in STATIC_COLUMNS}}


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
    return np.degrees(libm.arctan2(libm.sin(r), libm.cos(p) * libm.cos(r)))


def roll_for_tilt(theta, pitch):
    """Inverse of :func:`tilt_from_orientation` for a given pitch (used by the lab)."""
    t, p = np.radians(theta), np.radians(pitch)
    return np.degrees(libm.arctan2(libm.sin(t) * libm.cos(p), libm.cos(t)))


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
    i = _first_non_increase(raw.tracker_t)
    if i is not None:  # the clock maths below (median period, windows) needs a rising clock
        raise PourDataError("tracker " + _increase_problem(raw.tracker_t, i, "sample", lambda k: k), field="t",
                            **where)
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
    """Ingest raw trials into a :class:`PourDataset`; metadata from each ``raw.info``.

    In-memory trials are checked for structure only (segments present, samples finite,
    the tracker's clock rising); the range checks are the readers' (:func:`ingest_dir`,
    :func:`~pourbench.data.load`), or call :func:`check_limits` on the result.
    """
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


def _first_non_increase(t) -> int | None:
    """The first ``i`` with ``t[i + 1] <= t[i]``, or ``None`` when ``t`` increases strictly."""
    bad = np.flatnonzero(np.diff(np.asarray(t, float)) <= 0)
    return int(bad[0]) if bad.size else None


def _increase_problem(t, i: int, noun: str, number) -> str:
    """The problem at ``t[i], t[i + 1]`` (see :func:`_first_non_increase`); ``number(i)``
    is what ``noun`` (row, sample) ``i`` is called."""
    a, b = number(i), number(i + 1)
    if t[i + 1] == t[i]:
        return f"duplicate timestamp t={t[i]:.6g} at {noun}s {a} and {b}"
    return f"timestamps must increase: t={t[i]:.6g} at {noun} {a} is followed by t={t[i + 1]:.6g} at {noun} {b}"


def _check_increasing(table: CsvTable, column: str = "t") -> np.ndarray:
    t = table.numbers(column)
    i = _first_non_increase(t)
    if i is not None:
        raise table.error(_increase_problem(t, i, "row", table.row), i + 1, column)
    return t


def _check_within(table: CsvTable, checks: dict, limits: DataLimits | None) -> None:
    """Each ``column: limit name`` of ``checks`` within ``limits`` (``None``: no range checks)."""
    if limits is None:
        return
    for col, name in checks.items():
        i = limits.first_outside(name, table.numbers(col))
        if i is not None:
            raise table.error(limits.outside(name, table.numbers(col)[i]), i, col)


def _read_index(path: Path, limits) -> CsvTable:
    table = read_csv_checked(path, ("trial_id",) + STATIC_COLUMNS, numeric=STATIC_COLUMNS, text=("trial_id",),
                             id_column="trial_id", dtype={"trial_id": str})
    ids = table.df["trial_id"]
    dup = np.flatnonzero(ids.duplicated().to_numpy())
    if dup.size:
        j = int(dup[0])
        first = int(np.flatnonzero((ids == ids.iloc[j]).to_numpy())[0])
        raise table.error(f"duplicate trial id {ids.iloc[j]!r} (rows {table.row(first)} and {table.row(j)})", j,
                          "trial_id")
    _check_within(table, _RAW_LIMITS["trials"], limits)
    return table


def _read_ft(path: Path, trial: str, limits) -> dict:
    """The segments of one force/torque file, checked (see the module docstring)."""
    table = read_csv_checked(path, ("t", "segment") + FT_COLUMNS, numeric=("t",) + FT_COLUMNS, text=("segment",),
                             trial=trial)
    seg = table.df["segment"]
    order = pd.Index(SEGMENTS).get_indexer(seg)  # index into SEGMENTS, -1 for an unknown name
    if (order < 0).any():
        i = int(np.argmax(order < 0))
        raise table.error(f"unknown segment {seg.iloc[i]!r} (expected {', '.join(SEGMENTS)})", i, "segment")
    back = np.flatnonzero(np.diff(order) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise table.error(f"segment {seg.iloc[i]!r} after {seg.iloc[i - 1]!r}: each segment comes once, in the "
                          f"order {', '.join(SEGMENTS)}", i, "segment")
    present = [SEGMENTS[k] for k in np.unique(order)]
    for s in SEGMENTS:
        if s not in present:
            raise table.error(f"force/torque segment {s!r} is missing (the file has {', '.join(present)})",
                              field="segment")
    t = _check_increasing(table)
    pour = np.flatnonzero(order == SEGMENTS.index("pour"))
    k = np.arange(pour.size)
    off = np.flatnonzero(np.abs(t[pour] - k / FT_RATE) > 0.5 / FT_RATE)
    if off.size:
        j = int(off[0])
        raise table.error(f"pour sample {j} is at t={t[pour[j]]:.6g} s, off the pour's 1 kHz grid from t = 0 "
                          f"(expected {k[j] / FT_RATE:.6g} s within half a sample): ingest reads the pour's k-th "
                          "sample as t = k/1000 s", int(pour[j]), "t")
    _check_within(table, _RAW_LIMITS["ft"], limits)
    return {s: g[list(FT_COLUMNS)].to_numpy(float) for s, g in table.df.groupby("segment", sort=False)}


def _read_tracker(path: Path, trial: str, limits) -> tuple[np.ndarray, np.ndarray]:
    table = read_csv_checked(path, ("t",) + TRACKER_COLUMNS, numeric=("t",) + TRACKER_COLUMNS, trial=trial)
    if len(table.df) < 2:
        raise table.error("one data row; the tracker stream needs at least two samples")
    t = _check_increasing(table)
    _check_within(table, _RAW_LIMITS["tracker"], limits)
    tracker = table.df[list(TRACKER_COLUMNS)].to_numpy(float)
    if limits is not None:  # theta comes from these rows one to one: name the row, not a step of the dataset
        theta = tilt_from_orientation(*tracker[:, 3:].T)
        i = limits.first_outside("theta_deg", theta)
        if i is not None:
            raise table.error(limits.outside("theta_deg", theta[i], "(the tilt from this row's pitch and roll)"),
                              i, "theta")
    return t, tracker


def _stream_file(folder: Path, trial: str) -> Path:
    """``<trial>.csv``, or ``<trial>.csv.gz`` where only that exists."""
    plain = folder / f"{trial}.csv"
    gz = folder / f"{trial}.csv.gz"
    return gz if gz.exists() and not plain.exists() else plain


def read_raw_dir(raw_dir, limits: DataLimits | None = DEFAULT_LIMITS) -> list[RawTrial]:
    """Read a raw directory in the documented CSV layout, checking it (module docstring).

    Parameters
    ----------
    raw_dir : path-like
    limits : DataLimits or None
        Ranges for the static features, the raw force/torque axes and the tracker's
        angles; ``None`` skips the range checks only.

    Raises
    ------
    PourDataError
        Naming the file, the trial, the row and the column of the first problem.
    """
    raw_dir = Path(raw_dir)
    if not raw_dir.is_dir():
        raise PourDataError("not a raw directory (one holding trials.csv, ft/ and tracker/)", file=raw_dir)
    index = _read_index(raw_dir / "trials.csv", limits)
    raws = []
    for _, row in index.df.iterrows():
        tid = str(row["trial_id"])
        segs = _read_ft(_stream_file(raw_dir / "ft", tid), tid, limits)
        tracker_t, tracker = _read_tracker(_stream_file(raw_dir / "tracker", tid), tid, limits)
        info = {k: row[k] for k in index.df.columns if k != "trial_id"}
        raws.append(RawTrial(tid, segs, tracker_t, tracker, info))
    return raws


def ingest_dir(raw_dir, limits: DataLimits | None = DEFAULT_LIMITS) -> PourDataset:
    """Read, check and ingest a raw CSV directory.

    Parameters
    ----------
    raw_dir : path-like
    limits : DataLimits or None
        Checked on the raw streams (:func:`read_raw_dir`) and on the ingested dataset
        (:func:`check_limits`); ``None`` skips the range checks only.
    """
    raws = read_raw_dir(raw_dir, limits)
    ds = ingest(raws, source=str(raw_dir))
    if limits is not None:
        check_limits(ds, limits, file=raw_dir)
    return ds
