"""The paper's simulation: ``frc`` learns force from rotation, and an environment uses it.

``frc``: ``[theta_t, z] -> f_t``; loss: mean over trials of each trial's mean squared
error over its ``T_i`` steps (masked by length; zero padding as in the paper).  With it,
any generator can be rolled out without the physics (Alg. 2 of the paper), e.g.
``pourbench run --env frc``.

On the CPU ``frc`` trains, and the environment runs, in the compiled kernel
(:mod:`._lstm_kernel`) as ``lstm``'s ``vel`` and ``stp`` do: the same bits on every CPU, so
the closed loops it judges (``results/paper``) are the same on every CPU too.
"""

from __future__ import annotations

import numpy as np

from ..sim import Environment
from ..units import DT
from ._base import NotFittedError
from ._lstm_kernel import KernelNet
from ._networks import SeqNet, SequenceScaling
from ._presets import minibatch_recipe, network_seeds, preset_epochs, preset_schedule, training_kernel
from ._training import NetworkTask, train_networks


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
    device : str
        Where to train (``"cpu"``: the compiled kernel; ``"cuda"``: torch).
    progress : bool
        Show a progress bar.
    """

    def __init__(self, preset: str = "default", epochs: dict | None = None, hidden: int = 16,
                 device: str = "cpu", progress: bool = True):
        self.preset = preset
        self.epochs = epochs
        self.hidden = hidden
        self.device = device
        self.progress = progress

    def task(self, train, seed: int, scaling: SequenceScaling) -> NetworkTask:
        """``frc``'s training task on ``train`` (to be trained beside other networks)."""
        sc = scaling
        x = sc.force_inputs(train.padded("theta", "zero"), train.context).astype(np.float32)
        y = (train.padded("force", "zero") - sc.f_mean) / sc.f_std
        batch_trials, lr = minibatch_recipe("frc", preset_schedule(self.preset))
        return NetworkTask("frc", x, y, train.lengths, "regression", 1, preset_epochs(self.preset, self.epochs)["frc"],
                           network_seeds(seed)["frc"], batch_trials=batch_trials, lr=lr,
                           kernel=training_kernel(self.device))

    def adopt(self, net: SeqNet, log, train, scaling: SequenceScaling) -> ForceModel:
        """Take ``net`` (trained on :meth:`task`) as the fitted network."""
        self.scaling_, self.net_, self.log_ = scaling, net, log
        self.training_error_ = self.error(train)
        return self

    def error(self, data) -> float:
        """Teacher-forced error on ``data`` (lbf^2): the force predicted from each trial's
        recorded rotation against its recorded force, the mean over trials of each
        trial's mean over its steps (the training loss's measure, on any trials)."""
        if not hasattr(self, "net_"):
            raise NotFittedError("ForceModel is not fitted yet; call fit(train) first")
        sc, L = self.scaling_, data.lengths
        force0 = data.padded("force", "zero")
        x = sc.force_inputs(data.padded("theta", "zero"), data.context).astype(np.float32)
        valid = np.arange(data.t_max)[None, :] < L[:, None]
        pf = KernelNet.from_seqnet(self.net_).forward(x, L)[..., 0] * sc.f_std + sc.f_mean
        return float((((pf - force0) ** 2 * valid).sum(1) / L).mean())

    def fit(self, train, seed: int = 0, scaling: SequenceScaling | None = None) -> ForceModel:
        """Train ``frc`` on ``train`` (a :class:`~pourbench.data.PourDataset`)."""
        sc = scaling or SequenceScaling.from_dataset(train)
        net, log, _ = train_networks([self.task(train, seed, sc)], self.hidden, schedule=preset_schedule(self.preset),
                                     device=self.device, progress=self.progress, desc="lstm")[0]
        return self.adopt(net, log, train, sc)

    def force_env(self, z, dt: float = DT) -> LearnedForceEnv:
        """An environment whose force comes from this model, for contexts ``z`` (n, 8)."""
        if not hasattr(self, "net_"):
            raise NotFittedError("ForceModel is not fitted yet; call fit(train) first")
        return LearnedForceEnv(self.net_, self.scaling_, z, dt)


class LearnedForceEnv(Environment):
    """Force from a trained ``frc`` network (Alg. 2's simulation) for contexts ``z``, stepped
    in the compiled kernel (the same bits on every CPU, whichever kernel trained it)."""

    def __init__(self, net: SeqNet, scaling: SequenceScaling, z, dt: float = DT):
        self.net = net
        self.kernel_net = KernelNet.from_seqnet(net)
        self.scaling = scaling
        self.z = np.array(z, dtype=float, copy=True)
        self.n = self.z.shape[0]
        self.dt = dt

    def _x(self, theta):
        return self.scaling.force_inputs(np.asarray(theta, float)[:, None], self.z)[:, 0].astype(np.float32)

    def _force(self, f):
        return f[:, 0].astype(float) * self.scaling.f_std + self.scaling.f_mean

    def reset(self, theta_1):
        theta_1 = np.broadcast_to(np.asarray(theta_1, float), (self.n,))
        x = self._x(theta_1)
        self._state = self.kernel_net.initial_state(x)
        return self._force(self.kernel_net.step(x, *self._state))

    def step(self, theta):
        return self._force(self.kernel_net.step(self._x(theta), *self._state))
