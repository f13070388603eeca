"""Reading and writing datasets.

Formats that every command taking a dataset PATH accepts:

* ``*.npz`` -- pourbench's own format (:func:`save`): arrays ``theta, force, lengths,
  context, dt`` and every metadata column as its own array (``meta__<name>``), with
  ``meta_columns`` giving their order.  Round-trips exactly.
* ``*.npy`` -- an ``(n, T, 10)`` array in the paper's layout, zero padded; each trial's
  length is where its static features end (they are non-zero in any real trial).
* a directory of ``*.csv`` files, one per trial (the file stem is the trial id), with
  the columns ``theta, force, f_init, f_empty, f_final, d_cup, h_cup, d_ctn, h_ctn, rho``;
  an optional ``trials.csv`` beside them adds metadata by ``trial_id``.
* a raw directory (one with ``trials.csv`` and ``ft/``, see :mod:`pourbench.data._ingest`),
  ingested on the fly.

Data without identities gets them from the static features: each distinct
``(d_cup, h_cup)`` is a cup, each ``(d_ctn, h_ctn)`` a container, each ``rho`` a material.
"""

from __future__ import annotations

import zipfile
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd

from .._utils import atomic_dir, atomic_path
from ._ingest import ingest_dir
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


def _load_npz(path: Path) -> PourDataset:
    if not zipfile.is_zipfile(path):
        raise PourDataError("not an .npz archive (not a zip file)", file=path)
    with np.load(path, allow_pickle=False) as z:
        for key in ("theta", "force", "lengths", "context", "meta_columns"):
            if key not in z.files:
                raise PourDataError("missing array", file=path, field=key)
        meta = pd.DataFrame({c: z[f"meta__{c}"] for c in z["meta_columns"]})
        for c in meta.columns:
            if meta[c].dtype.kind == "U":
                meta[c] = meta[c].astype(object)
        ds = PourDataset.__new__(PourDataset)
        ds.theta, ds.force = z["theta"].astype(float), z["force"].astype(float)
        ds.lengths, ds.context = z["lengths"].astype(np.int64), z["context"].astype(float)
        ds.meta, ds.dt, ds.source = meta, float(z["dt"]), str(path)
        ds.lab = str(z["lab"]) if "lab" in z.files else None
    validate(ds, file=path)
    return ds


def check_trial_block(block, file, trial, unit: str, first_index: int) -> None:
    """One trial in the paper's ``(T, 10)`` layout: finite, static features constant."""
    bad = ~np.isfinite(block)
    if bad.any():
        t, j = np.argwhere(bad)[0]
        raise PourDataError(f"non-finite value at {unit} {t + first_index}", file=file, trial=trial,
                            field=FEATURES[j])
    spread = np.ptp(block[:, 2:], axis=0)
    if np.any(spread > 1e-9 * np.maximum(1, np.abs(block[0, 2:]))):
        j = int(np.argmax(spread)) + 2
        raise PourDataError("static feature changes within the trial", file=file, trial=trial,
                            field=FEATURES[j])


def _load_npy(path: Path) -> PourDataset:
    arr = np.load(path, allow_pickle=False)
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
        check_trial_block(arr[i, :L], path, tid, "step", 0)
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
        df = pd.read_csv(f)
        tid = f.stem
        for col in FEATURES:
            if col not in df.columns:
                raise PourDataError("missing column", file=f, trial=tid, field=col)
        if len(df) == 0:
            raise PourDataError("no rows (length 0)", file=f, trial=tid, field="length")
        block = df[list(FEATURES)].to_numpy(float)
        check_trial_block(block, f, tid, "row", 2)  # row numbers as a spreadsheet shows them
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
        more = pd.read_csv(extra, dtype={"trial_id": str})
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


def load(path: str | PathLike) -> PourDataset:
    """Load a dataset from any supported format (see the module docstring)."""
    path = Path(path)
    if not path.exists():
        raise PourDataError("no such file or directory", file=path)
    if path.is_dir():
        if (path / "ft").is_dir() and (path / "trials.csv").exists():
            return ingest_dir(path)
        return _load_csv_dir(path)
    if path.suffix == ".npz":
        return _load_npz(path)
    if path.suffix == ".npy":
        return _load_npy(path)
    raise PourDataError("unknown dataset format (expected .npz, .npy or a directory of CSVs)", file=path)
