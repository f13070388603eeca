"""The demonstrators' 1 kHz loop, compiled: perception, phases, the arm, then the physics.

One loop on purpose: every 1 ms step reads and updates a dozen state values of a trial
(the felt and seen signals, their delay lines, the phase, the arm, the physics); the order
of these updates is what makes the dataset bit-identical.  Each trial's step depends on
its own state only, so the batch is looped per trial inside each step; the physics is the
compiled step of :mod:`pourbench.sim` (the same operations as its array code).  The noise
arrives pre-drawn (``noise[k, 0/1/2]``: the Weber, drift and tremor draws of step ``k``),
in the order the array version of this loop drew it, so the dataset's hash did not change
when the loop was compiled (25 s -> ~2 s for the default lab; ``tests/test_lab.py`` pins
the hash).  The policies themselves are described in :mod:`._demonstrator`.
"""

from __future__ import annotations

import numba
import numpy as np

from ..sim._kernels import S_ALPHA, S_OMEGA, S_OUTFLOW, S_THETA, advance_one, force_norm, force_one
from ..units import G_SI, LAB_DT

_FLOW_SEEN = 3.0  # mL/s a subject notices as flow
_MAX_TILT = 150.0
_MAX_POUR_S = 7.0
_VISUAL_SMOOTH_S = 0.12
_HAPTIC_SMOOTH_S = 0.25
_SETTLE_TAU_S = 0.16  # the last part of the return slows as the cup nears the table
_AT_REST_DEG, _AT_REST_DEG_S = 0.4, 1.5

#: the per-trial policy arrays the loop reads, after ``delay_steps`` (in this order)
_POLICY_FIELDS = ("sight_gain", "weber", "rest", "approach_angle", "lead", "target_mm3", "pause_s", "hold",
                  "approach_speed", "seek_speed", "gain", "target_flow", "pause_at", "motor_tau", "return_speed",
                  "drift_deg_s", "rho_nominal", "haptic_weight")


@numba.njit(cache=True, nogil=True, fastmath=False)
def demonstrator_steps(k0, noise, trial, constants, loop_state, any_chunked, P, level, full, retained, chunk_sizes,
                       chunk_seconds, S, theta_log, force_log):
    """Steps ``k0 ..`` (one per row of ``noise``) of every trial; returns ``(k, done)``:
    the next step, and whether every trial finished (its logs then end at ``k``)."""
    (delay_steps, sight_gain, weber, rest, approach_angle, lead, target_mm3, pause_s, hold, approach_speed,
     seek_speed, gain, target_flow, pause_at, motor_tau, return_speed, drift_deg_s, rho_nominal, haptic_weight,
     trem_drive, weight0) = trial
    haptic_delay, weber_keep, c_weber, c_drift, c_trem_v, c_trem_x, sqrt_dt = constants
    (phase, t_phase, arm, omega, cmd_smooth, flow_seen, felt, weber_noise, out_hist, force_hist, seen_poured,
     stop_fraction, regulate_t, end, done, drift, trem_x, trem_v) = loop_state
    n = arm.size
    history = out_hist.shape[1]
    buf_half = np.empty(16)
    buf_one = np.empty(16)
    for b in range(noise.shape[0]):
        k = k0 + b
        for i in range(n):
            # perception: what the subject sees and feels now happened a while ago
            seen = (out_hist[i, (k - delay_steps[i]) % history] if k >= delay_steps[i] else 0.0) * sight_gain[i]
            flow_seen[i] += (seen - flow_seen[i]) * (LAB_DT / _VISUAL_SMOOTH_S)
            seen_poured[i] += seen * LAB_DT
            felt[i] += (force_hist[i, (k - haptic_delay) % history] - felt[i]) * (LAB_DT / _HAPTIC_SMOOTH_S)
            weber_noise[i] = weber_noise[i] * weber_keep + weber[i] * c_weber * noise[b, 0, i]
            felt_poured = (weight0[i] - felt[i] * (1.0 + weber_noise[i])) / G_SI * 1e6 / rho_nominal[i]  # mm^3
            judged = haptic_weight[i] * felt_poured + (1 - haptic_weight[i]) * seen_poured[i]
            t_phase[i] += LAB_DT
            theta = arm[i]
            ph = phase[i]
            if ph == 0 and t_phase[i] >= rest[i]:
                ph, t_phase[i] = 1, 0.0
            if ph == 1 and theta >= approach_angle[i]:
                ph, t_phase[i] = 2, 0.0
            if (ph == 1 or ph == 2) and flow_seen[i] > _FLOW_SEEN * 1000:
                ph, t_phase[i] = 3, 0.0
            regulate_t[i] += LAB_DT if ph == 3 else 0.0
            enough = judged + lead[i] * flow_seen[i] >= stop_fraction[i] * target_mm3[i]
            if (ph == 3 and (enough or regulate_t[i] > _MAX_POUR_S)) or (ph == 2 and theta > _MAX_TILT):
                ph, t_phase[i] = 4, 0.0
            # a two-pour trial stops early, lowers the cup part way, waits, and pours again
            if ph == 4 and stop_fraction[i] < 1.0 and theta <= approach_angle[i] - 15.0:
                ph, t_phase[i] = 5, 0.0
            if ph == 5 and t_phase[i] >= pause_s[i]:
                ph, t_phase[i] = 1, 0.0
                stop_fraction[i] = 1.0
            if ph == 4 and abs(theta) < _AT_REST_DEG and abs(omega[i]) < _AT_REST_DEG_S:
                ph, t_phase[i] = 6, 0.0
            if ph == 6 and t_phase[i] >= hold[i] and not done[i]:
                end[i] = k
                done[i] = True
            phase[i] = ph

            cmd = 0.0
            if ph == 1:
                cmd = approach_speed[i]
            elif ph == 2:
                cmd = seek_speed[i]
            elif ph == 3:
                regulate = 0.5 * seek_speed[i] + gain[i] * (target_flow[i] - flow_seen[i])
                regulate = min(max(regulate, -30.0), 45.0)
                if regulate_t[i] >= pause_at[i] and regulate_t[i] < pause_at[i] + pause_s[i]:
                    regulate = -8.0
                if theta >= _MAX_TILT:
                    regulate = min(regulate, 0.0)
                cmd = regulate
            elif ph == 4:
                # the aim is where the arm will be once its lag has caught up, so it lands
                # without overshooting below upright
                ahead = theta + omega[i] * motor_tau[i]
                cmd = -min(max(ahead / _SETTLE_TAU_S, -return_speed[i]), return_speed[i])
            drift[i] += -drift[i] * (LAB_DT / 1.0) + drift_deg_s[i] * c_drift * noise[b, 1, i]
            cmd = cmd + (drift[i] if (ph >= 1 and ph <= 5 and ph != 4) else 0.0)
            # two cascaded lags (critically damped): the arm's acceleration stays continuous
            lag = LAB_DT / (0.5 * motor_tau[i])
            cmd_smooth[i] += (cmd - cmd_smooth[i]) * lag
            omega[i] += (cmd_smooth[i] - omega[i]) * lag
            settled = ph >= 6
            if settled:
                omega[i] = 0.0
                cmd_smooth[i] = 0.0
            arm[i] = arm[i] + omega[i] * LAB_DT
            # tremor: noise-driven resonator at 8-12 Hz, on while the hand holds the cup up
            trem_v[i] += (c_trem_v * trem_v[i] - c_trem_x * trem_x[i]) * LAB_DT \
                + trem_drive[i] * sqrt_dt * noise[b, 2, i]
            trem_x[i] += trem_v[i] * LAB_DT
            fade = min(abs(arm[i]) / 3.0, 1.0) * (0.0 if settled else 1.0)

            advance_one(i, arm[i] + trem_x[i] * fade, LAB_DT, any_chunked, P, level, full, retained, chunk_sizes,
                        chunk_seconds, S, buf_half, buf_one)
            theta_log[i, k] = S[S_THETA, i]
            fx, fz = force_one(i, S[S_OMEGA, i], S[S_ALPHA, i], P, S)
            force_log[i, k, 0] = fx
            force_log[i, k, 1] = 0.0
            force_log[i, k, 2] = fz
            out_hist[i, k % history] = S[S_OUTFLOW, i]
            force_hist[i, k % history] = force_norm(fx, fz)
        all_done = True
        for i in range(n):
            if not done[i]:
                all_done = False
                break
        if all_done:
            return k + 1, True
    return k0 + noise.shape[0], False
