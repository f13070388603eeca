"""Physical outcome of generated pours, measured in the ground-truth physics."""

from __future__ import annotations

import numpy as np

from ..sim import PhysicsEnv

SUCCESS_TOLERANCE = 0.10  # relative pour error
SPILL_TOLERANCE_ML = 1e-6


def outcome(test, theta: np.ndarray, lengths: np.ndarray, stopped: np.ndarray, seed: int = 0) -> dict:
    """Replay the generated rotations in PhysicsEnv and compare with the demonstrations.

    Returns per-trial arrays: ``poured_ml``, ``pour_error_ml`` (generated minus the
    demonstration's poured volume), ``pour_error_pct``, ``spill_ml``, ``success``
    (within 10 % and no spill) and ``stopped``.
    """
    env = PhysicsEnv(test, noise=False, seed=seed)
    env.replay(theta, lengths)
    target = test.meta["v_poured_ml"].to_numpy(float)
    poured = env.poured_ml
    err = poured - target
    pct = 100.0 * err / np.maximum(target, 1e-9)
    spill = env.spilled_ml
    success = (np.abs(pct) <= 100 * SUCCESS_TOLERANCE) & (spill <= SPILL_TOLERANCE_ML)
    return {"poured_ml": poured, "pour_error_ml": err, "pour_error_pct": pct, "spill_ml": spill,
            "success": success, "stopped": np.asarray(stopped, bool)}
