"""float32 ``exp``, ``tanh`` and the logistic function in arithmetic alone, for numba kernels
(the compiled LSTM, :mod:`._lstm_kernel`).

Why not libm's ``expf`` and ``tanhf``: a call per element, which no loop can vectorise; in
the LSTM's forward pass they were about half of the time (five per unit and step: 0.11 of
0.235 s an epoch of the cup split; 0.03 s now).  These are ``+ - * /``, ``floor``,
``min``/``max`` and a bit cast: compiled without fast-math, no sum is reassociated and no
product fused, so they give the same bits at every vector width and on every CPU.  Their
accuracy against the exact values (tests/test_lstm_kernel.py, float32 inputs): ``exp32``
within 1.2 ulp over [-87, 88], ``tanh32`` 1.5 ulp, ``sigmoid32`` 2.5 ulp.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

#: how every kernel that must give the same bits on every CPU is compiled (fast-math off: no
#: sum reassociated, no product fused); :mod:`._lstm_kernel` uses it too
JIT_OPTIONS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


@intrinsic
def _float32_from_bits(typingctx, bits):
    """The float32 whose IEEE bits are the int32 ``bits`` (a bit cast, which LLVM vectorises)."""
    if bits != types.int32:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.FloatType())

    return types.float32(types.int32), codegen


@numba.njit(**JIT_OPTIONS)
def exp32(x):
    """``exp`` of a float32: ``2^n e^r`` with ``n = round(x / ln 2)``, ``r = x - n ln 2`` in two
    parts (Cody and Waite; ``n ln2_hi`` is exact), ``e^r`` by its Taylor polynomial of degree 7
    (|r| <= 0.35: truncation below 2e-9 relative) and ``2^n`` built from its bits.

    The input is clamped to [-87, 88] (``exp(-87)`` is 1.6e-38, ``exp(88)`` 1.7e38); NaN
    stays NaN.
    """
    if x != x:  # NaN stays NaN (a diverged network must not look finite)
        return x
    x = min(max(x, np.float32(-87.0)), np.float32(88.0))
    fn = np.floor(x * np.float32(1.4426950408889634) + np.float32(0.5))
    r = (x - fn * np.float32(0.693359375)) - fn * np.float32(-2.1219444005469057e-4)
    p = np.float32(1.0 / 5040.0)
    p = p * r + np.float32(1.0 / 720.0)
    p = p * r + np.float32(1.0 / 120.0)
    p = p * r + np.float32(1.0 / 24.0)
    p = p * r + np.float32(1.0 / 6.0)
    p = p * r + np.float32(0.5)
    p = p * r + np.float32(1.0)
    p = p * r + np.float32(1.0)
    return p * _float32_from_bits(np.int32((np.int32(fn) + np.int32(127)) << np.int32(23)))


@numba.njit(**JIT_OPTIONS)
def sigmoid32(a):
    """The logistic function of a float32, ``1 / (1 + exp(-a))`` with :func:`exp32`."""
    return np.float32(1.0) / (np.float32(1.0) + exp32(-a))


@numba.njit(**JIT_OPTIONS)
def tanh32(a):
    """``tanh`` of a float32: ``sign(a) (1 - 2 / (exp(2|a|) + 1))`` with :func:`exp32`, and below
    |a| = 0.55 its odd Taylor polynomial of degree 17 (truncation below 1e-7 relative), where
    the first form loses relative accuracy to cancellation."""
    b = abs(a)
    big = np.float32(1.0) - np.float32(2.0) / (exp32(np.float32(2.0) * b) + np.float32(1.0))
    b2 = b * b
    q = np.float32(6404582.0 / 10854718875.0)
    q = q * b2 - np.float32(929569.0 / 638512875.0)
    q = q * b2 + np.float32(21844.0 / 6081075.0)
    q = q * b2 - np.float32(1382.0 / 155925.0)
    q = q * b2 + np.float32(62.0 / 2835.0)
    q = q * b2 - np.float32(17.0 / 315.0)
    q = q * b2 + np.float32(2.0 / 15.0)
    q = q * b2 - np.float32(1.0 / 3.0)
    small = b + b * b2 * q
    t = small if b < np.float32(0.55) else big
    return -t if a < 0 else t
