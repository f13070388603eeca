"""Known answers and independent computations for the ProMP core."""

import numpy as np
import pytest

from pourbench.methods import ProMP

S = np.linspace(0.0, 1.0, 100)
POUR = 60 * np.sin(np.pi * S) ** 2  # starts and ends upright
MIN_JERK = 10 * S**3 - 15 * S**4 + 6 * S**5


def independent_basis(n_basis, n_steps):
    """The documented basis, written out again: centres over [-d, 1 + d], width d."""
    d = 1.0 / (n_basis - 3)
    c = np.linspace(-d, 1 + d, n_basis)
    s = np.linspace(0, 1, n_steps)
    b = np.exp(-((s[:, None] - c) ** 2) / (2 * d**2))
    return b / b.sum(1, keepdims=True)


def ridge_lstsq(Phi, y, ridge):
    """Ridge least squares as an augmented ordinary least-squares problem."""
    lam = ridge * np.mean(np.diag(Phi.T @ Phi))
    A = np.vstack([Phi, np.sqrt(lam) * np.eye(Phi.shape[1])])
    b = np.concatenate([y, np.zeros(Phi.shape[1])])
    return np.linalg.lstsq(A, b, rcond=None)[0]


def pour_demos(n, rng, noise=0.3):
    """Pour-like curves: amplitude, peak time and plateau vary from demo to demo."""
    amp = rng.uniform(40, 90, n)
    peak = rng.uniform(0.35, 0.65, n)
    width = rng.uniform(0.15, 0.3, n)
    Y = amp[:, None] * np.exp(-((S - peak[:, None]) ** 2) / (2 * width[:, None] ** 2))
    return Y + noise * rng.standard_normal(Y.shape)


def linear_context_demos(n, rng, noise=1e-3):
    """Curves that are an exact linear function of a 2-D context, plus small noise."""
    Z = np.c_[rng.uniform(0.2, 0.8, n), rng.uniform(100.0, 400.0, n)]  # e.g. a fill level and a mass in g
    Y = curves_of(Z) + noise * rng.standard_normal((n, S.size))
    log_t = log_duration_of(Z)
    return Z, Y, log_t


def curves_of(Z):
    f0 = 30 * np.sin(np.pi * S) ** 2
    f1 = 40 * np.sin(np.pi * S) ** 2 * S
    f2 = 0.05 * MIN_JERK
    return f0 + Z[:, :1] * f1 + Z[:, 1:] * f2


def log_duration_of(Z):
    return 1.0 + 0.8 * Z[:, 0] - 0.002 * Z[:, 1]


def learned_state(model):
    return {k: v for k, v in vars(model).items() if k.endswith("_")}


def test_basis_is_a_partition_of_unity_and_represents_smooth_curves():
    m = ProMP(n_basis=20).fit(np.vstack([POUR, MIN_JERK]))
    Phi = m.basis()
    assert Phi.shape == (100, 20)
    assert np.allclose(Phi, independent_basis(20, 100), atol=1e-13)
    assert np.allclose(Phi.sum(1), 1.0)
    # any phase: 7 samples, 1000 samples
    assert np.allclose(m.basis(7), independent_basis(20, 7), atol=1e-13)
    rec = m.trajectory(m.demo_weights_)
    assert np.array_equal(rec, m.trajectory(m.demo_weights_, 100))  # default n_steps: the training curves'
    err = np.sqrt(((rec - np.vstack([POUR, MIN_JERK])) ** 2).mean(1)) / np.array([np.ptp(POUR), np.ptp(MIN_JERK)])
    assert np.all(err < 1e-3), err
    # a ramp, including its ends (centres one spacing outside the clock)
    ramp = 3 * S + 1
    w = m.project(ramp)
    assert np.abs(m.trajectory(w)[0] - ramp).max() < 1e-3 * np.ptp(ramp)


@pytest.mark.parametrize("shrinkage", [0.0, 0.3])
def test_without_context_is_the_classical_promp(shrinkage):
    rng = np.random.default_rng(0)
    Y = pour_demos(12, rng)
    m = ProMP(n_basis=15, ridge=1e-4, reg_covar=1e-3, shrinkage=shrinkage).fit(Y)
    Phi = independent_basis(15, 100)
    # the mean trajectory is the ridge projection of the mean demo
    w_bar = ridge_lstsq(Phi, Y.mean(0), 1e-4)
    expected = Phi @ w_bar
    got = m.mean_trajectory()
    assert got.shape == (1, 100)
    assert np.abs(got[0] - expected).max() < 1e-9 * np.abs(expected).max()
    assert np.abs(m.mean_trajectory(n_steps=37)[0] - independent_basis(15, 37) @ w_bar).max() < 1e-9 * 90
    # the weights' covariance is the sample covariance of per-demo weights, regularised
    # as documented: (1 - delta) S + (delta + reg_covar) diag(S)
    W = np.array([ridge_lstsq(Phi, y, 1e-4) for y in Y])
    assert np.allclose(m.demo_weights_, W, rtol=0, atol=1e-9 * np.abs(W).max())
    Sw = np.cov(W, rowvar=False)
    Sigma = (1 - shrinkage) * Sw + (shrinkage + 1e-3) * np.diag(np.diag(Sw))
    w_mean, out_mean, w_cov = m.condition()
    assert out_mean is None
    assert np.allclose(w_mean[0], W.mean(0), rtol=0, atol=1e-10 * np.abs(W).max())
    assert w_cov.shape == (15, 15)
    assert np.abs(w_cov - Sigma).max() < 1e-9 * np.abs(Sigma).max()
    assert np.abs(m.weights_cov_ - Sigma).max() < 1e-9 * np.abs(Sigma).max()


def test_linear_context_is_recovered_on_unseen_contexts():
    rng = np.random.default_rng(1)
    Z, Y, log_t = linear_context_demos(30, rng)
    m = ProMP(n_basis=20).fit(Y, context=Z, outputs=log_t)
    Z_new = np.c_[rng.uniform(0.25, 0.75, 10), rng.uniform(120.0, 380.0, 10)]
    truth = curves_of(Z_new)
    pred = m.mean_trajectory(Z_new)
    spread = Y.std(0).mean()
    rmse = np.sqrt(((pred - truth) ** 2).mean())
    print(f"recovery RMSE {rmse:.2e}, spread of the curves {spread:.2f}, ratio {rmse / spread:.2e}")
    assert rmse < 2e-3 * spread
    w_mean, out_mean, w_cov = m.condition(Z_new)
    assert w_mean.shape == (10, 20) and out_mean.shape == (10, 1) and w_cov.shape == (20, 20)
    err_t = np.abs(out_mean[:, 0] - log_duration_of(Z_new)).max()
    print(f"log-duration max error {err_t:.2e} (spread {log_t.std():.3f})")
    assert err_t < 1e-3 * log_t.std()
    # the context explains almost all of the variance: the conditional covariance of the
    # curve is far below the unconditional one
    Phi = m.basis()
    cond_var = np.einsum("tb,bc,tc->t", Phi, w_cov, Phi).mean()
    marg_var = np.einsum("tb,bc,tc->t", Phi, m.weights_cov_, Phi).mean()
    assert cond_var < 1e-3 * marg_var
    # a single query as a 1-D array
    assert np.allclose(m.mean_trajectory(Z_new[3]), pred[3:4])


def test_conditioning_agrees_with_plain_numpy_gaussian_conditioning():
    rng = np.random.default_rng(2)
    n, nb = 25, 10
    Z = rng.normal(size=(n, 3)) * [1.0, 50.0, 0.01] + [0.0, 300.0, 2.0]
    Y = pour_demos(n, rng) + 10 * np.tanh(Z[:, :1] - 0.2 * (Z[:, 1:2] - 300) / 50) * S
    out = np.c_[np.log(rng.uniform(2, 6, n)) + 0.1 * Z[:, 0], rng.normal(size=n)]
    reg = 1e-3
    m = ProMP(n_basis=nb, reg_covar=reg).fit(Y, context=Z, outputs=out)
    Phi = independent_basis(nb, 100)
    W = np.array([ridge_lstsq(Phi, y, m.ridge) for y in Y])
    X = np.hstack([W, out, Z])
    # the documented regularisation, written in original units: reg_covar * each variance
    Sigma = np.cov(X, rowvar=False)
    Sigma = Sigma + reg * np.diag(np.diag(Sigma))
    mu = X.mean(0)
    a, b = slice(0, nb + 2), slice(nb + 2, None)
    Sbb_inv = np.linalg.inv(Sigma[b, b])
    z_new = rng.normal(size=(4, 3)) * [1.0, 50.0, 0.01] + [0.0, 300.0, 2.0]
    mean_a = mu[a] + (z_new - mu[b]) @ (Sigma[a, b] @ Sbb_inv).T
    cov_a = Sigma[a, a] - Sigma[a, b] @ Sbb_inv @ Sigma[b, a]
    w_mean, out_mean, w_cov = m.condition(z_new)
    assert np.allclose(w_mean, mean_a[:, :nb], rtol=1e-8, atol=1e-8 * np.abs(mean_a[:, :nb]).max())
    assert np.allclose(out_mean, mean_a[:, nb:], rtol=1e-8, atol=1e-10)
    assert np.allclose(w_cov, cov_a[:nb, :nb], rtol=1e-7, atol=1e-9 * np.abs(cov_a).max())
    assert np.allclose(m.conditional_cov_, cov_a, rtol=1e-7, atol=1e-9 * np.abs(cov_a).max())
    # the standardised covariance is the correlation matrix plus reg_covar on the diagonal
    corr = np.corrcoef(X, rowvar=False)
    assert np.allclose(m.covariance_, corr + reg * np.eye(X.shape[1]), atol=1e-10)
    # sampling: the draws' moments are the conditional ones
    ws, os_ = m.sample(z_new[:1], n_samples=20000, random_state=0)
    assert ws.shape == (1, 20000, nb) and os_.shape == (1, 20000, 2)
    draws = np.concatenate([ws[0], os_[0]], 1)
    sd = np.sqrt(np.diag(cov_a))
    assert np.all(np.abs(draws.mean(0) - mean_a[0]) < 0.05 * sd)
    emp = np.cov(draws, rowvar=False) / np.outer(sd, sd)
    assert np.abs(emp - cov_a / np.outer(sd, sd)).max() < 0.05


def test_ledoit_wolf_intensity_matches_scikit_learn():
    sklearn_covariance = pytest.importorskip("sklearn.covariance")
    rng = np.random.default_rng(3)
    Z, Y, log_t = linear_context_demos(15, rng, noise=0.5)
    m = ProMP(n_basis=12, shrinkage="ledoit-wolf").fit(Y, context=Z, outputs=log_t)
    X = np.hstack([m.demo_weights_, log_t[:, None], Z])
    Xs = (X - X.mean(0)) / X.std(0, ddof=1)
    delta = sklearn_covariance.ledoit_wolf_shrinkage(Xs, assume_centered=True)
    assert 0 < m.shrinkage_ <= 1
    assert m.shrinkage_ == pytest.approx(delta, rel=1e-10)
    C = np.corrcoef(X, rowvar=False)
    p = X.shape[1]
    assert np.allclose(m.covariance_, (1 - delta) * C + (delta + m.reg_covar) * np.eye(p), atol=1e-10)


def test_units_and_offsets_of_the_context_do_not_matter():
    rng = np.random.default_rng(4)
    Z, Y, log_t = linear_context_demos(20, rng, noise=0.5)
    Z_new = np.c_[rng.uniform(0.2, 0.8, 6), rng.uniform(100.0, 400.0, 6)]
    ref = ProMP(n_basis=15).fit(Y, context=Z, outputs=log_t)
    ref_mean = ref.mean_trajectory(Z_new)
    ref_w, ref_t, ref_cov = ref.condition(Z_new)
    for a, c in (([1000.0, 1.0], [0.0, 0.0]), ([1.0, 1e-3], [0.0, 0.0]), ([1.0, 1.0], [-7.0, 250.0]),
                 ([1e3, 1e-3], [5.0, -1.0])):
        m = ProMP(n_basis=15).fit(Y, context=Z * a + c, outputs=log_t)
        got = m.mean_trajectory(Z_new * a + c)
        assert np.abs(got - ref_mean).max() <= 1e-8 * np.abs(ref_mean).max()
        w, t, cov = m.condition(Z_new * a + c)
        assert np.abs(t - ref_t).max() <= 1e-8 * np.abs(ref_t).max()
        assert np.abs(cov - ref_cov).max() <= 1e-8 * np.abs(ref_cov).max()
    # outputs in other units: predicted in those units, the curve unchanged
    m = ProMP(n_basis=15).fit(Y, context=Z, outputs=1000 * log_t + 3)
    assert np.abs(m.mean_trajectory(Z_new) - ref_mean).max() <= 1e-8 * np.abs(ref_mean).max()
    assert np.allclose(m.condition(Z_new)[1], 1000 * ref_t + 3, rtol=1e-10)


def test_no_side_effects_and_deterministic():
    rng = np.random.default_rng(5)
    Z, Y, log_t = linear_context_demos(10, rng, noise=0.5)
    Z_new = Z[:3] + 0.01
    copies = [a.copy() for a in (Y, Z, log_t, Z_new)]
    m = ProMP(n_basis=12, shrinkage="ledoit-wolf")
    params = dict(vars(m))
    assert params == {"n_basis": 12, "ridge": 1e-6, "reg_covar": 1e-4, "shrinkage": "ledoit-wolf"}
    m.fit(Y, context=Z, outputs=log_t)
    first = {k: np.copy(v) for k, v in learned_state(m).items()}
    w, t, cov = m.condition(Z_new)
    m.mean_trajectory(Z_new)
    m.sample(Z_new, 3, random_state=0)
    m.trajectory(w)
    for before, after in zip(copies, (Y, Z, log_t, Z_new)):
        assert np.array_equal(before, after)
    # hyperparameters untouched; fitting again (same or fresh object, list input) gives the same state
    assert {k: v for k, v in vars(m).items() if not k.endswith("_")} == params
    m.fit(Y, context=Z, outputs=log_t)
    other = ProMP(n_basis=12, shrinkage="ledoit-wolf").fit(list(Y), context=Z, outputs=log_t)
    for state in (learned_state(m), learned_state(other)):
        assert state.keys() == first.keys()
        for k, v in first.items():
            assert np.array_equal(state[k], v), k
    # what condition returns is not the model's state
    cov[:] = 0.0
    w[:] = 0.0
    assert np.array_equal(m.condition(Z_new)[2], first["conditional_cov_"][:12, :12])
    # sampling is reproducible through random_state and varies without it being fixed
    a1, b1 = m.sample(Z_new, 4, random_state=7)
    a2, b2 = m.sample(Z_new, 4, random_state=7)
    assert np.array_equal(a1, a2) and np.array_equal(b1, b2)
    assert not np.array_equal(a1, m.sample(Z_new, 4, random_state=8)[0])


@pytest.mark.parametrize("shrinkage", [0.0, "ledoit-wolf"])
def test_fewer_demos_than_dimensions_is_well_posed(shrinkage):
    rng = np.random.default_rng(6)
    n, nb, dc = 5, 20, 6  # 5 demos; 27 dimensions; even the context block alone is singular
    Z = rng.normal(size=(n, dc))
    Y = pour_demos(n, rng) + 5 * Z[:, :1] * S
    log_t = np.log(rng.uniform(2, 6, n))
    reg = 1e-4
    m = ProMP(n_basis=nb, reg_covar=reg, shrinkage=shrinkage).fit(Y, context=Z, outputs=log_t)
    p = nb + 1 + dc
    assert np.linalg.matrix_rank(np.cov(np.hstack([m.demo_weights_, log_t[:, None], Z]), rowvar=False)) <= n - 1
    Z_new = rng.normal(size=(8, dc))
    w, t, cov = m.condition(Z_new)
    pred = m.mean_trajectory(Z_new)
    assert np.all(np.isfinite(w)) and np.all(np.isfinite(t)) and np.all(np.isfinite(cov)) and np.all(np.isfinite(pred))
    # the conditional covariance, in standardised units, lies within [reg_covar, p + reg_covar]
    k = nb + 1
    std_cov = m.conditional_cov_ / np.outer(m.scale_[:k], m.scale_[:k])
    ev = np.linalg.eigvalsh(std_cov)
    assert ev.min() >= reg * (1 - 1e-9) and ev.max() <= p + reg
    # and so does the whole joint covariance, though the sample covariance has rank n - 1
    ev_joint = np.linalg.eigvalsh(m.covariance_)
    assert ev_joint.min() >= reg * (1 - 1e-9) and ev_joint.max() <= p + reg
    np.linalg.cholesky(m.weights_cov_)
    print(f"shrinkage {m.shrinkage_:.3f}: condition numbers, joint {ev_joint.max() / ev_joint.min():.1e}, "
          f"conditional {ev.max() / ev.min():.1e}")
    # no blow-up far from the demos: the prediction stays within a few demo ranges
    assert np.abs(pred).max() < 5 * np.abs(Y).max()
    ws, os_ = m.sample(Z_new, 50, random_state=0)
    assert np.all(np.isfinite(ws)) and np.all(np.isfinite(os_))
    if shrinkage == 0.0:
        # with 5 demos and 6 context columns the regression interpolates: each training
        # context gives back its own demo
        rec = m.mean_trajectory(Z)
        assert np.sqrt(((rec - Y) ** 2).mean()) < 0.02 * Y.std(0).mean()


def test_invalid_inputs_are_refused():
    rng = np.random.default_rng(7)
    Y = pour_demos(6, rng)
    with pytest.raises(ValueError):
        ProMP(n_basis=3).fit(Y)
    with pytest.raises(ValueError):
        ProMP().fit([Y[0], Y[1][:50]])
    with pytest.raises(ValueError):
        ProMP().fit(Y, context=np.ones((5, 2)))
    with pytest.raises(ValueError):
        ProMP(shrinkage="oas").fit(Y)
    with pytest.raises(ValueError):
        ProMP(reg_covar=0.0).fit(Y)
    m = ProMP().fit(Y, context=rng.normal(size=(6, 2)))
    with pytest.raises(ValueError):
        m.condition(None)
    with pytest.raises(ValueError):
        m.condition(np.ones((2, 3)))
    with pytest.raises(AttributeError):
        ProMP().condition(None)
