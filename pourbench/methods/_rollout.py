"""Closed-loop rollout of any generator in any environment (the paper's Alg. 1/2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..sim import Environment
from ..units import DT

from ._base import Contexts, TrajectoryGenerator


@dataclass
class Rollout:
    """Generated trajectories of a batch.

    theta, force : ndarray, shape (n, T)  (padded with each rollout's last value)
    lengths : ndarray, shape (n,)
    stopped : ndarray of bool, shape (n,)  the method's stop fired (else cut at ``t_max``)
    """

    theta: np.ndarray
    force: np.ndarray
    lengths: np.ndarray
    stopped: np.ndarray

    def theta_list(self) -> list[np.ndarray]:
        return [self.theta[i, :L].copy() for i, L in enumerate(self.lengths)]


class RolloutError(RuntimeError):
    """The method returned something the rollout cannot execute."""


def rollout(method: TrajectoryGenerator, env: Environment, z: ArrayLike, theta_1: ArrayLike,
            t_max: int = 900) -> Rollout:
    """Run ``method`` against ``env`` for a batch until each stops or ``t_max`` steps.

    Parameters
    ----------
    method : fitted TrajectoryGenerator
    env : Environment  (``reset(theta_1) -> f_1``, ``step(theta) -> f``)
    z : ndarray, shape (n, 8)
    theta_1 : ndarray, shape (n,)
    t_max : int
    """
    z = np.array(z, dtype=float, copy=True)
    theta_1 = np.array(theta_1, dtype=float, copy=True)
    n = z.shape[0]
    theta = np.empty((n, t_max))
    force = np.empty((n, t_max))
    theta[:, 0] = theta_1
    force[:, 0] = env.reset(theta_1)
    method.reset(Contexts(z=z, theta_1=theta_1.copy(), f_1=force[:, 0].copy(), t_max=t_max,
                          dt=getattr(env, "dt", DT)))
    lengths = np.full(n, t_max, dtype=np.int64)
    stopped = np.zeros(n, bool)
    active = np.ones(n, bool)
    for t in range(t_max - 1):
        omega, stop = method.step(theta[:, t].copy(), force[:, t].copy())
        omega, stop = np.asarray(omega), np.asarray(stop)
        if omega.shape != (n,) or stop.shape != (n,):
            raise RolloutError(f"{method.name}.step returned shapes {omega.shape} and {stop.shape}; "
                               f"expected ({n},) and ({n},)")
        # checked like an input: a real angle increment and a yes/no per trial, never cast
        if omega.dtype.kind not in "iuf":
            raise RolloutError(f"{method.name}.step returned omega of dtype {omega.dtype} at step {t}; expected "
                               "real numbers (degrees per step)")
        if stop.dtype != bool:
            raise RolloutError(f"{method.name}.step returned stop of dtype {stop.dtype} at step {t}; expected "
                               "booleans (a float or string would be cast to True)")
        omega = omega.astype(float)
        if not np.isfinite(omega[active]).all():
            raise RolloutError(f"{method.name}.step returned non-finite omega at step {t}")
        theta[:, t + 1] = np.where(active, theta[:, t] + omega, theta[:, t])
        force[:, t + 1] = env.step(theta[:, t + 1])
        ending = active & stop.astype(bool)
        lengths[ending] = t + 2
        stopped |= ending
        active &= ~ending
        if not active.any():
            theta, force = theta[:, : t + 2], force[:, : t + 2]
            break
    # past its end a rollout holds still; report it padded with its last value
    T = theta.shape[1]
    idx = np.minimum(np.arange(T)[None, :], lengths[:, None] - 1)
    return Rollout(np.take_along_axis(theta, idx, 1), np.take_along_axis(force, idx, 1), lengths, stopped)
