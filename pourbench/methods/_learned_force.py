"""The paper's simulation: ``frc`` learns force from rotation, and an environment uses it.

``frc``: ``[theta_t, z] -> f_t``; loss: mean over trials of each trial's mean squared
error over its ``T_i`` steps (masked by length; zero padding as in the paper).  With it,
any generator can be rolled out without the physics (Alg. 2 of the paper), e.g.
``pourbench run --env frc``.
"""

from __future__ import annotations

import numpy as np
import torch

from ..sim import Environment
from ._base import NotFittedError
from ._networks import SeqNet, SequenceScaling, fit_network
from ._presets import network_seeds, preset_epochs


class ForceModel:
    """The ``frc`` network alone: force from rotation and context.

    Parameters
    ----------
    preset : {"default", "paper", "smoke"}
        Its epochs are the preset's ``frc`` epochs (``paper``: 2000).
    epochs : dict, optional
        Override, e.g. ``{"frc": 500}``.
    hidden : int
        LSTM units (the paper: 16).
    progress : bool
        Show a progress bar.
    """

    def __init__(self, preset: str = "default", epochs: dict | None = None, hidden: int = 16,
                 progress: bool = True):
        self.preset = preset
        self.epochs = epochs
        self.hidden = hidden
        self.progress = progress

    def fit(self, train, seed: int = 0, scaling: SequenceScaling | None = None) -> ForceModel:
        """Train ``frc`` on ``train`` (a :class:`~pourbench.data.PourDataset`)."""
        epochs = preset_epochs(self.preset, self.epochs)["frc"]
        self.scaling_ = scaling or SequenceScaling.from_dataset(train)
        sc = self.scaling_
        L = train.lengths
        force0 = train.padded("force", "zero")
        x = torch.tensor(sc.force_inputs(train.padded("theta", "zero"), train.context), dtype=torch.float32)
        y = (force0 - sc.f_mean) / sc.f_std
        self.net_, self.log_ = fit_network("frc", x, y, L, "regression", 1, self.hidden, epochs,
                                           network_seeds(seed)["frc"], self.progress)
        valid = np.arange(train.t_max)[None, :] < L[:, None]
        with torch.no_grad():
            pf = self.net_(x)[..., 0].numpy() * sc.f_std + sc.f_mean
        self.training_error_ = float((((pf - force0) ** 2 * valid).sum(1) / L).mean())
        return self

    def force_env(self, z, dt: float = 1 / 60) -> LearnedForceEnv:
        """An environment whose force comes from this model, for contexts ``z`` (n, 8)."""
        if not hasattr(self, "net_"):
            raise NotFittedError("ForceModel is not fitted yet; call fit(train) first")
        return LearnedForceEnv(self.net_, self.scaling_, z, dt)


class LearnedForceEnv(Environment):
    """Force from a trained ``frc`` network (Alg. 2's simulation) for contexts ``z``."""

    def __init__(self, net: SeqNet, scaling: SequenceScaling, z, dt: float = 1 / 60):
        self.net = net
        self.scaling = scaling
        self.z = np.array(z, dtype=float, copy=True)
        self.n = self.z.shape[0]
        self.dt = dt

    def _x(self, theta):
        x = self.scaling.force_inputs(np.asarray(theta, float)[:, None], self.z)[:, 0]
        return torch.tensor(x, dtype=torch.float32)

    def _force(self, f):
        return f[:, 0].double().numpy() * self.scaling.f_std + self.scaling.f_mean

    def reset(self, theta_1):
        theta_1 = np.broadcast_to(np.asarray(theta_1, float), (self.n,))
        x = self._x(theta_1)
        with torch.no_grad():
            self._state = self.net.initial_state(x)
            f, self._state = self.net.step(x, self._state)
        return self._force(f)

    def step(self, theta):
        with torch.no_grad():
            f, self._state = self.net.step(self._x(theta), self._state)
        return self._force(f)
