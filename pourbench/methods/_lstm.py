"""The paper's force-feedback LSTM system: ``vel``, ``stp`` and ``frc``.

Each network is an LSTM with 16 units and a fully connected output, with its initial
state computed from the first input: ``c_0 = fc(x_1)``, ``h_0 = tanh(c_0)``.

* ``vel``: ``[theta_t, f_t, z] -> omega_t = theta_{t+1} - theta_t``; loss: mean over
  trials of each trial's mean squared error over its ``T_i - 1`` steps (masked by length).
* ``stp``: same input -> softmax over {continue, stop}; cross-entropy over each trial's
  ``T_i`` steps.  **Stop label** (:func:`stop_labels`): 1 once the pour is over -- over
  the demonstration's final rest, the trailing steps where the cup stays within
  ``REST_DEG`` of where it was set down (in lab v2 a person holds the cup still, upright,
  for 0.25-0.5 s before the recording ends) -- and at least the last ``stop_window``
  steps; 0 before.  A single-step label would leave one positive per ~400 negatives, and a
  fixed window at the very end of lab v1's demonstrations sat where the cup was still
  moving, so ``stp`` learned "theta went negative" instead of "the pour is over".
* ``frc``: ``[theta_t, z] -> f_t``; loss as for ``vel`` over ``T_i`` steps.

Inputs are standardised with the training set's statistics (stored with the model);
targets of ``vel`` and ``frc`` are scaled by their training standard deviation, and the
reported errors are in the data's units (deg^2 per step^2, lbf^2).
Padding follows the paper (zero for ``vel``/``frc``, last value for ``stp``); the loss
masks by length, so padding values never enter it.
Training: full batch, Adam, learning rate 0.01, computed over length buckets
(:func:`train_network`), which gives the padded full batch's loss and gradient while
skipping most padded steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from ..sim._env import Environment
from ._base import Contexts, TrajectoryGenerator

PRESETS = {
    "paper": {"vel": 4000, "stp": 2000, "frc": 2000},
    "default": {"vel": 300, "stp": 150, "frc": 150},
    "smoke": {"vel": 150, "stp": 80, "frc": 80},  # for tests on small datasets
}


class SeqNet(nn.Module):
    """LSTM + FC, with the paper's learned initial state ``c_0 = fc(x_1)``, ``h_0 = tanh(c_0)``."""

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


def _make_net(n_in: int, n_out: int, hidden: int = 16) -> SeqNet:
    return SeqNet(n_in, n_out, hidden)


@dataclass
class TrainingLog:
    loss: list
    seconds: float


def length_buckets(lengths: np.ndarray, n_buckets: int) -> list[np.ndarray]:
    """Trial indices sorted by length and cut into ``n_buckets`` groups of similar length."""
    order = np.argsort(lengths, kind="stable")
    return [b for b in np.array_split(order, max(1, min(n_buckets, lengths.size))) if b.size]


def train_network(net, x, y, lengths, kind: str, epochs: int, seed: int, lr: float = 0.01,
                  desc: str = "", progress: bool = True, buckets: int | None = None) -> TrainingLog:
    """Full-batch Adam on one network; returns the loss per epoch.

    ``kind`` is ``"regression"`` (y: (n, T)) or ``"classification"`` (y: (n, T) of 0/1).
    ``lengths``: the number of valid steps of each trial for this loss.
    ``buckets``: default one per 100 trials, at most 8 (each bucket costs one pass over
    its time steps, so small batches gain nothing from splitting).

    Each epoch is one full-batch gradient step, computed bucket by bucket: trials sorted
    by length and cut into ``buckets`` groups, each padded only to its own longest trial.
    The loss is a weighted sum over the groups, so loss and gradient equal the padded
    full batch's (``buckets=1``) while far fewer padded steps are computed; on CPU this
    is also much faster than ``pack_padded_sequence``, whose varying batch sizes cost
    ~60x here (measured in ``benchmarks/bench_lstm.py``).
    """
    import time

    from tqdm.auto import tqdm

    torch.manual_seed(seed)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    L = np.asarray(lengths)
    n = L.size
    if buckets is None:
        buckets = int(np.clip(n // 100, 1, 8))
    groups = []
    total_steps = float(np.maximum(L, 0).sum())
    for b in length_buckets(L, buckets):
        Tb = min(max(int(L[b].max()), 1), x.shape[1])
        idx = torch.as_tensor(b)
        mask = (torch.arange(Tb)[None, :] < torch.as_tensor(L[b])[:, None]).to(x.dtype)
        groups.append((x[idx, :Tb], y[idx, :Tb], mask, b.size))
    losses = []
    t0 = time.perf_counter()
    bar = tqdm(range(epochs), desc=desc, disable=not progress, leave=False, mininterval=0.5)
    for _ in bar:
        opt.zero_grad()
        total = 0.0
        for xb, yb, mask, nb in groups:
            out = net(xb)
            if kind == "regression":
                err = (out[..., 0] - yb) ** 2
                per = (err * mask).sum(1) / mask.sum(1).clamp(min=1)
                part = per.sum() / n
            else:
                logp = torch.log_softmax(out, dim=-1)
                nll = -logp.gather(-1, yb[..., None].long())[..., 0]
                # the paper sums over steps and trials; the mean over valid steps has the
                # same minimiser and keeps Adam's step independent of the data's size
                part = (nll * mask).sum() / total_steps
            part.backward()
            total += float(part.detach())
        opt.step()
        losses.append(total)
        bar.set_postfix(loss=f"{total:.4g}", refresh=False)
    return TrainingLog(losses, time.perf_counter() - t0)


REST_DEG = 0.5


def stop_labels(theta: np.ndarray, lengths: np.ndarray, min_window: int) -> np.ndarray:
    """Stop labels ``(n, T)``: 1 over each trial's final rest (see the module docstring)."""
    n, T = theta.shape
    t = np.arange(T)[None, :]
    valid = t < lengths[:, None]
    final = theta[np.arange(n), lengths - 1][:, None]
    moving = valid & (np.abs(theta - final) > REST_DEG)
    # the first step after the last one that moved
    last_move = np.where(moving.any(1), T - 1 - np.argmax(moving[:, ::-1], axis=1), -1)
    start = np.minimum(last_move + 1, lengths - min_window)
    return ((t >= start[:, None]) & valid).astype(np.int64)


class LSTMGenerator(TrajectoryGenerator):
    """The paper's system (``vel`` + ``stp``, and ``frc`` for the learned environment).

    Parameters
    ----------
    preset : {"default", "paper", "smoke"}
        Epochs for vel / stp / frc (``paper``: 4000 / 2000 / 2000).
    epochs : dict, optional
        Override the preset's epochs, e.g. ``{"vel": 500}``.
    hidden : int
        LSTM units (the paper: 16).
    stop_window : int
        The fewest steps at the end of each demonstration labelled "stop" (the label
        covers the whole final rest when that is longer).
    train_frc : bool
        Also train ``frc`` (needed for :meth:`force_env`).
    progress : bool
        Show a progress bar per network.
    """

    name = "lstm"
    uses_force_feedback = True

    def __init__(self, preset: str = "default", epochs: dict | None = None, hidden: int = 16,
                 stop_window: int = 6, train_frc: bool = True, progress: bool = True):
        self.preset = preset
        self.epochs = epochs
        self.hidden = hidden
        self.stop_window = stop_window
        self.train_frc = train_frc
        self.progress = progress

    def _networks(self):
        return ("vel", "stp", "frc") if self.train_frc else ("vel", "stp")

    def _epochs(self):
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose one of {sorted(PRESETS)}")
        e = dict(PRESETS[self.preset])
        e.update(self.epochs or {})
        return e

    # -- data preparation ------------------------------------------------------------------
    def _inputs(self, theta, force, z, with_force=True):
        """Standardised inputs, shape (n, T, 10) or (n, T, 9)."""
        feats = [theta[..., None], force[..., None]] if with_force else [theta[..., None]]
        zz = np.broadcast_to(z[:, None, :], theta.shape + (z.shape[1],))
        x = np.concatenate(feats + [zz], axis=-1)
        mu, sd = (self.x_mean_, self.x_std_) if with_force else (self.xf_mean_, self.xf_std_)
        return (x - mu) / sd

    def fit(self, train, seed: int = 0):
        epochs = self._epochs()
        L = train.lengths
        valid = np.arange(train.t_max)[None, :] < L[:, None]
        th, f, z = train.theta, train.force, train.context
        raw = np.concatenate([th[valid][:, None], f[valid][:, None], np.repeat(z, L, axis=0)], axis=1)
        self.x_mean_ = raw.mean(0)
        sd = raw.std(0)
        self.x_std_ = np.where(sd > 1e-9, sd, 1.0)
        keep = [0] + list(range(2, raw.shape[1]))
        self.xf_mean_, self.xf_std_ = self.x_mean_[keep], self.x_std_[keep]
        omega = np.diff(th, axis=1)
        omega_valid = np.arange(train.t_max - 1)[None, :] < (L - 1)[:, None]
        self.omega_std_ = float(omega[omega_valid].std()) or 1.0
        self.f_mean_, self.f_std_ = float(f[valid].mean()), float(f[valid].std()) or 1.0

        f32 = torch.float32
        theta0, force0 = train.padded("theta", "zero"), train.padded("force", "zero")
        x_zero = torch.tensor(self._inputs(theta0, force0, z), dtype=f32)
        x_last = torch.tensor(self._inputs(train.padded("theta", "last"), train.padded("force", "last"), z), dtype=f32)
        x_frc = torch.tensor(self._inputs(theta0, None, z, with_force=False), dtype=f32)
        y_vel = np.zeros_like(th)
        y_vel[:, :-1] = np.where(omega_valid, omega, 0.0) / self.omega_std_
        y_stp = stop_labels(th, L, self.stop_window)
        y_frc = (force0 - self.f_mean_) / self.f_std_
        seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(3)]
        jobs = [("vel", x_zero, y_vel, L - 1, "regression", 1), ("stp", x_last, y_stp, L, "classification", 2),
                ("frc", x_frc, y_frc, L, "regression", 1)]
        # each network keeps its own seed whichever subset is trained
        wanted = set(self._networks())
        jobs, seeds = zip(*[(j, s) for j, s in zip(jobs, seeds) if j[0] in wanted])
        self.logs_, nets = {}, {}
        for (key, x, y, lengths, kind, n_out), s in zip(jobs, seeds):
            torch.manual_seed(s)
            nets[key] = _make_net(x.shape[-1], n_out, self.hidden)
            yt = torch.tensor(y, dtype=f32 if kind == "regression" else torch.int64)
            self.logs_[key] = train_network(nets[key], x, yt, lengths, kind, epochs[key], s,
                                            desc=f"lstm {key}", progress=self.progress)
        self.vel_, self.stp_, self.frc_ = nets.get("vel"), nets.get("stp"), nets.get("frc")
        errors = {}
        with torch.no_grad():
            if self.vel_ is not None:
                vmask = np.arange(train.t_max)[None, :] < (L - 1)[:, None]
                pred = self.vel_(x_zero)[..., 0].numpy() * self.omega_std_
                per = ((pred - y_vel * self.omega_std_) ** 2 * vmask).sum(1) / np.maximum(vmask.sum(1), 1)
                errors["vel_mse"] = float(per.mean())
                errors["stp_accuracy"] = float((self.stp_(x_last).argmax(-1).numpy() == y_stp)[valid].mean())
            if self.frc_ is not None:
                pf = self.frc_(x_frc)[..., 0].numpy() * self.f_std_ + self.f_mean_
                errors["frc_mse"] = float((((pf - force0) ** 2 * valid).sum(1) / L).mean())
        self.training_errors_ = errors
        self.fitted_ = True
        return self

    # -- generation (Alg. 1/2) ------------------------------------------------------------
    def reset(self, contexts: Contexts) -> None:
        self._check_fitted()
        self._z = np.array(contexts.z, dtype=float, copy=True)
        x1 = self._x(contexts.theta_1, contexts.f_1)
        with torch.no_grad():
            self._vel_state = self.vel_.initial_state(x1)
            self._stp_state = self.stp_.initial_state(x1)

    def _x(self, theta, f):
        x = self._inputs(np.asarray(theta, float)[:, None], np.asarray(f, float)[:, None], self._z)[:, 0]
        return torch.tensor(x, dtype=torch.float32)

    def step(self, theta_t, f_t):
        x = self._x(theta_t, f_t)
        with torch.no_grad():
            w, self._vel_state = self.vel_.step(x, self._vel_state)
            s, self._stp_state = self.stp_.step(x, self._stp_state)
        omega = w[:, 0].double().numpy() * self.omega_std_
        stop = s.argmax(-1).numpy() == 1
        return omega, stop

    def force_env(self, z) -> "LearnedForceEnv":
        """The paper's simulation: an environment whose force comes from ``frc``."""
        self._check_fitted()
        if self.frc_ is None:
            raise ValueError("this model was fitted with train_frc=False")
        return LearnedForceEnv(self, z)

    def plot_training_curves(self, path):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .._utils import atomic_path

        fig, axes = plt.subplots(1, len(self.logs_), figsize=(4 * len(self.logs_), 3.2))
        for ax, (k, log) in zip(np.atleast_1d(axes), self.logs_.items()):
            ax.plot(np.arange(1, len(log.loss) + 1), log.loss)
            ax.set(yscale="log", xlabel="epoch", ylabel="training loss (standardised)", title=k)
        fig.tight_layout()
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)


class ForceModel(LSTMGenerator):
    """Only the ``frc`` network: the learned environment for methods other than ``lstm``."""

    name = "frc"

    def __init__(self, preset: str = "default", epochs: dict | None = None, hidden: int = 16,
                 progress: bool = True):
        super().__init__(preset=preset, epochs=epochs, hidden=hidden, train_frc=True, progress=progress)

    def _networks(self):
        return ("frc",)

    def reset(self, contexts):
        raise TypeError("ForceModel only estimates force; use force_env(z)")


class LearnedForceEnv(Environment):
    """Force from a trained ``frc`` network (Alg. 2's simulation) for contexts ``z``."""

    def __init__(self, model: LSTMGenerator, z, dt: float = 1 / 60):
        self.model = model
        self.z = np.array(z, dtype=float, copy=True)
        self.n = self.z.shape[0]
        self.dt = dt

    def _x(self, theta):
        m = self.model
        x = m._inputs(np.asarray(theta, float)[:, None], None, self.z, with_force=False)[:, 0]
        return torch.tensor(x, dtype=torch.float32)

    def reset(self, theta_1):
        theta_1 = np.broadcast_to(np.asarray(theta_1, float), (self.n,))
        x = self._x(theta_1)
        with torch.no_grad():
            self._state = self.model.frc_.initial_state(x)
            f, self._state = self.model.frc_.step(x, self._state)
        return f[:, 0].double().numpy() * self.model.f_std_ + self.model.f_mean_

    def step(self, theta):
        with torch.no_grad():
            f, self._state = self.model.frc_.step(self._x(theta), self._state)
        return f[:, 0].double().numpy() * self.model.f_std_ + self.model.f_mean_
