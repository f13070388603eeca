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
  not searched (candidates that differ only in it collapse into one).  Candidates that
  differ only in parameters the method tags ``generation_params`` (read by ``reset``/``step``,
  never by ``fit``) share one fit: the same seed and data would give the same model.  ``knn`` has
  nothing to tune; ``force-servo``'s constants are physical guesses, fixed on purpose.
* **Checkpoints** (methods tagged ``checkpoint_selection``, e.g. ``lstm-robust``): chosen
  by the same inner fold and objective, as early stopping (:func:`select_checkpoint`):
  trained on the inner training trials, each kept checkpoint rolled out on the held-out
  training elements.
* **Objective.**  The two scores are on different scales, so candidates are ranked on
  each and the mean of the two ranks decides (ties: the lower W1-ratio, then the earlier
  candidate).  Rank averaging is scale-free and needs no weight between a shape score and
  an amount score.
* **Data without ground truth** (recordings): nothing says how much a rollout pours, so
  the rollouts run in the learned force environment (an ``frc`` trained on the inner
  training trials only, :class:`Validation`) and the second score is the fraction of
  rollouts whose own stop fired upright (``stopped``, higher is better).  A job judged in
  the learned environment (``--env frc``) is tuned in it too, the same way.
* **Small data.**  Where no inner fold holds out :data:`MIN_INNER_TEST` trials, nothing
  is tuned: every method keeps its first candidate (its defaults) and the record says why.
* **Inner fold.**  For each element kind of the split, a training element is held out,
  chosen deterministically: of the choices that hold out at least :data:`MIN_INNER_TEST`
  trials, the one with the largest held-out set that leaves at least a third of the
  training trials to fit on (or, where none does, the one that leaves the most).  At most
  :data:`MAX_INNER_TEST` held-out trials are rolled out (an evenly spaced subset), which
  bounds the cost.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ...data import PourDataError, PourDataset, split, split_kinds
from ...methods import get_method, get_method_class, rollout
from ...methods._contextual import shared_context_fits
from ...sim import PhysicsEnv
from ..metrics._dtw import dtw_matrix
from ..metrics._outcome import ending, outcome
from ..metrics._scores import matrix_scores

TUNING_BUDGET = 4
TUNING_SEED = 0  # the tuning's fits and noise; its choice is shared by every seed of a job
MIN_INNER_TEST = 6
MAX_INNER_TEST = 60
#: how long a rollout may run, s: the lab protocol's longest pour (its trials last 3-12 s).  A
#: constant of the protocol (``horizon_s`` in run.toml), the same for the jobs and their
#: tuning, never a test set's longest demonstration
HORIZON_S = 12.0


def horizon_steps(horizon_s: float, dt: float) -> int:
    """The samples of a rollout of ``horizon_s`` seconds at step ``dt`` (both ends included)."""
    return int(round(horizon_s / dt)) + 1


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
    options = [sorted(set(train.meta[kind])) for kind in split_kinds(split_name)]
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


@dataclass(frozen=True)
class Validation:
    """How the inner validation's rollouts are run and ranked.

    Attributes
    ----------
    env : {"physics", "frc"}
        ``physics``: the ground-truth physics; ``frc``: the learned force environment of
        ``force_model(inner_train, inner_fold)`` (trained on the inner training trials only).
    ground_truth : bool
        Whether the data has the lab's ground truth: the objective is then W1-ratio and the
        pour error, else W1-ratio and ``stopped``.
    force_model : callable, optional
        ``(inner_train, inner_fold) -> ForceModel`` (env ``frc``); the harness caches it.
    horizon_s : float
        How long a validation rollout may run (the run's :data:`HORIZON_S`).
    """

    env: str = "physics"
    ground_truth: bool = True
    force_model: Callable | None = None
    horizon_s: float = HORIZON_S

    @property
    def objective(self) -> tuple[str, str]:
        return ("w1_ratio", "pour_error_pct") if self.ground_truth else ("w1_ratio", "stopped")

    def describe(self) -> str:
        return f"mean rank of {self.objective[0]} and {self.objective[1]}"

    def environment(self, inner_train: PourDataset, fold: tuple, inner_test: PourDataset, seed: int):
        """The environment the held-out training trials are rolled out in."""
        if self.env == "physics":
            return PhysicsEnv(inner_test, noise=True, seed=seed)
        if self.force_model is None:
            raise ValueError("the learned validation environment needs a force_model")
        return self.force_model(inner_train, fold).force_env(inner_test.context)


PHYSICS_VALIDATION = Validation()


def validation_scores(method, inner_train: PourDataset | None, inner_test: PourDataset, seed: int,
                      D_test: np.ndarray | None = None, env=None, ground_truth: bool = True,
                      horizon_s: float = HORIZON_S) -> dict:
    """Fit ``method`` on ``inner_train`` (recorded view) and score it closed loop on ``inner_test``.

    ``inner_train=None``: score ``method`` as it is (already fitted).  ``D_test``: the DTW
    matrix of ``inner_test``'s demonstrations, when the caller has it (it is the same for
    every candidate).  ``env``: the environment to roll out in (default: the physics of
    ``inner_test``); ``horizon_s``: how long a rollout may run.  Returns ``w1_ratio``,
    ``stopped`` and, with ``ground_truth``,
    ``pour_error_pct``."""
    if inner_train is not None:
        method.fit(inner_train.recorded(), seed=seed)
    env = env if env is not None else PhysicsEnv(inner_test, noise=True, seed=seed)
    horizon = horizon_steps(horizon_s, inner_test.dt)
    r = rollout(method, env, inner_test.context, inner_test.theta[:, 0], t_max=horizon)
    demos = inner_test.theta_list()
    if D_test is None:
        D_test = dtw_matrix(demos, n_jobs=1)
    w1 = matrix_scores(D_test, dtw_matrix(r.theta_list(), demos, n_jobs=1))[0]["w1_ratio"]
    scores = {"w1_ratio": float(w1) if np.isfinite(w1) else np.inf}
    if ground_truth:
        out = outcome(inner_test, r.theta, r.lengths, r.stopped)
        pe = float(np.median(np.abs(out["pour_error_pct"])))
        scores["pour_error_pct"] = pe if np.isfinite(pe) else np.inf
    else:
        out = ending(r.theta, r.lengths, r.stopped)
    scores["stopped"] = float(np.mean(out["stopped"]))
    return scores


def inner_split(train: PourDataset, split_name: str) -> tuple[tuple, PourDataset, PourDataset]:
    """The inner fold, its training trials and its (at most :data:`MAX_INNER_TEST`) held-out trials."""
    fold = inner_fold(train, split_name)
    inner_train, inner_test = split(train, split_name, fold, min_test=MIN_INNER_TEST)
    if len(inner_test) > MAX_INNER_TEST:
        inner_test = inner_test.subset(np.linspace(0, len(inner_test) - 1, MAX_INNER_TEST).round().astype(int))
    return fold, inner_train, inner_test


def select_checkpoint(method, train: PourDataset, split_name: str, seed: int,
                      validation: Validation = PHYSICS_VALIDATION) -> dict:
    """Early stopping by the closed-loop score (for methods with ``checkpoints_``, the LSTMs).

    Fits ``method`` on the inner fold's training trials, scores each of its checkpoints
    closed loop on the held-out training elements with :func:`validation_scores` (in
    ``validation``'s environment), and leaves it on the one :func:`choose` picks.  The
    method stays fitted on the inner training trials: refitting on all of them would cost
    a second training and could not use the chosen checkpoint's weights.  Returns the
    record of the selection.
    """
    try:
        fold, inner_train, inner_test = inner_split(train, split_name)
    except PourDataError as exc:  # too few training trials to hold any out: the last checkpoint
        method.fit(train.recorded(), seed=seed)
        method.use_checkpoint(len(method.checkpoints_) - 1)
        return {"searched": False, "kind": "checkpoint", "reason": _no_inner_fold(exc), "n_inner_train": len(train),
                "chosen": method.checkpoints_[-1]}
    method.fit(inner_train.recorded(), seed=seed)
    D_test = dtw_matrix(inner_test.theta_list(), n_jobs=1)
    env = validation.environment(inner_train, fold, inner_test, seed)  # each rollout's reset() starts it afresh
    table = []
    for i, ck in enumerate(method.checkpoints_):
        method.use_checkpoint(i)
        table.append({"checkpoint": ck, **validation_scores(method, None, inner_test, seed, D_test, env,
                                                            validation.ground_truth, validation.horizon_s)})
    best = choose(table, validation.objective)
    method.use_checkpoint(best)
    return {"searched": True, "kind": "checkpoint", "inner_fold": list(fold), "n_inner_train": len(inner_train),
            "n_inner_test": len(inner_test), "objective": validation.describe(), "env": validation.env,
            "table": _finite_or_none(table), "chosen": table[best]["checkpoint"]}


def _no_inner_fold(exc: PourDataError) -> str:
    return (f"not tuned: {exc.args[0].split(': ', 1)[-1]}; the first candidate (the method's defaults) is "
            "used, as for every method of this split")


def _finite_or_none(table: list[dict]) -> list[dict]:
    """The table as JSON can hold it: a score that is not finite (a failed candidate) is ``None``."""
    return [{**r, **{k: (None if not np.isfinite(v) else v) for k, v in r.items()
                     if k in ("w1_ratio", "pour_error_pct", "stopped")}} for r in table]


def choose(table: Sequence[dict], objective: tuple[str, str] = ("w1_ratio", "pour_error_pct")) -> int:
    """Index of the best row of ``table`` (rows with both scores of ``objective``): the
    lowest mean rank over the two, ties broken by the first score, then by order.  Lower
    is better, except for ``stopped`` (a fraction that should be high)."""
    def score_of(name):
        x = np.array([row[name] for row in table], float)
        return -x if name == "stopped" else x

    def ranks(x):
        return np.argsort(np.argsort(x, kind="stable"), kind="stable").astype(float)

    first, second = (score_of(name) for name in objective)
    score = (ranks(first) + ranks(second)) / 2
    return int(np.lexsort((np.arange(len(table)), first, score))[0])


def tune(method: str, fixed: dict, train: PourDataset, split_name: str, seed: int,
         budget: int = TUNING_BUDGET, validation: Validation = PHYSICS_VALIDATION) -> tuple[dict, dict]:
    """Choose ``method``'s configuration on ``train`` (with its ground truth where it has
    one, for the validation rollouts only; see :class:`Validation`).  Returns the
    parameters to fit with (the user's fixed ones included) and a record of the search
    (JSON-able)."""
    cands = candidates(method, fixed, budget)
    if len(cands) == 1:
        return {**cands[0], **fixed}, {"searched": False, "budget": budget, "candidates": cands}
    try:
        fold, inner_train, inner_test = inner_split(train, split_name)
    except PourDataError as exc:  # a small dataset: every method keeps its defaults alike
        return {**cands[0], **fixed}, {"searched": False, "budget": budget, "candidates": cands,
                                       "reason": _no_inner_fold(exc)}
    D_test = dtw_matrix(inner_test.theta_list(), n_jobs=1)
    env = validation.environment(inner_train, fold, inner_test, seed)  # each rollout's reset() starts it afresh
    generation_only = set(get_method_class(method).get_tag("generation_params"))
    fitted = {}  # candidates that differ only in generation parameters share one fit
    table = []
    with shared_context_fits():  # and every fit of the same context regression, one
        for cand in cands:
            table.append(_candidate_row(method, cand, fixed, fitted, generation_only, inner_train, inner_test, seed,
                                        D_test, env, validation))
    best = choose(table, validation.objective)
    record = {"searched": True, "budget": budget, "inner_fold": list(fold), "n_inner_train": len(inner_train),
              "n_inner_test": len(inner_test), "objective": validation.describe(), "env": validation.env,
              "table": _finite_or_none(table), "chosen": cands[best]}
    return {**cands[best], **fixed}, record


def _candidate_row(method, cand, fixed, fitted, generation_only, inner_train, inner_test, seed, D_test, env,
                   validation) -> dict:
    """One candidate's row of the search table: fitted (or, differing from an earlier one
    only in generation parameters, a copy of its fit) and scored closed loop."""
    row = {"params": cand}
    params = {**cand, **fixed}
    fit_key = repr(sorted((k, v) for k, v in params.items() if k not in generation_only))
    try:
        if fit_key in fitted:
            model = copy.deepcopy(fitted[fit_key]).set_params(**params)
            scores = validation_scores(model, None, inner_test, seed, D_test, env, validation.ground_truth,
                                       validation.horizon_s)
        else:
            model = get_method(method, **params)
            scores = validation_scores(model, inner_train, inner_test, seed, D_test, env, validation.ground_truth,
                                       validation.horizon_s)
            if generation_only:
                fitted[fit_key] = model
        row.update(scores)
    except Exception as exc:  # a configuration that fails is scored last, not fatal
        row.update({name: (-np.inf if name == "stopped" else np.inf) for name in validation.objective},
                   error=f"{type(exc).__name__}: {exc}")
    return row
