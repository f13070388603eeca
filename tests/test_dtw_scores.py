import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pourbench.eval import dtw, dtw_matrix
from pourbench.eval import histogram_scores


def reference_dtw(a, b):
    """Independent O(nm) full-matrix symmetric2 recursion, normalised by n + m."""
    n, m = len(a), len(b)
    g = np.full((n + 1, m + 1), np.inf)
    g[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            d = abs(a[i - 1] - b[j - 1])
            g[i, j] = min(g[i - 1, j] + d, g[i, j - 1] + d, g[i - 1, j - 1] + 2 * d)
    return g[n, m] / (n + m)


def test_matches_dtw_python_plus_first_cell():
    import dtw as dtwpy

    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.normal(size=rng.integers(2, 60)).cumsum()
        b = rng.normal(size=rng.integers(2, 60)).cumsum()
        al = dtwpy.dtw(a, b, dist_method="cityblock", step_pattern="symmetric2")
        oracle = al.normalizedDistance + abs(a[0] - b[0]) / (len(a) + len(b))
        assert dtw(a, b) == pytest.approx(oracle, rel=1e-12, abs=1e-12)


def test_matches_reference_and_matrix_is_consistent():
    rng = np.random.default_rng(1)
    X = [rng.normal(size=rng.integers(1, 40)).cumsum() for _ in range(7)]
    Y = [rng.normal(size=rng.integers(1, 40)).cumsum() for _ in range(4)]
    D = dtw_matrix(X)
    C = dtw_matrix(X, Y, n_jobs=2)
    for i, a in enumerate(X):
        for j, b in enumerate(Y):
            assert C[i, j] == pytest.approx(reference_dtw(a, b), rel=1e-12)
        for j, b in enumerate(X):
            assert D[i, j] == pytest.approx(0.0 if i == j else reference_dtw(a, b), rel=1e-12, abs=1e-15)
    assert np.array_equal(D, D.T)


def test_rejects_bad_series():
    with pytest.raises(ValueError, match="non-finite"):
        dtw([0.0, np.nan], [1.0])
    with pytest.raises(ValueError, match="empty"):
        dtw([], [1.0])


series = arrays(np.float64, st.integers(1, 30), elements=st.floats(-100, 100, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(series, series)
def test_dtw_properties(a, b):
    assert dtw(a, a) == 0.0
    assert dtw(a, b) == pytest.approx(dtw(b, a), rel=1e-12, abs=1e-12)
    assert dtw(a, b) >= 0.0
    if len(a) == len(b):
        lockstep = np.abs(a - b).sum() * 2 / (len(a) + len(b))  # the diagonal path
        assert dtw(a, b) <= lockstep + 1e-9


samples = arrays(np.float64, st.integers(2, 60), elements=st.floats(0, 50, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(samples, samples, st.randoms())
def test_score_properties(x, y, rnd):
    same = histogram_scores(x, x)
    assert same["w1"] == 0.0 and same["ks"] == 0.0 and same["jsd"] == pytest.approx(0.0, abs=1e-7)
    s1 = histogram_scores(x, y)
    perm = list(y)
    rnd.shuffle(perm)
    s2 = histogram_scores(x[::-1].copy(), np.array(perm))
    for k in ("w1", "ks", "jsd"):
        assert s1[k] == pytest.approx(s2[k], rel=1e-9, abs=1e-12)
    assert 0.0 <= s1["ks"] <= 1.0 and 0.0 <= s1["jsd"] <= 1.0 + 1e-12


def test_scores_known_answer():
    h1 = np.array([1.0, 2.0, 3.0, 4.0])
    s = histogram_scores(h1, h1 + 1.0)
    assert s["w1"] == pytest.approx(1.0)
    assert s["w1_ratio"] == pytest.approx(1.0 / 2.5)
    assert s["ks"] == pytest.approx(0.25)


def test_lock_step_kernel_with_uneven_schedules():
    from pourbench.eval.metrics._dtw import dtw_pairs

    rng = np.random.default_rng(5)
    X = [rng.normal(size=rng.integers(1, 90)).cumsum() for _ in range(23)]
    pairs = np.array([(i, j) for i in range(23) for j in range(23) if (i * 7 + j) % 5 == 0])
    for n_jobs in (1, 2):
        for sub in (pairs[:3], pairs):  # fewer tasks than threads x lanes, and many
            got = dtw_pairs(X, sub, n_jobs=n_jobs)
            ref = [dtw(X[i], X[j]) for i, j in sub]
            assert np.array_equal(got, ref)  # the same operations in the same order, lane by lane


def test_endings_partition_the_rollouts_and_upright_means_within_3_deg():
    from pourbench.eval.metrics._outcome import ending, out_of_range

    theta = np.array([[1.0, 40.0, 3.9, 3.9],    # stopped 2.9 deg from theta_1: upright
                      [1.0, 40.0, 4.1, 4.1],    # stopped 3.1 deg away: tilted
                      [1.0, 40.0, 60.0, 70.0],  # never stopped: cut
                      [0.0, -6.0, 0.0, 0.0]])   # stopped upright, but dipped below -5 deg
    lengths = np.array([3, 3, 4, 3])
    fired = np.array([True, True, False, True])
    e = ending(theta, lengths, fired)
    np.testing.assert_array_equal(e["stopped"], [True, False, False, True])
    np.testing.assert_array_equal(e["stopped_tilted"], [False, True, False, False])
    np.testing.assert_array_equal(e["cut"], [False, False, True, False])
    assert (e["stopped"].astype(int) + e["stopped_tilted"] + e["cut"] == 1).all()
    # range [-5, 55 + 10]: only the cut rollout (70 deg) and the dip (-6 deg) leave it
    np.testing.assert_array_equal(out_of_range(theta, lengths, 55.0), [False, False, True, True])
    # padding past a rollout's length does not count
    np.testing.assert_array_equal(out_of_range(theta, np.array([3, 3, 3, 1]), 55.0), [False] * 4)
