"""Dynamic time warping as DESIGN section 6 defines it, compiled with numba.

Cost ``|a_i - b_j|``; symmetric2 step pattern (horizontal and vertical steps weigh the
cost once, the diagonal twice); the first cell entered as a diagonal step
(``g(1,1) = 2 d(1,1)``); the result divided by ``n + m``.  Every warping path then has
total weight ``n + m``, so this is the exact minimum of the normalised cost.

Hand-written rather than tslearn/dtaidistance: neither offers symmetric2 weights with
the ``n + m`` normalisation (both compute the unweighted squared-Euclidean recursion),
and a compiled two-row recursion parallel over pairs is faster than either
(``benchmarks/bench_dtw.py``).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=False, nogil=True)
def _dtw_cost(a, b):
    n, m = a.size, b.size
    prev = np.empty(m)
    cur = np.empty(m)
    d = abs(a[0] - b[0])
    prev[0] = 2.0 * d
    for j in range(1, m):
        prev[j] = prev[j - 1] + abs(a[0] - b[j])
    for i in range(1, n):
        ai = a[i]
        d = abs(ai - b[0])
        cur[0] = prev[0] + d
        for j in range(1, m):
            d = abs(ai - b[j])
            best = prev[j - 1] + 2.0 * d
            h = cur[j - 1] + d
            if h < best:
                best = h
            v = prev[j] + d
            if v < best:
                best = v
            cur[j] = best
        prev, cur = cur, prev
    return prev[m - 1] / (n + m)


@numba.njit(parallel=True, cache=True, nogil=True)
def _dtw_pairs(flat, offsets, lengths, pi, pj, out):
    for k in numba.prange(pi.size):
        i, j = pi[k], pj[k]
        a = flat[offsets[i]: offsets[i] + lengths[i]]
        b = flat[offsets[j]: offsets[j] + lengths[j]]
        out[k] = _dtw_cost(a, b)


def _as_series(x, name):
    arr = np.ascontiguousarray(np.asarray(x, dtype=np.float64)).ravel()
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has non-finite values")
    return arr


def dtw(a, b) -> float:
    """Normalised symmetric2 DTW distance between two 1-D series."""
    return float(_dtw_cost(_as_series(a, "a"), _as_series(b, "b")))


def _pack(series):
    arrs = [_as_series(s, f"series {k}") for k, s in enumerate(series)]
    lengths = np.array([a.size for a in arrs], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return np.concatenate(arrs), offsets, lengths


def dtw_pairs(series, pairs, n_jobs: int | None = None) -> np.ndarray:
    """DTW for index pairs ``(k, 2)`` into a list of series."""
    flat, offsets, lengths = _pack(series)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    # longest pairs first so that both threads stay busy to the end
    order = np.argsort(-(lengths[pairs[:, 0]] * lengths[pairs[:, 1]]), kind="stable")
    out = np.empty(len(pairs))
    res = np.empty(len(pairs))
    old = numba.get_num_threads()
    if n_jobs is not None:
        numba.set_num_threads(max(1, min(int(n_jobs), numba.config.NUMBA_NUM_THREADS)))
    try:
        _dtw_pairs(flat, offsets, lengths, np.ascontiguousarray(pairs[order, 0]),
                   np.ascontiguousarray(pairs[order, 1]), res)
    finally:
        numba.set_num_threads(old)
    out[order] = res
    return out


def dtw_matrix(X, Y=None, n_jobs: int | None = None) -> np.ndarray:
    """Pairwise DTW: ``X`` against itself (symmetric, zero diagonal) or against ``Y``.

    Parameters
    ----------
    X, Y : list of 1-D arrays (any lengths)
    n_jobs : int, optional  threads (default: numba's)

    Returns
    -------
    D : ndarray, shape (len(X), len(X)) or (len(X), len(Y))
    """
    X = list(X)
    if Y is None:
        n = len(X)
        iu = np.triu_indices(n, k=1)
        D = np.zeros((n, n))
        if iu[0].size:
            vals = dtw_pairs(X, np.column_stack(iu), n_jobs)
            D[iu] = vals
            D[iu[1], iu[0]] = vals
        return D
    Y = list(Y)
    n, m = len(X), len(Y)
    ii, jj = np.meshgrid(np.arange(n), np.arange(m) + n, indexing="ij")
    vals = dtw_pairs(X + Y, np.column_stack([ii.ravel(), jj.ravel()]), n_jobs)
    return vals.reshape(n, m)
