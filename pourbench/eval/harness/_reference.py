"""The human reference of every table: each test trial demonstrated again by the lab.

Not a method: it reads the test trials' identities (subject, elements, target amount),
which no method is given, and it is never ranked.  Its jobs run beside the methods' (one
per split, fold and seed; the seed is the redo's) wherever the data is a v2 lab draw with
its ground truth, and are scored exactly as a method's rollout is: DTW against the
original demonstrations, h1/h2 histograms, the outcome replayed in the trial's physics.
Its W1-ratio is the level of shape agreement no method can be asked to beat at the
split's size; its pour error is the demonstrators' own.  The redone trials are cached per
dataset and seed in ``OUT/cache/`` (the lab redoes all of them at once, ~12 s).
"""

from __future__ import annotations

import json

import numpy as np
from filelock import FileLock

from ..._utils import atomic_write_text
from ...data import PourDataset, load, save
from ...methods import TAG_DEFAULTS, Rollout, get_method_class
from ..records._records import REFERENCE
from ._judge import cache_path

__all__ = ["REFERENCE", "DemonstratedAgain", "method_class", "can_demonstrate_again", "reference_rollout"]

class DemonstratedAgain:
    """What the harness reads of the reference: a stochastic (one redo per seed), light job
    whose values are the lab's (the same on every CPU)."""

    name = REFERENCE
    _tags = {**TAG_DEFAULTS, "stochastic": True, "learned": False, "closed_loop": False}

    @classmethod
    def get_tag(cls, name: str):
        return cls._tags[name]

    @classmethod
    def config(cls) -> dict:
        return {"method": REFERENCE, "params": {}}


def method_class(name: str):
    """The class the harness reads a job's tags from (the reference's, or the registry's)."""
    return DemonstratedAgain if name == REFERENCE else get_method_class(name)


def can_demonstrate_again(dataset: PourDataset) -> bool:
    """Whether the lab can redo ``dataset``'s trials: a v2 lab draw with its ground truth."""
    from ..metrics._outcome import has_ground_truth

    return dataset.lab == "v2" and has_ground_truth(dataset)


def _again(out_dir, dataset: PourDataset, dataset_hash: str, seed: int) -> tuple[PourDataset, dict]:
    from ...lab import demonstrate_again

    p = cache_path(out_dir, f"again-s{seed}", "all", ("trials",), dataset_hash, ".npz")
    info_path = p.with_suffix(".json")
    p.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(p) + ".lock"):
        if p.exists() and info_path.exists():
            try:
                return load(p, limits=None), json.loads(info_path.read_text())
            except Exception:
                p.unlink()
        again, info = demonstrate_again(dataset, seed)
        save(again, p)
        atomic_write_text(info_path, json.dumps(info))
    return again, info


def reference_rollout(spec, dataset: PourDataset, test: PourDataset, horizon: int) -> tuple[Rollout, dict]:
    """The test trials demonstrated again (redo seed ``spec.seed``) as a rollout of at most
    ``horizon`` samples, and what the record says of it."""
    again, info = _again(spec.out_dir, dataset, spec.dataset_hash, spec.seed)
    where = {t: i for i, t in enumerate(again.trial_ids)}
    redo = again.subset([where[t] for t in test.trial_ids])
    lengths = np.minimum(redo.lengths, horizon).astype(np.int64)
    # padded with each redo's last value, as a rollout is, out to the horizon
    theta = redo.padded("theta", "last")[:, :horizon]
    theta = np.pad(theta, ((0, 0), (0, horizon - theta.shape[1])), mode="edge")
    stopped = redo.lengths <= horizon
    judge = {"env": "lab", "redo_seed": spec.seed, "redone_in_lab": int(info.get("redone", -1)),
             "outside_protocol": int(info.get("outside_protocol", -1))}
    return Rollout(theta=theta, force=np.zeros_like(theta), lengths=lengths, stopped=stopped), judge
