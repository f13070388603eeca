"""What the jobs of a run share, computed once: the dataset in each process, the
test-vs-test DTW matrix of each (split, fold) and the tuning's choice (both cached in
``OUT/cache/``, so that a resumed or parallel run reuses them).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Sequence
from os import PathLike as _OsPathLike

import numpy as np
from filelock import FileLock

from ... import __version__
from ..._utils import atomic_path, atomic_write_text
from ...data import PourDataset, load, split
from ..metrics._dtw import dtw_matrix
from ..metrics._outcome import has_ground_truth
from ._judge import JUDGE_KERNEL, cache_path, validation_for
from ._reference import method_class
from ._plan import JobSpec
from ._tuning import TUNING_BUDGET, TUNING_SEED, candidates, tune

PathLike = str | _OsPathLike


_DATASETS: dict = {}


def register_dataset(path: str, dataset: PourDataset) -> None:
    """Let jobs in this process use ``dataset`` for ``path`` without reading it again."""
    _DATASETS[path] = dataset


def cached_dataset(path):
    """The dataset at ``path``, read once per process (or the run's own, registered)."""
    if path not in _DATASETS:
        # the run checked the data's ranges before any job (with the user's limits)
        _DATASETS[path] = load(path, limits=None)
    return _DATASETS[path]


def demo_dtw_matrix(out_dir: PathLike, dataset: PourDataset, split_name: str, fold: Sequence[str],
                    dataset_hash: str, n_jobs: int | None = None) -> np.ndarray:
    """DTW between every pair of test trials of (split, fold), cached on disk."""
    p = cache_path(out_dir, "h1", split_name, fold, dataset_hash, ".npy")
    if p.exists():
        try:
            return np.load(p, allow_pickle=False)
        except Exception:
            p.unlink()
    _, test = split(dataset, split_name, fold)
    D = dtw_matrix(test.theta_list(), n_jobs=n_jobs)
    with atomic_path(p, suffix=".npy") as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, D)
    return D


def tuned_params(spec: JobSpec, train: PourDataset, timing: dict | None = None) -> tuple[dict, dict]:
    """The job's tuned parameters: chosen once per (method config, split, fold) with
    :data:`~pourbench.eval.harness._tuning.TUNING_SEED` and shared by every seed (the seeds
    measure the spread of the fit given its configuration), cached in ``OUT/cache/``.

    ``timing``: where given, ``timing["tune_wait_s"]`` is set to the seconds spent waiting
    for another process that was tuning the same job (its lock), which is no tuning work of
    this job's."""
    ident = {"config": spec.config, "tuning": candidates(spec.method, spec.params), "budget": TUNING_BUDGET,
             "version": __version__, "horizon_s": spec.horizon_s}
    recipe = method_class(spec.method).get_tag("recipe")
    if recipe is not None:  # what the method's fits compute, as in its job keys
        ident["recipe"] = recipe
    if spec.env != "physics":  # (the physics' key stays what it was)
        ident["env"], ident["frc_preset"], ident["judge_kernel"] = spec.env, spec.preset, JUDGE_KERNEL
    ident = json.dumps(ident, sort_keys=True)
    digest = hashlib.sha256(ident.encode()).hexdigest()[:12]
    p = cache_path(spec.out_dir, f"tune-{spec.name}-{digest}", spec.split, spec.fold, spec.dataset_hash, ".json")
    p.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with FileLock(str(p) + ".lock"):
        if timing is not None:
            timing["tune_wait_s"] = time.perf_counter() - t0
        if p.exists():
            try:
                got = json.loads(p.read_text())
                return got["params"], {**got["record"], "cached": True}
            except (ValueError, KeyError):
                p.unlink()
        params, record = tune(spec.method, spec.params, train, spec.split, TUNING_SEED,
                              validation=validation_for(spec, has_ground_truth(train)))
        atomic_write_text(p, json.dumps({"params": params, "record": record}, default=float))
    return params, record
