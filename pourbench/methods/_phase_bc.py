"""A learned force-feedback policy that pours: behaviour cloning with a learned phase switch.

Why not a sequence model.  The paper's LSTM copies the motion it sees (docs/results.md,
"why the LSTM fails in closed loop"): every state without motion is a fixed point of its
closed loop, and a pour has two such states, the start and the turnaround, where the
demonstrations pause.  This policy cannot copy:

* **no motion history**: a feed-forward network maps the *current* state to the rotation
  velocity (the copycat remedy of limiting what the input carries, Wen et al. 2020);
* **an explicit progress input**: the poured fraction the smoothed force shows,
  ``q = (f_init - f) / (f_init - f_final)``, the outflow it shows (``dq/dt``), the tilt
  relative to the start and the time since the tilt began (seconds; never normalised by
  a trial's length, which a test trial does not give), and ``z``;
* **learned phases** (``phases="learned"``): the demonstrations are cut at their peak tilt
  into a forward part (approach, seek, regulation) and a return.  A classifier learns,
  from the same inputs, *when the demonstrators turned back*; in a rollout the first
  confident "return" latches the return phase, which the velocity network reads as an
  input (with the time since the return began).  A regression over both parts without it
  must average "tilt on" and "turn back" at the turnaround, and that average, near zero,
  is the fixed point where a per-step regression freezes;
* **action chunking** (``chunk > 1``): the network predicts the next ``chunk`` velocities
  and a rollout averages every prediction made for the current step (temporal
  ensembling, ACT, Zhao et al. 2023), so one step's state cannot stall the motion;
* **states off the demonstrations**: copies of the rows with the tilt input offset and
  targets that steer back (DART-style), and noise on the standardised ``z`` (a test
  trial's cup, container or material is one the training never saw).

The still parts are not regressed (their velocity is zero at the very states where the
motion must start): a rollout rests for a duration drawn from the training
demonstrations' rests, and once set down holds for a drawn hold.  The limits the
demonstrations show are kept: the tilt stays within their largest excursion, the return
never passes upright, it latches at the latest after the longest forward part seen
(times ``1.5``), and it approaches upright at least exponentially (``return_tau``).

Everything it learns comes from the recorded demonstrations (theta and the sensed force);
the lab's physics never produces a target.

What is engineered and what is learned.  Engineered: the progress feature ``q`` and its
rate (the lab's demonstrator turns back on a straight line in exactly these two, see
docs/methods.md), the phase machine, the drawn rest and hold, and the limits above.
Learned: the velocity profile of each phase and where in (tilt, q, dq/dt, clock, z) the
demonstrators turned back.  Three controls measure what the force is worth
(``benchmarks/diagnose_phase_bc.py``):

* ``progress_input="average"``: the **force-blind twin**, trained and rolled out with
  ``q`` and ``dq/dt`` replaced by their training-average profile over the time since the
  tilt began (it can still time its pour by the clock and the context);
* ``force_input="shuffled"``: the policy as trained, fed the sensed force of the
  training demonstration with the nearest context, rescaled to this rollout's
  ``f_init`` and ``f_final`` (so its ``q`` is the donor's) and aligned on the time since
  the tilt began;
* ``progress_input="raw"``: the networks read the low-passed force and its rate in
  newtons-per-second units fixed by the training set, and ``z`` (which holds ``f_init``
  and ``f_final``), instead of ``q`` and ``dq/dt``: what the engineered feature carries.
"""

from __future__ import annotations

import zlib

import numpy as np
import torch
from torch import nn

from .. import _libm as libm
from ._base import Contexts, TrajectoryGenerator
from ._final_rest import REST_DEG
from ._phase_bc_rows import training_rows
from ._progress import poured_fraction, smoothing_gain
from ._validation import Interval, Options

N_CONTEXT = 8
Z_COLUMNS = slice(4, 4 + N_CONTEXT)  # z's columns in both networks' inputs (after tilt, q, flow, clock)
_REST, _FORWARD, _RETURN, _HOLD = 0, 1, 2, 3


def _mlp(n_in: int, hidden: int, n_out: int) -> nn.Module:
    return nn.Sequential(nn.Linear(n_in, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh(),
                         nn.Linear(hidden, n_out))


class PhaseBCPolicy(TrajectoryGenerator):
    """Feed-forward behaviour cloning on force progress, with a learned return switch.

    Parameters
    ----------
    hidden : int
        Units of each of the two hidden layers (velocity and switch networks).
    epochs : int
        Passes over the training rows (Adam, mini-batches of ``batch_size``).
    batch_size : int
    lr : float
    chunk : int
        Velocities predicted per step (1: none; > 1: action chunking with temporal
        ensembling, weights ``exp(-ensemble_decay * age)`` favouring older predictions as
        ACT does).
    ensemble_decay : float
    phases : {"learned", "none"}
        ``"none"``: one velocity network over the whole motion, no switch (the return is
        whatever it predicts; it stops once back within ``REST_DEG`` of the start).
    smooth_s : float
        Time constant of the causal low-pass on the force before ``q`` is read.
    flow_s : float
        The outflow input is ``dq/dt`` over this long.
    return_tau : float
        The return approaches upright at least as fast as this time constant (s).
    clock_input : bool
        Read the time since the tilt began (measured with ``context_noise=0.5``, seed 0:
        without it the median error on the held-out cup of the inner validation rose
        from 10.5 % to 50 %).
    context_noise : float
        Standard deviation of the noise added to the standardised ``z`` in training: test
        trials have a cup, container or material the training never saw, and a network
        that may not extrapolate sharply along ``z`` generalises to them.
    tilt_noise, copies, correction_s : float, int, float
        States off the demonstrations: ``copies`` extra copies of the rows with the tilt
        input offset (AR(1), std ``tilt_noise`` deg) and targets that steer the offset back
        within ``correction_s`` (DART-style noise injection, with the demonstration as
        the expert).  Without them a rollout that lags its demonstrations at the start
        finds states no row covers.
    row_step : int
        Train on every ``row_step``-th step of each demonstration (each copy from its own
        random first step): rows 1/60 s apart are near copies.  4 (0.6.0: 2) was chosen on
        the development draw (lab 1, docs/results.md) for its cost: a third to a half of
        the fitting time, at a mean W1-ratio of 0.164 there against every second step's 0.142.
    progress_input : {"fraction", "average", "raw"}
        What the networks read as progress: ``q`` and ``dq/dt`` from the sensed force
        (``"fraction"``), their training-average profile over the time since the tilt
        began (``"average"``: the force-blind twin), or the low-passed force and its rate,
        standardised by the training set's mean ``f_init`` and mean drop (``"raw"``).
    force_input : {"sensed", "shuffled"}
        Which force a rollout reads: its own, or (``"shuffled"``, a control) the recorded
        force of the training demonstration with the nearest standardised context,
        rescaled to this rollout's ``f_init`` and ``f_final`` and aligned on the time since
        the tilt began (never its own force: a rollout of a training trial gets another's).
    progress : bool
        Show a progress bar over the epochs.

    Attributes
    ----------
    rest_steps_, hold_steps_ : ndarray
        The training demonstrations' still parts before and after the motion (steps).
    max_forward_s_, max_excursion_ : float
    training_errors_ : dict
        Per-step velocity MSE ((deg/step)^2) of the fitted network on its training rows,
        beside the copy-the-last-velocity baseline, and the switch's accuracy.
    n_skipped_ : int
        Demonstrations left out (no motion, or a second pour after the peak).
    """

    name = "phase-bc"
    _tags = {"force_feedback": True, "stochastic": True, "requires_torch": True, "values_across_cpus": "tolerance",
             "cost": "heavy", "harness_defaults": {"progress": False}, "result_neutral_params": ("progress",)}
    _parameter_constraints = {
        "hidden": [Interval(int, 1, 1024)], "epochs": [Interval(int, 1, 10_000)],
        "batch_size": [Interval(int, 1, None)], "lr": [Interval(float, 0, 1, "right")],
        "chunk": [Interval(int, 1, 120)], "ensemble_decay": [Interval(float, 0, None)],
        "phases": [Options({"learned", "none"})], "smooth_s": [Interval(float, 0, 10)],
        "flow_s": [Interval(float, 0, 10, "right")], "return_tau": [Interval(float, 0, 10, "right")],
        "context_noise": [Interval(float, 0, None)], "tilt_noise": [Interval(float, 0, 90)], "clock_input": [bool],
        "copies": [Interval(int, 0, 20)], "row_step": [Interval(int, 1, 60)],
        "correction_s": [Interval(float, 0, 10, "right")],
        "progress_input": [Options({"fraction", "average", "raw"})],
        "force_input": [Options({"sensed", "shuffled"})], "progress": [bool]}

    @classmethod
    def get_test_params(cls):
        return [{"epochs": 1, "hidden": 16}, {"epochs": 1, "hidden": 8, "chunk": 4, "phases": "none"},
                {"epochs": 1, "hidden": 8, "progress_input": "average"},
                {"epochs": 1, "hidden": 8, "progress_input": "raw"}]

    def __init__(self, hidden: int = 64, epochs: int = 12, batch_size: int = 1024, lr: float = 3e-3,
                 chunk: int = 10, ensemble_decay: float = 0.01, phases: str = "learned", smooth_s: float = 0.1,
                 flow_s: float = 0.25, return_tau: float = 0.5, context_noise: float = 2.0,
                 clock_input: bool = True, tilt_noise: float = 3.0, copies: int = 2, correction_s: float = 0.3,
                 row_step: int = 4, progress_input: str = "fraction",
                 force_input: str = "sensed", progress: bool = True):
        self.hidden = hidden
        self.epochs = epochs
        self.batch_size = batch_size
        self.lr = lr
        self.chunk = chunk
        self.ensemble_decay = ensemble_decay
        self.phases = phases
        self.smooth_s = smooth_s
        self.flow_s = flow_s
        self.return_tau = return_tau
        self.context_noise = context_noise
        self.clock_input = clock_input
        self.tilt_noise = tilt_noise
        self.copies = copies
        self.correction_s = correction_s
        self.row_step = row_step
        self.progress_input = progress_input
        self.force_input = force_input
        self.progress = progress

    # -- the inputs, the same function for training rows and rollouts ----------------------
    def _state(self, rel, q, flow, clock_s, z_std):
        """``(n, 4 + 8)`` inputs of the switch: tilt, progress, outflow, clock, context."""
        clock_s = clock_s if self.clock_input else np.zeros_like(rel)
        return np.column_stack([rel / 90.0, q, flow, clock_s / 5.0, z_std]).astype(np.float32)

    def _velocity_input(self, state, returning, return_s):
        if self.phases == "none":
            return state
        return np.column_stack([state, returning, return_s / 2.0]).astype(np.float32)

    def _signal(self, f_smooth, z, fitted=None):
        """The progress signal read from the smoothed force: ``q``, or (``progress_input="raw"``)
        the force itself, centred and scaled by training-set constants (``fitted``'s, default
        the fitted ones; never this trial's)."""
        if self.progress_input == "raw":
            fitted = fitted or {"force_center_": self.force_center_, "force_scale_": self.force_scale_}
            return (np.asarray(f_smooth, float) - fitted["force_center_"]) / fitted["force_scale_"]
        return poured_fraction(f_smooth, z)

    def _z_std(self, z):
        return (np.asarray(z, float) - self.z_mean_) / self.z_scale_

    def fit(self, train, seed: int = 0):
        self.dt_ = float(train.dt)
        self.z_mean_ = train.context.mean(0)
        self.z_scale_ = train.context.std(0) + 1e-9
        limits, X, V, S, W, copy_mse = training_rows(self, train, np.random.default_rng([seed, 1]))
        for name, value in limits.items():
            setattr(self, name, value)
        self.omega_scale_ = float(V[:, 0].std()) or 1.0
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        rng = np.random.default_rng(seed)
        self.velocity_net_ = _mlp(X.shape[1], self.hidden, self.chunk)
        self.switch_net_ = _mlp(S.shape[1], self.hidden, 1) if self.phases == "learned" else None
        nets = [self.velocity_net_] + ([self.switch_net_] if self.switch_net_ is not None else [])
        opt = torch.optim.Adam([p for n in nets for p in n.parameters()], lr=self.lr)
        Xt, Vt = torch.from_numpy(X), torch.from_numpy(V / self.omega_scale_)
        St, Wt = torch.from_numpy(S), torch.from_numpy(W)
        n_batches = max(1, len(X) // self.batch_size)
        epochs = range(self.epochs)
        if self.progress:
            from tqdm.auto import tqdm
            epochs = tqdm(epochs, desc=self.name, leave=False)
        for _ in epochs:
            for idx in np.array_split(rng.permutation(len(X)), n_batches):
                idx = torch.from_numpy(idx)
                x, s = Xt[idx].clone(), St[idx].clone()
                if self.context_noise > 0:
                    # a test trial's cup, container or material is one the training never saw
                    z_noise = self.context_noise * torch.randn(len(idx), N_CONTEXT, generator=gen)
                    x[:, Z_COLUMNS] += z_noise
                    s[:, Z_COLUMNS] += z_noise
                loss = nn.functional.mse_loss(self.velocity_net_(x), Vt[idx])
                if self.switch_net_ is not None:
                    loss = loss + nn.functional.binary_cross_entropy_with_logits(self.switch_net_(s)[:, 0], Wt[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
        with torch.no_grad():
            pred = self.velocity_net_(Xt)[:, 0].numpy() * self.omega_scale_
            errors = {"vel_mse": float(np.mean((pred - V[:, 0]) ** 2)), "copy_last_mse": copy_mse}
            if self.switch_net_ is not None:
                errors["switch_accuracy"] = float(np.mean((self.switch_net_(St)[:, 0].numpy() > 0) == (W > 0.5)))
        self.training_errors_ = errors
        self.seed_ = seed
        return self

    # -- generation -----------------------------------------------------------------------
    def reset(self, contexts: Contexts) -> None:
        n = contexts.n
        self._z = np.array(contexts.z, float, copy=True)
        self._z_in = self._z_std(self._z)
        self._theta_1 = np.array(contexts.theta_1, float, copy=True)
        self._f_1 = np.array(contexts.f_1, float, copy=True)
        self._dt = contexts.dt
        self._gain = smoothing_gain(contexts.dt, self.smooth_s)
        self._flow_steps = max(1, int(round(self.flow_s / contexts.dt)))
        if self.force_input == "shuffled":
            self._donor_force = self._donor_forces()
            self._f_smooth = self._donor_force[:, 0].copy()
        else:
            self._f_smooth = self._f_1.copy()
        first = (np.full(n, self.average_progress_[0]) if self.progress_input == "average"
                 else self._signal(self._f_smooth, self._z))
        self._q_past = [first] * self._flow_steps
        self._rest, self._hold = self._still_parts(contexts)
        # the return must fit before t_max: 6 time constants bring any tilt within REST_DEG
        latest = (contexts.t_max - 1) * contexts.dt - 6 * self.return_tau - self._hold * contexts.dt
        self._latest_forward = np.minimum(1.5 * self.max_forward_s_, np.maximum(latest - self._rest * contexts.dt, 0.5))
        self._phase = np.full(n, _REST)
        self._t = np.zeros(n, int)  # steps in the current phase
        self._clock = np.zeros(n)  # s since the motion began
        self._steps = np.zeros(n, int)  # steps since the motion began
        self._plan_sum = np.zeros((n, self.chunk))
        self._plan_weight = np.zeros((n, self.chunk))
        self._peak = np.zeros(n)

    def _donor_forces(self) -> np.ndarray:
        """``(n, steps)``: for each rollout the recorded force of the training demonstration
        nearest in standardised context (never one with this very context: a rollout of a
        training trial gets another's), from the step its rows start, rescaled so that its
        ``q`` under this rollout's ``f_init`` and ``f_final`` is the donor's."""
        donors_z = self._z_std(self.onset_context_)
        distance = ((self._z_in[:, None, :] - donors_z[None, :, :]) ** 2).sum(-1)
        distance[distance == 0.0] = np.inf
        donor = np.argmin(distance, axis=1)
        dz = self.onset_context_[donor]
        drop = np.maximum(self._z[:, 0] - self._z[:, 2], 1e-6)
        donor_drop = np.maximum(dz[:, 0] - dz[:, 2], 1e-6)
        return self._z[:, :1] - (dz[:, :1] - self.onset_force_[donor]) * (drop / donor_drop)[:, None]

    def _still_parts(self, contexts: Contexts) -> tuple[np.ndarray, np.ndarray]:
        """Each rollout's rest and hold (steps), drawn from the training demonstrations'
        by a generator seeded with the fit's seed and the rollout's own context, so that a
        rollout does not depend on the batch it is in or its place there."""
        rest, hold = np.empty(contexts.n, int), np.empty(contexts.n, int)
        for i in range(contexts.n):
            row = np.concatenate([contexts.z[i], [contexts.theta_1[i], contexts.f_1[i]]]).astype(np.float64)
            rng = np.random.default_rng([self.seed_, zlib.crc32(row.tobytes())])
            rest[i] = self.rest_steps_[rng.integers(self.rest_steps_.size)]
            hold[i] = self.hold_steps_[rng.integers(self.hold_steps_.size)]
        return rest, hold

    def step(self, theta_t, f_t):
        dt = self._dt
        if self.force_input == "shuffled":
            f = self._donor_force[np.arange(self._steps.size), np.minimum(self._steps, self._donor_force.shape[1] - 1)]
        else:
            f = np.asarray(f_t, float)
        self._f_smooth = self._f_smooth + self._gain * (f - self._f_smooth)
        if self.progress_input == "average":
            q = self.average_progress_[np.minimum(self._steps, self.average_progress_.size - 1)]
        else:
            q = self._signal(self._f_smooth, self._z)
        flow = (q - self._q_past.pop(0)) / (self._flow_steps * dt)
        self._q_past.append(q)
        rel = np.asarray(theta_t, float) - self._theta_1
        phase = self._phase

        start = (phase == _REST) & (self._t >= self._rest)
        phase[start], self._t[start] = _FORWARD, 0
        state = self._state(rel, q, flow, self._clock, self._z_in)
        if self.switch_net_ is not None:
            with torch.no_grad():
                turn = self.switch_net_(torch.from_numpy(state))[:, 0].numpy() > 0.0
        else:
            turn = np.zeros(rel.size, bool)
        turn = (phase == _FORWARD) & (turn | (self._clock >= self._latest_forward))
        phase[turn], self._t[turn] = _RETURN, 0
        # a new phase: the chunks predicted before it do not apply (and none are kept at rest)
        fresh = start | turn | (phase == _REST) | (phase == _HOLD)
        self._plan_sum[fresh] = 0.0
        self._plan_weight[fresh] = 0.0

        returning = (phase == _RETURN).astype(np.float32)
        x = self._velocity_input(state, returning, self._t * dt * returning)
        with torch.no_grad():
            chunk = self.velocity_net_(torch.from_numpy(x)).double().numpy() * self.omega_scale_
        # temporal ensembling: older predictions weigh exp(decay * age) more than the newest
        self._plan_sum *= libm.exp(self.ensemble_decay)
        self._plan_weight *= libm.exp(self.ensemble_decay)
        self._plan_sum += chunk
        self._plan_weight += 1.0
        omega = self._plan_sum[:, 0] / self._plan_weight[:, 0]
        self._plan_sum = np.roll(self._plan_sum, -1, axis=1)
        self._plan_weight = np.roll(self._plan_weight, -1, axis=1)
        self._plan_sum[:, -1] = 0.0
        self._plan_weight[:, -1] = 0.0

        forward = np.clip(omega, -rel, self.max_excursion_ - rel)
        back = np.clip(np.minimum(omega, -rel * dt / self.return_tau), -rel, 0.0)
        if self.phases == "none":  # no switch: the network's own output, kept in the workspace
            back = forward
        omega = np.select([phase == _FORWARD, phase == _RETURN], [forward, back], 0.0)
        moved_back = (phase == _RETURN) | ((self.phases == "none") & (phase == _FORWARD) & (self._clock > 1.0))
        self._peak = np.maximum(self._peak, rel)
        down = moved_back & (np.abs(rel + omega) < REST_DEG)
        if self.phases == "none":  # without phases "set down" needs a tilt of 5 deg or more first
            down &= self._peak >= 5.0
        phase[down], self._t[down] = _HOLD, 0
        omega = np.where(phase == _HOLD, 0.0, omega)
        stop = (phase == _HOLD) & (self._t >= self._hold)
        self._clock += np.where(phase == _REST, 0.0, dt)
        self._steps += phase != _REST
        self._t += 1
        return omega, stop
