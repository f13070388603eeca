"""phase-bc's training rows, cut from the recorded demonstrations.

Each demonstration is cut at its peak tilt into a forward part and a return
(:func:`segments`; one that never pours, or pours twice, is left out), and every step of
both parts is a row: the policy's inputs, the next ``chunk`` velocities, the switch's
label (returning or not).  Copies of the rows with the tilt input offset by an AR(1)
noise (:func:`tilt_offsets`) carry targets that steer back (DART-style), so a rollout
off the demonstrations finds rows near it.  Nothing here is fitted: the policy's
``fit`` trains its networks on what :func:`training_rows` returns.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from .. import _libm as libm
from ._final_rest import stop_labels
from ._progress import flow_rate, lowpass, poured_fraction, smoothing_gain

ONSET_DEG = 0.1  # the motion has begun (the tracker's noise at rest is ~0.02 deg)
LEAD_STEPS = 3  # training rows start this many steps before the tilt clears ONSET_DEG
TILT_NOISE_S = 0.5  # correlation time of the tilt offsets
SECOND_POUR_DEG = 3.0  # a demonstration that tilts on by this much after its peak poured twice


def pad_last(rows: list) -> np.ndarray:
    """``(n, max length)``: each row padded with its last value."""
    out = np.empty((len(rows), max(len(r) for r in rows)))
    for k, r in enumerate(rows):
        out[k, :len(r)] = r
        out[k, len(r):] = r[-1]
    return out


def segments(train) -> list:
    """Per demonstration: motion start, peak (the return begins), set-down, or None."""
    settle = np.argmax(stop_labels(train.theta, train.lengths, 1), axis=1)
    out = []
    for i, L in enumerate(train.lengths):
        rel = train.theta[i, :L] - train.theta[i, 0]
        moving = np.flatnonzero(np.abs(rel) > ONSET_DEG)
        if moving.size == 0 or rel.max() < 5.0:
            out.append(None)
            continue
        # the force moves as the cup starts to turn, before the tilt clears the tracker's
        # noise: the rows start LEAD_STEPS earlier, where a rollout at rest starts too
        t0, peak = max(int(moving[0]) - LEAD_STEPS, 0), int(np.argmax(rel))
        after = rel[peak:]
        if np.max(after - np.minimum.accumulate(after)) > SECOND_POUR_DEG or settle[i] <= peak:
            out.append(None)
            continue
        out.append((t0, peak, int(settle[i])))
    return out


def tilt_offsets(n: int, dt: float, std: float, rng) -> np.ndarray:
    """An AR(1) offset of the tilt input (std ``std`` deg, ``TILT_NOISE_S`` correlation)."""
    keep = libm.exp(-dt / TILT_NOISE_S)
    e = rng.normal(0.0, std * np.sqrt(1 - keep ** 2), n)
    e[0] = rng.normal(0.0, std)
    return lfilter([1.0], [1.0, -keep], e)


def training_rows(policy, train, rng) -> tuple:
    """The training rows: (the fitted state they imply (the demonstrated limits, the
    progress constants), velocity inputs, velocity targets ``(rows, chunk)``, switch
    inputs, switch labels, copy-the-last-velocity MSE).  Sets nothing on ``policy``."""
    dt = float(train.dt)
    gain = smoothing_gain(dt, policy.smooth_s)
    flow_steps = max(1, int(round(policy.flow_s / dt)))
    demos = [(i, seg) for i, seg in enumerate(segments(train)) if seg is not None]
    if not demos:
        raise ValueError("phase-bc: no training demonstration with a pour (a tilt of 5 deg or more)")
    smoothed = {i: lowpass(train.force[i, :int(train.lengths[i])], gain) for i, _ in demos}
    # every demonstration's force from the step its rows start: the donors of
    # force_input="shuffled" and the source of the force-blind twin's average profile
    onset_force = pad_last([train.force[i, t0:int(train.lengths[i])] for i, (t0, _, _) in demos])
    onset_q = pad_last([poured_fraction(smoothed[i][t0:], train.context[i]) for i, (t0, _, _) in demos])
    progress = {"onset_force_": onset_force.astype(np.float32),
                "onset_context_": train.context[[i for i, _ in demos]].astype(np.float64),
                "average_progress_": onset_q.mean(0), "force_center_": float(train.context[:, 0].mean()),
                "force_scale_": float(np.maximum(train.context[:, 0] - train.context[:, 2], 1e-6).mean())}
    average = progress["average_progress_"]
    average_flow = flow_rate(average, flow_steps, dt)
    X, V, W, S, copy_err = [], [], [], [], []
    rests, holds, forward_s, peaks = [], [], [], []
    for i, (t0, peak, settle) in demos:
        L = int(train.lengths[i])
        th = train.theta[i, :L]
        z = train.context[i]
        t = np.arange(t0, settle)
        if policy.progress_input == "average":
            since = np.minimum(t - t0, average.size - 1)
            q, flow = average[since], average_flow[since]
        else:
            signal = policy._signal(smoothed[i], z, progress)
            q, flow = signal[t], flow_rate(signal, flow_steps, dt)[t]
        clock = (t - t0) * dt
        returning = (t >= peak).astype(np.float32)
        return_s = np.where(t >= peak, (t - peak) * dt, 0.0)
        z_rows = np.repeat(policy._z_std(z[None]), t.size, 0)
        omega = np.diff(th, append=th[-1])
        ahead = omega[np.minimum(t[:, None] + np.arange(policy.chunk)[None, :], L - 1)]
        offsets = [np.zeros(t.size)] + [tilt_offsets(t.size, dt, policy.tilt_noise, rng) for _ in range(policy.copies)]
        for k, offset in enumerate(offsets):
            # every row_step-th step: rows 1/60 s apart are near copies of each other
            r = slice(int(rng.integers(policy.row_step)) if k else 0, None, policy.row_step)
            state = policy._state(th[t[r]] - th[0] + offset[r], q[r], flow[r], clock[r], z_rows[r])
            X.append(policy._velocity_input(state, returning[r], return_s[r]))
            S.append(state)
            W.append(returning[r])
            # an offset tilt steers back toward the demonstration (DART without an expert)
            V.append(ahead[r] - (1.0 - libm.exp(-dt / policy.correction_s)) * offset[r, None])
        copy_err.append((omega[t] - omega[np.maximum(t - 1, 0)]) ** 2)
        rests.append(t0)
        holds.append(L - settle)
        forward_s.append((peak - t0) * dt)
        peaks.append(th[peak] - th[0])
    limits = {"rest_steps_": np.asarray(rests), "hold_steps_": np.asarray(holds),
              "max_forward_s_": float(np.max(forward_s)), "max_excursion_": float(np.max(peaks)),
              "n_skipped_": len(train) - len(rests), **progress}
    return (limits, np.concatenate(X), np.concatenate(V).astype(np.float32), np.concatenate(S),
            np.concatenate(W).astype(np.float32), float(np.mean(np.concatenate(copy_err))))
