"""Generalising over the context ``z``: the machinery every baseline shares.

:func:`time_normalise` (curves on a common normalised clock), :class:`ContextRegressor`
(standardised ``z`` -> per-demo parameters) and :class:`ParametricOpenLoop`, the base of
the open-loop methods, which differ only in what parameters they extract from a demo and
how they turn predicted parameters back into a trajectory.
"""

from __future__ import annotations

import contextlib
import copy
from contextvars import ContextVar

import numpy as np
from sklearn.base import clone
from sklearn.kernel_ridge import KernelRidge
from sklearn.linear_model import Ridge
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.neighbors import KNeighborsRegressor
from sklearn.preprocessing import StandardScaler

from .. import _libm as libm

from ._base import Contexts, OpenLoopGenerator

N_NORMALISED = 100


def time_normalise(curves, n_points: int = N_NORMALISED) -> np.ndarray:
    """Resample each 1-D curve onto ``n_points`` evenly spaced normalised times."""
    s = np.linspace(0.0, 1.0, n_points)
    return np.array([np.interp(s, np.linspace(0.0, 1.0, len(c)), c) for c in curves])


def resample(curve, n_steps: int) -> np.ndarray:
    return np.interp(np.linspace(0.0, 1.0, n_steps), np.linspace(0.0, 1.0, len(curve)), curve)


class LibmRBFKernelRidge(KernelRidge):
    """scikit-learn's RBF kernel ridge with the kernel's ``exp`` from :mod:`pourbench._libm`.

    scikit-learn's ``rbf_kernel`` calls numpy's ``exp``, whose AVX-512 kernel rounds other
    bits than the C library; this computes the same kernel the same way (squared
    distances, times ``-gamma``, exponentiated in place) with the C library's ``exp``, so
    the fit is the one an AVX2 CPU makes, on every CPU.
    """

    def _get_kernel(self, X, Y=None):
        if self.kernel != "rbf":
            return super()._get_kernel(X, Y)
        K = euclidean_distances(X, Y, squared=True)
        K *= -(1.0 / X.shape[1] if self.gamma is None else self.gamma)
        return libm.exp(K, out=K)


_SHARED_FITS: ContextVar[dict | None] = ContextVar("shared_context_fits", default=None)


@contextlib.contextmanager
def shared_context_fits():
    """Within this context a :class:`ContextRegressor` (of a named kind) fitted again on the
    same context, targets and seed takes a copy of the first fit instead of refitting.

    The fit is deterministic, so the copy is the fit it would make (tested): the inner
    validation's candidates that differ in what the regressor never sees (``gmr``'s
    mixture, ``gmr-ds``'s flow: both regress only the duration) share one cross-validated
    kernel ridge.  Scoped, not global, so that nothing outlives the search that shares it.
    """
    token = _SHARED_FITS.set({})
    try:
        yield
    finally:
        _SHARED_FITS.reset(token)


class ContextRegressor:
    """Predict per-demo parameters from the context ``z``.

    ``kind``: ``"kernel_ridge"`` (RBF kernel ridge, ``alpha`` and ``gamma`` chosen by
    3-fold cross-validation on the training demos), ``"ridge"``, ``"knn"``, or any
    scikit-learn regressor instance.  Inputs and targets are standardised.
    """

    def __init__(self, kind="kernel_ridge", seed: int = 0):
        self.kind = kind
        self.seed = seed

    def _estimator(self, n):
        if not isinstance(self.kind, str):
            return clone(self.kind)
        if self.kind == "kernel_ridge":
            grid = {"alpha": [1e-3, 1e-2, 1e-1, 1.0], "gamma": [0.02, 0.1, 0.5]}
            cv = KFold(min(3, n), shuffle=True, random_state=self.seed)
            return GridSearchCV(LibmRBFKernelRidge(kernel="rbf"), grid, cv=cv)
        if self.kind == "ridge":
            return Ridge(alpha=1.0)
        if self.kind == "knn":
            return KNeighborsRegressor(n_neighbors=min(5, n))
        raise ValueError(f"unknown regressor {self.kind!r}")

    def fit(self, z, Y):
        Y = np.asarray(Y, float)
        shared = _SHARED_FITS.get()
        key = None
        if shared is not None and isinstance(self.kind, str):
            z_arr = np.ascontiguousarray(z, float)
            key = (self.kind, self.seed, z_arr.shape, z_arr.tobytes(), Y.shape, np.ascontiguousarray(Y).tobytes())
            if key in shared:
                self.__dict__.update(copy.deepcopy(shared[key]))
                return self
        self.x_scaler_ = StandardScaler().fit(z)
        self.y_mean_, self.y_std_ = Y.mean(0), np.where(Y.std(0) > 1e-12, Y.std(0), 1.0)
        self.model_ = self._estimator(len(z)).fit(self.x_scaler_.transform(z), (Y - self.y_mean_) / self.y_std_)
        if key is not None:
            shared[key] = copy.deepcopy({k: getattr(self, k) for k in ("x_scaler_", "y_mean_", "y_std_", "model_")})
        return self

    def predict(self, z):
        out = self.model_.predict(self.x_scaler_.transform(z))
        return np.asarray(out).reshape(len(z), -1) * self.y_std_ + self.y_mean_


class ParametricOpenLoop(OpenLoopGenerator):
    """Open loop: per-demo parameters regressed on ``z``; subclasses define both maps."""

    def _demo_parameters(self, train, seed) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _trajectories(self, params, contexts: Contexts) -> list:  # pragma: no cover - abstract
        raise NotImplementedError

    def fit(self, train, seed: int = 0):
        self.dt_ = train.dt
        P = self._demo_parameters(train, seed)
        self.regressor_ = ContextRegressor(self.regressor, seed).fit(train.context, P)
        return self

    def plan(self, contexts):
        return self._trajectories(self.regressor_.predict(contexts.z), contexts)


def duration_steps(log_steps, t_max) -> np.ndarray:
    """Steps from a regressed log-duration, within [10, t_max]."""
    return np.clip(np.round(libm.exp(log_steps)).astype(int), 10, t_max)


def nearest_demos(z_train: np.ndarray, z_query: np.ndarray, k: int) -> np.ndarray:
    """Indices ``(n_query, k)`` of the ``k`` training contexts nearest to each query, in
    the (already standardised) context space; ties go to the lower index, so the result
    is deterministic."""
    d = ((z_query[:, None, :] - z_train[None]) ** 2).sum(-1)
    return np.argsort(d, axis=1, kind="stable")[:, :min(k, len(z_train))]
