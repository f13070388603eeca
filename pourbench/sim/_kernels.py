"""The physics step compiled with numba: one trial at a time, operation for operation.

:func:`~pourbench.sim.advance_numpy` and :func:`~pourbench.sim.sensor_force_numpy` are the
specification (array code, easy to read and to check against the design); the functions
here compute the same thing per trial in a scalar loop, in the same order of floating-point
operations, so that their results are *bit-identical* (``tests/test_kernels.py`` checks it
against the array code, and the lab's dataset hash pins it).  Why hand-written: the array
code issues ~120 numpy calls per step, which cost ~0.45 ms whatever the batch size, so
small batches (the inner validation's 60 trials, one trial in a test) were dominated by
dispatch; a compiled step costs what its arithmetic costs (``benchmarks/bench_physics.py``).

Things that keep the two bit-identical, each checked by the tests:

* ``np.radians(x)`` is ``x * (pi / 180)``; the array code's ``sin``/``cos`` are
  :mod:`pourbench._libm`'s and numba's ``math.sin``/``math.cos`` the same C library
  functions, on every CPU (numpy's own would be SVML's on AVX-512); ``sqrt`` is exact;
* numpy sums the 16 quadrature terms of a row pairwise (eight running sums, then a
  tree); :func:`_sum16` does the same;
* where the array code acts on the whole batch (``if params.chunked.any()``), the
  kernels take that batch-level flag and do the same (no-op) arithmetic on every trial;
* the outflow's quadrature is skipped where the head is zero: the array code's gives
  exactly (0, 0) there (its scale factor is 0).

The per-trial parameters travel packed in one array (``PourParams.kernel_args()``, rows
``P_*``) and the state is one array (``PourState.values``, rows ``S_*``; flags and the
piece counter stored as whole numbers), updated in place: a call with a few arrays costs
~1 us to dispatch, one with thirty costs tens.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..units import G_MM, G_SI
from ._geometry import _CHEB_W, _CHEB_X, THETA_STEP

_DEG = np.pi / 180.0
_ROOT_2G = float(np.sqrt(2.0 * G_MM))
STREAM_WIDTH_MM = 6.0  # the stream's landing spot is this wide (the array code takes it from here)
SLIDE_SPEED = float(np.sqrt(2.0 * G_MM * 10.0))  # mm/s, a chunk leaving with no liquid head
_X = np.ascontiguousarray(_CHEB_X, dtype=np.float64)
_W = np.ascontiguousarray(_CHEB_W, dtype=np.float64)
assert _X.size == 16

_jit = numba.njit(cache=True, nogil=True, fastmath=False)
# the per-trial step is inlined into its loops at numba's level (measured: as calls, the
# argument passing and reference counting of the arrays cost as much as the arithmetic)
_inline = numba.njit(cache=True, nogil=True, fastmath=False, inline="always")


@_inline
def _sum16(a):
    """numpy's pairwise sum of 16 contiguous values (eight running sums, then a tree)."""
    r0 = a[0] + a[8]
    r1 = a[1] + a[9]
    r2 = a[2] + a[10]
    r3 = a[3] + a[11]
    r4 = a[4] + a[12]
    r5 = a[5] + a[13]
    r6 = a[6] + a[14]
    r7 = a[7] + a[15]
    return ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))


@_inline
def _level(level, full, n_theta, n_frac, which, theta, volume):
    pos = min(max(theta, 0.0), 180.0) / THETA_STEP
    i0 = min(int(pos), n_theta - 2)
    wi = pos - i0
    q = math.sqrt(min(max(volume / full[which], 0.0), 1.0)) * (n_frac - 1)
    j0 = min(int(q), n_frac - 2)
    wj = q - j0
    top = level[which, i0, j0] * (1 - wj) + level[which, i0, j0 + 1] * wj
    bot = level[which, i0 + 1, j0] * (1 - wj) + level[which, i0 + 1, j0 + 1] * wj
    return top * (1 - wi) + bot * wi


@_inline
def _retained(retained, n_theta, which, theta):
    pos = min(max(theta, 0.0), 180.0) / THETA_STEP
    i0 = min(int(pos), n_theta - 2)
    w = pos - i0
    return retained[which, i0] * (1 - w) + retained[which, i0 + 1] * w


@_inline
def _opening_flow(head, R, th, buf_half, buf_one):
    """:func:`~pourbench.sim.opening_flow` for one trial: (q, jet)."""
    h = max(head, 0.0)
    if h == 0.0:  # the array code's quadrature gives exactly (0, 0) here: u_max = 0, so scale = 0
        return 0.0, 0.0
    s = max(math.sin(th * _DEG), 1e-9)
    projection = s if th < 90.0 else 1.0
    weir = h < 2.0 * R * s
    u_max = h / s if weir else 2.0 * R
    root_s = math.sqrt(s)
    for k in range(16):
        u = 0.5 * u_max * (1.0 + _X[k])
        if weir:
            width_rest = 2.0 * math.sqrt(max(2.0 * R - u, 0.0))
            rest = max(u_max - u, 0.0)
            buf_half[k] = (width_rest * root_s) * _W[k]
            buf_one[k] = (width_rest * s * math.sqrt(rest)) * _W[k]
        else:
            depth = max(h - u * s, 0.0)
            buf_half[k] = (2.0 * math.sqrt(depth)) * _W[k]
            buf_one[k] = (2.0 * depth) * _W[k]
    half = 0.5 * u_max
    scale = half * half
    i_half = scale * _sum16(buf_half)
    i_one = scale * _sum16(buf_one)
    q = projection * _ROOT_2G * i_half
    jet = _ROOT_2G * i_one / i_half if i_half > 0 else 0.0
    return q, jet


@_inline
def _caught(catch_radius, aim, drop, speed, theta):
    th = theta * _DEG
    horizontal = speed * (1.0 if theta < 90.0 else math.sin(th))
    throw = horizontal * math.sqrt(2.0 * drop / G_MM)
    offset = abs(aim + throw)
    return min(max((catch_radius - offset) / STREAM_WIDTH_MM + 0.5, 0.0), 1.0)


# rows of the packed per-trial parameters (PourParams.kernel_args) and state (PourState.values)
P_CUP, P_RIM, P_RHO, P_DISCHARGE, P_REPOSE, P_STABILITY, P_WET_HEAD, P_CHUNKED, P_CAPACITY, P_CATCH, P_AIM, \
    P_DROP, P_MASS, P_LEVER = range(14)
N_PARAMS = 14
S_THETA, S_OMEGA, S_ALPHA, S_VOLUME, S_PENDING, S_TRANSIT, S_TRANSIT_RATE, S_FLOWING, S_WET, S_CHUNK_COUNT, \
    S_OUTFLOW, S_JET_SPEED, S_IN_CONTAINER, S_SPILLED = range(14)
N_STATE = 14


@_inline
def advance_one(i, theta_new, dt, any_chunked, P, level, full, retained, chunk_sizes, chunk_seconds, S,
                buf_half, buf_one):
    """:func:`~pourbench.sim.advance_numpy` for trial ``i`` (the state ``S`` updated in place)."""
    n_theta, n_frac = level.shape[1], level.shape[2]
    cup = int(P[P_CUP, i])
    w = (theta_new - S[S_THETA, i]) / dt
    S[S_ALPHA, i] = (w - S[S_OMEGA, i]) / dt
    S[S_OMEGA, i] = w
    S[S_THETA, i] = theta_new
    transit = S[S_TRANSIT, i]
    held = S[S_VOLUME, i] - transit
    free = held - S[S_PENDING, i]
    run_tilt = theta_new - P[P_REPOSE, i]
    start_level = _level(level, full, n_theta, n_frac, cup, theta_new - P[P_STABILITY, i], free)
    fl = S[S_FLOWING, i] > 0.5 or start_level > 0
    lv = _level(level, full, n_theta, n_frac, cup, run_tilt, free)
    fl = fl and lv > 0
    S[S_FLOWING, i] = 1.0 if fl else 0.0
    wt = S[S_WET, i] > 0.5 or lv > P[P_WET_HEAD, i]
    S[S_WET, i] = 1.0 if wt else 0.0
    go = fl and wt
    q, jet = _opening_flow(lv if go else 0.0, P[P_RIM, i], run_tilt, buf_half, buf_one)
    above_lip = max(held - _retained(retained, n_theta, cup, run_tilt), 0.0)
    pend = min(S[S_PENDING, i], above_lip)
    out = min(P[P_DISCHARGE, i] * q * dt, max(above_lip - pend, 0.0)) if go else 0.0
    ch = P[P_CHUNKED, i] > 0.5
    leave = 0.0 if ch else out
    speed = max(jet, SLIDE_SPEED) if ch else jet
    if any_chunked:
        pend = pend + (out if ch else 0.0)
        idx = min(int(S[S_CHUNK_COUNT, i]), chunk_sizes.shape[1] - 1)
        size = chunk_sizes[i, idx]
        last = (held - pend) <= 1e-6
        start = ch and (transit <= 0) and ((pend >= size) or (last and (pend > 0)))
        piece = min(size, pend) if start else 0.0
        pend = pend - piece
        transit = transit + piece
        if start:
            S[S_TRANSIT_RATE, i] = piece / chunk_seconds[i, idx]
            S[S_CHUNK_COUNT, i] += 1.0
        slide = min(transit, S[S_TRANSIT_RATE, i] * dt) if ch else 0.0
        S[S_TRANSIT, i] = transit - slide
        leave = leave + slide
    S[S_PENDING, i] = pend
    S[S_VOLUME, i] = S[S_VOLUME, i] - leave
    S[S_OUTFLOW, i] = leave / dt
    js = speed if leave > 0 else 0.0
    S[S_JET_SPEED, i] = js
    caught = leave * _caught(P[P_CATCH, i], P[P_AIM, i], P[P_DROP, i], js, theta_new)
    room = max(P[P_CAPACITY, i] - S[S_IN_CONTAINER, i], 0.0)
    kept = min(caught, room)
    S[S_IN_CONTAINER, i] = S[S_IN_CONTAINER, i] + kept
    S[S_SPILLED, i] = S[S_SPILLED, i] + (leave - kept)


@_inline
def force_one(i, w_deg, a_deg, P, S):
    """:func:`~pourbench.sim.sensor_force_numpy` for trial ``i``: (fx, fz) in newtons."""
    theta = S[S_THETA, i]
    th = theta * _DEG
    w = w_deg * _DEG
    a = a_deg * _DEG
    rho = P[P_RHO, i]
    mass = (P[P_MASS, i] + rho * S[S_VOLUME, i] / 1000.0) / 1000.0
    L = P[P_LEVER, i]
    s, c = math.sin(th), math.cos(th)
    ax = L * (-a * s - w * w * c)
    az = L * (-a * c + w * w * s)
    fx_w = mass * ax
    fz_w = mass * (az + G_SI)
    mdot = rho * S[S_OUTFLOW, i] / 1e6
    push = mdot * S[S_JET_SPEED, i] / 1000.0
    past = theta >= 90.0
    fx_w = fx_w + push * (s if past else 1.0)
    fz_w = fz_w + push * (c if past else 0.0)
    return c * fx_w - s * fz_w, s * fx_w + c * fz_w


@_inline
def force_norm(fx, fz):
    """``np.linalg.norm([fx, 0, fz])`` as numpy computes it."""
    return math.sqrt(fx * fx + 0.0 + fz * fz)


@_jit
def advance_batch(theta_new, dt, any_chunked, P, level, full, retained, chunk_sizes, chunk_seconds, S):
    """:func:`advance_one` over the batch."""
    buf_half = np.empty(16)
    buf_one = np.empty(16)
    for i in range(theta_new.size):
        advance_one(i, theta_new[i], dt, any_chunked, P, level, full, retained, chunk_sizes, chunk_seconds, S,
                    buf_half, buf_one)


@_jit
def force_batch(P, S, omega_deg, alpha_deg, out):
    """The sensed force (N, sensor frame) of every trial into ``out (n, 3)``; rates given per trial."""
    for i in range(out.shape[0]):
        fx, fz = force_one(i, omega_deg[i], alpha_deg[i], P, S)
        out[i, 0] = fx
        out[i, 1] = 0.0
        out[i, 2] = fz


@_jit
def interpolated_steps(target, substeps, h, any_chunked, P, level, full, retained, chunk_sizes, chunk_seconds, S):
    """``substeps`` physics steps from the state's angle to ``target`` along a straight line
    in theta (the 60 Hz environment's substeps: ``start + (target - start) * (k / substeps)``)."""
    buf_half = np.empty(16)
    buf_one = np.empty(16)
    start = S[S_THETA].copy()
    for k in range(1, substeps + 1):
        frac = k / substeps
        for i in range(start.size):
            advance_one(i, start[i] + (target[i] - start[i]) * frac, h, any_chunked, P, level, full, retained,
                        chunk_sizes, chunk_seconds, S, buf_half, buf_one)
