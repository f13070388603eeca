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

from ._base import Contexts, TrajectoryGenerator, check_is_fitted
from .. import _libm as libm
from ._learned_force import ForceModel, LearnedForceEnv
from ._lstm_kernel import KernelNet
from ._networks import SequenceScaling, plot_training_curves
from ._final_rest import stop_labels
from ._presets import (NETWORKS, PRESETS, RECIPE, VEL_TARGET_MSE, checkpoint_epochs, minibatch_recipe,
                       network_seeds, preset_epochs, preset_schedule, training_kernel)
from ._training import NetworkTask, train_networks
from ._validation import Interval, Options, Table

class LSTMGenerator(TrajectoryGenerator):
    """The paper's system (``vel`` + ``stp``, and ``frc`` for the learned environment).

    Parameters
    ----------
    preset : {"default", "paper", "smoke"}
        How the networks train.  ``paper``: 4000 / 2000 / 2000 epochs of vel / stp / frc,
        one full-batch Adam step per epoch.  ``default``: mini-batches of trials of similar
        length, gradients clipped to norm 1 (Adam; vel and stp 16 trials at lr 1e-2, frc 32
        at 5e-3: :data:`~pourbench.methods._presets.MINIBATCH`); vel trains until its
        teacher-forced error on the training trials is at most 0.005 (deg/step)^2 (the
        paper's band, 0.002-0.005), at most 300 epochs; stp 20 epochs, frc 40.  ``smoke``: short full
        batch, for tests.
    epochs : dict, optional
        Override the preset's epochs, e.g. ``{"vel": 500}``.
    hidden : int
        LSTM units (the paper: 16).
    stop_window : int
        The fewest steps at the end of each demonstration labelled "stop" (the label
        covers the whole final rest when that is longer).
    train_frc : bool
        Also train ``frc`` (needed for :meth:`force_env`).
    max_trials : int or None
        Train on at most this many trials, drawn from the fit's seed (``None``: all, as
        the paper does).
    device : str
        Where to train (``"cpu"`` or ``"cuda"``); generation always runs on the CPU.
    progress : bool
        Show a progress bar per network.

    Attributes
    ----------
    checkpoints_ : list of dict
        ``{"vel": epoch, "stp": epoch}`` of each kept checkpoint (evenly spaced over the
        epochs, :data:`~pourbench.methods._presets.N_CHECKPOINTS`); :meth:`use_checkpoint`
        switches to one.  The harness picks it by a closed-loop score on held-out
        training elements; the last one is the fully trained system.
    checkpoint_ : int
        The checkpoint in use.
    """

    name = "lstm"
    # no closed-loop checkpoint selection: the paper has none (lstm-robust keeps it); on the CPU
    # it trains and runs in the compiled kernel (._lstm_kernel), torch only drawing its initial weights
    _tags = {"force_feedback": True, "stochastic": True, "requires_torch": True, "values_across_cpus": "exact",
             "cost": "heavy", "run_options": ("preset", "device"), "recipe": RECIPE,
             # a benchmark judges in its own environment (the physics, or one frc per split shared by
             # every method), so the method's own frc is not trained there; no bars inside workers
             "harness_defaults": {"train_frc": False, "progress": False},
             "result_neutral_params": ("progress",)}
    _parameter_constraints = {"preset": [Options(PRESETS)],
                              "epochs": [Table(NETWORKS, Interval(int, 0, 100_000)), None],
                              "hidden": [Interval(int, 1, 1024)], "stop_window": [Interval(int, 1, 600)],
                              "train_frc": [bool], "max_trials": [Interval(int, 1, None), None],
                              "device": [Options({"cpu", "cuda"})], "progress": [bool]}

    @classmethod
    def get_test_params(cls):
        # the checks ask for behaviour (determinism, save/load, a stop that fires), not skill
        # (test_lstm_learns_to_pour_and_stop asks for that): 100/50 epochs stop 5 of the 6
        # check rollouts, the smoke preset's 150/80 only 2 (the kernel's bits: every CPU)
        return [{"preset": "smoke", "epochs": {"vel": 100, "stp": 50}, "train_frc": False, "progress": False}]

    def __init__(self, preset: str = "default", epochs: dict | None = None, hidden: int = 16,
                 stop_window: int = 6, train_frc: bool = True, max_trials: int | None = None, device: str = "cpu",
                 progress: bool = True):
        self.preset = preset
        self.epochs = epochs
        self.hidden = hidden
        self.stop_window = stop_window
        self.train_frc = train_frc
        self.max_trials = max_trials
        self.device = device
        self.progress = progress

    def training_targets(self, train, sc):
        """The inputs and targets of ``vel`` and ``stp``: (x_vel, y_vel, L_vel, x_stp, y_stp, L_stp)."""
        L = train.lengths
        z = train.context
        x_zero = sc.inputs(train.padded("theta", "zero"), train.padded("force", "zero"), z)
        x_last = sc.inputs(train.padded("theta", "last"), train.padded("force", "last"), z)
        th = train.theta
        omega_valid = np.arange(train.t_max - 1)[None, :] < (L - 1)[:, None]
        y_vel = np.zeros_like(th)
        y_vel[:, :-1] = np.where(omega_valid, np.diff(th, axis=1), 0.0) / sc.omega_std
        return x_zero, y_vel, L - 1, x_last, stop_labels(th, L, self.stop_window), L

    def _augment(self, x_vel, y_vel, x_stp, seed):
        """Hook for training on other states than the demonstrations' (``lstm-robust``)."""
        return x_vel, y_vel, x_stp

    def _training_subset(self, train, seed):
        if self.max_trials is None or len(train) <= self.max_trials:
            return train
        if self.max_trials < 1:
            raise ValueError(f"max_trials must be >= 1 or None, got {self.max_trials}")
        rng = np.random.default_rng([seed, 15485863])
        return train.subset(np.sort(rng.choice(len(train), self.max_trials, replace=False)))

    def fit(self, train, seed: int = 0):
        train = self._training_subset(train, seed)
        self._fit_teacher_forced(train, seed, self.train_frc)
        return self

    def training_tasks(self, train, seed: int, sc: SequenceScaling) -> list[NetworkTask]:
        """``vel``'s and ``stp``'s training tasks (with ``_augment``'s copies, checkpoints
        and seeds), as :meth:`fit` trains them (``benchmarks/bench_training.py`` times these)."""
        epochs = preset_epochs(self.preset, self.epochs)
        seeds = network_seeds(seed)
        target = VEL_TARGET_MSE.get(self.preset)
        x_vel, y_vel, L_vel, x_stp, y_stp, L_stp = self.training_targets(train, sc)
        xa_vel, ya_vel, xa_stp = self._augment(x_vel, y_vel, x_stp, seed)
        reps = xa_vel.shape[0] // x_vel.shape[0]
        ck = {k: checkpoint_epochs(epochs[k]) for k in ("vel", "stp")}
        # the loss is in units of omega_std^2; 0.9: an epoch's mean loss is taken while the
        # weights still move, a little above the error the network ends the epoch with; the
        # stop is confirmed on the final weights (at lr 1e-2 their error can be above the mean)
        target_loss = None if target is None else 0.9 * target / sc.omega_std ** 2
        confirm_loss = None if target is None else 0.99 * target / sc.omega_std ** 2  # float32 vs 64 margin
        schedule = preset_schedule(self.preset)
        (vel_batch, vel_lr), (stp_batch, stp_lr) = (minibatch_recipe(k, schedule) for k in ("vel", "stp"))
        kernel = self.training_kernel()
        return [NetworkTask("vel", xa_vel.astype(np.float32), ya_vel, np.tile(L_vel, reps), "regression", 1,
                            epochs["vel"], seeds["vel"], checkpoints=ck["vel"], target_loss=target_loss,
                            confirm_loss=confirm_loss, batch_trials=vel_batch, lr=vel_lr, kernel=kernel),
                NetworkTask("stp", xa_stp.astype(np.float32), np.tile(y_stp, (reps, 1)), np.tile(L_stp, reps),
                            "classification", 2, epochs["stp"], seeds["stp"], checkpoints=ck["stp"],
                            batch_trials=stp_batch, lr=stp_lr, kernel=kernel)]

    def training_kernel(self) -> str:
        """How ``vel`` and ``stp`` train: the compiled kernel on the CPU (:mod:`._lstm_kernel`,
        the same bits on every CPU), torch on CUDA."""
        return training_kernel(self.device)

    def _fit_teacher_forced(self, train, seed, with_frc):
        """The paper's training: vel and stp on the demonstrations (and ``_augment``'s
        copies), frc beside them when ``with_frc``."""
        self.n_train_trials_ = len(train)
        sc = self.scaling_ = SequenceScaling.from_dataset(train)
        x_vel, y_vel, L_vel, x_stp, y_stp, L_stp = self.training_targets(train, sc)
        tasks = self.training_tasks(train, seed, sc)
        reps = tasks[0].x.shape[0] // x_vel.shape[0]
        ck = {t.key: t.checkpoints for t in tasks}
        force_model = None
        if with_frc:
            force_model = ForceModel(self.preset, self.epochs, self.hidden, self.device, self.progress)
            if reps == 1:  # trained beside vel and stp (batched on CUDA)
                tasks.append(force_model.task(train, seed, sc))
        trained = train_networks(tasks, self.hidden, schedule=preset_schedule(self.preset), device=self.device,
                                 progress=self.progress, desc=self.name)
        (vel, log_vel, snap_vel), (stp, log_stp, snap_stp) = trained[:2]
        self.logs_ = {"vel": log_vel, "stp": log_stp}
        # checkpoint i pairs vel's and stp's i-th (the same fraction of their epochs)
        self.checkpoints_ = [{"vel": int(a), "stp": int(b)} for a, b in zip(ck["vel"], ck["stp"])]
        self._checkpoint_nets = [(snap_vel.get(a, vel), snap_stp.get(b, stp))
                                 for a, b in zip(ck["vel"], ck["stp"])] or [(vel, stp)]
        self.vel_, self.stp_ = vel, stp
        self.checkpoint_ = len(self._checkpoint_nets) - 1
        errors = self._training_errors(x_vel, y_vel, L_vel, x_stp, y_stp, L_stp)
        self.force_model_ = None
        if force_model is not None:
            if len(trained) > 2:
                force_model.adopt(trained[2][0], trained[2][1], train, sc)
            else:
                force_model.fit(train, seed=seed, scaling=sc)
            self.force_model_ = force_model
            self.logs_["frc"] = force_model.log_
            errors["frc_mse"] = force_model.training_error_
        self.training_errors_ = errors

    def _training_errors(self, x_vel, y_vel, L_vel, x_stp, y_stp, L_stp) -> dict:
        """Teacher-forced errors on the (clean) training trials, in the data's units."""
        sc = self.scaling_
        vel, stp = KernelNet.from_seqnet(self.vel_), KernelNet.from_seqnet(self.stp_)
        vmask = np.arange(y_vel.shape[1])[None, :] < L_vel[:, None]
        pred = vel.forward(x_vel, L_vel)[..., 0] * sc.omega_std
        per = ((pred - y_vel * sc.omega_std) ** 2 * vmask).sum(1) / np.maximum(vmask.sum(1), 1)
        smask = np.arange(y_stp.shape[1])[None, :] < L_stp[:, None]
        hit = stp.forward(x_stp, L_stp).argmax(-1) == y_stp
        # the trivial predictor a teacher-forced error must be read against: omega_t = omega_{t-1}
        omega = y_vel * sc.omega_std
        copy = ((omega[:, 1:] - omega[:, :-1]) ** 2 * vmask[:, 1:]).sum(1) / np.maximum(vmask[:, 1:].sum(1), 1)
        return {"vel_mse": float(per.mean()), "copy_last_mse": float(copy.mean()),
                "vel_epochs": len(self.logs_["vel"].loss), "stp_accuracy": float(hit[smask].mean())}

    def use_checkpoint(self, index: int):
        """Generate with checkpoint ``index`` of :attr:`checkpoints_` (``-1``: the last)."""
        check_is_fitted(self)
        n = len(self._checkpoint_nets)
        if not -n <= index < n:
            raise IndexError(f"checkpoint {index} out of range: this model kept {n}")
        self.checkpoint_ = index % n
        self.vel_, self.stp_ = self._checkpoint_nets[self.checkpoint_]
        return self

    # -- generation (Alg. 1/2) ------------------------------------------------------------
    # generation runs the compiled kernel's step (the same bits on every CPU), whichever kernel trained
    def reset(self, contexts: Contexts) -> None:
        self._z = np.array(contexts.z, dtype=float, copy=True)
        self._vel_kernel, self._stp_kernel = KernelNet.from_seqnet(self.vel_), KernelNet.from_seqnet(self.stp_)
        x1 = self._x(contexts.theta_1, contexts.f_1)
        self._vel_state = self._vel_kernel.initial_state(x1)
        self._stp_state = self._stp_kernel.initial_state(x1)

    def _x(self, theta, f):
        x = self.scaling_.inputs(np.asarray(theta, float)[:, None], np.asarray(f, float)[:, None], self._z)[:, 0]
        return x.astype(np.float32)

    def step(self, theta_t, f_t):
        x = self._x(theta_t, f_t)
        w = self._vel_kernel.step(x, *self._vel_state)
        s = self._stp_kernel.step(x, *self._stp_state).astype(float)
        omega = w[:, 0].astype(float) * self.scaling_.omega_std
        #: stp's probability of "stop" at the last step (for diagnostics)
        self.stop_probability_ = 1.0 / (1.0 + libm.exp(s[:, 0] - s[:, 1]))
        stop = s.argmax(-1) == 1
        return omega, stop

    def force_env(self, z) -> LearnedForceEnv:
        """The paper's simulation: an environment whose force comes from ``frc``."""
        check_is_fitted(self)
        if self.force_model_ is None:
            raise ValueError("this model was fitted with train_frc=False")
        return self.force_model_.force_env(z)

    def plot_training_curves(self, path) -> None:
        check_is_fitted(self)
        plot_training_curves(self.logs_, path)
