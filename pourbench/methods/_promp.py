"""Contextual probabilistic movement primitives (Paraschos et al. 2013, 2018).

A 1-D trajectory on the normalised clock ``s in [0, 1]`` is ``y(s) = phi(s)^T w``; a
ProMP is a Gaussian over the weights ``w``.  Here the Gaussian is over the joint vector
``[w, outputs, context]`` of each demo, and a new trajectory is obtained by Gaussian
conditioning on the context (the benchmark's static features ``z``); ``outputs`` are
extra per-demo scalars predicted jointly (the benchmark passes the log duration).

Design choices:

* **Basis.**  ``n_basis`` normalised Gaussian RBFs
  ``phi_i(s) = b_i(s) / sum_j b_j(s)``, ``b_i(s) = exp(-(s - c_i)^2 / (2 sigma^2))``,
  with centres evenly spaced over ``[-d, 1 + d]`` (``d = 1 / (n_basis - 3)`` is the
  spacing, so the outermost centres lie one spacing outside the clock) and the width
  equal to the spacing, ``sigma = d`` -- no hand-tuned widths.  Why: with normalised
  RBFs the last kernel dominates beyond the last centre, so centres *at* 0 and 1 force
  an almost flat curve at the ends (a ramp is fitted 4x worse at n_basis = 20); one
  spacing outside removes that.  ``sigma = d`` rather than a half-height crossing
  (``FWHM = d``, as in the DMP core): narrow normalised kernels turn into a staircase
  (1e-2 instead of 1e-4 relative RMSE on smooth pours at n_basis = 20).
  **No bias term**: normalised RBFs sum to one, so a constant offset is already in
  their span and a bias column would be exactly collinear with their sum (a singular
  Gram matrix whose offset split only the ridge would decide).
* **Weights.**  Per demo, ridge least squares
  ``w = (Phi^T Phi + lambda I)^{-1} Phi^T y`` with ``lambda = ridge * mean(diag(Phi^T Phi))``:
  the ridge is relative to the Gram matrix, so it does not depend on the number of
  samples per curve; it only matters when the curves have fewer samples than kernels.
* **Standardisation.**  Every column of ``X = [w, outputs, context]`` is centred and
  divided by its sample standard deviation (``ddof = 1``); a column that is constant
  (``std <= 1e-12 max |x|``) is kept at zero with scale 1.  The model is estimated and
  conditioned in these units and mapped back, so rescaling or shifting a context
  column (metres vs millimetres) changes nothing.
* **Regularisation.**  The standardised sample covariance ``C`` (a correlation matrix)
  is regularised as ``(1 - delta) C + delta mu I + reg_covar I`` (``mu = tr(C) / p``),
  i.e. relative jitter as ``reg_covar`` in scikit-learn's ``GaussianMixture`` on
  standardised data, and optional shrinkage ``delta`` towards the scaled identity
  (``shrinkage``: a number, or ``"ledoit-wolf"`` for the Ledoit-Wolf 2004 estimate,
  computed on the standardised data as scikit-learn does, i.e. for the ``ddof = 0``
  covariance; the intensity is a ratio and is applied to ``C`` as is).
  With fewer demos than dimensions ``C`` is singular, but ``C + reg_covar I`` is
  positive definite with condition number at most ``(p + reg_covar) / reg_covar``
  (``tr C <= p``), and so is every Schur complement of it (Cauchy interlacing): each
  Cholesky factorisation is well-posed and the conditional covariance is sampleable.
  The default is jitter only (``shrinkage=0``): the conditional mean is a linear
  regression of the weights on the context, ``reg_covar`` acts on it as a ridge of
  ``reg_covar`` in standardised units, whereas shrinkage multiplies every
  weight-context covariance by ``1 - delta`` -- a bias of the prediction towards the
  unconditional mean, by an amount that Ledoit-Wolf sets from the sampling noise of
  the whole (mostly weight) block, i.e. that grows with ``n_basis / n_demos`` rather
  than with anything about the context.  Measured on ``synthetic_dataset(seed=0)``
  (8-D ``z``, n_basis = 20, RMSE of the conditional mean curve on held-out trials): on
  the seven unseen-element splits (555-1042 training demos) jitter alone is best and
  Ledoit-Wolf (delta ~ 0.03) is 1-3 % worse; on random subsets of 10 demos jitter
  alone over-fits (RMSE 66 against 19 for the mean curve) and Ledoit-Wolf (delta ~ 0.5)
  does not (20); at 20 demos 18.8 against 17.5.  With fewer than a few times
  ``d_c + 1`` demos, use ``shrinkage="ledoit-wolf"`` (or a larger ``reg_covar``).
* **Conditioning.**  ``mu_a|c = mu_a + S_ac S_cc^{-1} (c - mu_c)`` and
  ``S_a|c = S_aa - S_ac S_cc^{-1} S_ca`` (``a`` = weights and outputs), with a Cholesky
  factorisation of ``S_cc`` and ``cho_solve``, never an explicit inverse.  The
  conditional covariance does not depend on the value of the context: one shared
  matrix is returned.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve, cholesky

from .. import _libm as libm


def rbf_basis(s, centers, width) -> np.ndarray:
    """Normalised Gaussian RBFs, shape ``(len(s), len(centers))``; rows sum to one."""
    s = np.asarray(s, float)
    logb = -0.5 * ((s[:, None] - centers[None, :]) / width) ** 2
    logb -= logb.max(1, keepdims=True)  # normalise in log space: no 0/0 far from every centre
    b = libm.exp(logb)
    return b / b.sum(1, keepdims=True)


def ledoit_wolf_delta(X) -> float:
    """Ledoit-Wolf shrinkage intensity of the (already centred) data ``X (n, p)``.

    The same estimate as :func:`sklearn.covariance.ledoit_wolf_shrinkage` with
    ``assume_centered=True``: the weight of ``mu I`` in ``(1 - delta) S + delta mu I``.
    """
    X = np.asarray(X, float)
    n, p = X.shape
    if p == 1:
        return 0.0
    X2 = X**2
    emp_trace = X2.sum(0) / n
    mu = emp_trace.sum() / p
    delta_ = np.sum((X.T @ X) ** 2) / n**2
    beta = (np.sum(X2.T @ X2) / n - delta_) / (p * n)
    delta = (delta_ - 2.0 * mu * emp_trace.sum() + p * mu**2) / p
    beta = min(beta, delta)
    return 0.0 if beta <= 0 else float(beta / delta)


def _columns(a, n_cols, name):
    """A float copy of ``a`` as ``(n, n_cols)``; 1-D input is read row-major."""
    a = np.array(a, float, copy=True)
    if a.ndim == 1:
        a = a.reshape(-1, n_cols) if n_cols > 0 and a.size % n_cols == 0 else a[None]
    if a.ndim != 2 or a.shape[1] != n_cols:
        raise ValueError(f"{name} must have {n_cols} columns, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


class ProMP:
    """A probabilistic movement primitive, optionally conditioned on a context.

    Parameters
    ----------
    n_basis : int
        Normalised Gaussian RBFs (at least 4; centres over ``[-d, 1 + d]``, width ``d``,
        see the module docstring).
    ridge : float
        Ridge of the per-demo weight fit, relative to the mean diagonal of the Gram
        matrix ``Phi^T Phi``.
    reg_covar : float
        Added to the diagonal of the standardised joint covariance (units: one
        column's variance), after shrinkage.
    shrinkage : float or "ledoit-wolf"
        Weight ``delta`` of the scaled identity in the standardised covariance,
        ``(1 - delta) C + delta mu I``; ``"ledoit-wolf"`` estimates it from the data.

    Attributes
    ----------
    centers_ : ndarray, shape (n_basis,)
    width_ : float
    ridge_ : float
        The absolute ridge ``lambda`` of the weight fit.
    n_steps_ : int
        Samples per training curve (the default of ``n_steps`` below).
    n_outputs_, n_context_ : int
    demo_weights_ : ndarray, shape (n_demos, n_basis)
        Per-demo weights.
    mean_, scale_ : ndarray, shape (n_basis + n_outputs_ + n_context_,)
        Standardisation of ``[w, outputs, context]`` (constant columns: scale 1).
    shrinkage_ : float
        The ``delta`` used.
    covariance_ : ndarray, shape (p, p)
        Regularised joint covariance, standardised units.
    weights_mean_ : ndarray, shape (n_basis,)
    weights_cov_ : ndarray, shape (n_basis, n_basis)
        Unconditional mean and regularised covariance of the weights, original units.
    gain_ : ndarray, shape (n_basis + n_outputs_, n_context_)
        ``S_ac S_cc^{-1}`` in standardised units.
    conditional_cov_ : ndarray, shape (n_basis + n_outputs_, n_basis + n_outputs_)
        Covariance of ``[w, outputs]`` given the context, original units (equal to the
        unconditional one without context).
    conditional_chol_ : ndarray, shape (n_basis + n_outputs_, n_basis + n_outputs_)
        Lower Cholesky factor of that covariance in standardised units (for sampling).
    """

    def __init__(self, n_basis: int = 20, ridge: float = 1e-6, reg_covar: float = 1e-4, shrinkage=0.0):
        self.n_basis = n_basis
        self.ridge = ridge
        self.reg_covar = reg_covar
        self.shrinkage = shrinkage

    # -- basis -----------------------------------------------------------------------
    def basis(self, n_steps: int | None = None) -> np.ndarray:
        """The basis on ``n_steps`` evenly spaced phases of ``[0, 1]``, shape (n_steps, n_basis)."""
        n_steps = self.n_steps_ if n_steps is None else int(n_steps)
        return rbf_basis(np.linspace(0.0, 1.0, n_steps), self.centers_, self.width_)

    def _setup_basis(self):
        if int(self.n_basis) < 4:
            raise ValueError(f"n_basis must be at least 4, got {self.n_basis}")
        d = 1.0 / (int(self.n_basis) - 3)
        self.centers_ = np.linspace(-d, 1.0 + d, int(self.n_basis))
        self.width_ = d

    def project(self, Y) -> np.ndarray:
        """Ridge weights of curves ``Y (n, n_steps)`` (any ``n_steps``), shape (n, n_basis)."""
        Y = np.asarray(Y, float)
        Y = Y[None] if Y.ndim == 1 else Y
        Phi = self.basis(Y.shape[1])
        G = Phi.T @ Phi
        lam = self.ridge * np.mean(np.diag(G))
        return cho_solve(cho_factor(G + lam * np.eye(G.shape[0])), Phi.T @ Y.T).T

    # -- fitting ---------------------------------------------------------------------
    def fit(self, Y, context=None, outputs=None):
        """Fit to demos.

        One function on purpose: the joint Gaussian's standardisation, ridge fit of each
        demo's weights, covariance with its jitter and the conditioning blocks share the
        same index layout of ``[weights, outputs, context]``; apart they would pass it around.

        Parameters
        ----------
        Y : ndarray, shape (n_demos, n_steps), or a list of equal-length 1-D arrays
            Time-normalised curves.
        context : ndarray, shape (n_demos, d_c) or (n_demos,), optional
            Variables conditioned on at prediction time.
        outputs : ndarray, shape (n_demos, d_o) or (n_demos,), optional
            Per-demo scalars predicted jointly with the weights.

        Returns
        -------
        self
        """
        if not isinstance(Y, np.ndarray):
            items = [np.asarray(y, float) for y in Y]
            if any(y.ndim != 1 for y in items) or len({y.size for y in items}) > 1:
                raise ValueError("Y must be a 2-D array or a list of equal-length 1-D arrays")
            Y = np.stack(items) if items else np.empty((0, 0))
        Y = np.asarray(Y, float)
        if Y.ndim != 2 or Y.shape[0] < 2 or Y.shape[1] < 2:
            raise ValueError(f"Y must be (n_demos >= 2, n_steps >= 2), got shape {Y.shape}")
        if not np.all(np.isfinite(Y)):
            raise ValueError("Y contains NaN or inf")
        n = Y.shape[0]
        blocks = {}
        for name, a in (("outputs", outputs), ("context", context)):
            if a is None:
                blocks[name] = np.empty((n, 0))
                continue
            a = np.asarray(a, float)
            a = _columns(a, 1 if a.ndim == 1 else a.shape[1], name)
            if a.shape[0] != n:
                raise ValueError(f"{name} has {a.shape[0]} rows for {n} demos")
            blocks[name] = a

        if not self.reg_covar > 0:
            raise ValueError(f"reg_covar must be > 0 (it makes conditioning well-posed), got {self.reg_covar}")
        self._setup_basis()
        self.n_steps_ = Y.shape[1]
        G = self.basis().T @ self.basis()
        self.ridge_ = float(self.ridge * np.mean(np.diag(G)))
        self.demo_weights_ = self.project(Y)
        self.n_outputs_ = blocks["outputs"].shape[1]
        self.n_context_ = blocks["context"].shape[1]

        X = np.hstack([self.demo_weights_, blocks["outputs"], blocks["context"]])
        mean = X.mean(0)
        std = X.std(0, ddof=1)
        const = std <= 1e-12 * np.abs(X).max(0)
        self.mean_ = mean
        self.scale_ = np.where(const, 1.0, std)
        Xs = (X - mean) / self.scale_
        Xs[:, const] = 0.0
        p = X.shape[1]
        C = Xs.T @ Xs / (n - 1)
        if isinstance(self.shrinkage, str):
            if self.shrinkage != "ledoit-wolf":
                raise ValueError(f"shrinkage must be a number in [0, 1] or 'ledoit-wolf', got {self.shrinkage!r}")
            delta = ledoit_wolf_delta(Xs)
        else:
            delta = float(self.shrinkage)
            if not 0.0 <= delta <= 1.0:
                raise ValueError(f"shrinkage must be in [0, 1], got {delta}")
        self.shrinkage_ = delta
        cov = (1.0 - delta) * C + (delta * np.trace(C) / p + self.reg_covar) * np.eye(p)
        self.covariance_ = (cov + cov.T) / 2

        k = self.n_basis + self.n_outputs_
        sw = self.scale_[: self.n_basis]
        self.weights_mean_ = mean[: self.n_basis].copy()
        self.weights_cov_ = self.covariance_[: self.n_basis, : self.n_basis] * np.outer(sw, sw)
        if self.n_context_:
            c_cc = self.covariance_[k:, k:]
            c_ca = self.covariance_[k:, :k]
            self.gain_ = cho_solve(cho_factor(c_cc, lower=True), c_ca).T  # (k, d_c)
            schur = self.covariance_[:k, :k] - self.gain_ @ c_ca
        else:
            self.gain_ = np.zeros((k, 0))
            schur = self.covariance_[:k, :k].copy()
        schur = (schur + schur.T) / 2
        self.conditional_chol_ = cholesky(schur, lower=True)  # standardised units
        self.conditional_cov_ = schur * np.outer(self.scale_[:k], self.scale_[:k])
        return self

    # -- prediction ------------------------------------------------------------------
    def _conditional_mean_std(self, context):
        """Conditional mean of standardised ``[w, outputs]``, shape (n, n_basis + n_outputs_)."""
        if not hasattr(self, "covariance_"):
            raise AttributeError("this ProMP is not fitted yet: call fit first")
        k = self.n_basis + self.n_outputs_
        if context is None:
            if self.n_context_:
                raise ValueError(f"this ProMP was fitted with {self.n_context_} context columns: pass a context")
            return np.zeros((1, k))
        c = _columns(context, self.n_context_, "context")
        cs = (c - self.mean_[k:]) / self.scale_[k:]
        return cs @ self.gain_.T

    def condition(self, context=None):
        """Gaussian conditioning on the context.

        Parameters
        ----------
        context : ndarray, shape (n, d_c) (or (d_c,) for one query), optional
            ``None`` only for a model fitted without context (then ``n = 1``).

        Returns
        -------
        weights_mean : ndarray, shape (n, n_basis)
        outputs_mean : ndarray, shape (n, d_o), or None without outputs
        weights_cov : ndarray, shape (n_basis, n_basis)
            Shared by every query: a Gaussian's conditional covariance does not depend
            on the value conditioned on.
        """
        k = self.n_basis + self.n_outputs_
        m = self.mean_[:k] + self._conditional_mean_std(context) * self.scale_[:k]
        outputs = m[:, self.n_basis:] if self.n_outputs_ else None
        return m[:, : self.n_basis], outputs, self.conditional_cov_[: self.n_basis, : self.n_basis].copy()

    def trajectory(self, weights, n_steps: int | None = None) -> np.ndarray:
        """Curves of weights ``(n, n_basis)`` (or ``(n_basis,)``) on ``n_steps`` phases, shape (n, n_steps)."""
        W = np.atleast_2d(np.asarray(weights, float))
        return W @ self.basis(n_steps).T

    def mean_trajectory(self, context=None, n_steps: int | None = None) -> np.ndarray:
        """Conditional mean curve for each context, shape (n, n_steps)."""
        return self.trajectory(self.condition(context)[0], n_steps)

    def sample(self, context=None, n_samples: int = 1, random_state=None):
        """Draws of ``[weights, outputs]`` from their Gaussian conditional on ``context``.

        Parameters
        ----------
        context : ndarray, shape (n, d_c), optional
        n_samples : int
            Draws per context.
        random_state : None, int or numpy.random.Generator

        Returns
        -------
        weights : ndarray, shape (n, n_samples, n_basis)
            Turn into curves with :meth:`trajectory` (``weights.reshape(-1, n_basis)``).
        outputs : ndarray, shape (n, n_samples, d_o), or None without outputs
            Drawn jointly with the weights.
        """
        rng = np.random.default_rng(random_state)
        k = self.n_basis + self.n_outputs_
        mean = self._conditional_mean_std(context)
        eps = rng.standard_normal((mean.shape[0], int(n_samples), k))
        draws = self.mean_[:k] + (mean[:, None, :] + eps @ self.conditional_chol_.T) * self.scale_[:k]
        outputs = draws[..., self.n_basis:] if self.n_outputs_ else None
        return draws[..., : self.n_basis], outputs
