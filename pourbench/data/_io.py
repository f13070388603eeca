"""Reading and writing datasets.

Formats that every command taking a dataset PATH accepts:

* ``*.npz`` -- pourbench's own format (:func:`save`): arrays ``theta, force, lengths,
  context, dt`` and every metadata column as its own array (``meta__<name>``), with
  ``meta_columns`` giving their order, and ``format_version`` (1; a file without one
  is read as version 1, as files before the field existed were).  Round-trips exactly.
* ``*.npy`` -- an ``(n, T, 10)`` array in the paper's layout, zero padded; each trial's
  length is where its static features end (they are non-zero in any real trial).
* a directory of ``*.csv`` files, one per trial (the file stem is the trial id), with
  the columns ``theta, force, f_init, f_empty, f_final, d_cup, h_cup, d_ctn, h_ctn, rho``;
  an optional ``trials.csv`` beside them adds metadata by ``trial_id``.
* a raw directory (one with ``trials.csv`` and ``ft/``, see :mod:`pourbench.data._ingest`),
  ingested on the fly.

Data without identities gets them from the static features: each distinct
``(d_cup, h_cup)`` is a cup, each ``(d_ctn, h_ctn)`` a container, each ``rho`` a material.

Every format is checked as it is read (:func:`load`): its structure (shapes, numeric
arrays, finite values, constant static features; for CSV files each bad cell is named by
file, trial, row and column; no trial whose recorded part ends in the padding's value,
0 in both ``theta`` and ``force``) and, unless ``limits=None``, the physical ranges of
:class:`~pourbench.data.DataLimits`.
"""

from __future__ import annotations

import zipfile
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd

from .._utils import atomic_dir, atomic_path
from ._csv import read_csv_checked
from ._ingest import ingest_dir
from ._limits import DEFAULT_LIMITS, DataLimits, check_limits
from ._schema import DT, FEATURES, PourDataError, PourDataset, fill_identities, validate

_FORMAT_VERSION = 1


def save(ds: PourDataset, path: str | PathLike) -> Path:
    """Write ``ds`` as one ``.npz`` file, atomically."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    arrays = dict(theta=ds.theta, force=ds.force, lengths=ds.lengths, context=ds.context,
                  dt=np.array(ds.dt), format_version=np.array(_FORMAT_VERSION),
                  meta_columns=np.array(list(ds.meta.columns), dtype=str))
    if ds.lab is not None:
        arrays["lab"] = np.array(ds.lab)
    for col in ds.meta.columns:
        values = ds.meta[col].to_numpy()
        if values.dtype == object or pd.api.types.is_string_dtype(ds.meta[col]):
            values = ds.meta[col].astype(str).to_numpy().astype(str)
        arrays[f"meta__{col}"] = values
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    return path


def _npz_array(z, key: str, path: Path, kinds: str = "iuf") -> np.ndarray:
    """Array ``key`` of an open archive, refused unless its dtype kind is in ``kinds``."""
    if key not in z.files:
        raise PourDataError("missing array", file=path, field=key)
    try:
        arr = z[key]
    except ValueError:  # object arrays need pickle, which a data file must not
        raise PourDataError("stored as Python objects (object dtype), which pourbench does not unpickle",
                            file=path, field=key) from None
    if arr.dtype.kind not in kinds:
        what = {"iuf": "numbers", "U": "text"}.get(kinds, "text or numbers")
        raise PourDataError(f"stored as {arr.dtype} ({_KIND_NAMES.get(arr.dtype.kind, arr.dtype.kind)}), "
                            f"expected {what}", file=path, field=key)
    return arr


_KIND_NAMES = {"U": "strings", "S": "bytes", "O": "objects", "b": "booleans", "c": "complex numbers",
               "M": "dates", "m": "time spans", "V": "raw records"}


def _load_npz(path: Path) -> PourDataset:
    if not zipfile.is_zipfile(path):
        raise PourDataError("not an .npz archive (not a zip file)", file=path)
    with np.load(path, allow_pickle=False) as z:
        for key in ("theta", "force", "lengths", "context", "meta_columns", "dt"):
            if key not in z.files:
                raise PourDataError("missing array", file=path, field=key)
        if "format_version" in z.files:  # files from before the field are version 1
            version = _npz_array(z, "format_version", path)
            if version.shape != () or version.dtype.kind not in "iu" or int(version) != _FORMAT_VERSION:
                raise PourDataError(f"unknown format_version {version.tolist()!r}: this pourbench reads version "
                                    f"{_FORMAT_VERSION} (a file from a newer pourbench?)", file=path,
                                    field="format_version")
        theta, force = _npz_array(z, "theta", path), _npz_array(z, "force", path)
        lengths, context = _npz_array(z, "lengths", path), _npz_array(z, "context", path)
        dt = _npz_array(z, "dt", path)
        if lengths.dtype.kind == "f" and not np.array_equal(lengths, np.round(lengths)):
            raise PourDataError("lengths must be whole numbers of steps", file=path, field="lengths")
        if dt.size != 1:
            raise PourDataError(f"dt must be one number, got shape {dt.shape}", file=path, field="dt")
        columns = _npz_array(z, "meta_columns", path, kinds="U")
        meta = pd.DataFrame({c: _npz_array(z, f"meta__{c}", path, kinds="iufbU") for c in columns})
        for c in meta.columns:
            if meta[c].dtype.kind == "U":
                meta[c] = meta[c].astype(object)
        ds = PourDataset.__new__(PourDataset)
        ds.theta, ds.force = theta.astype(float), force.astype(float)
        ds.lengths, ds.context = lengths.astype(np.int64), context.astype(float)
        ds.meta, ds.dt, ds.source = meta, float(dt), str(path)
        ds.lab = str(z["lab"]) if "lab" in z.files else None
    validate(ds, file=path)
    return ds


def _static_change(block: np.ndarray) -> tuple[int, int] | None:
    """``(step, feature)`` where a trial's static features first change, or ``None``.

    ``block`` is one trial in the paper's ``(T, 10)`` layout; a feature whose spread is
    within 1e-9 of its value (rounding in a CSV) counts as constant.
    """
    spread = np.ptp(block[:, 2:], axis=0)
    if not np.any(spread > 1e-9 * np.maximum(1, np.abs(block[0, 2:]))):
        return None
    j = int(np.argmax(spread))
    return int(np.argmax(block[:, 2 + j] != block[0, 2 + j])), j + 2


def _load_npy(path: Path) -> PourDataset:
    with open(path, "rb") as fh:
        if fh.read(6) != b"\x93NUMPY":  # numpy would call any other file "pickled data"
            raise PourDataError("not an .npy file (no NumPy header)", file=path)
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError:  # an object array: it needs pickle, which a data file must not
        raise PourDataError("stored as Python objects (object dtype), which pourbench does not unpickle",
                            file=path, field="dtype") from None
    if arr.dtype.kind not in "iuf":
        raise PourDataError(f"stored as {arr.dtype} ({_KIND_NAMES.get(arr.dtype.kind, arr.dtype.kind)}), "
                            "expected numbers", file=path, field="dtype")
    if arr.ndim != 3 or arr.shape[2] != len(FEATURES):
        raise PourDataError(f"expected an (n, T, 10) array in the order {FEATURES}, got shape "
                            f"{arr.shape}", file=path, field="shape")
    static_nonzero = np.any(arr[:, :, 2:] != 0, axis=2)
    lengths = np.where(static_nonzero.any(axis=1),
                       arr.shape[1] - np.argmax(static_nonzero[:, ::-1], axis=1), 0)
    for i in range(arr.shape[0]):
        L = lengths[i]
        tid = f"trial_{i:04d}"
        if L == 0:
            raise PourDataError("trial has no non-zero static features (length 0)", file=path,
                                trial=tid, field="length")
        block = arr[i, :L]
        bad = ~np.isfinite(block)
        if bad.any():
            t, j = np.argwhere(bad)[0]
            raise PourDataError(f"non-finite value at step {t}", file=path, trial=tid, field=FEATURES[j])
        change = _static_change(block)
        if change is not None:
            raise PourDataError(f"static feature changes within the trial (at step {change[0]})", file=path,
                                trial=tid, field=FEATURES[change[1]])
    context = arr[np.arange(arr.shape[0]), 0, 2:]
    meta = fill_identities(pd.DataFrame({"trial_id": [f"trial_{i:04d}" for i in range(arr.shape[0])]}), context)
    theta = np.where(np.arange(arr.shape[1])[None] < lengths[:, None], arr[:, :, 0], 0.0)
    force = np.where(np.arange(arr.shape[1])[None] < lengths[:, None], arr[:, :, 1], 0.0)
    return PourDataset(theta, force, lengths, context, meta, DT, str(path))


def _load_csv_dir(path: Path) -> PourDataset:
    files = sorted(p for p in path.glob("*.csv") if p.name != "trials.csv")
    if not files:
        raise PourDataError("no per-trial *.csv files found", file=path)
    thetas, forces, ctx, ids = [], [], [], []
    for f in files:
        tid = f.stem
        table = read_csv_checked(f, FEATURES, numeric=FEATURES, trial=tid)
        block = table.df[list(FEATURES)].to_numpy(float)
        change = _static_change(block)
        if change is not None:
            raise table.error("static feature changes within the trial", change[0], FEATURES[change[1]])
        thetas.append(block[:, 0])
        forces.append(block[:, 1])
        ctx.append(block[0, 2:])
        ids.append(tid)
    lengths = np.array([a.size for a in thetas])
    theta = np.zeros((len(files), lengths.max()))
    force = np.zeros_like(theta)
    for i, (a, b) in enumerate(zip(thetas, forces)):
        theta[i, : a.size], force[i, : b.size] = a, b
    meta = pd.DataFrame({"trial_id": ids})
    extra = path / "trials.csv"
    if extra.exists():
        more = read_csv_checked(extra, ("trial_id",), text=("trial_id",), id_column="trial_id",
                                dtype={"trial_id": str}).df
        meta = meta.merge(more, on="trial_id", how="left")
    context = np.array(ctx)
    return PourDataset(theta, force, lengths, context, fill_identities(meta, context), DT, str(path))


def write_csv_dir(ds: PourDataset, out_dir: str | PathLike) -> Path:
    """Export ``ds`` as a directory of per-trial CSVs plus ``trials.csv`` (metadata)."""
    out_dir = Path(out_dir)
    arr = ds.as_array()
    with atomic_dir(out_dir) as tmp:
        for i, tid in enumerate(ds.trial_ids):
            pd.DataFrame(arr[i, : ds.lengths[i]], columns=FEATURES).to_csv(tmp / f"{tid}.csv", index=False)
        ds.meta.to_csv(tmp / "trials.csv", index=False)
    return out_dir


def load(path: str | PathLike, limits: DataLimits | None = DEFAULT_LIMITS) -> PourDataset:
    """Load a dataset from any supported format (see the module docstring), checked.

    Parameters
    ----------
    path : path-like
        An ``.npz``, an ``.npy``, a directory of per-trial CSVs or a raw directory.
    limits : DataLimits or None
        The physical ranges the values must lie within (default
        :data:`DEFAULT_LIMITS`; widen them for an unusual rig).  ``None`` skips the
        range checks and only those, for a file already checked once (a job worker
        re-loading its run's dataset).

    Raises
    ------
    PourDataError
        Naming the file, the trial, the row (CSV) and the field of the first problem.
    """
    path = Path(path)
    if not path.exists():
        raise PourDataError("no such file or directory", file=path)
    try:
        return _load_checked(path, limits)
    except PourDataError:
        raise
    except Exception as exc:  # a file that is not what its suffix says
        raise PourDataError(f"not a readable dataset ({type(exc).__name__}: {exc})", file=path) from None


# how each format sets a trial's length, for the message of a length that counts padding
_LENGTH_HINTS = {"csv": " (drop the file's trailing rows of zeros)", "npz": "",
                 "npy": " (an .npy trial ends where its static features end: set them to 0 from step {n})"}


def _check_padding(ds: PourDataset, file, kind: str) -> None:
    """Raise :class:`PourDataError` for a trial whose recorded part ends in samples that are
    exactly 0 in both ``theta`` and ``force`` -- the padding's value, counted as data.

    No pour reads that: the force stream weighs the cup (the level readings are positive,
    :class:`DataLimits`), a tilt computed from a tracker's orientation is exactly 0 only
    by chance, and the synthetic lab's streams hold no exact 0 at all.  ``lengths`` equal
    to ``T_max`` over zero padding has a method fit the padding as a pour held still at
    0 deg (issue 34 measured dmp's pour error doubled, without a warning), so it is an
    error, not a note.  Padding with the last value cannot be told from a cup held still:
    :func:`~pourbench.data.data_notes` points it out.
    """
    steps = np.arange(ds.t_max)[None, :]
    data = (steps < ds.lengths[:, None]) & ((ds.theta != 0) | (ds.force != 0))
    last = np.where(data, steps, -1).max(axis=1, initial=-1)  # each trial's last step that is not padding
    bad = np.flatnonzero(last < ds.lengths - 1)
    if not bad.size:
        return
    i = int(bad[0])
    total, n = int(ds.lengths[i]), int(last[i]) + 1
    if n == 0:
        problem = f"all its {total} samples are 0 in both theta and force, the padding's value: no recording"
    else:
        problem = (f"the samples past its first {n} ({total - n} of {total}, steps {n} to {total - 1}) are 0 in "
                   f"both theta and force, the padding's value: padding counted as data, so its length must be {n}"
                   + _LENGTH_HINTS[kind].format(n=n))
    raise PourDataError(problem, file=file, trial=ds.trial_ids[i], field="lengths")


def _load_checked(path: Path, limits: DataLimits | None) -> PourDataset:
    if path.is_dir():
        if (path / "ft").is_dir() and (path / "trials.csv").exists():
            return ingest_dir(path, limits)
        ds, kind = _load_csv_dir(path), "csv"
    elif path.suffix == ".npz":
        ds, kind = _load_npz(path), "npz"
    elif path.suffix == ".npy":
        ds, kind = _load_npy(path), "npy"
    else:
        raise PourDataError("unknown dataset format (expected .npz, .npy or a directory of CSVs)", file=path)
    _check_padding(ds, path, kind)
    if limits is not None:
        check_limits(ds, limits, file=path)
    return ds
