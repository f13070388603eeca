"""Discrete dynamical movement primitives (Ijspeert et al. 2013), fitted by LWR (default) or ridge.

Transformation system (per dimension), canonical system and forcing term::

    tau dz/dt = alpha_z (beta_z (g - y) - z) + s f(x)
    tau dy/dt = z
    tau dx/dt = -alpha_x x
    f(x) = x * sum_i psi_i(x) w_i / sum_i psi_i(x),   psi_i = exp(-h_i (x - c_i)^2)

Design choices that avoid the classic pitfalls:

* ``alpha_x`` is set so that the phase has decayed to ``final_phase`` (default 0.01) at
  ``t = tau``; the forcing term is then negligible at the end of the movement.
* The centres are spaced evenly in *time* (``c_i = exp(-alpha_x t_i)``) and each width
  comes from its spacing, so neighbouring kernels cross at half height
  (``h_i = 4 ln 2 / (c_{i+1} - c_i)^2``): no hand-tuned widths.
* Weights by locally weighted regression, one weighted least-squares fit per kernel
  (Schaal & Atkeson 1998): ``w_i = sum_t psi_i x_t f_t / sum_t psi_i x_t^2`` -- the
  source paper's choice and the default.  Each kernel is fitted as if it were alone, so
  where neighbours overlap the learned ``f`` is a smoothed version of the target.
  Optionally (``weights_fit="lsq"``) all weights of a dimension are fitted *jointly* by
  ridge regression on the normalised features ``Phi`` (the columns ``x psi_i / sum psi``):
  ``w = argmin ||Phi w - f||^2 + lambda ||w||^2``, with ``lambda`` relative to the mean of
  ``diag(Phi^T Phi)`` so that it does not depend on the number of samples or the units.
* Scaling ``s``: the classic ``(g - y0)`` factor is taken *relative to the demo's own*
  ``(g_d - y0_d)``, which reproduces the demo exactly for its own start and goal and
  scales it spatially (hence stays monotone) for a new goal.  When the demo's start and
  goal (nearly) coincide -- a pour starts and ends upright -- that ratio is meaningless
  and ``s = 1``: the forcing term is used as learned, so the movement is still
  reproduced instead of collapsing to nothing.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lstsq

from .. import _libm as libm

_LN2 = libm.log(2.0)


def canonical_alpha(final_phase: float = 0.01) -> float:
    """``alpha_x`` such that ``x(tau) = final_phase``."""
    return -libm.log(final_phase)


def basis_centers_widths(n_basis: int, alpha_x: float):
    """Centres in phase (evenly spaced in time) and widths from their spacing."""
    t = np.linspace(0.0, 1.0, n_basis)
    c = libm.exp(-alpha_x * t)
    gaps = np.abs(np.diff(c))
    gaps = np.append(gaps, gaps[-1])
    return c, 4.0 * _LN2 / gaps**2


def _features(x, centers, widths):
    psi = libm.exp(-widths * (x[..., None] - centers) ** 2)
    return psi / np.maximum(psi.sum(-1, keepdims=True), 1e-300) * x[..., None]


_WEIGHTS_FITS = ("lwr", "lsq")


def fit_forcing_weights(t, Y, alpha_z, beta_z, alpha_x, centers, widths, *, weights_fit: str = "lwr",
                        regularization: float = 1e-8):
    """Forcing-term weights for one demonstration.

    Parameters
    ----------
    t : ndarray, shape (n_steps,)
        Sample times of the demo (increasing; ``tau = t[-1] - t[0]``).
    Y : ndarray, shape (n_steps, n_dims)
        The demo.  Not modified.
    alpha_z, beta_z : float
        Gains of the transformation system.
    alpha_x : float
        Decay of the canonical system.
    centers, widths : ndarray, shape (n_basis,)
        The kernels, as returned by :func:`basis_centers_widths`.
    weights_fit : {"lwr", "lsq"}, default "lwr"
        ``"lwr"``: locally weighted regression, one weighted least-squares fit per kernel
        (Schaal & Atkeson 1998; the default, and the method's published behaviour).
        ``"lsq"``: one joint ridge regression of all kernels' weights per dimension.
    regularization : float, default 1e-8
        Only for ``"lsq"``: the ridge, *relative* to the data's scale.  The penalty
        ``lambda ||w||^2`` uses ``lambda = regularization * mean(diag(Phi^T Phi))``, where
        ``Phi (n_steps, n_basis)`` is the design matrix of normalised features; the fit is
        therefore invariant to the number of samples and to the demo's units (the weights
        scale with ``Y``).  ``0`` gives the (minimum-norm) ordinary least-squares fit.
        Keep it well below ``final_phase**2``: the features carry the factor ``x``, so the
        last kernels' diagonal entries are about ``final_phase**2`` times the mean and a
        larger ridge shrinks their weights (the end of the movement) first.

    Raises
    ------
    ValueError
        For an unknown ``weights_fit`` or a negative (or NaN) ``regularization``.

    Returns
    -------
    weights : ndarray, shape (n_basis, n_dims)
    """
    if weights_fit not in _WEIGHTS_FITS:
        raise ValueError(f"weights_fit must be one of {_WEIGHTS_FITS}, got {weights_fit!r}")
    if not regularization >= 0.0:
        raise ValueError(f"regularization must be >= 0, got {regularization!r}")
    tau = t[-1] - t[0]
    s = (t - t[0]) / tau
    x = libm.exp(-alpha_x * s)
    # second-order one-sided differences at the ends: first-order ones put a spurious
    # acceleration at t = 0 that the start of the rollout would reproduce as a dip
    yd = np.gradient(Y, t, axis=0, edge_order=2)
    ydd = np.gradient(yd, t, axis=0, edge_order=2)
    g = Y[-1]
    f_target = tau**2 * ydd - alpha_z * (beta_z * (g - Y) - tau * yd)
    if weights_fit == "lsq":
        return _ridge(_features(x, centers, widths), f_target, regularization)
    psi = libm.exp(-widths * (x[:, None] - centers) ** 2)  # (n_steps, n_basis)
    # one weighted least-squares fit per kernel, regressor x (the phase)
    num = (psi * x[:, None]).T @ f_target  # (n_basis, n_dims)
    den = (psi * x[:, None] ** 2).sum(0)[:, None]
    return num / np.maximum(den, 1e-12)


def _ridge(Phi, F, regularization):
    """``argmin_W ||Phi W - F||^2 + lambda ||W||^2`` for every column of ``F`` at once.

    ``Phi (n_steps, n_basis)``, ``F (n_steps, n_dims)`` -> ``W (n_basis, n_dims)``, with
    ``lambda = regularization * mean(diag(Phi^T Phi))``.  Solved as the augmented least-
    squares problem ``[Phi; sqrt(lambda) I] W = [F; 0]`` (SVD-based ``lstsq``), which does
    not square ``Phi``'s condition number as the normal equations would.
    """
    n_basis = Phi.shape[1]
    lam = regularization * float(np.einsum("ij,ij->", Phi, Phi)) / n_basis
    if lam > 0.0:
        Phi = np.vstack([Phi, np.sqrt(lam) * np.eye(n_basis)])
        F = np.vstack([F, np.zeros((n_basis, F.shape[1]))])
    W, *_ = lstsq(Phi, F, lapack_driver="gelsd")
    return W


def integrate(weights, y0, goal, tau, n_steps, alpha_z, beta_z, alpha_x, centers, widths,
              scale=None, substeps: int = 10):
    """Integrate a batch of DMPs.

    Parameters
    ----------
    weights : ndarray, shape (n, n_basis, n_dims)
    y0, goal : ndarray, shape (n, n_dims)
    tau : ndarray, shape (n,)  durations (s)
    n_steps : int  output samples per rollout over [0, tau]
    scale : ndarray, shape (n, n_dims), optional  forcing scale ``s`` (default 1)

    Returns
    -------
    Y : ndarray, shape (n, n_steps, n_dims)
    """
    weights = np.asarray(weights, float)
    n, _, d = weights.shape
    y = np.array(y0, float, copy=True).reshape(n, d)
    g = np.asarray(goal, float).reshape(n, d)
    tau = np.asarray(tau, float).reshape(n, 1)
    scale = np.ones((n, d)) if scale is None else np.asarray(scale, float).reshape(n, d)
    z = np.zeros((n, d))
    out = np.empty((n, n_steps, d))
    out[:, 0] = y
    dt_rel = 1.0 / (n_steps - 1) / substeps  # in units of tau
    x = np.ones(n)
    for k in range(1, n_steps):
        for _ in range(substeps):
            feats = _features(x, centers, widths)  # (n, n_basis)
            f = np.einsum("nb,nbd->nd", feats, weights) * scale
            zdot = alpha_z * (beta_z * (g - y) - z) + f  # tau * dz/dt
            # semi-implicit Euler in normalised time s = t / tau (tau cancels)
            z = z + zdot * dt_rel
            y = y + z * dt_rel
            x = x * libm.exp(-alpha_x * dt_rel)
        out[:, k] = y
    return out


class DMP:
    """A discrete DMP for one demonstration ``Y (n_steps, n_dims)``.

    Parameters
    ----------
    n_basis : int
        Kernels of the forcing term.
    alpha_z : float
        Stiffness; ``beta_z = alpha_z / 4`` (critically damped).
    final_phase : float
        Phase value at ``t = tau`` (sets ``alpha_x``).
    goal_tolerance : float
        Relative ``|g - y0|`` (to the demo's range) below which the forcing is unscaled.
    weights_fit : {"lwr", "lsq"}, default "lwr"
        How the forcing weights are fitted: ``"lwr"``, locally weighted regression (one
        fit per kernel, the default and the published method) or ``"lsq"``, one joint
        ridge regression per dimension (see :func:`fit_forcing_weights`).
    regularization : float, default 1e-8
        Ridge of the ``"lsq"`` fit, relative to the data's scale: ``lambda =
        regularization * mean(diag(Phi^T Phi))`` for the design matrix ``Phi (n_steps,
        n_basis)``; keep it well below ``final_phase**2``.  Ignored by ``"lwr"``.
    """

    def __init__(self, n_basis: int = 25, alpha_z: float = 25.0, final_phase: float = 0.01,
                 goal_tolerance: float = 0.05, *, weights_fit: str = "lwr", regularization: float = 1e-8):
        self.n_basis = n_basis
        self.alpha_z = alpha_z
        self.final_phase = final_phase
        self.goal_tolerance = goal_tolerance
        self.weights_fit = weights_fit
        self.regularization = regularization

    @property
    def beta_z(self):
        return self.alpha_z / 4.0

    def fit(self, Y, t=None):
        """Fit to one demo ``Y (n_steps, n_dims)`` sampled at ``t (n_steps,)`` (default 0..1)."""
        Y = np.asarray(Y, float)
        Y = Y[:, None] if Y.ndim == 1 else Y
        t = np.linspace(0.0, 1.0, Y.shape[0]) if t is None else np.asarray(t, float)
        self.alpha_x_ = canonical_alpha(self.final_phase)
        self.centers_, self.widths_ = basis_centers_widths(self.n_basis, self.alpha_x_)
        self.weights_ = fit_forcing_weights(t, Y, self.alpha_z, self.beta_z, self.alpha_x_,
                                            self.centers_, self.widths_, weights_fit=self.weights_fit,
                                            regularization=self.regularization)
        self.y0_, self.goal_ = Y[0].copy(), Y[-1].copy()
        self.duration_ = float(t[-1] - t[0])
        self.n_steps_ = Y.shape[0]
        self.amplitude_ = np.maximum(np.ptp(Y, axis=0), 1e-12)
        return self

    def forcing_scale(self, y0, goal):
        """The ``s`` factor for a new start and goal (see the module docstring)."""
        demo = self.goal_ - self.y0_
        ratio = (np.asarray(goal) - np.asarray(y0)) / np.where(np.abs(demo) > 0, demo, 1.0)
        return np.where(np.abs(demo) > self.goal_tolerance * self.amplitude_, ratio, 1.0)

    def rollout(self, y0=None, goal=None, duration=None, n_steps=None):
        """Generate ``(t (n_steps,), Y (n_steps, n_dims))``; defaults reproduce the demo."""
        y0 = self.y0_ if y0 is None else np.atleast_1d(np.asarray(y0, float))
        goal = self.goal_ if goal is None else np.atleast_1d(np.asarray(goal, float))
        duration = self.duration_ if duration is None else float(duration)
        n_steps = self.n_steps_ if n_steps is None else int(n_steps)
        s = self.forcing_scale(y0, goal)
        Y = integrate(self.weights_[None], y0[None], goal[None], np.array([duration]), n_steps,
                      self.alpha_z, self.beta_z, self.alpha_x_, self.centers_, self.widths_, s[None])[0]
        return np.linspace(0.0, duration, n_steps), Y
