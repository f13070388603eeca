"""Human demonstrators as feedback policies, simulated together with the physics.

Each subject rotates the cup quickly to a little short of where it expects the material
to reach the lip, seeks slowly until it sees flow, then modulates the rotation to hold a
flow that suits the receiving container and the amount, and returns upright when the
poured amount *as it perceives it* (delayed, smoothed, with a personal bias) plus an
anticipation lead reaches the target.  The cup's own rotation follows the command
through a critically damped motor lag, with a small coloured tremor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._physics import PourParams, PourState, advance, sensor_force

LAB_DT = 1e-3  # the demonstrations are simulated at the force sensor's 1 kHz


@dataclass(frozen=True)
class SubjectStyle:
    name: str
    approach_speed: float  # deg/s
    margin: float  # deg short of the expected flow onset
    seek_speed: float  # deg/s
    preferred_flow: float  # mL/s for a 90 mm container and 150 mL
    gain: float  # deg/s per mL/s of flow error
    delay: float  # s, visual reaction delay
    lead: float  # s of flow anticipated when deciding to stop
    return_speed: float  # deg/s
    motor_tau: float  # s
    rest: float  # s still before moving


SUBJECTS: tuple[SubjectStyle, ...] = (
    SubjectStyle("S1", 85, 6.0, 12, 34, 0.55, 0.22, 0.35, 95, 0.11, 0.35),
    SubjectStyle("S2", 110, 3.0, 16, 44, 0.85, 0.17, 0.25, 115, 0.09, 0.45),
    SubjectStyle("S3", 60, 9.0, 8, 24, 0.40, 0.30, 0.50, 65, 0.15, 0.45),
)

_FLOW_SEEN = 3.0  # mL/s a subject notices as flow
_MAX_TILT = 118.0
_MAX_POUR_S = 6.0
_HISTORY = 1024  # ring-buffer steps (> longest delay at 1 kHz)


@dataclass
class PolicyParams:
    """Per-trial parameters of the demonstrators (arrays of shape (n,))."""

    approach_speed: np.ndarray
    approach_angle: np.ndarray
    seek_speed: np.ndarray
    target_flow: np.ndarray  # mm^3/s
    gain: np.ndarray  # deg/s per mm^3/s
    delay_steps: np.ndarray
    lead: np.ndarray
    return_speed: np.ndarray
    motor_tau: np.ndarray
    rest: np.ndarray
    target_mm3: np.ndarray
    perception_bias: np.ndarray
    tremor_seed: int


def simulate_demonstrations(params: PourParams, policy: PolicyParams, max_seconds: float = 13.0):
    """Run the demonstrators and the physics together at 1 kHz.

    Returns
    -------
    theta : ndarray, shape (n, n_steps)  rotation at every 1 kHz sample (deg)
    force : ndarray, shape (n, n_steps, 3)  noiseless sensor force (N), float32
    n_steps : ndarray, shape (n,)  samples until each trial ended
    state : PourState  final state (poured, spilled, remaining volume)
    """
    n = params.n
    steps = int(round(max_seconds / LAB_DT))
    state = PourState.initial(params, 0.0)
    theta_log = np.zeros((n, steps))
    force_log = np.zeros((n, steps, 3), dtype=np.float32)
    phase = np.zeros(n, np.int8)
    t_phase = np.zeros(n)
    omega = np.zeros(n)
    cmd_smooth = np.zeros(n)
    flow_seen = np.zeros(n)
    out_hist = np.zeros((n, _HISTORY))
    poured_hist = np.zeros((n, _HISTORY))
    rows = np.arange(n)
    end = np.full(n, steps, dtype=np.int64)
    done = np.zeros(n, bool)
    rng = np.random.default_rng(policy.tremor_seed)
    tremor = np.zeros(n)
    filt = LAB_DT / 0.2  # perception smooths what it sees over ~0.2 s
    for k in range(steps):
        theta = state.theta
        # what the subject sees now happened delay_steps ago
        j = (k - policy.delay_steps) % _HISTORY
        seen_out = np.where(k >= policy.delay_steps, out_hist[rows, j], 0.0)
        seen_poured = np.where(k >= policy.delay_steps, poured_hist[rows, j], 0.0)
        flow_seen += (seen_out - flow_seen) * filt
        t_phase += LAB_DT

        cmd = np.zeros(n)
        # 0 rest -> 1 approach -> 2 seek -> 3 regulate -> 4 return -> 5 settle
        go = (phase == 0) & (t_phase >= policy.rest)
        phase[go], t_phase[go] = 1, 0.0
        sought = (phase == 1) & (theta >= policy.approach_angle)
        phase[sought], t_phase[sought] = 2, 0.0
        seen = (phase == 2) & (flow_seen > _FLOW_SEEN * 1000)
        phase[seen], t_phase[seen] = 3, 0.0
        perceived_total = seen_poured * policy.perception_bias + policy.lead * flow_seen
        finish = ((phase == 3) & ((perceived_total >= policy.target_mm3) | (t_phase > _MAX_POUR_S))) | (
            (phase == 2) & (theta > _MAX_TILT))
        phase[finish], t_phase[finish] = 4, 0.0
        upright = (phase == 4) & (theta <= 0.8)
        phase[upright], t_phase[upright] = 5, 0.0
        finished = (phase == 5) & (t_phase >= 0.45) & ~done
        end[finished] = k
        done |= finished

        cmd = np.where(phase == 1, policy.approach_speed, cmd)
        cmd = np.where(phase == 2, policy.seek_speed, cmd)
        regulate = 0.5 * policy.seek_speed + policy.gain * (policy.target_flow - flow_seen)
        regulate = np.clip(regulate, -30.0, 45.0)
        regulate = np.where(theta >= _MAX_TILT, np.minimum(regulate, 0.0), regulate)
        cmd = np.where(phase == 3, regulate, cmd)
        slow_down = np.clip(theta / 25.0 + 0.15, 0.15, 1.0)
        cmd = np.where(phase == 4, -policy.return_speed * slow_down, cmd)
        cmd = np.where(phase == 5, -5.0 * theta, cmd)
        # coloured tremor (Ornstein-Uhlenbeck, ~0.1 s correlation), absent at rest
        tremor += -tremor * (LAB_DT / 0.1) + 6.0 * np.sqrt(LAB_DT) * rng.standard_normal(n)
        cmd = cmd + np.where((phase >= 1) & (phase <= 4), tremor, 0.0)
        # two cascaded lags (critically damped): the arm's acceleration stays continuous
        cmd_smooth += (cmd - cmd_smooth) * (LAB_DT / (0.5 * policy.motor_tau))
        omega += (cmd_smooth - omega) * (LAB_DT / (0.5 * policy.motor_tau))
        omega = np.where(done, 0.0, omega)

        advance(params, state, theta + omega * LAB_DT, LAB_DT)
        theta_log[:, k] = state.theta
        force_log[:, k] = sensor_force(params, state)
        out_hist[:, k % _HISTORY] = state.outflow
        poured_hist[:, k % _HISTORY] = state.in_container + state.spilled
        if done.all():
            theta_log, force_log = theta_log[:, : k + 1], force_log[:, : k + 1]
            break
    return theta_log, force_log, end, state
