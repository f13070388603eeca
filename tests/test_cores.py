"""Known answers and the numerical pitfalls of DMP, GMR and FPCA."""

import numpy as np
import pytest

from pourbench.methods import DMP, FPCA, GMR
from pourbench.methods import basis_centers_widths, canonical_alpha, integrate

T = np.linspace(0, 2, 300)
S = T / 2
MIN_JERK = 10 * S**3 - 15 * S**4 + 6 * S**5
POUR = 60 * np.sin(np.pi * T / 2) ** 2  # starts and ends upright


def test_dmp_reproduces_demo_and_ends_at_rest():
    Y = np.c_[POUR, MIN_JERK]
    dmp = DMP(n_basis=40).fit(Y, T)
    t, R = dmp.rollout()
    rmse = np.sqrt(((R - Y) ** 2).mean(0)) / np.ptp(Y, 0)
    assert np.all(rmse < 0.01)
    v = np.gradient(R, t, axis=0)
    peak_speed = np.abs(np.gradient(Y, T, axis=0)).max(0)
    assert np.all(np.abs(R[-1] - Y[-1]) < 0.01 * np.ptp(Y, 0))
    assert np.all(np.abs(v[-1]) < 0.05 * peak_speed)


def test_dmp_start_equals_goal_does_not_collapse():
    dmp = DMP().fit(POUR[:, None], T)
    _, R = dmp.rollout()
    assert R[:, 0].max() == pytest.approx(POUR.max(), rel=0.02)
    # the classic (g - y0) factor would have switched the forcing term off entirely
    w = dmp.weights_[None]
    flat = integrate(w, [[0.0]], [[0.0]], [2.0], 300, 25.0, 6.25, dmp.alpha_x_, dmp.centers_, dmp.widths_,
                     scale=[[0.0]])
    assert np.abs(flat).max() < 1e-9


def test_dmp_goal_change_stays_monotone():
    dmp = DMP().fit(MIN_JERK[:, None], T)
    for goal in (0.3, 3.0):
        _, R = dmp.rollout(goal=[goal])
        steps = np.diff(R[:, 0]) * np.sign(goal)
        assert steps.min() > -1e-3 * abs(goal)
        assert R[-1, 0] == pytest.approx(goal, rel=0.01)
    # without the demo-relative scaling the same goal change overshoots and comes back
    _, R = dmp.rollout(goal=[3.0])
    w = dmp.weights_[None]
    raw = integrate(w, [[0.0]], [[3.0]], [2.0], 300, 25.0, 6.25, dmp.alpha_x_, dmp.centers_, dmp.widths_)[0, :, 0]
    assert not np.allclose(raw, R[:, 0], atol=0.05)


def test_canonical_system_has_decayed_and_widths_follow_spacing():
    ax = canonical_alpha(0.01)
    assert np.exp(-ax) == pytest.approx(0.01)
    c, h = basis_centers_widths(10, ax)
    # neighbouring kernels cross at half height
    mid = (c[:-1] + c[1:]) / 2
    assert np.allclose(np.exp(-h[:-1] * (mid - c[:-1]) ** 2), 0.5)


def test_dmp_does_not_modify_input():
    Y = np.c_[POUR]
    before = Y.copy()
    DMP().fit(Y, T).rollout(y0=[1.0])
    assert np.array_equal(Y, before)


def test_gmr_one_component_is_exact_conditional():
    rng = np.random.default_rng(0)
    cov = np.array([[2.0, 0.8, 0.3], [0.8, 1.0, -0.2], [0.3, -0.2, 0.5]])
    X = rng.multivariate_normal([1.0, -2.0, 0.5], cov, 20000)
    g = GMR(n_components=1, reg_covar=1e-9).fit(X)
    mu, S = X.mean(0), np.cov(X, rowvar=False, bias=True)
    q = np.array([[0.0, 1.0], [2.0, -1.0]])
    mean, c = g.predict(q, given=[0, 2], return_cov=True)
    gi, o = [0, 2], [1]
    gain = S[np.ix_(o, gi)] @ np.linalg.inv(S[np.ix_(gi, gi)])
    exact = mu[o] + (q - mu[gi]) @ gain.T
    exact_cov = S[np.ix_(o, o)] - gain @ S[np.ix_(gi, o)]
    np.testing.assert_allclose(mean, exact, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(c[0], exact_cov, rtol=1e-5)


def test_gmr_recovers_sine_from_noisy_samples():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 2 * np.pi, 3000)
    y = np.sin(x) + rng.normal(0, 0.1, x.size)
    g = GMR(n_components=10, random_state=0).fit(np.c_[x, y])
    q = np.linspace(0.3, 2 * np.pi - 0.3, 50)
    assert np.abs(g.predict(q[:, None], [0])[:, 0] - np.sin(q)).max() < 0.1


def test_gmr_far_query_uses_log_sum_exp():
    rng = np.random.default_rng(2)
    X = np.r_[rng.normal(0, 0.1, (500, 2)), rng.normal(5, 0.1, (500, 2))]
    g = GMR(n_components=2).fit(X)
    out = g.predict(np.array([[200.0]]), [0])  # each density underflows to 0 in linear space
    assert np.isfinite(out).all()


def test_gmr_regularisation_is_relative_to_scale():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, 2000)
    X = np.c_[x, 2 * x + rng.normal(0, 0.01, x.size)]
    small = GMR(n_components=3, reg_covar=1e-3).fit(X * 1e-4).predict(np.array([[0.5e-4]]), [0])
    big = GMR(n_components=3, reg_covar=1e-3).fit(X * 1e4).predict(np.array([[0.5e4]]), [0])
    np.testing.assert_allclose(small / 1e-4, big / 1e4, rtol=1e-6)
    assert small[0, 0] / 1e-4 == pytest.approx(1.0, abs=0.02)


def _clusters(n_per=600, d=3, k=4, seed=0):
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.normal(size=(n_per, d)) @ rng.normal(size=(d, d)) * 0.3 + rng.normal(size=d) * 3
                           for _ in range(k)])


@pytest.mark.parametrize("n_steps", [1, 3, 8])
def test_em_takes_scikit_learns_steps(n_steps):
    # the same seeding and the same E and M steps: after a fixed number of steps the
    # parameters agree with scikit-learn's to rounding (no convergence test involved)
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    from pourbench.methods._em import fit_gaussian_mixture

    for d, k in ((3, 4), (2, 7)):
        X = _clusters(d=d, k=k)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            want = GaussianMixture(k, covariance_type="full", reg_covar=1e-3, init_params="k-means++",
                                   random_state=3, max_iter=n_steps, tol=0).fit(X)
            got = fit_gaussian_mixture(X, k, reg_covar=1e-3, random_state=3, max_iter=n_steps, tol=0)
        for name in ("weights_", "means_", "covariances_", "precisions_cholesky_", "precisions_"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-9, atol=1e-12, err_msg=name)
        assert got.lower_bound_ == pytest.approx(want.lower_bound_, rel=1e-12)
        assert got.n_iter_ == want.n_iter_ == n_steps and not got.converged_


def test_em_converges_where_scikit_learn_does_and_scores_like_it():
    from sklearn.mixture import GaussianMixture

    from pourbench.methods._em import fit_gaussian_mixture

    X = _clusters(seed=1)
    want = GaussianMixture(4, covariance_type="full", reg_covar=1e-4, init_params="k-means++", random_state=0,
                           n_init=2).fit(X)
    got = fit_gaussian_mixture(X, 4, reg_covar=1e-4, random_state=0, n_init=2)
    assert got.converged_ and got.n_iter_ == want.n_iter_
    np.testing.assert_allclose(got.means_, want.means_, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(got.score_samples(X), want.score_samples(X), rtol=1e-9)  # sklearn's own scoring
    assert np.isclose(got.weights_.sum(), 1.0)


def test_em_refuses_a_collapsed_component_and_warns_when_not_converged():
    from sklearn.exceptions import ConvergenceWarning

    from pourbench.methods._em import fit_gaussian_mixture

    with pytest.raises(ValueError, match="not positive definite"):
        fit_gaussian_mixture(np.zeros((20, 2)), 2, reg_covar=0.0, random_state=0)
    with pytest.raises(ValueError, match="n_samples >= n_components"):
        fit_gaussian_mixture(np.ones((3, 2)), 4)
    with pytest.warns(ConvergenceWarning, match="did not converge"):
        fit_gaussian_mixture(_clusters(), 4, random_state=0, max_iter=2, tol=0)


def test_fpca_reconstructs_and_explains_variance():
    t = np.linspace(0, 1, 120)
    rng = np.random.default_rng(4)
    coef = rng.normal(size=(40, 3))
    X = coef[:, :1] * np.sin(np.pi * t) + coef[:, 1:2] * t + coef[:, 2:] * np.cos(3 * np.pi * t)
    p = FPCA(n_components=3).fit(X)
    R = p.inverse_transform(p.transform(X), n_points=120)
    assert np.abs(R - X).max() < 0.01 * np.ptp(X)
    assert p.explained_variance_ratio_.sum() == pytest.approx(1.0, abs=1e-3)
    assert np.all(np.diff(p.explained_variance_ratio_) <= 0)
    # fewer components explain less
    assert FPCA(n_components=1).fit(X).explained_variance_ratio_.sum() < 0.99


def test_fpca_multidimensional_and_variable_length():
    t1, t2 = np.linspace(0, 1, 80), np.linspace(0, 1, 130)
    curves = [np.c_[np.sin(np.pi * t) * a, t * a] for t, a in ((t1, 1.0), (t2, 2.0), (t1, 3.0), (t2, 0.5))]
    p = FPCA(n_components=2).fit(curves)
    R = p.inverse_transform(p.transform(curves), n_points=80)
    assert R.shape == (4, 80, 2)
    assert np.abs(R[0] - curves[0]).max() < 0.01
