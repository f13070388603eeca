"""Where a job's closed loop is judged: the ground-truth physics, or the learned force
environment (the paper's Alg. 2) that recordings without a lab behind them are judged in.

* ``physics``: the synthetic lab's physics of each test trial; needs its ground truth.
* ``frc``: one ``frc`` network per (split, fold), trained once with :data:`JUDGE_SEED` on
  that split's training trials (as recorded) and shared by every method and seed, so
  every method is judged by the same simulator.  A method that trains an ``frc`` of its
  own (the LSTM system, ``train_frc=True``) seeds it from its job's seed, which never
  equals :data:`JUDGE_SEED`: no method holds the judge's twin.
* ``auto`` (the default): ``physics`` where the data has the ground truth, else ``frc``.

The inner validation of a job judged by ``frc`` runs in an ``frc`` of its own, trained on
the inner training trials only (the held-out training elements never train their judge).
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike
from pathlib import Path

from filelock import FileLock

from ..._utils import atomic_path
from ...data import PourDataset
from ...methods import TORCH_EXTRA, torch_available
from ...methods._presets import training_kernel
from ...sim import PhysicsEnv
from ..metrics._outcome import has_ground_truth, missing_ground_truth
from ._runconfig import UsageError
from ._tuning import Validation

#: the judge's frc seed; job seeds count up from 0, so a method's own frc is never its twin
JUDGE_SEED = 7_919_001
#: where the judges train, and so the kernel they train in (the CPU's: the compiled kernel,
#: the same bits on every CPU); the kernel is in the keys of the jobs they judge and in their
#: cache's name, so that a judge trained otherwise (in torch's nn.LSTM, as the judges were
#: before) is never reused
JUDGE_DEVICE = "cpu"
JUDGE_KERNEL = training_kernel(JUDGE_DEVICE)


def resolve_env(env: str, dataset: PourDataset) -> str:
    """The environment a run judges in: ``auto`` becomes ``physics`` or ``frc``; ``physics``
    on data without the lab's ground truth is a :class:`UsageError` naming what is missing."""
    if env == "auto":
        return "physics" if has_ground_truth(dataset) else "frc"
    if env == "physics" and not has_ground_truth(dataset):
        missing = missing_ground_truth(dataset)
        raise UsageError(f"--env physics needs the synthetic lab's ground truth, which {dataset.source} lacks "
                         f"({', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}); recordings are judged "
                         "in the learned force environment: --env frc (or leave --env out)")
    if env == "frc" and not torch_available():
        raise UsageError(f"the learned force environment (--env frc, the judge of recordings) needs torch, which is "
                         f"not installed: {TORCH_EXTRA}")
    return env


def cache_path(out_dir, kind, split_name, fold, dataset_hash, suffix):
    return Path(out_dir) / "cache" / f"{kind}__{split_name}__{'-'.join(fold)}__{dataset_hash}{suffix}"


def force_model(out_dir: str | PathLike, train: PourDataset, split_name: str, fold: Sequence[str], preset: str,
                dataset_hash: str, role: str = "judge", seed: int = JUDGE_SEED, progress: bool = False):
    """The ``frc`` trained on ``train`` (recorded view) for (split, fold), once: cached in
    ``OUT/cache/`` and locked, so concurrent jobs wait for one training instead of each
    doing it.  ``role``: ``"judge"`` (the split's training trials) or ``"inner"`` (the
    inner fold's training trials; ``fold`` is then the outer fold joined with the inner)."""
    import joblib

    from ...methods import ForceModel  # torch: imported only when the learned environment is asked for

    p = cache_path(out_dir, f"frc-{role}-{preset}-{JUDGE_KERNEL}-s{seed}", split_name, fold, dataset_hash, ".joblib")
    p.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(p) + ".lock"):
        if p.exists():
            try:
                return joblib.load(p)
            except Exception:
                p.unlink()
        model = ForceModel(preset=preset, device=JUDGE_DEVICE, progress=progress).fit(train.recorded(), seed=seed)
        with atomic_path(p, suffix=".joblib") as tmp:
            joblib.dump(model, tmp)
    return model


def judge_environment(spec, train: PourDataset, test: PourDataset):
    """The job's environment for its test trials and what the record says of it."""
    if spec.env == "physics":
        return PhysicsEnv(test, noise=True, seed=spec.seed), {"env": "physics", "noise_seed": spec.seed}
    if spec.env == "frc":
        frc = force_model(spec.out_dir, train, spec.split, spec.fold, spec.preset, spec.dataset_hash)
        # checked where it judges: its teacher-forced error on the held-out element's
        # demonstrations (as recorded), beside the error on the trials it was trained on
        info = {"env": "frc", "frc_seed": JUDGE_SEED, "frc_preset": spec.preset, "frc_kernel": JUDGE_KERNEL,
                "frc_trained_on": len(train),
                "frc_training_mse_lbf2": float(frc.training_error_),
                "frc_test_mse_lbf2": frc.error(test.recorded()), "frc_tested_on": len(test)}
        return frc.force_env(test.context), info
    raise ValueError(f"unknown environment {spec.env!r}")


def validation_for(spec, ground_truth: bool) -> Validation:
    """The inner validation of ``spec``'s job: in the physics, or in an ``frc`` trained on
    the inner training trials only (cached per outer and inner fold)."""
    if spec.env == "physics":
        return Validation("physics", ground_truth, horizon_s=spec.horizon_s)

    def inner_force_model(inner_train: PourDataset, inner_fold: Sequence[str]):
        return force_model(spec.out_dir, inner_train, spec.split, tuple(spec.fold) + ("inner",) + tuple(inner_fold),
                           spec.preset, spec.dataset_hash, role="inner")

    return Validation("frc", ground_truth, inner_force_model, horizon_s=spec.horizon_s)
