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

from ..sim import PourParams, PourState, advance, sensor_force
from ..units import G_SI, LAB_DT  # the demonstrations are simulated at the force sensor's 1 kHz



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

_FLOW_SEEN = 3.0  # mL/s a subject notices as flow
_MAX_TILT = 150.0
_MAX_POUR_S = 7.0
_HISTORY = 1024  # ring-buffer steps (> longest delay at 1 kHz)
_HAPTIC_DELAY_S = 0.11
_HAPTIC_SMOOTH_S = 0.25
_VISUAL_SMOOTH_S = 0.12
_WEBER_CORRELATION_S = 0.4
_SETTLE_TAU_S = 0.16  # the last part of the return slows as the cup nears the table
_AT_REST_DEG, _AT_REST_DEG_S = 0.4, 1.5
_TREMOR_HZ, _TREMOR_Q = 9.5, 3.0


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

    One loop on purpose: every 1 ms step reads and updates a dozen state arrays of the
    batch (the felt and seen signals, their delay lines, the phase of each trial, the
    physics); split into functions they would be passed around a million times per
    dataset, and the order of these updates is what makes the dataset bit-identical.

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
    rows = np.arange(n)
    rng = np.random.default_rng(policy.noise_seed)
    # 0 rest, 1 approach, 2 seek, 3 regulate, 4 return, 5 pause between two pours,
    # 6 set down (still), then done
    phase = np.zeros(n, np.int8)
    t_phase = np.zeros(n)
    arm = state.theta.copy()
    omega = np.zeros(n)
    cmd_smooth = np.zeros(n)
    flow_seen = np.zeros(n)
    felt = np.linalg.norm(sensor_force(params, state), axis=1)
    weight0 = felt * (1.0 + policy.weber * rng.standard_normal(n))
    weber_noise = policy.weber * rng.standard_normal(n)
    out_hist = np.zeros((n, _HISTORY))
    force_hist = np.repeat(felt[:, None], _HISTORY, axis=1)
    haptic_delay = int(round(_HAPTIC_DELAY_S / LAB_DT))
    seen_poured = np.zeros(n)
    stop_fraction = policy.first_stop.copy()
    regulate_t = np.zeros(n)
    end = np.full(n, steps, dtype=np.int64)
    done = np.zeros(n, bool)
    drift = np.zeros(n)
    trem_x, trem_v = np.zeros(n), np.zeros(n)
    w0 = 2 * np.pi * _TREMOR_HZ
    zeta = 1 / (2 * _TREMOR_Q)
    # white-noise intensity that gives the resonator the wanted rms: var = s^2 / (4 zeta w0^3)
    trem_drive = policy.tremor_deg * np.sqrt(4 * zeta * w0**3)
    weber_keep = np.exp(-LAB_DT / _WEBER_CORRELATION_S)
    for k in range(steps):
        # perception: what the subject sees and feels now happened a while ago
        j = (k - policy.delay_steps) % _HISTORY
        seen = np.where(k >= policy.delay_steps, out_hist[rows, j], 0.0) * policy.sight_gain
        flow_seen += (seen - flow_seen) * (LAB_DT / _VISUAL_SMOOTH_S)
        seen_poured += seen * LAB_DT
        felt += (force_hist[:, (k - haptic_delay) % _HISTORY] - felt) * (LAB_DT / _HAPTIC_SMOOTH_S)
        weber_noise = weber_noise * weber_keep + policy.weber * np.sqrt(1 - weber_keep**2) * rng.standard_normal(n)
        felt_poured = (weight0 - felt * (1.0 + weber_noise)) / G_SI * 1e6 / policy.rho_nominal  # mm^3
        judged = policy.haptic_weight * felt_poured + (1 - policy.haptic_weight) * seen_poured
        t_phase += LAB_DT
        theta = arm

        go = (phase == 0) & (t_phase >= policy.rest)
        phase[go], t_phase[go] = 1, 0.0
        sought = (phase == 1) & (theta >= policy.approach_angle)
        phase[sought], t_phase[sought] = 2, 0.0
        noticed = ((phase == 1) | (phase == 2)) & (flow_seen > _FLOW_SEEN * 1000)
        phase[noticed], t_phase[noticed] = 3, 0.0
        regulate_t += np.where(phase == 3, LAB_DT, 0.0)
        enough = judged + policy.lead * flow_seen >= stop_fraction * policy.target_mm3
        finish = ((phase == 3) & (enough | (regulate_t > _MAX_POUR_S))) | ((phase == 2) & (theta > _MAX_TILT))
        phase[finish], t_phase[finish] = 4, 0.0
        # a two-pour trial stops early, lowers the cup part way, waits, and pours again
        lowered = (phase == 4) & (stop_fraction < 1.0) & (theta <= policy.approach_angle - 15.0)
        phase[lowered], t_phase[lowered] = 5, 0.0
        again = (phase == 5) & (t_phase >= policy.pause_s)
        phase[again], t_phase[again] = 1, 0.0
        stop_fraction = np.where(again, 1.0, stop_fraction)
        down = (phase == 4) & (np.abs(theta) < _AT_REST_DEG) & (np.abs(omega) < _AT_REST_DEG_S)
        phase[down], t_phase[down] = 6, 0.0
        finished = (phase == 6) & (t_phase >= policy.hold) & ~done
        end[finished] = k
        done |= finished

        cmd = np.zeros(n)
        cmd = np.where(phase == 1, policy.approach_speed, cmd)
        cmd = np.where(phase == 2, policy.seek_speed, cmd)
        regulate = 0.5 * policy.seek_speed + policy.gain * (policy.target_flow - flow_seen)
        regulate = np.minimum(np.maximum(regulate, -30.0), 45.0)
        pausing = (regulate_t >= policy.pause_at) & (regulate_t < policy.pause_at + policy.pause_s)
        regulate = np.where(pausing, -8.0, regulate)
        regulate = np.where(theta >= _MAX_TILT, np.minimum(regulate, 0.0), regulate)
        cmd = np.where(phase == 3, regulate, cmd)
        # the return slows as the cup nears the table and lands without overshoot
        # the aim is where the arm will be once its lag has caught up, so it lands without
        # overshooting below upright
        ahead = theta + omega * policy.motor_tau
        settle = np.clip(ahead / _SETTLE_TAU_S, -policy.return_speed, policy.return_speed)
        cmd = np.where(phase == 4, -settle, cmd)
        holding = (phase >= 1) & (phase <= 5)
        drift += -drift * (LAB_DT / 1.0) + policy.drift_deg_s * np.sqrt(2 * LAB_DT / 1.0) * rng.standard_normal(n)
        cmd = cmd + np.where(holding & (phase != 4), drift, 0.0)
        # two cascaded lags (critically damped): the arm's acceleration stays continuous
        cmd_smooth += (cmd - cmd_smooth) * (LAB_DT / (0.5 * policy.motor_tau))
        omega += (cmd_smooth - omega) * (LAB_DT / (0.5 * policy.motor_tau))
        settled = phase >= 6
        omega = np.where(settled, 0.0, omega)
        cmd_smooth = np.where(settled, 0.0, cmd_smooth)
        arm = arm + omega * LAB_DT
        # tremor: noise-driven resonator at 8-12 Hz, on while the hand holds the cup up
        trem_v += (-2 * zeta * w0 * trem_v - w0 * w0 * trem_x) * LAB_DT \
            + trem_drive * np.sqrt(LAB_DT) * rng.standard_normal(n)
        trem_x += trem_v * LAB_DT
        fade = np.minimum(np.abs(arm) / 3.0, 1.0) * ~settled

        advance(params, state, arm + trem_x * fade, LAB_DT)
        theta_log[:, k] = state.theta
        f = sensor_force(params, state)
        force_log[:, k] = f
        out_hist[:, k % _HISTORY] = state.outflow
        force_hist[:, k % _HISTORY] = np.linalg.norm(f, axis=1)
        if done.all():
            theta_log, force_log = theta_log[:, : k + 1], force_log[:, : k + 1]
            break
    return theta_log, force_log, end, state
