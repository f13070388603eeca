"""Planning a run: which folds, which jobs, in which order; and each job's key.

A job is (method configuration, split, fold, seed).  What the harness does with a
method it reads from the method's tags (``get_tag``), never from its name: a
``stochastic`` method runs with every seed, a deterministic one with seed 0; a
``checkpoint_selection`` method has its checkpoint chosen by the inner validation; its
``run_options`` (``preset``, ``device``) come from the run; its ``harness_defaults`` are
applied unless the user set them; ``cost = "heavy"`` jobs start first.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

from ... import __version__
from ...data import DEFAULT_FOLDS, PourDataError, PourDataset, default_fold, folds, split
from ...methods import get_method, get_method_class, is_builtin, method_code_identity, registered_class
from ._judge import JUDGE_KERNEL, JUDGE_SEED
from ._reference import REFERENCE, DemonstratedAgain, can_demonstrate_again, method_class
from ._tuning import HORIZON_S, TUNING_BUDGET, candidates

MIN_TEST_TRIALS = 3  # a fold with fewer test trials is skipped (with a note)


@dataclass(frozen=True)
class JobSpec:
    """One job.  ``method``: registry name; ``label``: the name results are reported under
    (a variant's; the method's name if empty); ``params``: what the method is built with
    (the user's, the run's options and the harness defaults; never the tuning's)."""

    method: str
    params: dict
    config: dict
    split: str
    fold: tuple
    seed: int
    env: str
    preset: str  # the learned frc environment's training preset (env "frc" only)
    dataset_path: str
    dataset_hash: str
    out_dir: str
    threads: int = 1
    tune: bool = False
    label: str = ""
    horizon_s: float = HORIZON_S  # how long a rollout may run (the protocol's constant)
    timeout_s: float | None = None  # --job-timeout: supervision, not identity (never in the key)
    method_class: type | None = None  # a class registered in the run's process, carried to its workers

    @property
    def name(self) -> str:
        return self.label or self.method

    @property
    def third_party(self) -> bool:
        """Whether the job runs code that is not pourbench's own (neither a built-in nor the
        human reference): its key holds that code's digest, and it runs in a worker process."""
        return self.method != REFERENCE and not is_builtin(self.method)

    def identity(self) -> dict:
        """Everything that determines the job's result, and nothing else: the method's
        config less its result-neutral parameters, the split, fold and seed, the
        environment (with the frc's preset where the frc judges), the dataset, the
        package version, the method's ``recipe`` tag where it has one and, when tuned, the
        candidates searched."""
        neutral = method_class(self.method).get_tag("result_neutral_params")
        config = {"method": self.config["method"],
                  "params": {k: v for k, v in self.config["params"].items() if k not in neutral}}
        ident = {"config": config, "split": self.split, "fold": list(self.fold), "seed": self.seed,
                 "env": self.env, "dataset": self.dataset_hash, "version": __version__, "horizon_s": self.horizon_s}
        if self.env == "frc":  # the judge: its training preset, seed and kernel
            ident["frc_preset"], ident["judge_seed"], ident["judge_kernel"] = self.preset, JUDGE_SEED, JUDGE_KERNEL
        if self.tune:  # what is searched is part of what determines the result
            ident["tuning"] = {"budget": TUNING_BUDGET, "candidates": candidates(self.method, self.params)}
        recipe = method_class(self.method).get_tag("recipe")
        if recipe is not None:  # what its options stand for (a preset's epochs and learning rates)
            ident["recipe"] = recipe
        if self.third_party:  # a plugin's code is not pourbench's version
            ident["code"] = method_code_identity(self.method)
        return ident

    @functools.cached_property
    def _key(self) -> str:
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()[:16]

    def key(self) -> str:
        """The digest of :meth:`identity` (computed once: the path, the lock and the record use it)."""
        return self._key

    @property
    def path(self) -> Path:
        fold = "-".join(self.fold)
        return Path(self.out_dir) / "jobs" / f"{self.name}__{self.split}__{fold}__s{self.seed}__{self.key()}.json"


def spread_folds(candidates: list[tuple], first: tuple, k: int) -> list[tuple]:
    """``k`` of ``candidates``, ``first`` first, then each time the fold that holds out the
    most elements not held out yet (ties: sorted order): deterministic, spread over the
    elements."""
    pool = sorted(candidates)
    chosen = [first] if first in pool else []
    pool = [f for f in pool if f not in chosen]
    while pool and len(chosen) < k:
        seen = [set(f[i] for f in chosen) for i in range(len(pool[0]))]
        # max keeps the first of equal scores: the earliest in sorted order
        best = max(pool, key=lambda f: sum(v not in seen[i] for i, v in enumerate(f)))
        chosen.append(best)
        pool.remove(best)
    return chosen[:k]



def runnable_folds(dataset: PourDataset, split_name: str, fold_mode) -> tuple[list[tuple], list[str]]:
    """The folds of ``split_name`` to run, and a note for each one skipped.

    ``fold_mode`` is ``"default"`` (the paper's held-out elements), ``"all"``, or a number
    K: K folds spread over the elements (:func:`spread_folds`, the default fold first).  A
    fold whose test set would hold fewer than :data:`MIN_TEST_TRIALS` trials, or that
    leaves no training trial, is skipped.
    """
    kept, notes = [], []
    if fold_mode == "default":
        candidates = [default_fold(split_name, dataset)]
        if tuple(candidates[0]) != DEFAULT_FOLDS[split_name]:
            notes.append(f"{split_name}: the data hold no trial of the default held-out element(s) "
                         f"{'+'.join(DEFAULT_FOLDS[split_name])}; holding out {'+'.join(candidates[0])} instead "
                         "(the first fold in sorted order)")
    else:
        candidates = folds(split_name, dataset)
    for fold in candidates:
        try:
            split(dataset, split_name, fold, min_test=MIN_TEST_TRIALS)
        except PourDataError as exc:
            if fold_mode in ("default", "all"):
                notes.append(f"skipped {split_name} fold {'+'.join(fold)}: {exc.args[0].split(': ', 1)[-1]}")
            continue
        kept.append(tuple(fold))
    if fold_mode not in ("default", "all"):
        if int(fold_mode) > len(kept):
            notes.append(f"{split_name} has {len(kept)} runnable fold(s); --folds {fold_mode} runs all {len(kept)}")
        kept = spread_folds(kept, tuple(default_fold(split_name, dataset)), int(fold_mode))
    return kept, notes



def job_params(method: str, user_params: dict, run_options: dict) -> dict:
    """The parameters a run builds ``method`` with: the user's, then each of the method's
    ``run_options`` taken from the run where it differs from the method's own default,
    then its ``harness_defaults``."""
    cls = get_method_class(method)
    params = dict(user_params)
    defaults = cls().get_params()
    for option in cls.get_tag("run_options"):
        if option in run_options and run_options[option] != defaults.get(option):
            params.setdefault(option, run_options[option])
    for name, value in cls.get_tag("harness_defaults").items():
        params.setdefault(name, value)
    return params


def given_config(method, params: dict) -> dict:
    """The method's config (:meth:`~pourbench.methods.TrajectoryGenerator.config`) with the
    parameters it was built with laid over what ``get_params`` reports: a ``get_params``
    that leaves one out, or reports another value, can never make two configurations share
    a key.  For a method whose ``get_params`` is right (every built-in, as
    ``check_generator`` holds) this is its config unchanged."""
    config = method.config()
    given = json.loads(json.dumps(params, default=str))
    return {**config, "params": {**config["params"], **given}}


def plan_jobs(dataset: PourDataset, dataset_path: str | PathLike, dataset_hash: str, config,
              out_dir: str | PathLike, threads: int) -> list[JobSpec]:
    """One :class:`JobSpec` per (method, split, fold, seed) of ``config`` (a
    :class:`~pourbench.eval.RunConfig`), in that order; then, where the data is a
    lab draw and ``config.reference``, the human reference's
    (:mod:`~pourbench.eval.harness._reference`).

    Every method's parameters are validated here, before any job runs
    (:class:`~pourbench.methods.InvalidParameterError`).
    """
    specs = []
    fold_lists = {sp: runnable_folds(dataset, sp, config.folds)[0] for sp in config.splits}
    run_options = {"preset": config.preset, "device": config.device}
    for label in config.methods:
        name = config.base(label)
        params = job_params(name, config.params.get(label, {}), run_options)
        method = get_method(name, **params)
        method.validate_params()
        method_config = given_config(method, params)
        n_seeds = config.seeds if type(method).get_tag("stochastic") else 1
        for sp in config.splits:
            for fold in fold_lists[sp]:
                for seed in range(n_seeds):
                    specs.append(JobSpec(name, params, method_config, sp, tuple(fold), seed, config.env,
                                         config.preset, str(dataset_path), dataset_hash, str(out_dir), threads,
                                         config.tune, label if label != name else "", config.horizon_s,
                                         method_class=registered_class(name)))
    if config.reference and can_demonstrate_again(dataset):
        # the human reference: every test trial demonstrated again, one redo per seed
        for sp in config.splits:
            for fold in fold_lists[sp]:
                for seed in range(config.seeds):
                    specs.append(JobSpec(REFERENCE, {}, DemonstratedAgain.config(), sp, tuple(fold), seed, config.env,
                                         config.preset, str(dataset_path), dataset_hash, str(out_dir), threads,
                                         False, "", config.horizon_s))
    return specs


def longest_first(specs: list[JobSpec], ds: PourDataset) -> list[JobSpec]:
    """Jobs in the order that keeps every worker busy to the end (longest processing time
    first): methods tagged ``cost = "heavy"`` (training is most of a default run's CPU
    time) by the time steps they train on, then the rest by the DTW cells of their
    test-vs-generated matrix.

    Within each of the two groups every seed-0 job comes before the other seeds' jobs:
    a job's tuning is computed once per (method, split, fold) and shared by its seeds
    (:func:`~pourbench.eval.harness._caches.tuned_params`), so a seed started beside the
    job that tunes would only wait for it, a worker idle (measured on ``results/default``'s
    0.6 records, where seeds ran side by side: 70 s of waiting, most of it ``gmr-ds``'s)."""
    sizes = {}
    for s in specs:
        if (s.split, s.fold) not in sizes:
            train, test = split(ds, s.split, s.fold)
            sizes[s.split, s.fold] = (float(train.lengths.sum()), float(test.lengths.sum()) ** 2)
    heavy = {s.method: method_class(s.method).get_tag("cost") == "heavy" for s in specs}

    def key(s):
        train_steps, test_cells = sizes[s.split, s.fold]
        return (not heavy[s.method], s.seed > 0, -(train_steps if heavy[s.method] else test_cells))

    return sorted(specs, key=key)
