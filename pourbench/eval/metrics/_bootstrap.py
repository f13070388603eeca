"""The W1-ratio's bootstrap replicates and jackknife values, computed as weighted resamples (compiled).

A resample over the test trials (indices drawn with replacement, as counts ``c``) only
repeats values the full sample already has: the pair of distinct trials ``i < j`` enters
``h1`` ``c_i c_j`` times, and the (generated ``i``, demonstration ``j``) pair, ``i != j``,
enters ``h2`` ``c_i c_j`` times (the score's h2 has no self-pairs, so a trial drawn twice
adds no pair of a generation with its own demonstration, and none of two copies of one
trial).  So every resample's W1 and median are functions of the counts on two arrays
sorted *once*: the median is read off the cumulative counts, and W1 is
``sum |F_h1 - F_h2| dx`` over the merged support, exactly scipy's formula
(``wasserstein_distance``) with integer weights.  This is written here rather than calling
scipy per resample because it is the same number (~1e-15 relative; the sum runs over
distinct values instead of repeated ones: :func:`w1_ratio_replicates_reference` is the
test's independent computation) at ``O(n^2)`` a resample instead of sorting ``1.5 n^2``
values; the merged order of h1 and h2 is the same for every resample, so it is sorted
once and each resample is one branch-free pass (0.6 ms a resample on the material
split's 389 trials, ``benchmarks/bench_hot_paths.py``).

The trial draws are not the job's own: :func:`resample_counts` draws them from a stream
fixed by the (split, fold) alone, so every seed of every method (and the report's
per-trial metrics) sees the same resampled test sets, and the report can resample seeds
and trials together from the replicates alone (:mod:`pourbench.eval.metrics._intervals`).
A jackknife (each trial left out once) gives BCa's acceleration (the coverage study's comparison).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numba
import numpy as np
from scipy.stats import wasserstein_distance

#: resamples of the test trials per job (and per cell in the report)
N_BOOT = 2000


@numba.njit(cache=True, nogil=True)
def _ratio(counts, v1, i1, j1, x, p, q, from_h1):
    """W1(h1, h2) / median(h1) of one resample, or NaN where it has no distinct pair (or a
    zero median).  ``v1``: h1's values sorted, with their trial pairs ``i1, j1``; ``x``:
    h1's and h2's values merged and sorted, with their trial pairs ``p, q`` and which
    histogram each is from (1.0: h1).

    The weights are never stored: h1 holds ``sum_{i<j} c_i c_j = ((sum c)^2 - sum c^2) / 2``
    values and h2 twice as many; the merged order is the same for every resample, so W1 is
    one branch-free pass (``sum |F_h1 - F_h2| dx``; a value drawn 0 times leaves both CDFs
    as they were)."""
    tot = 0
    sq = 0
    for c in counts:
        tot += c
        sq += c * c
    pairs = (tot * tot - sq) // 2
    if pairs == 0:
        return np.nan
    # the median of the repeated values: the mean of the two middle ranks (np.median)
    lo_rank, hi_rank = (pairs - 1) // 2, pairs // 2
    seen = 0
    lo_val = hi_val = np.nan
    for k in range(v1.size):
        c = counts[i1[k]] * counts[j1[k]]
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
    inv1 = 1.0 / float(pairs)
    inv2 = 0.5 * inv1
    cu = cv = 0.0
    w1_sum = 0.0
    for k in range(x.size - 1):
        w = float(counts[p[k]] * counts[q[k]])
        cu += w * from_h1[k]
        cv += w * (1.0 - from_h1[k])
        w1_sum += abs(cu * inv1 - cv * inv2) * (x[k + 1] - x[k])
    return w1_sum / med


@numba.njit(cache=True, nogil=True)
def _ratios(counts, v1, i1, j1, x, p, q, from_h1):
    out = np.empty(counts.shape[0])
    for b in range(counts.shape[0]):
        out[b] = _ratio(counts[b], v1, i1, j1, x, p, q, from_h1)
    return out


def _sorted_pairs(D_test: np.ndarray, D_generated: np.ndarray):
    D_test = np.asarray(D_test, float)
    D_generated = np.asarray(D_generated, float)
    n = D_test.shape[0]
    iu = np.triu_indices(n, k=1)
    vals1 = D_test[iu]
    o1 = np.argsort(vals1, kind="stable")
    off = ~np.eye(n, dtype=bool)
    rows, cols = np.nonzero(off)
    vals = np.concatenate([vals1, D_generated[off]])
    o = np.argsort(vals, kind="stable")
    p = np.concatenate([iu[0], rows])[o].astype(np.int64)
    q = np.concatenate([iu[1], cols])[o].astype(np.int64)
    from_h1 = (o < vals1.size).astype(float)
    return vals1[o1], iu[0][o1].astype(np.int64), iu[1][o1].astype(np.int64), vals[o], p, q, from_h1


def resample_key(split_name: str, fold: Sequence[str]) -> int:
    """The seed of the trial resamples of (split, fold): the same for every job and the report."""
    text = f"{split_name}|{'-'.join(fold)}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def resample_counts(n: int, n_boot: int = N_BOOT, key: int = 0) -> np.ndarray:
    """``(n_boot, n)`` int64: how often each of ``n`` test trials is drawn in each resample
    (``n`` draws with replacement), from the stream ``key`` (:func:`resample_key`)."""
    rng = np.random.default_rng(key)
    idx = rng.integers(0, n, size=(n_boot, n))
    counts = np.zeros((n_boot, n), np.int64)
    np.add.at(counts, (np.repeat(np.arange(n_boot), n), idx.ravel()), 1)
    return counts


def w1_ratio_replicates(D_test: np.ndarray, D_generated: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The W1-ratio of each resample ``counts`` (``(n_boot, n)``, :func:`resample_counts`).

    D_test : (n, n) DTW between the test demonstrations; D_generated : (n, n), row:
    generated, column: demonstration.  NaN for a resample without a distinct pair (or
    with a zero median of h1).
    """
    pairs = _sorted_pairs(D_test, D_generated)
    return _ratios(np.ascontiguousarray(counts, np.int64), *pairs)


def w1_ratio_jackknife(D_test: np.ndarray, D_generated: np.ndarray) -> np.ndarray:
    """``(n,)``: the W1-ratio with each test trial left out in turn (the BCa acceleration)."""
    n = np.asarray(D_test).shape[0]
    counts = np.ones((n, n), np.int64)
    np.fill_diagonal(counts, 0)
    return w1_ratio_replicates(D_test, D_generated, counts)


def w1_ratio_replicates_reference(D_test: np.ndarray, D_generated: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """:func:`w1_ratio_replicates` built the direct way: each resample's arrays, then scipy
    (the independent computation the compiled one is tested against)."""
    D_test = np.asarray(D_test, float)
    D_generated = np.asarray(D_generated, float)
    n = D_test.shape[0]
    out = []
    for c in np.asarray(counts):
        idx = np.repeat(np.arange(n), c)
        same = idx[:, None] == idx[None, :]
        iu = np.triu_indices(idx.size, k=1)
        keep = ~same[iu]
        h1 = D_test[idx[iu[0]][keep], idx[iu[1]][keep]]
        if h1.size == 0 or not np.median(h1) > 0:
            out.append(np.nan)
            continue
        h2 = D_generated[np.ix_(idx, idx)][~same]
        out.append(wasserstein_distance(h1, h2) / float(np.median(h1)))
    return np.array(out)
