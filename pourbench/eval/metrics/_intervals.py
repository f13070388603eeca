"""Bootstrap intervals over seeds and test trials together.

A cell of the benchmark (one method on one split) is a crossed design: ``k`` training
seeds, each rolled out on the same ``n`` test trials.  Its estimate is the mean over
seeds of a statistic of the trials (the W1-ratio, a median, a mean).  What is uncertain
is both which trials were drawn and which seeds were, so a resample draws both
(:func:`seed_counts` for the seeds, :func:`~pourbench.eval.metrics._bootstrap.resample_counts` for
the trials, applied to every seed: a hard trial is hard for all of them), and the
statistic of resample ``b`` is the mean, over the drawn seeds, of each seed's value on
the drawn trials (:func:`combine_seeds`).  A resample of k seeds carries ``(k - 1) / k``
of their variance (the plug-in variance: 2/3 with three seeds), so the drawn seeds'
deviation from the mean of all k is scaled by ``sqrt(k / (k - 1))`` (the usual
small-sample correction of a bootstrapped mean, Davison & Hinkley 1997, Sec. 3.8); with
three seeds no bootstrap reaches the width of a t-interval with 2 degrees of freedom,
and ``benchmarks/bench_coverage.py`` measures what that costs a method whose seeds
disagree.  Nothing is added to an interval afterwards.

The report's interval is :func:`shifted_percentile_interval`: the percentile interval of
the replicates, moved so that their median sits on the estimate.  The W1-ratio is a
distance between two samples, so each resample adds noise of its own and its replicates
sit above the estimate much as the estimate sits above what it estimates; BCa
(:func:`bca_interval`, Efron's, jackknife acceleration; kept for the coverage study)
corrects that offset only within the replicates' range, so where they all lie above the
estimate (a method near the demonstrations' own level) its interval lies above the
estimate too and covers nothing: on the coverage study's near-copies it holds the
large-sample value in 0 % of cells at n = 8-34 and its own estimate in as few as 0 %.
The shifted interval targets the score's expected value at the split's size instead,
holds its estimate by construction and covers 90-100 % of simulated cells without seed
spread at every n of the study; with three seeds whose spread dominates it covers 80-88 %
at n = 34 and 163 (results/bench_coverage.md).  Both are
written here because ``scipy.stats.bootstrap`` resamples one sample of observations: it
cannot draw the trials of a pair-based statistic (h1 and h2 are pairs of trials) or two
crossed factors (its BCa is the test's independent check of ours on one sample).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr, ndtri

__all__ = ["bca_interval", "shifted_percentile_interval", "seed_counts", "combine_seeds", "statistic_replicates",
           "statistic_jackknife"]


def seed_counts(n_seeds: int, n_boot: int, key: int = 0) -> np.ndarray:
    """``(n_boot, n_seeds)``: how often each seed is drawn in each resample (``n_seeds``
    draws with replacement); all ones for a single seed."""
    if n_seeds == 1:
        return np.ones((n_boot, 1), np.int64)
    rng = np.random.default_rng([key, 0x5EED])
    idx = rng.integers(0, n_seeds, size=(n_boot, n_seeds))
    return (idx[:, :, None] == np.arange(n_seeds)[None, None, :]).sum(1)


def combine_seeds(per_seed: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The cell's replicates from each seed's: ``per_seed`` ``(k, n_boot)`` (seed ``s``'s
    statistic on trial resample ``b``), ``counts`` ``(n_boot, k)`` (:func:`seed_counts`):
    ``m_b + sqrt(k / (k - 1)) (mean of the drawn seeds - m_b)``, ``m_b`` the mean of all k
    seeds on resample ``b`` (see the module docstring).

    ``m_b + sqrt(k / (k - 1)) (mean of the drawn seeds - m_b)``, ``m_b`` the mean over all
    seeds on resample ``b`` (see the module docstring); NaN where a drawn seed's value is."""
    per_seed = np.asarray(per_seed, float)
    k = per_seed.shape[0]
    if k == 1:
        return per_seed[0].copy()
    m = per_seed.mean(0)
    drawn = (np.asarray(counts, float) * per_seed.T).sum(1) / k
    return m + np.sqrt(k / (k - 1)) * (drawn - m)


def bca_interval(estimate: float, replicates, jackknife=None, alpha: float = 0.05) -> tuple[float, float]:
    """Efron's bias-corrected and accelerated interval.

    Parameters
    ----------
    estimate : float  the statistic on the full sample
    replicates : array (n_boot,)  its bootstrap replicates (NaN ones are dropped)
    jackknife : array (n,) or None  the statistic with each unit left out (acceleration;
        None or fewer than 3 finite values: ``a = 0``)
    alpha : float  ``1 - alpha`` is the nominal coverage

    Returns ``(low, high)``; NaN where there are no finite replicates.  All replicates
    equal: that value twice.
    """
    r = np.asarray(replicates, float)
    r = r[np.isfinite(r)]
    if r.size == 0 or not np.isfinite(estimate):
        return float("nan"), float("nan")
    if np.all(r == r[0]):
        return float(r[0]), float(r[0])
    share = ((r < estimate).sum() + 0.5 * (r == estimate).sum()) / r.size
    # a share of exactly 0 or 1 would make z0 infinite: the interval is then an end of the range
    share = min(max(share, 0.5 / r.size), 1 - 0.5 / r.size)
    z0 = float(ndtri(share))
    a = 0.0
    if jackknife is not None:
        j = np.asarray(jackknife, float)
        j = j[np.isfinite(j)]
        if j.size >= 3:
            d = j.mean() - j
            ss = float((d * d).sum())
            den = 6.0 * ss * np.sqrt(ss)
            a = float((d ** 3).sum()) / den if den > 0 else 0.0
    levels = []
    for z in (ndtri(alpha / 2), ndtri(1 - alpha / 2)):
        w = z0 + z
        levels.append(float(ndtr(z0 + w / (1 - a * w))))
    lo, hi = np.quantile(r, levels)
    return float(lo), float(hi)


def shifted_percentile_interval(estimate: float, replicates, alpha: float = 0.05,
                                bounds: tuple[float, float] = (-np.inf, np.inf)) -> tuple[float, float]:
    """The percentile interval moved so that the replicates' median sits on the estimate.

    ``[estimate - (m - q_lo), estimate + (q_hi - m)]``, ``m`` the replicates' median and
    ``q`` their ``alpha/2`` and ``1 - alpha/2`` quantiles.  A resample of a statistic that
    measures a distance between two samples (the W1-ratio) adds sampling noise of its own,
    so its replicates sit above the estimate as the estimate sits above what it
    estimates; the percentile interval keeps the replicates' shape (transformation-
    respecting) and the shift removes that offset.  It targets the statistic's expected
    value at this sample size (the benchmark's score on a test set of this size), not
    its large-sample limit, and contains its estimate by construction (``q_lo <= m <=
    q_hi``).  ``bounds``: the statistic's range; an end beyond it is cut to it (the
    estimate is inside the range, so this never moves the interval onto its estimate).
    NaN where there are no finite replicates.
    """
    r = np.asarray(replicates, float)
    r = r[np.isfinite(r)]
    if r.size == 0 or not np.isfinite(estimate):
        return float("nan"), float("nan")
    q_lo, m, q_hi = np.quantile(r, [alpha / 2, 0.5, 1 - alpha / 2])
    lo, hi = estimate - (m - q_lo), estimate + (q_hi - m)
    return float(max(lo, bounds[0])), float(min(hi, bounds[1]))


def _weighted_statistic(sorted_values: np.ndarray, counts: np.ndarray, statistic: str) -> np.ndarray:
    """The statistic of each row of ``counts`` (weights of ``sorted_values``, ascending)."""
    total = counts.sum(1)
    if statistic == "mean":
        return (counts @ sorted_values) / total
    # in the counts' own integer type (a cumulative count is at most n): the report passes
    # int16 counts, a quarter of int64's memory traffic in the passes below
    cum = np.cumsum(counts, axis=1, dtype=counts.dtype)
    lo = ((total - 1) // 2).astype(counts.dtype)
    hi = (total // 2).astype(counts.dtype)
    # the first position whose cumulative count exceeds the rank
    i_lo = (cum <= lo[:, None]).sum(1)
    i_hi = (cum <= hi[:, None]).sum(1)
    return (sorted_values[i_lo] + sorted_values[i_hi]) / 2.0


def statistic_replicates(values, counts: np.ndarray, statistic: str) -> np.ndarray:
    """``(n_boot,)``: ``statistic`` ("median" or "mean") of ``values`` ``(n,)`` on each
    trial resample ``counts`` ``(n_boot, n)``; exactly ``np.median`` / ``np.mean`` of the
    resampled values."""
    v = np.asarray(values, float)
    order = np.argsort(v, kind="stable")
    return _weighted_statistic(v[order], np.asarray(counts)[:, order], statistic)


def statistic_jackknife(values, statistic: str) -> np.ndarray:
    """``(n,)``: ``statistic`` of ``values`` with each one left out in turn."""
    n = np.size(values)
    counts = np.ones((n, n), np.int64)
    np.fill_diagonal(counts, 0)
    return statistic_replicates(values, counts, statistic)
