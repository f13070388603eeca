"""The DMP core against a reference implementation (movement_primitives' ``DMP``) and a
known answer for the joint least-squares fit of the forcing weights."""

import numpy as np
import pytest

from pourbench.methods import DMP, basis_centers_widths, canonical_alpha, fit_forcing_weights, integrate

TAU, DT = 2.0, 0.01
N_STEPS = round(TAU / DT) + 1
T = np.linspace(0.0, TAU, N_STEPS)
N_BASIS = 25  # our default
U = T / TAU


def _min_jerk(u):
    u = np.clip(u, 0.0, 1.0)
    return 10 * u**3 - 15 * u**4 + 6 * u**5


S = _min_jerk(U)  # a time warp that is at rest (zero velocity and acceleration) at both ends

# ten distinct smooth 2-D demonstrations, each starting and ending at rest like the DMPs do
SHAPES = {
    "line": np.c_[S, 0.5 * S],
    "arc": np.c_[np.cos(np.pi * S), np.sin(np.pi * S)],
    "pour": np.c_[np.sin(np.pi * S) ** 2, S],  # first dimension starts and ends at the same value
    "sines": np.c_[S + 0.3 * np.sin(2 * np.pi * S), 0.2 * np.sin(3 * np.pi * S)],
    "poly": np.c_[S**2 * (3 - 2 * S), S * (1 - S) * (1 + 2 * S)],
    "via": np.c_[0.6 * _min_jerk(2 * U) + 0.4 * _min_jerk(2 * U - 1), _min_jerk(2 * U) - 0.5 * _min_jerk(2 * U - 1)],
    "bump": np.c_[np.exp(-(((S - 0.5) / 0.15) ** 2)) - np.exp(-((0.5 / 0.15) ** 2)), S**3],
    "eight": np.c_[np.sin(2 * np.pi * S), 0.5 * np.sin(4 * np.pi * S)],
    "spiral": np.c_[S * np.cos(3 * np.pi * S), S * np.sin(3 * np.pi * S)],
    "wiggle": np.c_[S + 0.1 * np.sin(6 * np.pi * S), 1 - S + 0.05 * np.sin(8 * np.pi * S)],
}


def _rmse(R, Y):
    return float(np.sqrt(((R - Y) ** 2).mean()))


@pytest.fixture(scope="module")
def reference_dmp():
    pytest.importorskip("movement_primitives")
    pytest.importorskip("pytransform3d")  # movement_primitives.dmp imports it
    from movement_primitives.dmp import DMP as ReferenceDMP

    return ReferenceDMP


@pytest.fixture(scope="module")
def our_rmse():
    """RMSE of our DMP's reproduction of every shape, for both weight fits."""
    out = {}
    for fit in ("lwr", "lsq"):
        rmse = []
        for Y in SHAPES.values():
            t, R = DMP(N_BASIS, weights_fit=fit).fit(Y, T).rollout()
            assert np.allclose(t, T)
            rmse.append(_rmse(R, Y))
        out[fit] = np.array(rmse)
    return out


@pytest.mark.parametrize("step_function", ["euler", "rk4"])
def test_lsq_reproduces_demos_as_well_as_movement_primitives(reference_dmp, our_rmse, step_function):
    """Median over ten shapes of RMSE(ours) / RMSE(movement_primitives) <= 1.1 with ``lsq``.

    Identical in both: the transformation system ``tau^2 ydd = alpha (beta (g - y) - tau yd)
    + f`` with the same gains (its defaults ``alpha_y = 25, beta_y = 6.25`` are ours,
    ``alpha_z = 25, beta_z = alpha_z / 4``); the canonical system ``x = exp(-alpha_x t / tau)``
    with ``x(tau) = 0.01``; the same number of kernels, centred at evenly spaced times
    including both ends; the features ``x psi_i / sum_j psi_j``; the execution time and dt
    (201 samples over 2 s); each reproduction from the demo's own start and goal (its DMP has
    no goal scaling, ours uses ``s = 1`` there), starting at rest.

    Not identical, each library's own design choice:

    * widths: its kernel is 0.8 high at the next centre (``h = -ln 0.8 / dc^2``), ours cross
      at half height midway (``h = 4 ln 2 / dc^2``, about 12x narrower in ``h``);
    * demo derivatives: its are first-order at the ends with the final velocity and
      acceleration set to 0; ours are second-order one-sided;
    * ridge: its ``imitate`` default is an absolute ``lambda = 0``; ours is relative, 1e-8;
    * integration: its ``"euler"`` is the same semi-implicit Euler as ours with 10 substeps
      per dt (``int_dt = 0.001``); its default ``"rk4"`` (``"rk4-cython"`` gives the same
      numbers) takes one RK4 step per dt and evaluates the forcing term at the end of the
      step and beyond, one dt late, which alone costs it about 1 % of the amplitude mid-
      movement.  Against ``"euler"`` the comparison is therefore one of the fits; both are
      checked.

    The comparison is fair in what matters to a user: the same demonstration, the same
    number of parameters, the same dynamics and gains and the same time grid.  It is made at
    our default 25 kernels; with few kernels (10-15) its wider kernels reproduce these
    smooth shapes better than ours however the weights are fitted.
    """
    ref = []
    for Y in SHAPES.values():
        dmp = reference_dmp(n_dims=Y.shape[1], execution_time=TAU, dt=DT, n_weights_per_dim=N_BASIS)
        dmp.imitate(T, Y)
        t, R = dmp.open_loop(step_function=step_function)
        assert t.shape == T.shape and np.allclose(t, T)
        ref.append(_rmse(R, Y))
    ref = np.array(ref)
    lsq = np.median(our_rmse["lsq"] / ref)
    lwr = np.median(our_rmse["lwr"] / ref)
    assert lsq <= 1.1
    # LWR is still LWR: its kernels are fitted one at a time and reproduce measurably worse
    assert lwr > 3.0 * lsq


def test_lsq_recovers_the_weights_of_an_exactly_representable_demo():
    """A demo integrated from known weights: ``lsq`` recovers them, LWR does not."""
    n_basis, n_steps, tau, alpha_z = 12, 2001, 2.0, 25.0
    alpha_x = canonical_alpha(0.01)
    centers, widths = basis_centers_widths(n_basis, alpha_x)
    y0, goal = np.array([0.0, 0.3]), np.array([1.0, -0.5])
    W = np.random.default_rng(0).normal(0.0, 50.0, (n_basis, 2))

    def ends(weights):
        k = len(weights)
        return integrate(weights, np.tile(y0, (k, 1)), np.tile(goal, (k, 1)), np.full(k, tau), n_steps,
                         alpha_z, alpha_z / 4, alpha_x, centers, widths)[:, -1]

    # the fit takes the demo's last sample as its goal: move W (minimum-norm, along the
    # linear map weights -> end point) so the demo ends exactly at the goal it was made with
    base = ends(np.zeros((1, n_basis, 2)))[0]
    M = ends(np.repeat(np.eye(n_basis)[:, :, None], 2, axis=2)) - base  # (n_basis, n_dims)
    W = W + M * (goal - base - (M * W).sum(0)) / (M**2).sum(0)
    Y = integrate(W[None], y0[None], goal[None], np.array([tau]), n_steps, alpha_z, alpha_z / 4, alpha_x,
                  centers, widths)[0]
    assert np.allclose(Y[-1], goal, atol=1e-10)
    t = np.linspace(0.0, tau, n_steps)
    before = Y.copy()

    def error(weights_fit):
        fitted = fit_forcing_weights(t, Y, alpha_z, alpha_z / 4, alpha_x, centers, widths,
                                     weights_fit=weights_fit, regularization=1e-12)
        return np.abs(fitted - W).max() / np.abs(W).max()

    assert error("lsq") < 2e-3  # what is left comes from the finite differences
    assert error("lwr") > 0.05
    assert np.array_equal(Y, before)


def test_lwr_stays_the_default_and_lsq_is_a_different_fit():
    Y = SHAPES["eight"]
    default = DMP(N_BASIS).fit(Y, T).weights_
    assert np.array_equal(default, DMP(N_BASIS, weights_fit="lwr", regularization=0.3).fit(Y, T).weights_)
    lsq = DMP(N_BASIS, weights_fit="lsq").fit(Y, T).weights_
    assert lsq.shape == default.shape == (N_BASIS, 2)
    assert not np.allclose(lsq, default, rtol=0.05)


def test_lsq_regularisation_is_relative_to_the_data_scale():
    Y = SHAPES["spiral"]
    before = Y.copy()
    for reg in (0.0, 1e-4):
        w = DMP(N_BASIS, weights_fit="lsq", regularization=reg).fit(Y, T).weights_
        w_mm = DMP(N_BASIS, weights_fit="lsq", regularization=reg).fit(1000.0 * Y, T).weights_
        np.testing.assert_allclose(w_mm, 1000.0 * w, rtol=1e-9, atol=1e-9 * np.abs(w_mm).max())
    assert np.array_equal(Y, before)
    # a strong ridge shrinks the weights
    strong = DMP(N_BASIS, weights_fit="lsq", regularization=1.0).fit(Y, T).weights_
    assert np.abs(strong).sum() < np.abs(w).sum()


@pytest.mark.parametrize("kwargs", [{"weights_fit": "ridge"}, {"weights_fit": "lsq", "regularization": -1e-3},
                                    {"weights_fit": "lsq", "regularization": float("nan")}])
def test_invalid_weight_fit_options_raise(kwargs):
    with pytest.raises(ValueError):
        DMP(5, **kwargs).fit(SHAPES["line"], T)
