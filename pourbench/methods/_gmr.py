"""Gaussian mixture regression.

The joint density of all columns is a GMM fitted by EM (k-means++ initialisation, seeded;
scikit-learn's algorithm, compiled: :func:`~pourbench.methods._em.fit_gaussian_mixture`).
Columns are standardised first, so the covariance regularisation ``reg_covar`` is relative
to each column's scale.  Prediction conditions every component on the given columns and
mixes them with responsibilities computed in log space (log-sum-exp), so far-away queries
do not underflow to 0/0.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from .. import _libm as libm
from ._em import fit_gaussian_mixture


class GMR:
    """Gaussian mixture regression.

    Parameters
    ----------
    n_components : int
    reg_covar : float
        Added to the diagonal of every covariance, in units of the standardised data.
    random_state : int
    max_iter, n_init : int
        As :class:`sklearn.mixture.GaussianMixture`'s.
    """

    def __init__(self, n_components: int = 5, reg_covar: float = 1e-4, random_state: int = 0,
                 max_iter: int = 200, n_init: int = 1):
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.random_state = random_state
        self.max_iter = max_iter
        self.n_init = n_init

    def fit(self, X):
        """Fit the joint GMM to ``X (n_samples, n_dims)``."""
        X = np.asarray(X, float)
        self.mean_ = X.mean(0)
        self.scale_ = np.where(X.std(0) > 1e-12, X.std(0), 1.0)
        Xs = (X - self.mean_) / self.scale_
        self.gmm_ = fit_gaussian_mixture(Xs, self.n_components, reg_covar=self.reg_covar,
                                         random_state=self.random_state, max_iter=self.max_iter, n_init=self.n_init)
        self.n_dims_ = X.shape[1]
        self._cache = {}
        return self

    def _conditional(self, given):
        key = tuple(given)
        if key not in self._cache:
            g = np.asarray(given)
            o = np.setdiff1d(np.arange(self.n_dims_), g)
            comps = []
            for mu, cov in zip(self.gmm_.means_, self.gmm_.covariances_):
                c_gg = cov[np.ix_(g, g)]
                cf = cho_factor(c_gg, lower=True)
                gain = cho_solve(cf, cov[np.ix_(g, o)]).T  # Sigma_og Sigma_gg^-1
                cond_cov = cov[np.ix_(o, o)] - gain @ cov[np.ix_(g, o)]
                logdet = 2 * libm.log(np.diag(cf[0])).sum()
                comps.append((mu[g], mu[o], cf, gain, cond_cov, logdet))
            self._cache[key] = (o, comps)
        return self._cache[key]

    def predict(self, X_given, given, return_cov: bool = False):
        """Conditional mean (and covariance) of the other columns given ``given`` columns.

        Parameters
        ----------
        X_given : ndarray, shape (n, len(given))
        given : sequence of int
            Column indices the values of ``X_given`` belong to.
        return_cov : bool

        Returns
        -------
        mean : ndarray, shape (n, n_out)
        cov : ndarray, shape (n, n_out, n_out)  (only with ``return_cov``)
        """
        given = [int(i) for i in np.atleast_1d(given)]
        Xg = np.atleast_2d(np.asarray(X_given, float))
        o, comps = self._conditional(given)
        xs = (Xg - self.mean_[given]) / self.scale_[given]
        n, k = xs.shape[0], len(given)
        log_r = np.empty((n, len(comps)))
        means = np.empty((len(comps), n, o.size))
        for j, (mu_g, mu_o, cf, gain, _, logdet) in enumerate(comps):
            d = xs - mu_g
            sol = cho_solve(cf, d.T).T
            log_r[:, j] = (libm.log(self.gmm_.weights_[j]) - 0.5 * (d * sol).sum(1)
                           - 0.5 * (logdet + k * libm.log(2 * np.pi)))
            means[j] = mu_o + d @ gain.T
        resp = libm.exp(log_r - libm.logsumexp(log_r, axis=1, keepdims=True))  # (n, K)
        mean = np.einsum("nk,kno->no", resp, means)
        out = mean * self.scale_[o] + self.mean_[o]
        if not return_cov:
            return out
        second = np.einsum("nk,kno,knp->nop", resp, means, means)
        within = np.einsum("nk,kop->nop", resp, np.stack([c[4] for c in comps]))
        cov = within + second - np.einsum("no,np->nop", mean, mean)
        cov = cov * np.outer(self.scale_[o], self.scale_[o])
        return out, cov
