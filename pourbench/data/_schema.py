"""The data model: :class:`PourDataset`, a batch of variable-length pouring trials."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..units import DT
CONTEXT_FIELDS = ("f_init", "f_empty", "f_final", "d_cup", "h_cup", "d_ctn", "h_ctn", "rho")
FEATURES = ("theta", "force") + CONTEXT_FIELDS  # the paper's a_t, in order
IDENTITY_FIELDS = ("subject", "cup", "container", "material")
# what a real lab records about a trial besides its streams and z: methods see only these
RECORDED_META = ("trial_id",) + IDENTITY_FIELDS


class PourDataError(ValueError):
    """Bad input data: the message names the file, the trial, the row and the field.

    Parameters
    ----------
    problem : str
        What is wrong, one line.
    file, trial : optional
        Where: the file (a path) and the trial's id.
    row : int, optional
        The row of a CSV file as a spreadsheet shows it (the header is row 1).
    field : str, optional
        The field: a column, an array or a feature's name.

    The message reads ``file F, trial T, row R, field 'x': problem``, leaving out what
    is not known.
    """

    def __init__(self, problem: str, *, file=None, trial=None, row=None, field=None):
        where = []
        if file is not None:
            where.append(f"file {file}")
        if trial is not None:
            where.append(f"trial {trial}")
        if row is not None:
            where.append(f"row {row}")
        if field is not None:
            where.append(f"field {field!r}")
        self.file, self.trial, self.row, self.field = file, trial, row, field
        super().__init__((", ".join(where) + ": " if where else "") + problem)


@dataclass(eq=False)
class PourDataset:
    """Variable-length pouring trials.

    Attributes
    ----------
    theta : ndarray, shape (n, T_max)
        Cup rotation (deg); entries past ``lengths[i]`` are padding (zero).
    force : ndarray, shape (n, T_max)
        Sensed force magnitude (lbf), padded likewise.
    lengths : ndarray of int, shape (n,)
    context : ndarray, shape (n, 8)
        Static features ``f_init, f_empty, f_final, d_cup, h_cup, d_ctn, h_ctn, rho``.
    meta : pandas.DataFrame, n rows
        ``trial_id, subject, cup, container, material`` and, for synthetic data, the
        ground truth (volumes in mL, the cup's geometry, the container's capacity).
    dt : float
        Sampling interval (s).
    source : str
        Where the data came from (a path, or the synthetic lab's call).
    lab : str or None
        The synthetic lab's version that generated the data (``None`` for recorded data);
        it enters :meth:`content_hash`, so results on different labs never mix.
    """

    theta: np.ndarray
    force: np.ndarray
    lengths: np.ndarray
    context: np.ndarray
    meta: pd.DataFrame
    dt: float = DT
    source: str = "<memory>"
    lab: str | None = None

    def __post_init__(self):
        self.theta = np.asarray(self.theta, dtype=float)
        self.force = np.asarray(self.force, dtype=float)
        self.lengths = np.asarray(self.lengths, dtype=np.int64)
        self.context = np.asarray(self.context, dtype=float)
        self.meta = self.meta.reset_index(drop=True)
        validate(self)

    # -- basic views -------------------------------------------------------------------
    def __len__(self) -> int:
        return self.lengths.size

    @property
    def t_max(self) -> int:
        return self.theta.shape[1]

    @property
    def trial_ids(self) -> list[str]:
        return [str(t) for t in self.meta["trial_id"]]

    def theta_list(self) -> list[np.ndarray]:
        return [self.theta[i, :n].copy() for i, n in enumerate(self.lengths)]

    def force_list(self) -> list[np.ndarray]:
        return [self.force[i, :n].copy() for i, n in enumerate(self.lengths)]

    def subset(self, index) -> PourDataset:
        """Trials selected by a boolean mask or integer index (copies; T_max shrinks)."""
        idx = np.asarray(index)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        lengths = self.lengths[idx]
        t = int(lengths.max()) if lengths.size else 1
        return PourDataset(self.theta[idx, :t].copy(), self.force[idx, :t].copy(), lengths.copy(),
                           self.context[idx].copy(), self.meta.iloc[idx].copy(), self.dt, self.source,
                           self.lab)

    def recorded(self) -> PourDataset:
        """A copy with only what a real lab records: streams, ``z`` and identities.

        The synthetic lab's ground truth (true volumes, hidden conditions, the cup's
        exact shape) is dropped; the harness fits every method on this view.
        """
        return PourDataset(self.theta.copy(), self.force.copy(), self.lengths.copy(), self.context.copy(),
                           self.meta[list(RECORDED_META)].copy(), self.dt, self.source, self.lab)

    def padded(self, which: str = "theta", mode: str = "zero") -> np.ndarray:
        """A copy of ``theta`` or ``force`` padded with zeros or with each trial's last value."""
        arr = getattr(self, which).copy()
        return pad(arr, self.lengths, mode)

    def as_array(self, mode: str = "zero") -> np.ndarray:
        """The paper's layout: shape ``(n, T_max, 10)``, features in :data:`FEATURES` order."""
        n, t = self.theta.shape
        out = np.empty((n, t, 10))
        out[:, :, 0] = self.padded("theta", mode)
        out[:, :, 1] = self.padded("force", mode)
        out[:, :, 2:] = self.context[:, None, :]
        if mode == "zero":
            mask = np.arange(t)[None, :] >= self.lengths[:, None]
            out[mask] = 0.0
        return out

    def content_hash(self) -> str:
        """A short hash of the arrays and metadata (stable across processes).

        It covers every metadata column, ground truth included (the outcome metrics and
        the physics depend on it), and the lab's version; lab v1's hash predates both and
        covers the arrays and identities only, so that it stays what it always was.
        """
        h = hashlib.sha256()
        for a in (self.theta, self.force, self.lengths, self.context):
            h.update(np.ascontiguousarray(a).tobytes())
        for col in ("trial_id",) + IDENTITY_FIELDS:
            h.update("\x1f".join(map(str, self.meta[col])).encode())
        if self.lab != "v1":
            h.update(f"lab={self.lab}".encode())
            for col in self.meta.columns:
                if col not in RECORDED_META:
                    h.update(col.encode() + b"\x1e" + "\x1f".join(map(str, self.meta[col].tolist())).encode())
        return h.hexdigest()[:16]

    def __repr__(self) -> str:
        return (f"PourDataset(n={len(self)}, T_max={self.t_max}, dt={self.dt:.4g}, "
                f"source={self.source!r})")


def fill_identities(meta: pd.DataFrame, context: np.ndarray) -> pd.DataFrame:
    """Add missing ``subject, cup, container, material`` columns derived from ``context``."""
    meta = meta.copy()
    n = context.shape[0]
    if "trial_id" not in meta.columns:
        meta["trial_id"] = [f"trial_{i:04d}" for i in range(n)]

    def ids(cols, prefix):
        keys = [tuple(np.round(row, 6)) for row in context[:, cols]]
        order = {k: i for i, k in enumerate(sorted(set(keys)))}
        return [f"{prefix}{order[k] + 1}" for k in keys]

    derived = {"cup": ids([3, 4], "cup"), "container": ids([5, 6], "ctn"),
               "material": ids([7], "mat"), "subject": ["unknown"] * n}
    for col, values in derived.items():
        if col not in meta.columns:
            meta[col] = values
    return meta


def pad(arr: np.ndarray, lengths: np.ndarray, mode: str) -> np.ndarray:
    """A copy of ``arr`` with each row past ``lengths[i]`` set to zero or to its last value."""
    arr = np.array(arr, dtype=float, copy=True)
    t = arr.shape[1]
    mask = np.arange(t)[None, :] >= lengths[:, None]
    if mode == "zero":
        arr[mask] = 0.0
    elif mode == "last":
        last = arr[np.arange(arr.shape[0]), np.maximum(lengths - 1, 0)]
        arr = np.where(mask, last[:, None], arr)
    else:
        raise ValueError(f"padding mode must be 'zero' or 'last', not {mode!r}")
    return arr


def validate(ds: PourDataset, file=None) -> None:
    """Raise :class:`PourDataError` for the first inconsistency found."""
    file = file if file is not None else ds.source
    n = ds.lengths.size
    if ds.theta.ndim != 2 or ds.force.shape != ds.theta.shape or ds.theta.shape[0] != n:
        raise PourDataError(f"theta {ds.theta.shape} and force {ds.force.shape} must both be "
                            f"(n, T_max) with n = {n} lengths", file=file, field="theta")
    if ds.context.shape != (n, len(CONTEXT_FIELDS)):
        raise PourDataError(f"context must have shape ({n}, 8), got {ds.context.shape}",
                            file=file, field="context")
    if len(ds.meta) != n:
        raise PourDataError(f"meta has {len(ds.meta)} rows for {n} trials", file=file, field="meta")
    for col in ("trial_id",) + IDENTITY_FIELDS:
        if col not in ds.meta.columns:
            raise PourDataError("missing metadata column", file=file, field=col)
    ids = ds.meta["trial_id"].astype(str)
    if ids.duplicated().any():
        raise PourDataError("duplicate trial id", file=file, trial=ids[ids.duplicated()].iloc[0],
                            field="trial_id")
    for i in range(n):
        L = int(ds.lengths[i])
        if L <= 0:
            raise PourDataError(f"length must be positive, got {L}", file=file, trial=ids[i], field="length")
        if L > ds.theta.shape[1]:
            raise PourDataError(f"length {L} exceeds the array's {ds.theta.shape[1]} steps",
                                file=file, trial=ids[i], field="length")
    for name, arr in (("theta", ds.theta), ("force", ds.force)):
        valid = np.arange(arr.shape[1])[None, :] < ds.lengths[:, None]
        bad = valid & ~np.isfinite(arr)
        if bad.any():
            i, t = np.argwhere(bad)[0]
            raise PourDataError(f"non-finite value {arr[i, t]} at step {t}", file=file,
                                trial=ids[i], field=name)
    bad = ~np.isfinite(ds.context)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise PourDataError(f"non-finite value {ds.context[i, j]}", file=file, trial=ids[i],
                            field=CONTEXT_FIELDS[j])
    if not (np.isfinite(ds.dt) and ds.dt > 0):
        raise PourDataError(f"dt must be positive, got {ds.dt}", file=file, field="dt")


# a trial's last samples repeating one sample exactly, in both streams, this many times
# over: a sensor's noise changes a float's last digits from one sample to the next (the
# synthetic lab's streams never repeat a sample at all), while padding with the last
# value repeats it to T_max; 10 steps is 1/6 s at 60 Hz
HELD_TAIL_STEPS = 10
# equal lengths over fewer trials can be chance; over 3, the lab's (186 to 719 steps) never are
_EQUAL_LENGTHS_MIN_TRIALS = 3


def data_notes(ds: PourDataset) -> list[str]:
    """Facts about ``ds`` that are no error but limit what a benchmark on it can say.

    For a run's report, one line each, empty for data like the synthetic lab's:

    * a context column with the same value in every trial (``rho`` of a one-material
      lab): no method can learn its effect;
    * every trial of one length (``T_max``): a lab's pours differ in duration, so either
      the trials were resampled to one length or ``lengths`` counts the padding;
    * trials whose last :data:`HELD_TAIL_STEPS` or more samples repeat one sample exactly
      in both ``theta`` and ``force``, as padding with the last value does (zero padding
      counted as data is an error of :func:`~pourbench.data.load`);
    * trials with varying values past their length, which padding never has: if they are
      recorded samples, ``lengths`` cuts the trial short.

    Parameters
    ----------
    ds : PourDataset

    Returns
    -------
    list of str
        The notes, dataset-wide facts first; one note covers every trial of its kind.
    """
    notes = []
    n = len(ds)
    if n >= 2:
        for j, name in enumerate(CONTEXT_FIELDS):
            col = ds.context[:, j]
            # within rounding of its value (a CSV's digits), as a trial's static features
            if np.ptp(col) <= 1e-9 * max(1.0, abs(col[0])):
                notes.append(f"context column {name!r} is constant ({col[0]:g}) over all {n} trials: methods "
                             "cannot learn its effect")
    if n >= _EQUAL_LENGTHS_MIN_TRIALS and np.all(ds.lengths == ds.lengths[0]):
        notes.append(f"all {n} trials are {int(ds.lengths[0])} steps long: a lab's pours differ in duration; if the "
                     "trials are padded to one length, lengths counts the padding")
    steps = np.arange(1, ds.t_max)[None, :]
    changes = (ds.theta[:, 1:] != ds.theta[:, :-1]) | (ds.force[:, 1:] != ds.force[:, :-1])
    # each trial's last sample that differs from the one before it (0: none does)
    last = np.where(changes & (steps < ds.lengths[:, None]), steps, 0).max(axis=1, initial=0)
    held = ds.lengths - 1 - last
    bad = np.flatnonzero(held >= HELD_TAIL_STEPS)
    if bad.size:
        i = int(bad[0])
        notes.append(f"trial {ds.trial_ids[i]}: its last {int(held[i])} of {int(ds.lengths[i])} samples repeat its "
                     f"sample at step {int(last[i])} exactly in both theta and force, as padding with the last value "
                     f"does; if they are padding, its length is {int(last[i]) + 1}" + _likewise(ds, bad[1:]))
    beyond = []
    for i, length in enumerate(ds.lengths):
        for name, arr in (("theta", ds.theta), ("force", ds.force)):
            tail = arr[i, length:]
            tail = tail[np.isfinite(tail)]  # NaN is a padding too
            if tail.size and np.ptp(tail) > 0:
                beyond.append((i, name))
                break
    if beyond:
        i, name = beyond[0]
        notes.append(f"trial {ds.trial_ids[i]}: {name} varies past its length {int(ds.lengths[i])}, which padding "
                     "never does; if those are recorded samples, lengths cuts the trial short"
                     + _likewise(ds, [b[0] for b in beyond[1:]]))
    return notes


def _likewise(ds: PourDataset, index, shown: int = 3) -> str:
    """``"; likewise 2 more trials (T0001, T0003)"`` for the trials ``index``, the first few by id."""
    if not len(index):
        return ""
    every = ds.trial_ids
    ids = [every[i] for i in index]
    more = ", ..." if len(ids) > shown else ""
    return f"; likewise {len(ids)} more trial{'s' if len(ids) != 1 else ''} ({', '.join(ids[:shown])}{more})"
