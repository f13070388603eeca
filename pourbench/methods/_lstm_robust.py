"""``lstm-robust``: the paper's networks and inputs, trained on the states they visit.

The paper's ``vel`` and ``stp`` are trained with teacher forcing: they only ever see the
demonstrated states, so in closed loop a small error takes them where they have never
been and the error persists (exposure bias; ``results/lstm/diagnosis.md``).  This
method keeps the architecture, inputs, losses and presets, and changes what the
networks are trained on.  Three strategies (``strategy``), from what a real lab records
(no expert to query; the force of states off the demonstrations comes from the learned
``frc``, the paper's own simulation):

* ``"dagger"`` (the default): DAgger with a tracking expert.  After teacher-forced
  training, ``vel`` is run free against ``frc`` from every training trial's start for
  its demonstration's length, executing at each step a mixture of the expert's velocity
  (fraction ``beta ** round``) and its own; at each visited state the expert's label is
  the velocity that follows the demonstration and closes the gap with time constant
  ``correction_tau_s``, ``omega_t + (1 - exp(-dt / tau)) (theta_t - theta_hat_t)``,
  within the demonstrations' 99th-percentile speed; ``stp`` is labelled by the
  demonstration's clock.  Both networks are fine-tuned for
  ``dagger_epochs`` on the demonstrations plus the latest rollouts, ``iterations``
  times; each iteration is a checkpoint (the closed-loop validation picks one).
* ``"dart"``: noise injection with corrective targets: each demonstration is copied with
  a smooth random offset on the theta the networks read (AR(1), ``noise_deg``,
  ``noise_tau_s``) and ``vel``'s target becomes ``omega_t - (1 - exp(-dt / tau)) delta_t``.
* ``"noise"``: the same copies, the demonstrated velocity kept.

Which is the default was decided by the closed-loop validation on held-out training
elements (docs/design.md, section 5.4, has what each scored).
"""

from __future__ import annotations

import numpy as np
import torch

from .. import _libm as libm
from ..units import DT
from ._lstm import LSTMGenerator
from ._presets import KERNELS, RECIPE, preset_schedule
from ._training import NetworkTask, train_networks
from ._validation import Interval, Options

STRATEGIES = ("dagger", "dart", "noise")


def smooth_offsets(shape: tuple, sd: float, tau_steps: float, rng: np.random.Generator) -> np.ndarray:
    """Stationary AR(1) noise along the last axis: standard deviation ``sd``, correlation
    time ``tau_steps`` (steps)."""
    a = float(libm.exp(-1.0 / max(tau_steps, 1e-9)))
    eps = rng.standard_normal(shape) * sd * np.sqrt(1 - a * a)
    out = np.empty(shape)
    out[..., 0] = rng.standard_normal(shape[:-1]) * sd
    for t in range(1, shape[-1]):
        out[..., t] = a * out[..., t - 1] + eps[..., t]
    return out


def tracking_expert(omega_demo, theta_demo, theta, gain, v_max):
    """The demonstration's velocity plus a correction towards it, within the demonstrations'
    own speed (a person does not rotate faster to catch up): (n,) arrays -> (n,)."""
    return np.clip(omega_demo + gain * (theta_demo - theta), -v_max, v_max)


def mixed_run(vel, force_env, scaling, z, theta_demo, omega_demo, lengths, beta, gain, v_max):
    """Roll ``vel`` out against ``force_env`` from each demonstration's start for its
    length, executing ``beta`` of the expert's velocity and ``1 - beta`` of ``vel``'s at each
    step (DAgger's mixture; ``beta = 0``: the learner alone).

    Returns the visited theta, force (n, T) and the expert's labels (n, T) at those states.
    """
    n, T = theta_demo.shape
    theta = np.empty((n, T))
    force = np.empty((n, T))
    label = np.zeros((n, T))
    theta[:, 0] = theta_demo[:, 0]
    force[:, 0] = force_env.reset(theta[:, 0])
    inside = np.arange(T - 1)[None, :] < (lengths - 1)[:, None]
    with torch.no_grad():
        x = torch.tensor(scaling.inputs(theta[:, :1], force[:, :1], z)[:, 0], dtype=torch.float32)
        state = vel.initial_state(x)
        for t in range(T - 1):
            w, state = vel.step(x, state)
            learner = w[:, 0].double().numpy() * scaling.omega_std
            label[:, t] = np.where(inside[:, t], tracking_expert(omega_demo[:, t], theta_demo[:, t], theta[:, t],
                                                                 gain, v_max), 0.0)
            executed = np.where(inside[:, t], beta * label[:, t] + (1 - beta) * learner, learner)
            theta[:, t + 1] = theta[:, t] + executed
            force[:, t + 1] = force_env.step(theta[:, t + 1])
            x = torch.tensor(scaling.inputs(theta[:, t + 1:t + 2], force[:, t + 1:t + 2], z)[:, 0],
                             dtype=torch.float32)
    return theta, force, label


class RobustLSTMGenerator(LSTMGenerator):
    """The paper's system trained to recover from its own errors (see the module docstring).

    Parameters
    ----------
    strategy : {"dagger", "dart", "noise"}
    iterations : int
        DAgger rounds.
    dagger_epochs : int
        Fine-tuning epochs of vel and stp per round.
    beta : float
        DAgger's expert share of the executed velocity in round 1 (``beta ** k`` in round k).
    correction_tau_s : float
        Time constant of the corrective target (dagger and dart), seconds.
    noise_deg, noise_tau_s : float
        The theta-input offset of dart and noise: standard deviation (deg), correlation time (s).
    preset, epochs, hidden, stop_window, train_frc, max_trials, device, progress
        As for :class:`~pourbench.methods.LSTMGenerator`.
    """

    name = "lstm-robust"
    # its DAgger rollouts run vel in torch, against its own frc; that frc's kernel is in its
    # recipe (its job keys moved when frc left torch for the compiled kernel; lstm's did not:
    # no value of an lstm job reads its own frc)
    _tags = {"checkpoint_selection": True, "values_across_cpus": "tolerance",
             "recipe": {**RECIPE, "frc_kernels": KERNELS}}
    _parameter_constraints = {
        **LSTMGenerator._parameter_constraints, "strategy": [Options(STRATEGIES)],
        "iterations": [Interval(int, 0, 100)], "dagger_epochs": [Interval(int, 1, 100_000)],
        "beta": [Interval(float, 0, 1)], "correction_tau_s": [Interval(float, 0, 100, "neither")],
        "noise_deg": [Interval(float, 0, 90)], "noise_tau_s": [Interval(float, 0, 100, "neither")]}

    @classmethod
    def get_test_params(cls):
        # beta=0.5: half the expert's velocity in the one round keeps the visited states near the
        # demos, so this briefly trained policy stops on its own whatever the CPU's last bits
        # (with beta=0 it stopped on none of the 6 check rollouts with torch's AVX2 kernels and
        # on some with its AVX-512 ones: a coin toss, not a property)
        return [{"preset": "smoke", "epochs": {"vel": 40, "stp": 20, "frc": 20}, "dagger_epochs": 10, "iterations": 1,
                 "beta": 0.5, "train_frc": False, "progress": False}]

    def __init__(self, strategy: str = "dagger", iterations: int = 2, dagger_epochs: int = 100, beta: float = 0.0,
                 correction_tau_s: float = 0.3, noise_deg: float = 1.0, noise_tau_s: float = 0.5,
                 preset: str = "default", epochs: dict | None = None, hidden: int = 16, stop_window: int = 6,
                 train_frc: bool = True, max_trials: int | None = 400, device: str = "cpu", progress: bool = True):
        super().__init__(preset=preset, epochs=epochs, hidden=hidden, stop_window=stop_window, train_frc=train_frc,
                         max_trials=max_trials, device=device, progress=progress)
        self.strategy = strategy
        self.iterations = iterations
        self.dagger_epochs = dagger_epochs
        self.beta = beta
        self.correction_tau_s = correction_tau_s
        self.noise_deg = noise_deg
        self.noise_tau_s = noise_tau_s

    def _augment(self, x_vel, y_vel, x_stp, seed):
        if self.strategy == "dagger" or self.noise_deg == 0:
            return x_vel, y_vel, x_stp
        sc = self.scaling_
        rng = np.random.default_rng([seed, 104729])
        delta = smooth_offsets(y_vel.shape, self.noise_deg, self.noise_tau_s / DT, rng)
        # offsets on padded steps never reach the loss: the networks are causal and it is masked
        xv, xs = x_vel.copy(), x_stp.copy()
        xv[..., 0] += delta / sc.x_std[0]
        xs[..., 0] += delta / sc.x_std[0]
        yv = y_vel
        if self.strategy == "dart":
            yv = y_vel - (1 - libm.exp(-DT / self.correction_tau_s)) * delta / sc.omega_std
        return np.concatenate([x_vel, xv]), np.concatenate([y_vel, yv]), np.concatenate([x_stp, xs])

    def fit(self, train, seed: int = 0):
        if self.strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {self.strategy!r}; choose one of {', '.join(STRATEGIES)}")
        if self.strategy != "dagger":
            return super().fit(train, seed)
        if self.iterations < 0 or self.dagger_epochs < 1:
            raise ValueError("iterations must be >= 0 and dagger_epochs >= 1")
        train = self._training_subset(train, seed)
        self._fit_teacher_forced(train, seed, with_frc=True)
        sc, L, z = self.scaling_, train.lengths, train.context
        x_vel, y_vel, L_vel, x_stp, y_stp, L_stp = self.training_targets(train, sc)
        theta = train.padded("theta", "last")
        valid = np.arange(train.t_max)[None, :] < L[:, None]
        gain = 1 - libm.exp(-DT / self.correction_tau_s)
        env = self.force_model_.force_env(z)
        omega_demo = y_vel * sc.omega_std
        v_max = float(np.quantile(np.abs(omega_demo[:, :-1][np.arange(train.t_max - 1)[None, :] < (L - 1)[:, None]]),
                                  0.99))
        self.checkpoints_ = [{**self.checkpoints_[-1], "dagger": 0}]
        self._checkpoint_nets = [(self.vel_, self.stp_)]
        schedule = preset_schedule(self.preset)
        for it in range(1, self.iterations + 1):
            th_hat, f_hat, label = mixed_run(self.vel_, env, sc, z, theta, omega_demo, L, self.beta ** it, gain,
                                             v_max)
            # past each demonstration's end: the padding the paper uses (zero for vel, last for stp)
            xz = sc.inputs(np.where(valid, th_hat, 0.0), np.where(valid, f_hat, 0.0), z)
            last = np.minimum(np.arange(train.t_max)[None, :], L[:, None] - 1)
            xl = sc.inputs(np.take_along_axis(th_hat, last, 1), np.take_along_axis(f_hat, last, 1), z)
            target = label / sc.omega_std
            tasks = [NetworkTask("vel", np.concatenate([x_vel, xz]).astype(np.float32),
                                 np.concatenate([y_vel, target]), np.tile(L_vel, 2), "regression", 1,
                                 self.dagger_epochs, 0, init=self.vel_, kernel=self.training_kernel()),
                     NetworkTask("stp", np.concatenate([x_stp, xl]).astype(np.float32),
                                 np.tile(y_stp, (2, 1)), np.tile(L_stp, 2), "classification", 2,
                                 self.dagger_epochs, 0, init=self.stp_, kernel=self.training_kernel())]
            (vel, log_v, _), (stp, log_s, _) = train_networks(tasks, self.hidden, schedule=schedule,
                                                               device=self.device, progress=self.progress,
                                                               desc=f"{self.name} dagger {it}")
            self.vel_, self.stp_ = vel, stp
            self.logs_[f"vel_dagger{it}"], self.logs_[f"stp_dagger{it}"] = log_v, log_s
            self.checkpoints_.append({**self.checkpoints_[0], "dagger": it})
            self._checkpoint_nets.append((vel, stp))
        self.checkpoint_ = len(self._checkpoint_nets) - 1
        self.training_errors_.update(self._training_errors(x_vel, y_vel, L_vel, x_stp, y_stp, L_stp))
        if not self.train_frc:
            self.force_model_ = None
        return self
