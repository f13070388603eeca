"""Transcendental functions with the same bits on every x86-64 CPU: the C library's.

numpy's float64 ``exp``, ``log``, ``log1p``, ``tan``, ``arccos``, ``arctan2``, ``power``,
... take SVML kernels on CPUs with AVX-512 and call the C library (glibc's libm) on the
others.  The two round differently in the last bit on a few percent of inputs (measured
on 200,000 points of an AVX-512 machine: ``exp`` 9,266, ``arccos`` 18,007, ``x ** 0.7``
10,915), and a pour's thresholds (a flow onset, the stop) carry one such bit into every
later sample: the lab drew another dataset on such a CPU.

Every function here is a loop compiled by numba that calls libm's scalar function on each
element, on every CPU.  numba vectorises a call to ``exp`` only with Intel's SVML
installed, which pourbench turns off (``NUMBA_DISABLE_INTEL_SVML``, set by
:mod:`pourbench._cpu` before numba loads; :func:`check_no_svml` refuses to run otherwise).
Why not ``math.exp`` per element in Python: 12 times slower on 200,000 points (2.4 ms against
29 ms on the 2-core machine; numpy's SVML kernel takes 1.3 ms there); why not only the
environment switch of :mod:`pourbench._cpu`: it cannot act once numpy is loaded, and a
user's notebook imports numpy first.  Why plain compiled loops behind a small Python
wrapper, not ``numba.vectorize`` ufuncs (this module's first form): numba caches a ufunc's
element function but builds and optimises its loop wrapper again in every process, 60 ms
per signature; a process that touched eight of them spent a second before its first job
(the test suite's ~45 processes, half a minute).  The two loops here (one per arity, the
function chosen by a code outside the loop) load from numba's cache in a few milliseconds.

What this promises: the same bits wherever libm picks the same variant of each function.
glibc 2.36 (Debian 12) selects its FMA variants on every CPU with AVX2 and FMA (the
functions' ifuncs), so x86-64-v3 and later CPUs agree; an x86-64 CPU without FMA, another
glibc or another C library (musl, macOS, Windows) may differ in the last bit, and so may
arm64 (glibc's generic code there, with other ifuncs; not checked).

The functions take float32 (libm's ``expf`` etc.) and float64 arrays and scalars, broadcast,
and accept ``out=``, like numpy's ufuncs; float32 in gives float32 out, other inputs
(integers, Python floats, float64) are computed in float64, and scalar or 0-d input gives a
numpy scalar.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# numpy's name -> the C library's function, in numba's spelling (the codes of the loops below)
_UNARY = ("exp", "expm1", "log", "log1p", "log2", "log10", "sin", "cos", "tan", "arcsin", "arccos", "arctan",
          "sinh", "cosh", "tanh")
_BINARY = ("arctan2", "power", "hypot")
FUNCTIONS = _UNARY + _BINARY
"""The names of numpy's functions this module replaces (what the tests' source check maps)."""

__all__ = [*FUNCTIONS, "FUNCTIONS", "logsumexp", "check_no_svml"]

_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


@numba.njit(**_JIT)
def _unary_loop(code, x, out):  # noqa: C901  (one branch per function, each its own loop)
    n = x.size
    if code == 0:
        for i in range(n):
            out[i] = math.exp(x[i])
    elif code == 1:
        for i in range(n):
            out[i] = math.expm1(x[i])
    elif code == 2:
        for i in range(n):
            out[i] = math.log(x[i])
    elif code == 3:
        for i in range(n):
            out[i] = math.log1p(x[i])
    elif code == 4:
        for i in range(n):
            out[i] = math.log2(x[i])
    elif code == 5:
        for i in range(n):
            out[i] = math.log10(x[i])
    elif code == 6:
        for i in range(n):
            out[i] = math.sin(x[i])
    elif code == 7:
        for i in range(n):
            out[i] = math.cos(x[i])
    elif code == 8:
        for i in range(n):
            out[i] = math.tan(x[i])
    elif code == 9:
        for i in range(n):
            out[i] = math.asin(x[i])
    elif code == 10:
        for i in range(n):
            out[i] = math.acos(x[i])
    elif code == 11:
        for i in range(n):
            out[i] = math.atan(x[i])
    elif code == 12:
        for i in range(n):
            out[i] = math.sinh(x[i])
    elif code == 13:
        for i in range(n):
            out[i] = math.cosh(x[i])
    else:
        for i in range(n):
            out[i] = math.tanh(x[i])


@numba.njit(**_JIT)
def _binary_loop(code, x, y, out):
    n = x.size
    if code == 0:
        for i in range(n):
            out[i] = math.atan2(x[i], y[i])
    elif code == 1:
        for i in range(n):
            out[i] = math.pow(x[i], y[i])
    else:
        for i in range(n):
            out[i] = math.hypot(x[i], y[i])


_F32, _F64 = np.dtype(np.float32), np.dtype(np.float64)


def _operand(x, dtype=None) -> np.ndarray:
    """``x`` as a C-contiguous array of ``dtype`` (float32 for a float32 array or scalar,
    float64 for anything else when ``dtype`` is None): no copy where it already is one."""
    if type(x) is not np.ndarray:
        x = np.asarray(x) if isinstance(x, np.generic) else np.asarray(x, _F64)
    if dtype is None:
        dtype = _F32 if x.dtype == _F32 else _F64
    return x if x.dtype == dtype and x.flags.c_contiguous else np.asarray(x, dtype, order="C")


def _weak(x) -> bool:
    """A Python number: numpy's promotion rules let the other operand's dtype decide."""
    return isinstance(x, (int, float)) and not isinstance(x, np.generic)


_svml_checked = False


def _check_svml_once() -> None:
    global _svml_checked
    check_no_svml()
    _svml_checked = True


def _finish(result: np.ndarray, out):
    if out is None:
        return result[()] if result.ndim == 0 else result
    if out.shape != result.shape:
        raise ValueError(f"out has shape {out.shape}, the result {result.shape}")
    out[...] = result
    return out


class _Unary:
    """numpy's ``name`` computed by the C library (see the module's docstring)."""

    nin = 1
    _names = _UNARY  # the loop's codes

    def __init__(self, name: str):
        self.__name__ = self.__qualname__ = name
        self._code = self._names.index(name)

    def __call__(self, x, out=None):
        if not _svml_checked:
            _check_svml_once()
        x = _operand(x)
        if out is not None and out.dtype == x.dtype and out.shape == x.shape and out.flags.c_contiguous:
            # in place even when ``out`` is ``x``: each element is read before it is written
            _unary_loop(self._code, x.reshape(-1), out.reshape(-1))
            return out
        result = np.empty(x.shape, x.dtype)
        _unary_loop(self._code, x.reshape(-1), result.reshape(-1))
        return _finish(result, out)

    def __repr__(self):
        return f"<pourbench._libm.{self.__name__}>"


class _Binary(_Unary):
    nin = 2
    _names = _BINARY

    def __call__(self, x, y, out=None):
        if not _svml_checked:
            _check_svml_once()
        if _weak(x) and not _weak(y):
            y = _operand(y)
            x = _operand(x, y.dtype)
        else:
            x = _operand(x)
            y = _operand(y, x.dtype if _weak(y) else None)
        if x.dtype != y.dtype:
            x, y = _operand(x, _F64), _operand(y, _F64)
        if x.shape != y.shape:
            x, y = (np.asarray(a, order="C") for a in np.broadcast_arrays(x, y))
        result = np.empty(x.shape, x.dtype)
        _binary_loop(self._code, x.reshape(-1), y.reshape(-1), result.reshape(-1))
        return _finish(result, out)


exp, expm1, log, log1p, log2, log10 = (_Unary(n) for n in _UNARY[:6])
sin, cos, tan, arcsin, arccos, arctan = (_Unary(n) for n in _UNARY[6:12])
sinh, cosh, tanh = (_Unary(n) for n in _UNARY[12:])
arctan2, power, hypot = (_Binary(n) for n in _BINARY)


def logsumexp(a, axis=None, keepdims: bool = False):
    """``log(sum(exp(a)))`` along ``axis``, computed as scipy 1.17's ``logsumexp`` computes it
    for real input, with this module's ``exp``, ``log1p`` and ``log`` (scipy's calls numpy's).

    scipy's algorithm, step for step, so that on an AVX2 CPU the two agree bit for bit: the
    maxima are taken out of the sum (``m`` of them), ``out = log1p(s / m) + log(m) + max``
    with ``s`` the sum of the others' ``exp(a - max)``; where that is not finite (all
    ``-inf``, an ``inf``), ``log(sum(exp(a)))``.
    """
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
