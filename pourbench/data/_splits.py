"""The paper's seven unseen-element splits."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from ._schema import PourDataError, PourDataset

SPLITS = ("cup", "container", "material", "cup+container", "container+material",
          "cup+material", "cup+container+material")
_FIELD = {"cup": "cup", "container": "container", "material": "material"}
# held-out elements of the default fold: one of each kind, as in the paper
DEFAULT_ELEMENTS = {"cup": "cup3", "container": "ctn4", "material": "beans"}
DEFAULT_FOLDS = {name: tuple(DEFAULT_ELEMENTS[k] for k in name.split("+")) for name in SPLITS}
# fewer training trials than ProMP's default 20 basis weights leave its weight covariance
# singular (its reg_covar alone holds it up), and gmr's default 15 neighbours are then most
# of the training set: a score on such a fold says more about the fold than the method
MIN_TRAIN_TRIALS = 20


def split_kinds(name: str) -> list[str]:
    """The kinds of element split ``name`` holds out (``"cup+material"``: cup, material)."""
    if name not in SPLITS:
        raise ValueError(f"unknown split {name!r}; choose one of {', '.join(SPLITS)}")
    return name.split("+")


def folds(name: str, dataset: PourDataset) -> list[tuple[str, ...]]:
    """Every choice of held-out elements for split ``name`` (one element per kind)."""
    kinds = split_kinds(name)
    values = [sorted(dataset.meta[_FIELD[k]].astype(str).unique()) for k in kinds]
    return list(itertools.product(*values))


def default_fold(name: str, dataset: PourDataset) -> tuple[str, ...]:
    """The default fold; for data with other identities, the first fold in sorted order."""
    fold = DEFAULT_FOLDS[name] if name in DEFAULT_FOLDS else None
    kinds = split_kinds(name)
    if fold is not None and all((dataset.meta[_FIELD[k]].astype(str) == v).any() for k, v in zip(kinds, fold)):
        return fold
    return folds(name, dataset)[0]


def split(dataset: PourDataset, name: str, fold: Sequence[str] | None = None,
          min_test: int = 2) -> tuple[PourDataset, PourDataset]:
    """Split into ``(train, test)`` for the unseen-element split ``name``.

    ``test`` holds the trials that contain every held-out element of ``fold``; ``train``
    the trials that contain none of them (trials with only some are left out).
    """
    kinds = split_kinds(name)
    fold = default_fold(name, dataset) if fold is None else tuple(fold)
    if isinstance(fold, str) or len(fold) != len(kinds):
        raise ValueError(f"split {name!r} needs one held-out element per kind {kinds}, got {fold!r}")
    has = np.array([(dataset.meta[_FIELD[k]].astype(str) == str(v)).to_numpy() for k, v in zip(kinds, fold)])
    test = has.all(axis=0)
    train = ~has.any(axis=0)
    if test.sum() < min_test:
        raise PourDataError(f"split {name!r} fold {fold} has {int(test.sum())} test trial(s); "
                            f"at least {min_test} are needed", file=dataset.source, field=name)
    if not train.any():
        raise PourDataError(f"split {name!r} fold {fold} leaves no training trials",
                            file=dataset.source, field=name)
    return dataset.subset(train), dataset.subset(test)


def training_notes(train: PourDataset, split_name: str, fold: Sequence[str],
                   min_train: int = MIN_TRAIN_TRIALS) -> list[str]:
    """Notes (not errors) on the training set of one fold, for a run's report.

    Parameters
    ----------
    train : PourDataset
        The fold's training trials (the first of :func:`split`'s pair).
    split_name : str
        One of :data:`SPLITS`.
    fold : sequence of str
        The held-out elements, e.g. ``("cup3",)``.
    min_train : int
        Fewer training trials than this get a note (default :data:`MIN_TRAIN_TRIALS`).

    Returns
    -------
    list of str
        Empty, or a note that the fold trains on fewer than ``min_train`` trials.
    """
    split_kinds(split_name)
    fold = (fold,) if isinstance(fold, str) else tuple(fold)
    if len(train) >= min_train:
        return []
    return [f"{split_name} fold {'+'.join(map(str, fold))} trains on {len(train)} trial{'s' if len(train) != 1 else ''}"
            f", fewer than {min_train}: its scores say more about the few trials than about the methods"]
