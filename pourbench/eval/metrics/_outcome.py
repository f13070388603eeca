"""Physical outcome of generated pours, measured in the ground-truth physics."""

from __future__ import annotations

import numpy as np

from ...data import PourDataset
from ...sim import REQUIRED_FIELDS, PhysicsEnv
from ...units import PHYSICAL_LIMIT_DEG, TRACKER_HZ

SUCCESS_TOLERANCE = 0.10  # relative pour error (the card's "on target" too)
#: what counts as a spill, everywhere (the success metric, the dataset card): any material that
#: left the cup outside the container.  The volumes are the physics' ground truth (noise-free,
#: never a sensor reading), so the threshold only absorbs float rounding; a dribble of a few
#: drops is a spill a person pouring would be asked to avoid (the lab's demonstrations: 13 % of
#: trials, 2.8 % above 0.5 mL)
SPILL_TOLERANCE_ML = 1e-6


SETTLE_STEPS = TRACKER_HZ  # 1 s held at the final angle: what is still running over the lip lands
UPRIGHT_TOLERANCE_DEG = 3.0  # a stop within this of theta_1 ends the pour upright
RANGE_MARGIN_DEG = (5.0, 10.0)  # a rollout stays within [-5, max training angle + 10]


def ending(theta: np.ndarray, lengths: np.ndarray, stopped: np.ndarray) -> dict:
    """How each rollout ended: three boolean arrays, exactly one true per rollout.

    ``stopped``: the method's own stop fired with theta within ``UPRIGHT_TOLERANCE_DEG`` of
    ``theta_1``; ``stopped_tilted``: it fired anywhere else (a method's own time limit
    included); ``cut``: the rollout reached ``T_max`` without a stop.

    theta : (n, T) padded rollouts; lengths : (n,); stopped : (n,) whether the stop fired.
    """
    theta = np.asarray(theta, float)
    lengths = np.asarray(lengths)
    fired = np.asarray(stopped, bool)
    last = theta[np.arange(len(lengths)), lengths - 1]
    upright = np.abs(last - theta[:, 0]) <= UPRIGHT_TOLERANCE_DEG
    return {"stopped": fired & upright, "stopped_tilted": fired & ~upright, "cut": ~fired}


def invalid_trials(theta: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Per rollout: whether it left the physically possible at any step (a non-finite
    angle, or ``|theta| > PHYSICAL_LIMIT_DEG``).  Such a trial is scored as a failed pour
    (:func:`outcome`), and a method with any is marked wherever it is ranked."""
    theta = np.asarray(theta, float)
    valid = np.arange(theta.shape[1])[None, :] < np.asarray(lengths)[:, None]
    with np.errstate(invalid="ignore"):
        impossible = ~np.isfinite(theta) | (np.abs(theta) > PHYSICAL_LIMIT_DEG)
    return np.any(impossible & valid, axis=1)


def out_of_range(theta: np.ndarray, lengths: np.ndarray, train_max_deg: float) -> np.ndarray:
    """Per rollout: whether it left ``[-5 deg, train_max_deg + 10 deg]`` at any step."""
    theta = np.asarray(theta, float)
    valid = np.arange(theta.shape[1])[None, :] < np.asarray(lengths)[:, None]
    low, high = -RANGE_MARGIN_DEG[0], train_max_deg + RANGE_MARGIN_DEG[1]
    return np.any(((theta < low) | (theta > high)) & valid, axis=1)


#: what the outcome replay needs besides the streams: the physics' description of each trial
#: and the demonstration's poured volume (the synthetic lab's ground truth; no recording has it)
GROUND_TRUTH_FIELDS = REQUIRED_FIELDS + ("v_poured_ml",)


def missing_ground_truth(dataset) -> list[str]:
    """The ground-truth fields ``dataset`` (or its metadata table) lacks; ``[]`` where the
    physics environment and the outcome metrics can run on it."""
    meta = getattr(dataset, "meta", dataset)
    return [c for c in GROUND_TRUTH_FIELDS if c not in meta.columns]


def has_ground_truth(dataset) -> bool:
    """Whether ``dataset`` carries the synthetic lab's ground truth (see :func:`missing_ground_truth`)."""
    return not missing_ground_truth(dataset)


def rollout_ending(theta: np.ndarray, lengths: np.ndarray, stopped: np.ndarray, train_max_deg: float) -> dict:
    """What is measured of a rollout without any ground truth: how it ended (:func:`ending`)
    and whether it left the range of the training demonstrations (:func:`out_of_range`)."""
    return {**ending(theta, lengths, stopped), "out_of_range": out_of_range(theta, lengths, train_max_deg),
            "invalid": invalid_trials(theta, lengths)}


def outcome(test: PourDataset, theta: np.ndarray, lengths: np.ndarray, stopped: np.ndarray, seed: int = 0) -> dict:
    """Replay the generated rotations in PhysicsEnv and compare with the demonstrations.

    Each trajectory is executed, then held at its last angle for ``SETTLE_STEPS``; its
    volumes are read at that moment, so the outcome of one trial never depends on how
    long the other trials of its batch run.

    Returns per-trial arrays: ``poured_ml``, ``pour_error_ml`` (generated minus the
    demonstration's poured volume), ``pour_error_pct``, ``spill_ml``, ``success``
    (within 10 % and no spill) and how the rollout ended (:func:`ending`: ``stopped``,
    ``stopped_tilted``, ``cut``) and ``invalid`` (:func:`invalid_trials`).  An invalid trial
    is not replayed (the physics would read a meaningless angle): it is scored as a failed
    pour, nothing poured and the cup's whole content (``v_init_ml``) spilled.
    """
    lengths = np.asarray(lengths)
    theta = np.asarray(theta, float)
    invalid = invalid_trials(theta, lengths)
    env = PhysicsEnv(test, noise=False, seed=seed)
    T = int(lengths.max()) + SETTLE_STEPS
    idx = np.minimum(np.arange(T)[None, :], lengths[:, None] - 1)
    held = np.take_along_axis(theta, np.minimum(idx, theta.shape[1] - 1), axis=1)
    held[invalid] = theta[invalid, :1]  # held upright where it began
    read_at = lengths - 1 + SETTLE_STEPS
    poured = np.empty(len(lengths))
    spill = np.empty(len(lengths))
    env.reset(held[:, 0])
    for t in range(T):
        if t:
            env.step(held[:, t])
        now = read_at == t
        poured[now], spill[now] = env.poured_ml[now], env.spilled_ml[now]
    poured[invalid] = 0.0
    spill[invalid] = test.meta["v_init_ml"].to_numpy(float)[invalid]
    target = test.meta["v_poured_ml"].to_numpy(float)
    err = poured - target
    pct = 100.0 * err / np.maximum(target, 1e-9)
    success = (np.abs(pct) <= 100 * SUCCESS_TOLERANCE) & (spill <= SPILL_TOLERANCE_ML)
    return {"poured_ml": poured, "pour_error_ml": err, "pour_error_pct": pct, "spill_ml": spill,
            "success": success, **ending(theta, lengths, stopped), "invalid": invalid}
