"""The score is a distance and its intervals resample seeds and trials together (issue: a
score and intervals a statistician would sign)."""

import numpy as np
import pytest
from scipy import stats

from pourbench.eval import dtw_matrix, matrix_scores
from pourbench.eval.metrics._bootstrap import (resample_counts, resample_key, w1_ratio_jackknife, w1_ratio_replicates,
                                               w1_ratio_replicates_reference)
from pourbench.eval.metrics._intervals import (bca_interval, combine_seeds, seed_counts, shifted_percentile_interval,
                                               statistic_jackknife, statistic_replicates)
from pourbench.eval.metrics._scores import h2_distances

#: the test-set sizes of the seven default splits of lab draw 0
SPLIT_SIZES = (8, 12, 27, 34, 96, 163, 389)


def _points(n, seed=0, d=3):
    return np.random.default_rng(seed).normal(size=(n, d))


def _dist(a, b):
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))


@pytest.mark.parametrize("n", SPLIT_SIZES)
def test_a_perfect_copy_scores_exactly_zero_at_every_split_size(n):
    x = _points(n, n)
    D = _dist(x, x)
    scores = matrix_scores(D, D.copy())[0]
    assert scores == {"w1": 0.0, "w1_ratio": 0.0, "jsd": 0.0, "ks": 0.0}
    # and so does every resample: its interval is [0, 0]
    reps = w1_ratio_replicates(D, D, resample_counts(n, 50, 1))
    assert np.all(reps[np.isfinite(reps)] == 0.0)
    assert shifted_percentile_interval(0.0, reps) == (0.0, 0.0)


def test_h2_leaves_out_the_self_pairs_which_are_the_paired_metric():
    G = np.arange(16.0).reshape(4, 4)
    assert sorted(h2_distances(G)) == sorted(set(range(16)) - {0, 5, 10, 15})


def test_a_generator_that_returns_the_demonstrations_gets_the_test_matrix_bit_for_bit():
    """DTW of (generated = demonstration i, demonstration j) equals the test-vs-test DTW
    exactly, so the copy's score is 0 through the harness's own DTW."""
    rng = np.random.default_rng(3)
    demos = [np.cumsum(rng.normal(size=rng.integers(30, 80))) for _ in range(9)]
    D = dtw_matrix(demos, n_jobs=1)
    G = dtw_matrix([d.copy() for d in demos], demos, n_jobs=1)
    assert np.array_equal(G, D)
    assert matrix_scores(D, G)[0]["w1_ratio"] == 0.0


def test_the_score_does_not_depend_on_the_order_of_the_test_trials():
    x = _points(30, 1)
    g = x + np.random.default_rng(2).normal(0.3, 0.4, x.shape)
    D, G = _dist(x, x), _dist(g, x)
    p = np.random.default_rng(5).permutation(30)
    a, b = matrix_scores(D, G)[0], matrix_scores(D[np.ix_(p, p)], G[np.ix_(p, p)])[0]
    for k in a:
        assert b[k] == pytest.approx(a[k], rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("n, rounding", [(2, None), (7, None), (40, None), (25, 1)])
def test_w1_replicates_from_counts_equal_resampling_the_arrays(n, rounding):
    """The compiled replicates (weights on arrays sorted once) against building each
    resample's h1 and h2 (no self-pairs, no pair of two copies of a trial) and calling
    scipy; ties (rounded distances) included."""
    rng = np.random.default_rng(n)
    x = rng.normal(size=(n, 1))
    D = np.abs(x - x.T)
    G = np.abs(x + rng.normal(0.5, 0.5, (n, 1)) - x.T)
    if rounding is not None:
        D, G = np.round(D, rounding), np.round(G, rounding)
    counts = resample_counts(n, 60, resample_key("cup", ("cup3",)))
    np.testing.assert_allclose(w1_ratio_replicates(D, G, counts), w1_ratio_replicates_reference(D, G, counts),
                               rtol=1e-12, atol=0)
    # the jackknife is the resample that draws every trial but one once
    ones = np.ones((n, n), np.int64) - np.eye(n, dtype=np.int64)
    np.testing.assert_allclose(w1_ratio_jackknife(D, G), w1_ratio_replicates_reference(D, G, ones), rtol=1e-12)


def test_resamples_draw_n_trials_and_depend_on_the_split_and_fold_only():
    c = resample_counts(20, 300, resample_key("cup", ("cup3",)))
    assert c.shape == (300, 20) and np.all(c.sum(1) == 20)
    assert np.array_equal(c, resample_counts(20, 300, resample_key("cup", ("cup3",))))
    assert not np.array_equal(c, resample_counts(20, 300, resample_key("cup", ("cup1",))))
    # each trial is drawn once per resample on average
    assert c.mean() == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("statistic, fn", [("median", np.median), ("mean", np.mean)])
def test_statistic_replicates_are_the_statistic_of_the_resampled_values(statistic, fn):
    v = np.round(np.random.default_rng(0).normal(size=15), 1)  # ties
    counts = resample_counts(15, 40, 7)
    want = [fn(np.repeat(v, c)) for c in counts]
    np.testing.assert_allclose(statistic_replicates(v, counts, statistic), want, rtol=1e-14)
    jack = [fn(np.delete(v, i)) for i in range(15)]
    np.testing.assert_allclose(statistic_jackknife(v, statistic), jack, rtol=1e-14)


def test_bca_agrees_with_scipy_on_one_sample():
    """An independent computation: scipy.stats.bootstrap's BCa on the mean of a skewed
    sample, against ours on our own resamples (Monte Carlo error only)."""
    x = np.random.default_rng(4).exponential(size=40)
    counts = resample_counts(40, 20000, 11)
    ours = bca_interval(x.mean(), statistic_replicates(x, counts, "mean"), statistic_jackknife(x, "mean"))
    res = stats.bootstrap((x,), np.mean, n_resamples=20000, method="BCa", random_state=0).confidence_interval
    assert ours == pytest.approx((res.low, res.high), rel=0.02)


def test_bca_and_the_shifted_interval_on_degenerate_and_one_sided_replicates():
    assert bca_interval(1.0, np.ones(50)) == (1.0, 1.0)
    # every replicate above the estimate: BCa cannot reach below them, the shifted interval can
    reps = 0.3 + np.random.default_rng(0).exponential(0.05, 500)
    lo, hi = bca_interval(0.25, reps)
    assert lo > 0.25
    lo, hi = shifted_percentile_interval(0.25, reps, bounds=(0.0, np.inf))
    m = np.median(reps)
    assert lo == pytest.approx(0.25 - (m - np.quantile(reps, 0.025))) and lo < 0.25 < hi
    assert shifted_percentile_interval(0.01, reps, bounds=(0.0, np.inf))[0] == 0.0  # cut at the range


def test_the_shifted_interval_always_holds_its_estimate():
    rng = np.random.default_rng(9)
    for _ in range(200):
        reps = rng.gamma(rng.uniform(0.3, 5), rng.uniform(0.01, 2), 300) + rng.uniform(-1, 1)
        est = rng.uniform(-2, 5)
        lo, hi = shifted_percentile_interval(est, reps)
        assert lo <= est <= hi


def test_seeds_and_trials_are_resampled_together():
    per_seed = np.array([[1.0, 2.0, 3.0], [3.0, 4.0, 5.0]])
    counts = np.array([[2, 0], [0, 2], [1, 1]])
    # the drawn seeds' mean, its deviation from all seeds' mean scaled by sqrt(k / (k - 1))
    m = per_seed.mean(0)
    np.testing.assert_allclose(combine_seeds(per_seed, counts), m + np.sqrt(2) * (np.array([1.0, 4.0, 4.0]) - m))
    # so the replicates' variance over the seeds is the seeds' sample variance / k
    many = np.random.default_rng(0).normal(size=(3, 1)) * np.ones((3, 20000))
    reps = combine_seeds(many, seed_counts(3, 20000, 2))
    assert reps.var() == pytest.approx(many[:, 0].var(ddof=1) / 3, rel=0.05)
    assert np.array_equal(combine_seeds(per_seed[:1], seed_counts(1, 3)), per_seed[0])
    c = seed_counts(3, 1000, 5)
    assert np.all(c.sum(1) == 3) and (c == 3).any() and (c == 0).any()
