"""The bootstrap interval of the W1-ratio, computed as a weighted resample (compiled).

A resample over the test trials (indices drawn with replacement) only repeats values the
full sample already has: the pair of distinct trials ``i < j`` enters ``h1`` ``c_i c_j``
times (``c``: how often each trial was drawn) and the (generated ``i``, demonstration ``j``)
pair enters ``h2`` ``c_i c_j`` times, or ``c_i`` times for a generation with its own
demonstration.  So every resample's W1 and median are functions of the counts on two
arrays sorted *once*: the median is read off the cumulative counts, and W1 is
``sum |F_h1 - F_h2| dx`` over the merged support, exactly scipy's formula
(``wasserstein_distance``) with integer weights.  The resamples are the same draws as
building each resample's arrays and calling scipy (:func:`bootstrap_w1_ratio_reference`,
kept as the test's independent computation); the values agree to ~1e-15 relative (the
sum runs over distinct values instead of repeated ones), and one resample costs
``O(n^2)`` instead of sorting ``1.5 n^2`` values: 15 s -> 0.2 s for the material split's
389 trials (``benchmarks/bench_hot_paths.py``).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.stats import wasserstein_distance


@numba.njit(cache=True, nogil=True)
def _ratio(counts, v1, i1, j1, v2, r2, s2):
    """W1(h1, h2) / median(h1) of one resample, or NaN where it has no distinct pair (or a
    zero median); ``v1``/``v2`` sorted, with the trial indices of each value."""
    m1, m2 = v1.size, v2.size
    w1 = np.empty(m1)
    w2 = np.empty(m2)
    n1 = 0.0
    for k in range(m1):
        w = float(counts[i1[k]] * counts[j1[k]])
        w1[k] = w
        n1 += w
    if n1 == 0.0:
        return np.nan
    n2 = 0.0
    for k in range(m2):
        a, b = r2[k], s2[k]
        w = float(counts[a] * counts[b]) if a != b else float(counts[a])
        w2[k] = w
        n2 += w
    # the median of the repeated values: the mean of the two middle ranks (np.median)
    total = int(n1)
    lo_rank, hi_rank = (total - 1) // 2, total // 2
    seen = 0
    lo_val = hi_val = np.nan
    for k in range(m1):
        c = int(w1[k])
        if c == 0:
            continue
        if seen <= lo_rank < seen + c:
            lo_val = v1[k]
        if seen <= hi_rank < seen + c:
            hi_val = v1[k]
            break
        seen += c
    med = (lo_val + hi_val) / 2.0
    if not med > 0:
        return np.nan
    # W1: walk the merged support; between consecutive values the CDFs are constant
    a = b = 0
    cu = cv = 0.0
    prev = 0.0
    started = False
    w1_sum = 0.0
    while a < m1 or b < m2:
        if b >= m2 or (a < m1 and v1[a] <= v2[b]):
            x, wu, wv = v1[a], w1[a], 0.0
            a += 1
        else:
            x, wu, wv = v2[b], 0.0, w2[b]
            b += 1
        if wu == 0.0 and wv == 0.0:
            continue
        if started:
            w1_sum += abs(cu / n1 - cv / n2) * (x - prev)
        cu += wu
        cv += wv
        prev = x
        started = True
    return w1_sum / med


def bootstrap_w1_ratio(D_test: np.ndarray, D_generated: np.ndarray, n_boot: int = 200, seed: int = 0,
                       alpha: float = 0.05) -> tuple[float, float]:
    """95 % percentile interval of the W1-ratio under a bootstrap over the test trials.

    Each resample draws ``n`` trial indices with replacement and takes, consistently,
    ``h1`` from the pairs of *distinct* drawn trials (a trial drawn twice adds no
    zero-distance pair) and ``h2`` from the (generated, demonstration) pairs of the drawn
    trials that the full sample has: each draw's own pair, and the pairs of distinct
    trials (a trial drawn twice adds no extra pair of a generation with its own
    demonstration).  D_test : (n, n); D_generated : (n, n) (row: generated, column: demonstration).
    Computed from counts (see the module docstring); resamples without a distinct pair
    or with a zero median are skipped.
    """
    D_test = np.asarray(D_test, float)
    D_generated = np.asarray(D_generated, float)
    n = D_test.shape[0]
    rng = np.random.default_rng(seed)
    iu = np.triu_indices(n, k=1)
    vals1 = D_test[iu]
    o1 = np.argsort(vals1, kind="stable")
    v1, i1, j1 = vals1[o1], iu[0][o1].astype(np.int64), iu[1][o1].astype(np.int64)
    vals2 = D_generated.ravel()
    o2 = np.argsort(vals2, kind="stable")
    v2, r2, s2 = vals2[o2], (o2 // n).astype(np.int64), (o2 % n).astype(np.int64)
    out = []
    for _ in range(n_boot):
        counts = np.bincount(rng.integers(0, n, n), minlength=n).astype(np.int64)
        r = _ratio(counts, v1, i1, j1, v2, r2, s2)
        if np.isfinite(r):
            out.append(r)
    if not out:
        return float("nan"), float("nan")
    lo, hi = np.quantile(out, [alpha / 2, 1 - alpha / 2])
    return float(lo), float(hi)


def bootstrap_w1_ratio_reference(D_test: np.ndarray, D_generated: np.ndarray, n_boot: int = 200, seed: int = 0,
                                 alpha: float = 0.05) -> tuple[float, float]:
    """:func:`bootstrap_w1_ratio` built the direct way: each resample's arrays, then scipy
    (the independent computation the compiled one is tested against)."""
    D_test = np.asarray(D_test, float)
    D_generated = np.asarray(D_generated, float)
    n = D_test.shape[0]
    rng = np.random.default_rng(seed)
    out = []
    iu = np.triu_indices(n, k=1)
    for _ in range(n_boot):
        idx = rng.integers(0, n, n)
        a, b = idx[iu[0]], idx[iu[1]]
        keep = a != b
        h1 = D_test[a[keep], b[keep]]
        if h1.size == 0:
            continue
        med = float(np.median(h1))
        if med <= 0:
            continue
        own_or_distinct = (idx[:, None] != idx[None, :]) | np.eye(n, dtype=bool)
        h2 = D_generated[np.ix_(idx, idx)][own_or_distinct]
        out.append(wasserstein_distance(h1, h2) / med)
    if not out:
        return float("nan"), float("nan")
    lo, hi = np.quantile(out, [alpha / 2, 1 - alpha / 2])
    return float(lo), float(hi)
