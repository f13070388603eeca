"""Environments that execute a generated rotation and answer with the sensed force."""

from __future__ import annotations

import numpy as np

from ..units import DT, FT_HZ, FT_NOISE_N, N_PER_LBF, TRACKER_HZ
from ._physics import PourParams, PourState, advance_substeps, sensor_force

# the 60 Hz force of a demonstration is the mean of ~17 noisy 1 kHz samples
_RATE_FILTER_S = 0.02
_FORCE_NOISE_LBF = FT_NOISE_N / np.sqrt(FT_HZ / TRACKER_HZ) / N_PER_LBF


class Environment:
    """Protocol of a batched pouring environment (physics, learned model or a robot).

    ``reset(theta_1) -> f_1`` and ``step(theta) -> f``, both over a batch of shape (n,).
    """

    n: int
    dt: float

    def reset(self, theta_1: np.ndarray) -> np.ndarray:  # pragma: no cover - protocol
        raise NotImplementedError

    def step(self, theta: np.ndarray) -> np.ndarray:  # pragma: no cover - protocol
        raise NotImplementedError


class PhysicsEnv(Environment):
    """The ground-truth physics, batched over the trials of ``dataset``.

    Parameters
    ----------
    dataset : PourDataset or pandas.DataFrame
        Trials (or their metadata) with the synthetic lab's ground truth.
    noise : bool
        Add the sensor's noise (as averaged onto the 60 Hz clock) to the force.
    seed : int
        Seed of that noise.
    substeps : int
        Physics steps per 60 Hz step; the rotation is interpolated linearly between.
        8 (2.1 ms) replays the lab's 1 kHz demonstrations as closely as 16 does (poured
        volume within 0.02 % at the 95th percentile, both) at half the cost.
    """

    def __init__(self, dataset, noise: bool = True, seed: int = 0, substeps: int = 8, dt: float = DT):
        meta = getattr(dataset, "meta", dataset)
        self.params = PourParams.from_table(meta)
        self.n = self.params.n
        self.dt = float(getattr(dataset, "dt", dt))
        self.noise = noise
        self.seed = seed
        self.substeps = int(substeps)
        self.state: PourState | None = None

    def _force(self) -> np.ndarray:
        # rates on the 60 Hz clock: the substeps' piecewise-linear rotation has no
        # meaningful acceleration of its own
        f = np.linalg.norm(sensor_force(self.params, self.state, self._omega, self._alpha), axis=1) / N_PER_LBF
        if self.noise:
            f = f + self._rng.normal(0.0, _FORCE_NOISE_LBF, self.n)
        return f

    def reset(self, theta_1) -> np.ndarray:
        theta_1 = np.broadcast_to(np.asarray(theta_1, float), (self.n,)).copy()
        self.state = PourState.initial(self.params, theta_1)
        self._rng = np.random.default_rng(self.seed)
        self._omega = np.zeros(self.n)
        self._alpha = np.zeros(self.n)
        return self._force()

    def step(self, theta) -> np.ndarray:
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        target = np.asarray(theta, float)
        if target.shape != (self.n,):
            raise ValueError(f"theta must have shape ({self.n},), got {target.shape}")
        if not np.isfinite(target).all():
            raise ValueError("theta contains non-finite values")
        start = self.state.theta.copy()
        advance_substeps(self.params, self.state, target, self.substeps, self.dt)
        # rates from the 60 Hz angles through a causal low-pass (as a robot's controller
        # estimates them): a raw second difference would turn tracker jitter into force
        blend = self.dt / (self.dt + _RATE_FILTER_S)
        omega = self._omega + blend * ((target - start) / self.dt - self._omega)
        self._alpha = self._alpha + blend * ((omega - self._omega) / self.dt - self._alpha)
        self._omega = omega
        return self._force()

    def replay(self, theta_seq: np.ndarray, lengths=None) -> np.ndarray:
        """Execute whole rotation sequences ``(n, T)``; returns the force ``(n, T)``.

        Past ``lengths[i]`` a trial holds its last angle.
        """
        theta_seq = np.asarray(theta_seq, float)
        T = theta_seq.shape[1]
        if lengths is not None:
            idx = np.minimum(np.arange(T)[None, :], np.asarray(lengths)[:, None] - 1)
            theta_seq = np.take_along_axis(theta_seq, idx, axis=1)
        out = np.empty_like(theta_seq)
        out[:, 0] = self.reset(theta_seq[:, 0])
        for t in range(1, T):
            out[:, t] = self.step(theta_seq[:, t])
        return out

    @property
    def poured_ml(self) -> np.ndarray:
        return self.state.in_container / 1000.0

    @property
    def spilled_ml(self) -> np.ndarray:
        return self.state.spilled / 1000.0

    @property
    def remaining_ml(self) -> np.ndarray:
        return self.state.volume / 1000.0
