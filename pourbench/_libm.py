"""Transcendental functions with the same bits on every x86-64 CPU: the C library's.

numpy's float64 ``exp``, ``log``, ``log1p``, ``tan``, ``arccos``, ``arctan2``, ``power``,
... take SVML kernels on CPUs with AVX-512 and call the C library (glibc's libm) on the
others.  The two round differently in the last bit on a few percent of inputs (measured
on 200,000 points of an AVX-512 machine: ``exp`` 9,266, ``arccos`` 18,007, ``x ** 0.7``
10,915), and a pour's thresholds (a flow onset, the stop) carry one such bit into every
later sample: the lab drew another dataset on such a CPU.

Every ufunc here is compiled by numba into a numpy ufunc whose inner loop calls libm's
scalar function, on every CPU.  numba vectorises a call to ``exp`` only with Intel's SVML
installed, which pourbench turns off (``NUMBA_DISABLE_INTEL_SVML``, set by
:mod:`pourbench._cpu` before numba loads; :func:`check_no_svml` refuses to run otherwise).
Why not ``math.exp`` per element in Python: 12 times slower on 200,000 points (2.4 ms against
29 ms on the 2-core machine; numpy's SVML kernel takes 1.3 ms there); why not only the
environment switch of :mod:`pourbench._cpu`: it cannot act once numpy is loaded, and a
user's notebook imports numpy first.

What this promises: the same bits wherever libm picks the same variant of each function.
glibc 2.36 (Debian 12) selects its FMA variants on every CPU with AVX2 and FMA (the
functions' ifuncs), so x86-64-v3 and later CPUs agree; an x86-64 CPU without FMA, another
glibc or another C library (musl, macOS, Windows) may differ in the last bit, and so may
arm64 (glibc's generic code there, with other ifuncs; not checked).

The ufuncs take float32 (libm's ``expf`` etc.) and float64 arrays and scalars, broadcast,
and accept ``out=``, like numpy's.  Inputs of other kinds (integers, Python floats) are
computed in float64.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_UNARY = ["float32(float32)", "float64(float64)"]
_BINARY = ["float32(float32, float32)", "float64(float64, float64)"]

# numpy's name -> (the C library's function as numba calls it, signatures)
_DEFINITIONS = {
    "exp": (lambda x: math.exp(x), _UNARY),
    "expm1": (lambda x: math.expm1(x), _UNARY),
    "log": (lambda x: math.log(x), _UNARY),
    "log1p": (lambda x: math.log1p(x), _UNARY),
    "log2": (lambda x: math.log2(x), _UNARY),
    "log10": (lambda x: math.log10(x), _UNARY),
    "sin": (lambda x: math.sin(x), _UNARY),
    "cos": (lambda x: math.cos(x), _UNARY),
    "tan": (lambda x: math.tan(x), _UNARY),
    "arcsin": (lambda x: math.asin(x), _UNARY),
    "arccos": (lambda x: math.acos(x), _UNARY),
    "arctan": (lambda x: math.atan(x), _UNARY),
    "sinh": (lambda x: math.sinh(x), _UNARY),
    "cosh": (lambda x: math.cosh(x), _UNARY),
    "tanh": (lambda x: math.tanh(x), _UNARY),
    "arctan2": (lambda y, x: math.atan2(y, x), _BINARY),
    "power": (lambda x, y: math.pow(x, y), _BINARY),
    "hypot": (lambda x, y: math.hypot(x, y), _BINARY),
}
UFUNCS = tuple(_DEFINITIONS)
"""The names of numpy's functions this module replaces (what the tests' source check maps)."""

__all__ = [*UFUNCS, "UFUNCS", "logsumexp", "check_no_svml"]  # the ufuncs are built on first use (__getattr__)


def __getattr__(name: str):
    """Build a ufunc on first use (numba's cache makes that ~0.1 s; all 18 at import would
    add 2 s to every worker's start)."""
    if name not in _DEFINITIONS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return _ufunc(name)


def _ufunc(name: str) -> np.ufunc:
    if name in globals():
        return globals()[name]
    check_no_svml()
    kernel, signatures = _DEFINITIONS[name]
    kernel.__name__ = kernel.__qualname__ = name  # the ufunc's name and numba's cache file
    ufunc = numba.vectorize(signatures, nopython=True, cache=True)(kernel).ufunc
    globals()[name] = ufunc
    return ufunc


def logsumexp(a, axis=None, keepdims: bool = False):
    """``log(sum(exp(a)))`` along ``axis``, computed as scipy 1.17's ``logsumexp`` computes it
    for real input, with this module's ``exp``, ``log1p`` and ``log`` (scipy's calls numpy's).

    scipy's algorithm, step for step, so that on an AVX2 CPU the two agree bit for bit: the
    maxima are taken out of the sum (``m`` of them), ``out = log1p(s / m) + log(m) + max``
    with ``s`` the sum of the others' ``exp(a - max)``; where that is not finite (all
    ``-inf``, an ``inf``), ``log(sum(exp(a)))``.
    """
    exp, log, log1p = _ufunc("exp"), _ufunc("log"), _ufunc("log1p")
    a = np.atleast_1d(np.asarray(a, dtype=float))
    axis = tuple(range(a.ndim)) if axis is None else axis
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        fallback = log(np.sum(exp(a), axis=axis, keepdims=True))
        a_max = np.max(a, axis=axis, keepdims=True)
        is_max = a == a_max
        m = np.sum(is_max.astype(a.dtype), axis=axis, keepdims=True, dtype=a.dtype)
        s = np.sum(exp(np.where(is_max, -np.inf, a) - a_max), axis=axis, keepdims=True, dtype=a.dtype)
        s = np.where(s == 0, s, s / m)
        out = log1p(s) + log(m) + a_max
    out = np.where(np.isfinite(out), out, fallback)
    out = out if keepdims else np.squeeze(out, axis=axis)
    return out[()] if out.ndim == 0 else out


def check_no_svml() -> None:
    """Refuse to go on when numba uses Intel's SVML (its vector ``exp`` is not libm's)."""
    if numba.config.USING_SVML:
        raise RuntimeError("numba uses Intel SVML here, whose vector exp/log/sin differ from the C library's in "
                           "the last bit; set NUMBA_DISABLE_INTEL_SVML=1 before numba loads (import pourbench "
                           "first: it sets it)")
