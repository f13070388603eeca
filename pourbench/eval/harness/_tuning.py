"""Inner validation: every method's hyperparameters chosen the same way, on training data only.

For one job (method, split, fold, seed) the routine holds out training *elements* the way
the outer split holds out test elements (for the ``cup+container`` split: one training cup
and one training container), fits each candidate configuration on the remaining training
trials (as a lab records them, never the ground truth), rolls it out closed loop in the
physics for the held-out training trials and scores it with the harness's own measures:
the W1-ratio of the DTW histograms and the median absolute pour error.  The chosen
configuration is then fitted on the whole training set by the harness.

* **Budget.**  Every tuned method gets at most :data:`TUNING_BUDGET` configurations (its
  search space, its class's ``search_space()``, lists them in order); a parameter the user fixed is
  not searched (candidates that differ only in it collapse into one).  ``knn`` has
  nothing to tune; ``force-servo``'s constants are physical guesses, fixed on purpose.
* **Checkpoints** (methods tagged ``checkpoint_selection``, e.g. ``lstm-robust``): chosen
  by the same inner fold and objective, as early stopping (:func:`select_checkpoint`):
  trained on the inner training trials, each kept checkpoint rolled out on the held-out
  training elements.
* **Objective.**  The two scores are on different scales, so candidates are ranked on
  each and the mean of the two ranks decides (ties: the lower W1-ratio, then the earlier
  candidate).  Rank averaging is scale-free and needs no weight between a shape score and
  an amount score.
* **Inner fold.**  For each element kind of the split, a training element is held out,
  chosen deterministically: of the choices that hold out at least :data:`MIN_INNER_TEST`
  trials, the one with the largest held-out set that leaves at least a third of the
  training trials to fit on (or, where none does, the one that leaves the most).  At most
  :data:`MAX_INNER_TEST` held-out trials are rolled out (an evenly spaced subset), which
  bounds the cost.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from ...data import PourDataError, PourDataset, split
from ...methods import get_method, get_method_class, rollout
from ...sim import PhysicsEnv
from ..metrics._dtw import dtw_matrix
from ..metrics._outcome import outcome
from ..metrics._scores import matrix_scores

TUNING_BUDGET = 4
TUNING_SEED = 0  # the tuning's fits and noise; its choice is shared by every seed of a job
MIN_INNER_TEST = 6
MAX_INNER_TEST = 60


def candidates(method: str, fixed: dict, budget: int = TUNING_BUDGET) -> list[dict]:
    """The configurations searched for ``method``: its own space (the class's
    ``search_space()``) without the parameters the user fixed (duplicates removed), at most
    ``budget``; ``[{}]`` when nothing is searched."""
    out = []
    for cand in get_method_class(method).search_space() or [{}]:
        free = {k: v for k, v in cand.items() if k not in fixed}
        if free not in out:
            out.append(free)
    return out[:budget] or [{}]


def inner_fold(train: PourDataset, split_name: str) -> tuple[str, ...]:
    """The training elements held out for validation (see the module docstring)."""
    kinds = split_name.split("+")
    column = {"cup": "cup", "container": "container", "material": "material"}
    options = [sorted(set(train.meta[column[k]])) for k in kinds]
    sizes = {}
    for fold in itertools.product(*options):
        try:
            inner_train, inner_test = split(train, split_name, fold, min_test=MIN_INNER_TEST)
        except PourDataError:
            continue
        sizes[fold] = (len(inner_train), len(inner_test))
    # the largest held-out set that leaves a third of the training trials to fit on; else
    # (holding out two or three element kinds removes much) the one that leaves the most
    roomy = [f for f, (n_tr, _) in sizes.items() if n_tr >= len(train) / 3]
    if roomy:
        best = max(roomy, key=lambda f: (sizes[f][1], f))
    elif sizes:
        best = max(sizes, key=lambda f: (sizes[f][0], f))
    else:
        best = None
    if best is None:
        raise PourDataError(f"no inner validation fold with at least {MIN_INNER_TEST} held-out training trials",
                            field=split_name)
    return best


def validation_scores(method, inner_train: PourDataset | None, inner_test: PourDataset, seed: int,
                      D_test: np.ndarray | None = None) -> dict:
    """Fit ``method`` on ``inner_train`` (recorded view) and score it closed loop on ``inner_test``.

    ``inner_train=None``: score ``method`` as it is (already fitted).  ``D_test``: the DTW
    matrix of ``inner_test``'s demonstrations, when the caller has it (it is the same for
    every candidate).  Returns ``w1_ratio``, ``pour_error_pct`` and ``stopped``."""
    if inner_train is not None:
        method.fit(inner_train.recorded(), seed=seed)
    env = PhysicsEnv(inner_test, noise=True, seed=seed)
    r = rollout(method, env, inner_test.context, inner_test.theta[:, 0], t_max=inner_test.t_max)
    demos = inner_test.theta_list()
    if D_test is None:
        D_test = dtw_matrix(demos, n_jobs=1)
    w1 = matrix_scores(D_test, dtw_matrix(r.theta_list(), demos, n_jobs=1))[0]["w1_ratio"]
    out = outcome(inner_test, r.theta, r.lengths, r.stopped)
    pe = float(np.median(np.abs(out["pour_error_pct"])))
    return {"w1_ratio": float(w1) if np.isfinite(w1) else np.inf, "pour_error_pct": pe if np.isfinite(pe) else np.inf,
            "stopped": float(np.mean(out["stopped"]))}


def inner_split(train: PourDataset, split_name: str) -> tuple[tuple, PourDataset, PourDataset]:
    """The inner fold, its training trials and its (at most :data:`MAX_INNER_TEST`) held-out trials."""
    fold = inner_fold(train, split_name)
    inner_train, inner_test = split(train, split_name, fold, min_test=MIN_INNER_TEST)
    if len(inner_test) > MAX_INNER_TEST:
        inner_test = inner_test.subset(np.linspace(0, len(inner_test) - 1, MAX_INNER_TEST).round().astype(int))
    return fold, inner_train, inner_test


def select_checkpoint(method, train: PourDataset, split_name: str, seed: int) -> dict:
    """Early stopping by the closed-loop score (for methods with ``checkpoints_``, the LSTMs).

    Fits ``method`` on the inner fold's training trials, scores each of its checkpoints
    closed loop on the held-out training elements with :func:`validation_scores`, and
    leaves it on the one :func:`choose` picks.  The method stays fitted on the inner
    training trials: refitting on all of them would cost a second training and could not
    use the chosen checkpoint's weights.  Returns the record of the selection.
    """
    fold, inner_train, inner_test = inner_split(train, split_name)
    method.fit(inner_train.recorded(), seed=seed)
    D_test = dtw_matrix(inner_test.theta_list(), n_jobs=1)
    table = []
    for i, ck in enumerate(method.checkpoints_):
        method.use_checkpoint(i)
        table.append({"checkpoint": ck, **validation_scores(method, None, inner_test, seed, D_test)})
    best = choose(table)
    method.use_checkpoint(best)
    return {"searched": True, "kind": "checkpoint", "inner_fold": list(fold), "n_inner_train": len(inner_train),
            "n_inner_test": len(inner_test), "objective": "mean rank of w1_ratio and pour_error_pct",
            "table": [{**r, **{k: (None if not np.isfinite(v) else v) for k, v in r.items()
                               if k in ("w1_ratio", "pour_error_pct")}} for r in table],
            "chosen": table[best]["checkpoint"]}


def choose(table: Sequence[dict]) -> int:
    """Index of the best row of ``table`` (rows with ``w1_ratio`` and ``pour_error_pct``):
    the lowest mean rank over the two, ties broken by W1-ratio, then by order."""
    w1 = np.array([row["w1_ratio"] for row in table], float)
    pe = np.array([row["pour_error_pct"] for row in table], float)

    def ranks(x):
        return np.argsort(np.argsort(x, kind="stable"), kind="stable").astype(float)

    score = (ranks(w1) + ranks(pe)) / 2
    return int(np.lexsort((np.arange(len(table)), w1, score))[0])


def tune(method: str, fixed: dict, train: PourDataset, split_name: str, seed: int,
         budget: int = TUNING_BUDGET) -> tuple[dict, dict]:
    """Choose ``method``'s configuration on ``train`` (with its ground truth, for the
    validation rollouts only).  Returns the parameters to fit with (the user's fixed ones
    included) and a record of the search (JSON-able)."""
    cands = candidates(method, fixed, budget)
    if len(cands) == 1:
        return {**cands[0], **fixed}, {"searched": False, "budget": budget, "candidates": cands}
    fold, inner_train, inner_test = inner_split(train, split_name)
    D_test = dtw_matrix(inner_test.theta_list(), n_jobs=1)
    table = []
    for cand in cands:
        row = {"params": cand}
        try:
            row.update(validation_scores(get_method(method, **{**cand, **fixed}), inner_train, inner_test, seed,
                                         D_test))
        except Exception as exc:  # a configuration that fails is scored last, not fatal
            row.update(w1_ratio=np.inf, pour_error_pct=np.inf, error=f"{type(exc).__name__}: {exc}")
        table.append(row)
    best = choose(table)
    record = {"searched": True, "budget": budget, "inner_fold": list(fold), "n_inner_train": len(inner_train),
              "n_inner_test": len(inner_test), "objective": "mean rank of w1_ratio and pour_error_pct",
              "table": [{**r, **{k: (None if not np.isfinite(v) else v) for k, v in r.items()
                                 if k in ("w1_ratio", "pour_error_pct")}} for r in table],
              "chosen": cands[best]}
    return {**cands[best], **fixed}, record
