"""What a measured value must lie within to be a measurement at all: :class:`DataLimits`.

The limits are physical, not statistical: a value outside them cannot come from a cup
being poured (a tilt of 1e6 deg, a negative cup diameter), or can only come from a rig
unlike the documented one.  They are checked where data enters pourbench --
:func:`~pourbench.data.load`, :func:`~pourbench.data.ingest_dir`,
:func:`~pourbench.data.read_raw_dir` -- and never by :class:`~pourbench.data.PourDataset`
itself, so that a dataset loaded with widened limits stays usable (``subset`` and
``recorded`` rebuild it).  Values within the limits but far from the other trials are
for the dataset card to point out (``pourbench data describe``), not errors.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import ClassVar

import numpy as np

from ._schema import CONTEXT_FIELDS, PourDataError, PourDataset


def _limit(lo: float, hi: float, unit: str, what: str):
    return field(default=(lo, hi), metadata={"unit": unit, "what": what})


@dataclass(frozen=True)
class DataLimits:
    """Closed ranges ``(lo, hi)`` that input values must lie within.

    The defaults hold the documented rig (a 6-axis force/torque sensor under the cup,
    a 6-DoF tracker, tabletop cups and containers) with a wide margin: the synthetic
    lab's most extreme values (labs v1 and v2, seed 0, 1,138 trials each) are given in
    brackets.  For an unusual rig, widen a range: ``DataLimits(theta_deg=(-90, 270))``,
    :meth:`from_mapping`, or on the command line ``--limit theta_deg=-90,270``
    (:func:`parse_limit_items`).  A bound may be infinite (no limit on that side).

    Attributes
    ----------
    theta_deg : (-30, 180)
        Cup rotation (deg) [-4.3 .. 155.8].  Pouring tilts between upright and upside
        down; a little back-tilt while the cup is carried is allowed.
    force_lbf : (-1, 50)
        The force stream (lbf) [0.15 .. 1.77].  A magnitude is never negative; -1 leaves
        room for a tared sensor's noise.  50 lbf is 22.7 kg on the cup.
    f_init_lbf, f_empty_lbf, f_final_lbf : (0.001, 50)
        The level readings (lbf) [0.19 .. 1.48]: strictly positive, a cup weighs
        something (0.001 lbf is half a gram).
    d_cup_mm, h_cup_mm, d_ctn_mm, h_ctn_mm : (1, 1000)
        Cup and container diameter and height (mm) [60 .. 150]: strictly positive.
    rho : (0.01, 25)
        Relative density of the material [0.54 .. 1.0]: strictly positive, from
        foam beads to beyond mercury.
    ft_force_n : (-200, 200)
        Each raw force axis ``fx, fy, fz`` of the force/torque sensor (N)
        [-4.5 .. 10.7]: the order of the rated range of a small 6-axis sensor; a reading
        beyond it is saturated or mis-scaled (mV or counts not converted).
    ft_torque_nm : (-20, 20)
        Each raw torque axis ``tx, ty, tz`` (N m) [-0.50 .. 0.22].
    tracker_angle_deg : (-360, 360)
        The tracker's ``yaw, pitch, roll`` (deg) [-27.0 .. 155.8]: beyond a full turn a
        value is not an angle (radians mislabelled would pass; 1e6 would not).
    length_steps : (10, inf)
        A trial's length in samples (``lengths``; steps of the dataset's ``dt``, 1/60 s)
        [186 .. 719; 3.1 s .. 12.0 s].  Tilting a cup to pour and back takes seconds: the
        lab's shortest trial is over 18 times the bound, and 10 steps is 1/6 s, no pour at all.
        A trial of 1 or 2 samples is a recording cut off, or a row of something else read
        as a trial.  No upper bound: a slow pour is still a pour.
    """

    theta_deg: tuple[float, float] = _limit(-30.0, 180.0, "deg", "cup rotation theta")
    force_lbf: tuple[float, float] = _limit(-1.0, 50.0, "lbf", "force stream")
    f_init_lbf: tuple[float, float] = _limit(0.001, 50.0, "lbf", "level reading before the pour")
    f_empty_lbf: tuple[float, float] = _limit(0.001, 50.0, "lbf", "level reading of the empty cup")
    f_final_lbf: tuple[float, float] = _limit(0.001, 50.0, "lbf", "level reading after the pour")
    d_cup_mm: tuple[float, float] = _limit(1.0, 1000.0, "mm", "cup diameter")
    h_cup_mm: tuple[float, float] = _limit(1.0, 1000.0, "mm", "cup height")
    d_ctn_mm: tuple[float, float] = _limit(1.0, 1000.0, "mm", "container diameter")
    h_ctn_mm: tuple[float, float] = _limit(1.0, 1000.0, "mm", "container height")
    rho: tuple[float, float] = _limit(0.01, 25.0, "", "relative density")
    ft_force_n: tuple[float, float] = _limit(-200.0, 200.0, "N", "raw force axis fx, fy, fz")
    ft_torque_nm: tuple[float, float] = _limit(-20.0, 20.0, "N m", "raw torque axis tx, ty, tz")
    tracker_angle_deg: tuple[float, float] = _limit(-360.0, 360.0, "deg", "tracker yaw, pitch, roll")
    length_steps: tuple[float, float] = _limit(10.0, math.inf, "steps", "trial length")

    #: the limit each field of a dataset (:data:`~pourbench.data.FEATURES`) is checked against
    FIELD_LIMITS: ClassVar[dict[str, str]] = {
        "theta": "theta_deg", "force": "force_lbf",
        **dict(zip(CONTEXT_FIELDS, ("f_init_lbf", "f_empty_lbf", "f_final_lbf", "d_cup_mm", "h_cup_mm", "d_ctn_mm",
                                    "h_ctn_mm", "rho")))}

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                lo, hi = (float(v) for v in value)
            except (TypeError, ValueError):
                raise PourDataError(f"a limit is two numbers (lo, hi), got {value!r}", field=f.name) from None
            if math.isnan(lo) or math.isnan(hi) or not lo < hi:
                raise PourDataError(f"a limit needs lo < hi, got ({lo:g}, {hi:g})", field=f.name)
            # frozen: the normalised pair (floats, a tuple) replaces what was passed
            object.__setattr__(self, f.name, (lo, hi))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The limits' names, in declaration order."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, mapping: Mapping, base: DataLimits | None = None) -> DataLimits:
        """``base`` (default: the defaults) with the ranges in ``mapping`` replaced.

        Parameters
        ----------
        mapping : mapping of str to (lo, hi)
            E.g. ``{"theta_deg": [-90, 270]}`` (a run file's ``[limits]`` table).
        base : DataLimits, optional

        Raises
        ------
        PourDataError
            For an unknown name (the message lists the known ones) or a bad range.
        """
        unknown = [k for k in mapping if k not in cls.names()]
        if unknown:
            raise PourDataError(f"unknown data limit {unknown[0]!r}; known: {', '.join(cls.names())}",
                                field=unknown[0])
        return replace(base if base is not None else cls(), **dict(mapping))

    def bounds_text(self, name: str) -> str:
        """``"[lo, hi] unit"`` of limit ``name``."""
        lo, hi = getattr(self, name)
        return f"[{lo:g}, {hi:g}]" + (f" {self.unit(name)}" if self.unit(name) else "")

    def unit(self, name: str) -> str:
        """The unit of limit ``name`` (``""`` for a ratio)."""
        return next(f.metadata["unit"] for f in fields(self) if f.name == name)

    def outside(self, name: str, value: float, where: str = "") -> str:
        """The one-line problem for ``value`` outside limit ``name`` (``where``: e.g. ``"at step 17"``)."""
        unit = f" {self.unit(name)}" if self.unit(name) else ""
        at = f" {where}" if where else ""
        return (f"{value:g}{unit}{at} is outside the limit {name} = {self.bounds_text(name)}; "
                f"if your rig really records such values, widen it (--limit {name}=LO,HI)")

    def first_outside(self, name: str, values) -> int | None:
        """Flat index of the first of ``values`` outside limit ``name``, or ``None``."""
        lo, hi = getattr(self, name)
        values = np.asarray(values)
        bad = np.flatnonzero((values < lo) | (values > hi))
        return int(bad[0]) if bad.size else None


DEFAULT_LIMITS = DataLimits()


def parse_limit_items(items: Iterable[str], base: DataLimits | None = None) -> DataLimits:
    """Limits from command-line items ``NAME=LO,HI`` (``--limit theta_deg=-90,270``).

    Parameters
    ----------
    items : iterable of str
        Each ``NAME=LO,HI``; ``LO`` or ``HI`` may be ``inf`` / ``-inf``.  A later item
        for the same name wins.
    base : DataLimits, optional
        What the items change (default: the defaults).

    Raises
    ------
    PourDataError
        On bad syntax, an unknown name or a range with ``lo >= hi``.
    """
    ranges = {}
    for item in items:
        name, eq, rest = str(item).partition("=")
        parts = rest.split(",")
        try:
            if not eq or len(parts) != 2:
                raise ValueError
            ranges[name.strip()] = (float(parts[0]), float(parts[1]))
        except ValueError:
            raise PourDataError(f"--limit {item!r}: expected NAME=LO,HI with two numbers, e.g. theta_deg=-90,270 "
                                f"(names: {', '.join(DataLimits.names())})") from None
    return DataLimits.from_mapping(ranges, base)


def check_limits(ds: PourDataset, limits: DataLimits | None = None, file=None) -> None:
    """Raise :class:`PourDataError` for the first value of ``ds`` outside ``limits``.

    Checks each trial's length (``lengths``), ``theta`` and ``force`` (every recorded
    step; padding is not data) and the eight static features; the message names the
    trial, the field, the step and the limit.

    Parameters
    ----------
    ds : PourDataset
    limits : DataLimits, optional
        Default: :data:`DEFAULT_LIMITS`.
    file : optional
        The file to name (default ``ds.source``).
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    file = ds.source if file is None else file
    ids = ds.trial_ids
    i = limits.first_outside("length_steps", ds.lengths)
    if i is not None:
        steps = int(ds.lengths[i])
        raise PourDataError(limits.outside("length_steps", steps, f"({steps * ds.dt:.3g} s)"), file=file,
                            trial=ids[i], field="lengths")
    recorded = np.arange(ds.t_max)[None, :] < ds.lengths[:, None]
    for name, arr, limit in (("theta", ds.theta, "theta_deg"), ("force", ds.force, "force_lbf")):
        lo, hi = getattr(limits, limit)
        bad = recorded & ((arr < lo) | (arr > hi))
        if bad.any():
            i, t = np.argwhere(bad)[0]
            raise PourDataError(limits.outside(limit, arr[i, t], f"at step {t}"), file=file, trial=ids[i],
                                field=name)
    for j, name in enumerate(CONTEXT_FIELDS):
        limit = DataLimits.FIELD_LIMITS[name]
        i = limits.first_outside(limit, ds.context[:, j])
        if i is not None:
            raise PourDataError(limits.outside(limit, ds.context[i, j]), file=file, trial=ids[i], field=name)
