"""Dynamic time warping as docs/design.md (section 6) defines it, compiled with numba.

Cost ``|a_i - b_j|``; symmetric2 step pattern (horizontal and vertical steps weigh the
cost once, the diagonal twice); the first cell entered as a diagonal step
(``g(1,1) = 2 d(1,1)``); the result divided by ``n + m``.  Every warping path then has
total weight ``n + m``, so this is the exact minimum of the normalised cost.

Hand-written rather than tslearn/dtaidistance: neither offers symmetric2 weights with
the ``n + m`` normalisation (both compute the unweighted squared-Euclidean recursion),
and a compiled two-row recursion that advances ``LANES`` pairs in lock-step (hiding
the add-min dependency chain of a single pair), parallel over pairs with a balanced
schedule, is faster than either (``benchmarks/bench_dtw.py``).  :func:`dtw` (one pair)
keeps the plain recursion; it is also the reference the lock-step kernel is tested on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np
from numpy.typing import ArrayLike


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


LANES = 16  # pairs advanced in lock-step; measured (ns/cell, 1 core): 8 -> 0.84, 16 -> 0.33, 32 -> 0.30


@numba.njit(cache=True, nogil=True, fastmath=False)
def _dtw_lanes(a, B, m_lens, out, out_pos):
    """DTW of ``a`` against up to LANES series at once.

    ``B (m_max * LANES,)`` holds the series interleaved (``B[j * LANES + k]`` is step
    ``j`` of lane ``k``, padded past ``m_lens[k]``) so that the lane loop is one
    contiguous SIMD run that the compiler vectorises; each lane's recursion is the same
    as :func:`_dtw_cost`, operation for operation, and cells past a lane's own length
    never feed cells before it, so the padding cannot change a result.
    """
    n = a.size
    m = B.size // LANES
    prev = np.empty(m * LANES)
    cur = np.empty(m * LANES)
    a0 = a[0]
    for k in range(LANES):
        prev[k] = 2.0 * abs(a0 - B[k])
    for j in range(1, m):
        base = j * LANES
        for k in range(LANES):
            prev[base + k] = prev[base - LANES + k] + abs(a0 - B[base + k])
    for i in range(1, n):
        ai = a[i]
        for k in range(LANES):
            cur[k] = prev[k] + abs(ai - B[k])
        for j in range(1, m):
            base = j * LANES
            for k in range(LANES):
                # min(h + d, v + d) == min(h, v) + d exactly (rounding is monotone): one add
                # fewer per cell than the single-pair recursion, the same result bit for bit
                d = abs(ai - B[base + k])
                diag = prev[base - LANES + k] + 2.0 * d
                hv = min(cur[base - LANES + k], prev[base + k]) + d
                cur[base + k] = min(diag, hv)
        prev, cur = cur, prev
    for k in range(LANES):
        if m_lens[k] > 0:
            out[out_pos[k]] = prev[(m_lens[k] - 1) * LANES + k] / (n + m_lens[k])


@numba.njit(parallel=True, cache=True, nogil=True)
def _dtw_tasks(flat, offsets, lengths, task_row, task_cols, task_pos, out):
    for t in numba.prange(task_row.size):
        i = task_row[t]
        a = flat[offsets[i]: offsets[i] + lengths[i]]
        m = 0
        for k in range(LANES):
            c = task_cols[t, k]
            if c >= 0 and lengths[c] > m:
                m = lengths[c]
        if m == 0:  # an empty slot that evens out the threads' chunks
            continue
        B = np.zeros(m * LANES)
        m_lens = np.zeros(LANES, dtype=np.int64)
        for k in range(LANES):
            c = task_cols[t, k]
            if c >= 0:
                L = lengths[c]
                for j in range(L):
                    B[j * LANES + k] = flat[offsets[c] + j]
                m_lens[k] = L
        _dtw_lanes(a, B, m_lens, out, task_pos[t])


def _schedule(pairs, lengths, n_threads):
    """Group pairs that share a first series into lanes of similar length, then deal the
    groups to threads longest first (greedy), so every thread ends at about the same time.

    Returns task arrays in the order numba's static ``prange`` chunks them per thread.
    """
    rows, cols, pos = [], [], []
    order = np.lexsort((lengths[pairs[:, 1]], pairs[:, 0]))
    p = pairs[order]
    idx = order
    starts = np.flatnonzero(np.r_[True, p[1:, 0] != p[:-1, 0]])
    ends = np.r_[starts[1:], len(p)]
    for s, e in zip(starts, ends):
        for g in range(s, e, LANES):
            c = np.full(LANES, -1, np.int64)
            q = np.zeros(LANES, np.int64)
            c[: min(LANES, e - g)] = p[g: min(g + LANES, e), 1]
            q[: min(LANES, e - g)] = idx[g: min(g + LANES, e)]
            rows.append(p[g, 0])
            cols.append(c)
            pos.append(q)
    rows = np.array(rows, np.int64)
    cols = np.array(cols, np.int64).reshape(-1, LANES)
    pos = np.array(pos, np.int64).reshape(-1, LANES)
    cost = lengths[rows] * np.where(cols >= 0, lengths[np.maximum(cols, 0)], 0).max(1)
    n_threads = max(1, n_threads)
    bins = [[] for _ in range(n_threads)]
    load = np.zeros(n_threads)
    for t in np.argsort(-cost, kind="stable"):
        b = int(np.argmin(load))
        bins[b].append(t)
        load[b] += cost[t]
    # numba splits prange's range into equal contiguous chunks: pad bins to equal counts
    width = max(len(b) for b in bins)
    sel = np.concatenate([np.array(b + [-1] * (width - len(b)), np.int64) for b in bins])
    keep = sel >= 0
    rows_o = np.where(keep, rows[np.maximum(sel, 0)], 0)
    cols_o = np.where(keep[:, None], cols[np.maximum(sel, 0)], -1)
    pos_o = np.where(keep[:, None], pos[np.maximum(sel, 0)], 0)
    return rows_o, cols_o, pos_o


def _as_series(x, name):
    arr = np.ascontiguousarray(np.asarray(x, dtype=np.float64)).ravel()
    if arr.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} has non-finite values")
    return arr


def dtw(a: ArrayLike, b: ArrayLike) -> float:
    """Normalised symmetric2 DTW distance between two 1-D series."""
    return float(_dtw_cost(_as_series(a, "a"), _as_series(b, "b")))


def _pack(series):
    arrs = [_as_series(s, f"series {k}") for k, s in enumerate(series)]
    lengths = np.array([a.size for a in arrs], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return np.concatenate(arrs), offsets, lengths


def dtw_pairs(series: Sequence[ArrayLike], pairs: ArrayLike, n_jobs: int | None = None) -> np.ndarray:
    """DTW for index pairs ``(k, 2)`` into a list of series."""
    flat, offsets, lengths = _pack(series)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    out = np.full(len(pairs), np.nan)
    if not len(pairs):
        return out
    old = numba.get_num_threads()
    threads = old if n_jobs is None else max(1, min(int(n_jobs), numba.config.NUMBA_NUM_THREADS))
    rows, cols, pos = _schedule(pairs, lengths, threads)
    numba.set_num_threads(threads)
    try:
        _dtw_tasks(flat, offsets, lengths, rows, cols, pos, out)
    finally:
        numba.set_num_threads(old)
    return out


def dtw_matrix(X: Sequence[ArrayLike], Y: Sequence[ArrayLike] | None = None, n_jobs: int | None = None) -> np.ndarray:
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
