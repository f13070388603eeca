"""The paper's force-feedback LSTM system: ``vel`` and ``stp`` read the force, and ``frc``.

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
* ``frc`` (:class:`~pourbench.methods.ForceModel`, optional): the learned environment.

The networks, their standardisation and training are in :mod:`._networks`; errors are
reported in the data's units (deg^2 per step^2, lbf^2).  Padding follows the paper (zero
for ``vel``, last value for ``stp``); the loss masks by length, so padding values never
enter it.
"""

from __future__ import annotations

import numpy as np
import torch

from ._base import Contexts, TrajectoryGenerator
from ._learned_force import ForceModel, LearnedForceEnv
from ._networks import SeqNet, SequenceScaling, TrainingLog, fit_network, plot_training_curves
from ._presets import network_seeds, preset_epochs

# models saved before the networks moved to ._networks pickled these names from here
_PICKLED_HERE = (SeqNet, TrainingLog)

REST_DEG = 0.5


def stop_labels(theta: np.ndarray, lengths: np.ndarray, min_window: int) -> np.ndarray:
    """Stop labels ``(n, T)``: 1 over each trial's final rest (see the module docstring).

    theta : ndarray, shape (n, T); lengths : ndarray, shape (n,)
    """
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

    def fit(self, train, seed: int = 0):
        epochs = preset_epochs(self.preset, self.epochs)
        seeds = network_seeds(seed)
        L = train.lengths
        valid = np.arange(train.t_max)[None, :] < L[:, None]
        sc = self.scaling_ = SequenceScaling.from_dataset(train)
        z = train.context
        x_zero = torch.tensor(sc.inputs(train.padded("theta", "zero"), train.padded("force", "zero"), z),
                              dtype=torch.float32)
        x_last = torch.tensor(sc.inputs(train.padded("theta", "last"), train.padded("force", "last"), z),
                              dtype=torch.float32)
        th = train.theta
        omega_valid = np.arange(train.t_max - 1)[None, :] < (L - 1)[:, None]
        y_vel = np.zeros_like(th)
        y_vel[:, :-1] = np.where(omega_valid, np.diff(th, axis=1), 0.0) / sc.omega_std
        y_stp = stop_labels(th, L, self.stop_window)
        self.vel_, log_vel = fit_network("vel", x_zero, y_vel, L - 1, "regression", 1, self.hidden,
                                         epochs["vel"], seeds["vel"], self.progress)
        self.stp_, log_stp = fit_network("stp", x_last, y_stp, L, "classification", 2, self.hidden,
                                         epochs["stp"], seeds["stp"], self.progress)
        self.logs_ = {"vel": log_vel, "stp": log_stp}
        with torch.no_grad():
            vmask = np.arange(train.t_max)[None, :] < (L - 1)[:, None]
            pred = self.vel_(x_zero)[..., 0].numpy() * sc.omega_std
            per = ((pred - y_vel * sc.omega_std) ** 2 * vmask).sum(1) / np.maximum(vmask.sum(1), 1)
            errors = {"vel_mse": float(per.mean()),
                      "stp_accuracy": float((self.stp_(x_last).argmax(-1).numpy() == y_stp)[valid].mean())}
        self.force_model_ = None
        if self.train_frc:
            self.force_model_ = ForceModel(self.preset, self.epochs, self.hidden, self.progress).fit(
                train, seed=seed, scaling=sc)
            self.logs_["frc"] = self.force_model_.log_
            errors["frc_mse"] = self.force_model_.training_error_
        self.training_errors_ = errors
        return self

    def __setstate__(self, state):
        # a model saved before SequenceScaling and ForceModel existed kept the statistics
        # as separate attributes and the frc network as frc_; read it into today's layout
        if "x_mean_" in state and "scaling_" not in state:
            state = dict(state)
            state["scaling_"] = SequenceScaling(state.pop("x_mean_"), state.pop("x_std_"), state.pop("omega_std_"),
                                                state.pop("f_mean_"), state.pop("f_std_"))
            for old in ("xf_mean_", "xf_std_", "fitted_"):
                state.pop(old, None)
            frc = state.pop("frc_", None)
            state["force_model_"] = None
            if frc is not None:
                fm = ForceModel(state.get("preset", "default"), state.get("epochs"), state.get("hidden", 16), False)
                fm.scaling_, fm.net_ = state["scaling_"], frc
                fm.log_ = state.get("logs_", {}).get("frc")
                fm.training_error_ = state.get("training_errors_", {}).get("frc_mse")
                state["force_model_"] = fm
        self.__dict__.update(state)

    # -- generation (Alg. 1/2) ------------------------------------------------------------
    def reset(self, contexts: Contexts) -> None:
        self._z = np.array(contexts.z, dtype=float, copy=True)
        x1 = self._x(contexts.theta_1, contexts.f_1)
        with torch.no_grad():
            self._vel_state = self.vel_.initial_state(x1)
            self._stp_state = self.stp_.initial_state(x1)

    def _x(self, theta, f):
        x = self.scaling_.inputs(np.asarray(theta, float)[:, None], np.asarray(f, float)[:, None], self._z)[:, 0]
        return torch.tensor(x, dtype=torch.float32)

    def step(self, theta_t, f_t):
        x = self._x(theta_t, f_t)
        with torch.no_grad():
            w, self._vel_state = self.vel_.step(x, self._vel_state)
            s, self._stp_state = self.stp_.step(x, self._stp_state)
        omega = w[:, 0].double().numpy() * self.scaling_.omega_std
        stop = s.argmax(-1).numpy() == 1
        return omega, stop

    def force_env(self, z) -> LearnedForceEnv:
        """The paper's simulation: an environment whose force comes from ``frc``."""
        self.check_fitted()
        if self.force_model_ is None:
            raise ValueError("this model was fitted with train_frc=False")
        return self.force_model_.force_env(z)

    def plot_training_curves(self, path) -> None:
        self.check_fitted()
        plot_training_curves(self.logs_, path)
