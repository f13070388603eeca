"""Functional PCA of time-normalised curves on a cubic B-spline basis.

Written on scipy rather than scikit-fda: scikit-fda 0.10.1 installs with this project's
pins but its FPCA does not import (``TypeError: metaclass conflict`` inside
``multimethod`` 2.1 when ``skfda.preprocessing.dim_reduction`` loads), and it would add
14 packages for one eigendecomposition.

Each curve (one per demo, any length, optionally several dimensions) is mapped to
normalised time ``[0, 1]`` and represented by the coefficients ``c`` of a B-spline basis
(penalised least squares, a small second-derivative penalty).  With the basis' Gram
matrix ``W = int B B^T dt``, the functional covariance operator's eigenproblem becomes
``W^{1/2} S W^{1/2} u = lambda u`` (``S`` the covariance of the coefficients); the
principal functions have coefficients ``W^{-1/2} u`` and orthonormal in L2, and scores
are the L2 inner products ``<x - mean, xi_k>``.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline


def _basis(n_basis: int, degree: int = 3):
    inner = np.linspace(0.0, 1.0, n_basis - degree + 1)
    knots = np.concatenate([[0.0] * degree, inner, [1.0] * degree])
    return knots, degree


def _design(knots, degree, s):
    return BSpline.design_matrix(np.clip(s, 0.0, 1.0), knots, degree).toarray()


def _as_curves(curves):
    """A list of (n_steps_i, n_dims) arrays from an array or a list of 1-D/2-D arrays."""
    if isinstance(curves, np.ndarray) and curves.ndim in (2, 3):
        arr = curves if curves.ndim == 3 else curves[..., None]
        return [a for a in arr], curves.ndim == 2
    out = [np.asarray(c, float) for c in curves]
    flat = all(c.ndim == 1 for c in out)
    return [c[:, None] if c.ndim == 1 else c for c in out], flat


class FPCA:
    """Functional principal component analysis.

    Parameters
    ----------
    n_components : int
    n_basis : int
        Cubic B-splines per dimension.
    smoothing : float
        Weight of the integrated squared second derivative in the coefficient fit,
        relative to the data term.
    """

    def __init__(self, n_components: int = 5, n_basis: int = 25, smoothing: float = 1e-7):
        self.n_components = n_components
        self.n_basis = n_basis
        self.smoothing = smoothing

    def _setup(self):
        self.knots_, self.degree_ = _basis(self.n_basis)
        # Gauss-Legendre quadrature per knot interval: exact for products of cubics
        x, w = np.polynomial.legendre.leggauss(8)
        edges = np.unique(self.knots_)
        s = ((edges[:-1, None] + edges[1:, None]) / 2 + (edges[1:, None] - edges[:-1, None]) / 2 * x).ravel()
        wq = ((edges[1:, None] - edges[:-1, None]) / 2 * w).ravel()
        B = _design(self.knots_, self.degree_, s)
        self.gram_ = B.T @ (B * wq[:, None])
        d2 = BSpline(self.knots_, np.eye(self.n_basis), self.degree_).derivative(2)(s)
        self.penalty_ = d2.T @ (d2 * wq[:, None])

    def coefficients(self, curves) -> np.ndarray:
        """Basis coefficients, shape (n, n_dims * n_basis)."""
        items, _ = _as_curves(curves)
        out = []
        for c in items:
            s = np.linspace(0.0, 1.0, c.shape[0])
            B = _design(self.knots_, self.degree_, s)
            lhs = B.T @ B / c.shape[0] + self.smoothing * self.penalty_
            out.append(np.linalg.solve(lhs, B.T @ c / c.shape[0]).T.ravel())
        return np.array(out)

    def fit(self, curves):
        """Fit to curves: ``(n, n_steps)``, ``(n, n_steps, n_dims)`` or a list of arrays."""
        self._setup()
        items, self.flat_ = _as_curves(curves)
        self.n_dims_ = items[0].shape[1]
        C = self.coefficients(items)
        self.mean_coef_ = C.mean(0)
        S = np.cov(C - self.mean_coef_, rowvar=False, bias=False).reshape(C.shape[1], C.shape[1])
        W = np.kron(np.eye(self.n_dims_), self.gram_)
        evals, evecs = np.linalg.eigh(W)
        w_half = evecs @ np.diag(np.sqrt(np.maximum(evals, 1e-15))) @ evecs.T
        w_ihalf = evecs @ np.diag(1 / np.sqrt(np.maximum(evals, 1e-15))) @ evecs.T
        lam, u = np.linalg.eigh(w_half @ S @ w_half)
        order = np.argsort(lam, kind="stable")[::-1]
        lam, u = np.maximum(lam[order], 0.0), u[:, order]
        k = min(self.n_components, C.shape[0] - 1 if C.shape[0] > 1 else 1, C.shape[1])
        self.components_coef_ = (w_ihalf @ u[:, :k]).T  # (k, n_coef)
        self.explained_variance_ = lam[:k]
        self.explained_variance_ratio_ = lam[:k] / lam.sum() if lam.sum() > 0 else np.zeros(k)
        self._W = W
        return self

    def transform(self, curves) -> np.ndarray:
        """Scores, shape (n, n_components)."""
        C = self.coefficients(curves) - self.mean_coef_
        return C @ self._W @ self.components_coef_.T

    def inverse_transform(self, scores, n_points: int = 100) -> np.ndarray:
        """Curves from scores on ``n_points`` evenly spaced normalised times."""
        scores = np.atleast_2d(np.asarray(scores, float))
        C = self.mean_coef_ + scores @ self.components_coef_
        B = _design(self.knots_, self.degree_, np.linspace(0.0, 1.0, n_points))
        Y = np.einsum("tb,ndb->ntd", B, C.reshape(len(C), self.n_dims_, self.n_basis))
        return Y[..., 0] if self.flat_ else Y
