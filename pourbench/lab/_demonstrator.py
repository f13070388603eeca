"""Human demonstrators as feedback policies on what a person senses, simulated with the physics.

A subject knows the target amount and the cup, container and material; everything else
they learn through their senses while pouring:

* the **weight** they feel: the sensed force, delayed (proprioceptive loop), low-passed,
  with multiplicative perceptual noise of a Weber fraction of a few per cent (slowly
  varying, as a judgement of heaviness is);
* the **flow** they see: the outflow delayed 150-300 ms, smoothed, and misjudged by a
  per-trial factor of tens of per cent.

The motion: rest, a quick approach to a little short of where the subject *expects* the
material to reach the lip (their own estimate from the fill level they see, learned over
their trials, wrong by several degrees), a slow seek until they see or feel flow, a
regulation of the flow they see toward a flow that suits the container and the amount,
and the return when the amount they judge poured (weight and sight combined) plus an
anticipation of what is still running reaches the target; then the cup is set down and
held still, upright.  Some trials have a correction (a pause with a small tilt back, or
a second pour after stopping early).  The arm follows the command through a critically
damped lag; physiological tremor (8-12 Hz) and a slow drift ride on top.  Nothing here
reads the physics' hidden state: the policies see only the force and the outflow
through their perception model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _libm as libm
from ..sim import PourParams, PourState, sensor_force
from ..units import LAB_DT  # the demonstrations are simulated at the force sensor's 1 kHz
from ._demonstrator_loop import _POLICY_FIELDS, demonstrator_steps



@dataclass(frozen=True)
class SubjectStyle:
    """A subject's typical behaviour; each trial draws its own values around these."""

    name: str
    approach_speed: float  # deg/s
    margin: float  # deg short of the expected flow onset
    seek_speed: float  # deg/s
    preferred_flow: float  # mL/s for a 90 mm container and 150 mL
    gain: float  # deg/s per mL/s of flow error
    delay: float  # s, visual reaction delay
    lead: float  # s of seen flow anticipated when deciding to stop
    return_speed: float  # deg/s
    motor_tau: float  # s
    rest: float  # s still before moving
    haptic_weight: float  # share of the felt weight in the judged amount (the rest: sight)


SUBJECTS: tuple[SubjectStyle, ...] = (
    SubjectStyle("S1", 85, 4.0, 12, 34, 0.15, 0.20, 0.35, 95, 0.11, 0.35, 0.75),
    SubjectStyle("S2", 110, 2.0, 16, 44, 0.22, 0.16, 0.25, 115, 0.09, 0.45, 0.55),
    SubjectStyle("S3", 60, 6.0, 8, 24, 0.11, 0.26, 0.50, 65, 0.15, 0.45, 0.85),
)

_HISTORY = 1024  # ring-buffer steps (> longest delay at 1 kHz)
_HAPTIC_DELAY_S = 0.11
_WEBER_CORRELATION_S = 0.4
_TREMOR_HZ, _TREMOR_Q = 9.5, 3.0
_NOISE_BLOCK = 1000  # steps of noise drawn at once (3 x n x 1000 doubles)


@dataclass
class PolicyParams:
    """Per-trial parameters of the demonstrators (arrays of shape (n,))."""

    theta_1: np.ndarray  # deg, where the cup rests before the pour
    approach_speed: np.ndarray
    approach_angle: np.ndarray
    seek_speed: np.ndarray
    target_flow: np.ndarray  # mm^3/s
    gain: np.ndarray  # deg/s per mm^3/s
    delay_steps: np.ndarray  # visual delay
    lead: np.ndarray
    return_speed: np.ndarray
    motor_tau: np.ndarray
    rest: np.ndarray
    hold: np.ndarray  # s held still after setting the cup down
    target_mm3: np.ndarray
    rho_nominal: np.ndarray  # what the subject believes the material weighs per volume
    haptic_weight: np.ndarray
    weber: np.ndarray  # relative sd of a weight judgement
    sight_gain: np.ndarray  # seen flow / true flow
    tremor_deg: np.ndarray  # rms of the physiological tremor
    drift_deg_s: np.ndarray  # rms of the slow drift of the commanded speed
    pause_at: np.ndarray  # s into the regulation when a pause starts (inf: none)
    pause_s: np.ndarray
    first_stop: np.ndarray  # fraction of the target at which a two-pour trial stops first (1: one pour)
    noise_seed: int


def simulate_demonstrations(params: PourParams, policy: PolicyParams, max_seconds: float = 13.0):
    """Run the demonstrators and the physics together at 1 kHz.

    The 1 ms loop is compiled (:func:`~._demonstrator_loop.demonstrator_steps`, which
    states the policies step by step); here the batch's state is set up and the noise is
    drawn, block by block, in the order the loop consumes it.

    Returns
    -------
    theta : ndarray, shape (n, n_steps)  rotation at every 1 kHz sample (deg)
    force : ndarray, shape (n, n_steps, 3)  noiseless sensor force (N), float32
    n_steps : ndarray, shape (n,)  samples until each trial ended
    state : PourState  final state (poured, spilled, remaining volume)
    """
    n = params.n
    steps = int(round(max_seconds / LAB_DT))
    state = PourState.initial(params, policy.theta_1)
    theta_log = np.zeros((n, steps))
    force_log = np.zeros((n, steps, 3), dtype=np.float32)
    rng = np.random.default_rng(policy.noise_seed)
    felt = np.linalg.norm(sensor_force(params, state), axis=1)
    weight0 = felt * (1.0 + policy.weber * rng.standard_normal(n))
    weber_noise = policy.weber * rng.standard_normal(n)
    w0 = 2 * np.pi * _TREMOR_HZ
    zeta = 1 / (2 * _TREMOR_Q)
    weber_keep = libm.exp(-LAB_DT / _WEBER_CORRELATION_S)
    # the loop's own state, in _demonstrator_loop's order: 0 rest, 1 approach, 2 seek,
    # 3 regulate, 4 return, 5 pause between two pours, 6 set down (still), then done
    z = np.zeros(n)
    loop_state = (np.zeros(n, np.int8), z.copy(), state.theta.copy(), z.copy(), z.copy(), z.copy(), felt,
                  weber_noise, np.zeros((n, _HISTORY)), np.repeat(felt[:, None], _HISTORY, axis=1), z.copy(),
                  policy.first_stop.astype(float, copy=True), z.copy(), np.full(n, steps, dtype=np.int64),
                  np.zeros(n, bool), z.copy(), z.copy(), z.copy())
    c = np.ascontiguousarray
    trial = (c(policy.delay_steps, np.int64), *(c(getattr(policy, f), float) for f in _POLICY_FIELDS),
             # white-noise intensity that gives the resonator the wanted rms: var = s^2 / (4 zeta w0^3)
             c(policy.tremor_deg * np.sqrt(4 * zeta * w0**3), float), c(weight0, float))
    constants = (int(round(_HAPTIC_DELAY_S / LAB_DT)), weber_keep, np.sqrt(1 - weber_keep**2),
                 np.sqrt(2 * LAB_DT / 1.0), -2 * zeta * w0, w0 * w0, np.sqrt(LAB_DT))
    k = 0
    while k < steps:
        # the three noises of a step, drawn as the array code drew them (weber, drift, tremor)
        block = rng.standard_normal((min(_NOISE_BLOCK, steps - k), 3, n))
        k, finished = demonstrator_steps(k, block, trial, constants, loop_state, params.any_chunked,
                                         *params.kernel_args(), state.values, theta_log, force_log)
        if finished:
            theta_log, force_log = theta_log[:, :k], force_log[:, :k]
            break
    return theta_log, force_log, loop_state[13], state
