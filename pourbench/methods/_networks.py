"""The paper's sequence networks and how they are trained (shared by ``lstm`` and ``frc``).

Each network is an LSTM with 16 units and a fully connected output, with its initial
state computed from the first input: ``c_0 = fc(x_1)``, ``h_0 = tanh(c_0)``.

Inputs are standardised with the training set's statistics (:class:`SequenceScaling`,
stored with the model); targets of ``vel`` and ``frc`` are scaled by their training
standard deviation.  How they are trained is in :mod:`._training`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn



class SeqNet(nn.Module):
    """LSTM + FC, with the paper's learned initial state ``c_0 = fc(x_1)``, ``h_0 = tanh(c_0)``.

    ``forward(x)``: ``(n, T, n_in) -> (n, T, n_out)``; ``step(x_t, state)``: one step of a
    batch, ``(n, n_in) -> (n, n_out)``.
    """

    def __init__(self, n_in: int, n_out: int, hidden: int = 16):
        super().__init__()
        self.init = nn.Linear(n_in, hidden)
        self.lstm = nn.LSTM(n_in, hidden, batch_first=True)
        self.out = nn.Linear(hidden, n_out)

    def initial_state(self, x1):
        c0 = self.init(x1)
        return torch.tanh(c0)[None], c0[None]

    def forward(self, x):
        h, _ = self.lstm(x, self.initial_state(x[:, 0]))
        return self.out(h)

    def step(self, x_t, state):
        h, state = self.lstm(x_t[:, None], state)
        return self.out(h[:, 0]), state


@dataclass(frozen=True)
class SequenceScaling:
    """The training set's statistics: inputs ``[theta, force, z]`` (mean, sd per feature),
    the rotation velocity's and the force's scale.

    Computed over each trial's valid steps only (padding never enters).
    """

    x_mean: np.ndarray  # (10,)
    x_std: np.ndarray  # (10,)
    omega_std: float
    f_mean: float
    f_std: float

    @classmethod
    def from_dataset(cls, train) -> SequenceScaling:
        L = train.lengths
        valid = np.arange(train.t_max)[None, :] < L[:, None]
        th, f, z = train.theta, train.force, train.context
        raw = np.concatenate([th[valid][:, None], f[valid][:, None], np.repeat(z, L, axis=0)], axis=1)
        sd = raw.std(0)
        omega = np.diff(th, axis=1)
        omega_valid = np.arange(train.t_max - 1)[None, :] < (L - 1)[:, None]
        return cls(raw.mean(0), np.where(sd > 1e-9, sd, 1.0), float(omega[omega_valid].std()) or 1.0,
                   float(f[valid].mean()), float(f[valid].std()) or 1.0)

    def inputs(self, theta, force, z) -> np.ndarray:
        """Standardised ``[theta, f, z]``: theta, force (n, T), z (n, 8) -> (n, T, 10)."""
        zz = np.broadcast_to(z[:, None, :], theta.shape + (z.shape[1],))
        x = np.concatenate([theta[..., None], force[..., None], zz], axis=-1)
        return (x - self.x_mean) / self.x_std

    def force_inputs(self, theta, z) -> np.ndarray:
        """Standardised ``[theta, z]`` (``frc``'s input): (n, T), (n, 8) -> (n, T, 9)."""
        keep = [0] + list(range(2, self.x_mean.size))
        zz = np.broadcast_to(z[:, None, :], theta.shape + (z.shape[1],))
        x = np.concatenate([theta[..., None], zz], axis=-1)
        return (x - self.x_mean[keep]) / self.x_std[keep]


@dataclass
class TrainingLog:
    loss: list
    seconds: float


def plot_training_curves(logs: dict, path) -> None:
    """Training loss per epoch of each network in ``logs`` (name -> TrainingLog), as a PNG."""
    from .._plotting import save_png, subplots

    fig, axes = subplots(1, len(logs), figsize=(4 * len(logs), 3.2))
    for ax, (k, log) in zip(np.atleast_1d(axes), logs.items()):
        ax.plot(np.arange(1, len(log.loss) + 1), log.loss)
        ax.set(yscale="log", xlabel="epoch", ylabel="training loss (standardised)", title=k)
    fig.tight_layout()
    save_png(fig, path, dpi=110)
