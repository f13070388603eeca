"""EM for a Gaussian mixture with full covariances, compiled with numba: scikit-learn's
``GaussianMixture(covariance_type="full", init_params="k-means++")`` algorithm, step for step.

The same k-means++ seeding (scikit-learn's ``kmeans_plusplus``, the same random state), the
same first M-step from those one-point responsibilities, the same E and M steps
(``nk = sum resp + 10 eps``, centred covariances plus ``reg_covar`` on the diagonal,
precision Cholesky factors), the same stopping rule (the change of the mean log-likelihood
before each M-step below ``tol``) and ``n_init`` rule.  It returns a fitted
``GaussianMixture``, so scikit-learn's ``score_samples``, ``predict`` and ``sample`` work on it.

Hand-written for speed, where scikit-learn's is correct but slow for the mixtures GMR fits
(2-3 columns): every E and M step loops over the components in Python and makes full
``(n_samples, n_features)`` temporaries for each, and a fit pays milliseconds of validation,
so ``gmr``'s hundreds of small neighbourhood fits are overhead and ``gmr-ds``'s 100,000-point
fits are memory traffic (``benchmarks/bench_em.py``: the ratio).  Here one pass over the data
is an E step, two are an M step.  The sums run in a fixed order and ``exp``/``log`` are the C
library's, so the fit is the same on every CPU; it differs from scikit-learn's in the last
bits only (tested: parameters after a fixed number of steps to 1e-9, converged fits to 1e-6).
"""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
from sklearn.cluster import kmeans_plusplus
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from sklearn.utils import check_random_state

from .. import _libm as libm

#: the fit's algorithm as the job keys of the methods that use it carry it (their ``recipe``
#: tag): records fitted by scikit-learn's own EM, equal only to rounding, are never reused
ALGORITHM = "scikit-learn's full-covariance EM, compiled (pourbench 0.6 methods._em)"
_LOG_2PI = math.log(2.0 * math.pi)
_TINY = 10.0 * np.finfo(float).eps  # scikit-learn's guard on empty components


@numba.njit(cache=True, nogil=True, fastmath=False)
def _e_step(X, means, prec_chol, log_weights, resp):
    """Responsibilities into ``resp (n, K)``; returns the mean log-likelihood."""
    n, d = X.shape
    n_comp = means.shape[0]
    log_det = np.empty(n_comp)
    for k in range(n_comp):
        s = 0.0
        for i in range(d):
            s += math.log(prec_chol[k, i, i])
        log_det[k] = s
    wlp = np.empty(n_comp)
    total = 0.0
    for t in range(n):
        top = -np.inf
        for k in range(n_comp):
            q = 0.0
            for j in range(d):  # y = (x - mu) @ P, P upper triangular
                acc = 0.0
                for i in range(j + 1):
                    acc += (X[t, i] - means[k, i]) * prec_chol[k, i, j]
                q += acc * acc
            wlp[k] = -0.5 * (d * _LOG_2PI + q) + log_det[k] + log_weights[k]
            if wlp[k] > top:
                top = wlp[k]
        s = 0.0
        for k in range(n_comp):
            e = math.exp(wlp[k] - top)
            resp[t, k] = e
            s += e
        inv = 1.0 / s
        for k in range(n_comp):
            resp[t, k] *= inv
        total += top + math.log(s)
    return total / n


@numba.njit(cache=True, nogil=True, fastmath=False)
def _m_step(X, resp, reg_covar, nk, means, covs, prec_chol):
    """Component masses, means, covariances and precision Cholesky factors from ``resp``.
    Returns the first component whose covariance is not positive definite, else -1."""
    n, d = X.shape
    n_comp = resp.shape[1]
    nk[:] = 0.0
    means[:] = 0.0
    covs[:] = 0.0
    for t in range(n):
        for k in range(n_comp):
            r = resp[t, k]
            nk[k] += r
            for i in range(d):
                means[k, i] += r * X[t, i]
    for k in range(n_comp):
        nk[k] += _TINY
        for i in range(d):
            means[k, i] /= nk[k]
    diff = np.empty(d)
    for t in range(n):
        for k in range(n_comp):
            r = resp[t, k]
            for i in range(d):
                diff[i] = X[t, i] - means[k, i]
            for i in range(d):
                ri = r * diff[i]
                for j in range(i + 1):
                    covs[k, i, j] += ri * diff[j]
    chol = np.empty((d, d))
    for k in range(n_comp):
        for i in range(d):
            for j in range(i + 1):
                covs[k, i, j] /= nk[k]
                covs[k, j, i] = covs[k, i, j]
            covs[k, i, i] += reg_covar
        # Cholesky factor L of the covariance, then P = (L^-1)^T
        chol[:] = 0.0
        for j in range(d):
            s = covs[k, j, j]
            for p in range(j):
                s -= chol[j, p] * chol[j, p]
            if not s > 0.0:
                return k
            chol[j, j] = math.sqrt(s)
            for i in range(j + 1, d):
                s = covs[k, i, j]
                for p in range(j):
                    s -= chol[i, p] * chol[j, p]
                chol[i, j] = s / chol[j, j]
        prec_chol[k, :, :] = 0.0
        for j in range(d):
            prec_chol[k, j, j] = 1.0 / chol[j, j]
            for i in range(j + 1, d):
                s = 0.0
                for p in range(j, i):
                    s -= chol[i, p] * prec_chol[k, j, p]
                prec_chol[k, j, i] = s / chol[i, i]
    return -1


def _m_step_checked(X, resp, reg_covar, nk, means, covs, prec_chol):
    bad = _m_step(X, resp, reg_covar, nk, means, covs, prec_chol)
    if bad >= 0:
        raise ValueError(f"Fitting the mixture model failed: the covariance of component {bad} is not positive "
                         "definite (too few samples, or collapsed onto one point); increase reg_covar or decrease "
                         "n_components")


def fit_gaussian_mixture(X, n_components: int, *, reg_covar: float = 1e-6, random_state=None, max_iter: int = 100,
                         tol: float = 1e-3, n_init: int = 1) -> GaussianMixture:
    """Fit a full-covariance Gaussian mixture to ``X`` by EM.

    Parameters
    ----------
    X : ndarray, shape (n_samples, n_features)
    n_components, reg_covar, random_state, max_iter, tol, n_init
        As :class:`sklearn.mixture.GaussianMixture`'s (``init_params="k-means++"``).

    Returns
    -------
    GaussianMixture
        Fitted: ``weights_``, ``means_``, ``covariances_``, ``precisions_cholesky_``,
        ``precisions_``, ``converged_``, ``n_iter_``, ``lower_bound_``.
    """
    X = np.ascontiguousarray(X, dtype=float)
    n, d = X.shape
    if n < max(n_components, 2):
        raise ValueError(f"Expected n_samples >= n_components but got n_components = {n_components}, "
                         f"n_samples = {n}")
    rng = check_random_state(random_state)
    resp = np.empty((n, n_components))
    nk = np.empty(n_components)
    means, covs = np.empty((n_components, d)), np.empty((n_components, d, d))
    prec_chol = np.empty((n_components, d, d))
    best, best_bound, converged_any = None, -np.inf, False
    for _ in range(n_init):
        resp[:] = 0.0
        _, seeds = kmeans_plusplus(X, n_components, random_state=rng)
        resp[seeds, np.arange(n_components)] = 1.0
        _m_step_checked(X, resp, reg_covar, nk, means, covs, prec_chol)
        weights = nk / n
        bound, converged, n_iter = -np.inf, False, 0
        for n_iter in range(1, max_iter + 1):  # noqa: B007 (the count is kept)
            previous = bound
            bound = _e_step(X, means, prec_chol, libm.log(weights), resp)
            _m_step_checked(X, resp, reg_covar, nk, means, covs, prec_chol)
            weights = nk / nk.sum()
            if abs(bound - previous) < tol:
                converged = True
                break
        if bound > best_bound or best_bound == -np.inf:
            best_bound, converged_any = bound, converged
            best = (weights.copy(), means.copy(), covs.copy(), prec_chol.copy(), n_iter)
    if not converged_any and max_iter > 0:
        warnings.warn("Best performing initialization did not converge. Try different init parameters, or increase "
                      "max_iter, tol, or check for degenerate data.", ConvergenceWarning, stacklevel=2)
    gm = GaussianMixture(n_components, covariance_type="full", reg_covar=reg_covar, init_params="k-means++",
                         random_state=random_state, max_iter=max_iter, tol=tol, n_init=n_init)
    gm.weights_, gm.means_, gm.covariances_, gm.precisions_cholesky_, gm.n_iter_ = best
    gm.precisions_ = np.matmul(gm.precisions_cholesky_, np.transpose(gm.precisions_cholesky_, (0, 2, 1)))
    gm.converged_, gm.lower_bound_, gm.n_features_in_ = converged_any, best_bound, d
    return gm
