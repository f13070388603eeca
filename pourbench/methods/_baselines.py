"""The classical baselines as pouring methods, each generalising over the context ``z``:
DMP, time-indexed GMR, dynamical GMR (with force feedback), functional PCA, and the two
floors (nearest-neighbour replay, mean trajectory).

Default hyperparameters were chosen by ``benchmarks/validate_hyperparams.py``: an inner
validation on the ``cup`` split's training set only (one training cup held out), scored
by the median pour error in PhysicsEnv; its table is in ``results/validation/``.
"""

from __future__ import annotations

import numpy as np
from sklearn.preprocessing import StandardScaler

from ._base import OpenLoopGenerator, TrajectoryGenerator
from ._contextual import N_NORMALISED, ContextRegressor, ParametricOpenLoop, duration_steps, resample, time_normalise
from ._dmp import DMP, integrate
from ._fpca import FPCA
from ._gmr import GMR


class DMPGenerator(ParametricOpenLoop):
    """One DMP per demonstration; weights, goal, peak and duration regressed on ``z``.

    The start is the rollout's own ``theta_1``.  The predicted peak rescales the DMP's
    excursion (the weights already carry the shape).
    """

    name = "dmp"

    def __init__(self, n_basis: int = 40, alpha_z: float = 25.0, regressor="kernel_ridge"):
        self.n_basis = n_basis
        self.alpha_z = alpha_z
        self.regressor = regressor

    def _demo_parameters(self, train, seed):
        rows = []
        for th in train.theta_list():
            y = th - th[0]
            dmp = DMP(self.n_basis, self.alpha_z).fit(y[:, None], np.arange(y.size) * train.dt)
            rows.append(np.concatenate([dmp.weights_[:, 0], [y[-1], y.max(), np.log(y.size)]]))
        ref = DMP(self.n_basis, self.alpha_z).fit(np.zeros((3, 1)))
        self.alpha_x_, self.centers_, self.widths_ = ref.alpha_x_, ref.centers_, ref.widths_
        return np.array(rows)

    def _trajectories(self, P, contexts):
        nb = self.n_basis
        w, goal, peak = P[:, :nb], P[:, nb], P[:, nb + 1]
        steps = duration_steps(P[:, nb + 2], contexts.t_max)
        n = len(P)
        Y = integrate(w[:, :, None], np.zeros((n, 1)), goal[:, None], (steps - 1) * self.dt_, 200,
                      self.alpha_z, self.alpha_z / 4, self.alpha_x_, self.centers_, self.widths_)[..., 0]
        out = []
        for i in range(n):
            y = Y[i]
            top = y.max()
            if top > 1.0 and peak[i] > 1.0:
                y = y * (peak[i] / top)
            out.append(resample(y, steps[i]))
        return out


class GMRGenerator(ParametricOpenLoop):
    """Time-indexed GMR: a GMM over ``[s, z, theta]`` (``s`` normalised time) conditioned
    on ``[s, z]``; the duration is regressed on ``z``."""

    name = "gmr"

    def __init__(self, n_components: int = 12, n_time: int = 40, reg_covar: float = 0.02,
                 regressor="kernel_ridge"):
        self.n_components = n_components
        self.n_time = n_time
        self.reg_covar = reg_covar
        self.regressor = regressor

    def _demo_parameters(self, train, seed):
        curves = time_normalise([t - t[0] for t in train.theta_list()], self.n_time)
        s = np.linspace(0, 1, self.n_time)
        n = len(curves)
        X = np.column_stack([np.tile(s, n), np.repeat(train.context, self.n_time, axis=0), curves.ravel()])
        self.gmr_ = GMR(self.n_components, reg_covar=self.reg_covar, random_state=seed).fit(X)
        return np.log(train.lengths)[:, None]

    def _trajectories(self, P, contexts):
        steps = duration_steps(P[:, 0], contexts.t_max)
        s = np.linspace(0, 1, N_NORMALISED)
        n = contexts.n
        given = np.column_stack([np.tile(s, n), np.repeat(contexts.z, s.size, axis=0)])
        curves = self.gmr_.predict(given, list(range(1 + contexts.z.shape[1]))).reshape(n, s.size)
        return [resample(c, k) for c, k in zip(curves, steps)]


class FPCAGenerator(ParametricOpenLoop):
    """Functional PCA of the time-normalised demos; scores and duration regressed on ``z``."""

    name = "fpca"

    def __init__(self, n_components: int = 6, n_basis: int = 25, regressor="kernel_ridge"):
        self.n_components = n_components
        self.n_basis = n_basis
        self.regressor = regressor

    def _demo_parameters(self, train, seed):
        curves = time_normalise([t - t[0] for t in train.theta_list()])
        self.fpca_ = FPCA(self.n_components, self.n_basis).fit(curves)
        return np.column_stack([self.fpca_.transform(curves), np.log(train.lengths)])

    def _trajectories(self, P, contexts):
        steps = duration_steps(P[:, -1], contexts.t_max)
        curves = self.fpca_.inverse_transform(P[:, :-1], N_NORMALISED)
        return [resample(c, k) for c, k in zip(curves, steps)]


class KNNGenerator(OpenLoopGenerator):
    """Replay the demonstration whose (standardised) context is nearest."""

    name = "knn"

    def __init__(self):
        pass

    def fit(self, train, seed: int = 0):
        self.scaler_ = StandardScaler().fit(train.context)
        self.z_ = self.scaler_.transform(train.context)
        self.demos_ = [t - t[0] for t in train.theta_list()]
        return self

    def plan(self, contexts):
        q = self.scaler_.transform(contexts.z)
        d = ((q[:, None, :] - self.z_[None]) ** 2).sum(-1)
        return [self.demos_[j] for j in np.argmin(d, axis=1)]


class MeanGenerator(OpenLoopGenerator):
    """The mean time-normalised trajectory played over the mean duration (or, with
    ``barycenter=True``, tslearn's DTW barycenter of the demos)."""

    name = "mean"

    def __init__(self, barycenter: bool = False):
        self.barycenter = barycenter

    def fit(self, train, seed: int = 0):
        demos = [t - t[0] for t in train.theta_list()]
        steps = int(round(train.lengths.mean()))
        if self.barycenter:
            from tslearn.barycenters import dtw_barycenter_averaging
            from tslearn.utils import to_time_series_dataset

            sub = [resample(d, max(20, len(d) // 4)) for d in demos]
            size = int(round(np.mean([len(d) for d in sub])))
            # start from the time-normalised mean: deterministic, and DBA only refines it
            init = time_normalise(sub, size).mean(0)[:, None]
            bary = dtw_barycenter_averaging(to_time_series_dataset(sub), barycenter_size=size,
                                            init_barycenter=init, max_iter=10)[:, 0]
            self.curve_ = resample(bary, steps)
        else:
            self.curve_ = resample(time_normalise(demos).mean(0), steps)
        return self

    def plan(self, contexts):
        return [self.curve_] * contexts.n


class GMRDynamicGenerator(TrajectoryGenerator):
    """Dynamical GMR with force feedback: a GMM over ``[theta, f, z, omega]``,
    conditioned on the current ``[theta_t, f_t, z]`` to give ``omega_t``.

    Stops when the motion has returned near its start after having poured (peak above
    ``theta_1 + pour_angle``, back below ``theta_1 + return_angle``), or at the duration
    regressed on ``z`` (times ``duration_margin``).
    """

    name = "gmr-ds"
    uses_force_feedback = True

    def __init__(self, n_components: int = 16, reg_covar: float = 0.1, subsample: int = 4,
                 pour_angle: float = 20.0, return_angle: float = 3.0, duration_margin: float = 1.2,
                 regressor="kernel_ridge"):
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.subsample = subsample
        self.pour_angle = pour_angle
        self.return_angle = return_angle
        self.duration_margin = duration_margin
        self.regressor = regressor

    def fit(self, train, seed: int = 0):
        rows = []
        for i, L in enumerate(train.lengths):
            th, f = train.theta[i, :L], train.force[i, :L]
            omega = np.diff(th)
            # leave out the still phases before and after the motion: there omega = 0
            # at the very states where the motion must start, a fixed point of the flow
            moving = np.flatnonzero(np.abs(th - th[0]) > 0.5)
            first = moving[0] if moving.size else 0
            last = min(moving[-1] if moving.size else L - 2, L - 2)
            k = np.arange(first, last + 1, self.subsample)
            rows.append(np.column_stack([th[k], f[k], np.repeat(train.context[i][None], k.size, 0), omega[k]]))
        self.gmr_ = GMR(self.n_components, reg_covar=self.reg_covar, random_state=seed).fit(np.concatenate(rows))
        self.n_given_ = 2 + train.context.shape[1]
        self.duration_ = ContextRegressor(self.regressor, seed).fit(train.context, np.log(train.lengths)[:, None])
        return self

    def reset(self, contexts):
        self._z = np.array(contexts.z, float, copy=True)
        self._start = np.array(contexts.theta_1, float, copy=True)
        self._limit = np.minimum(np.exp(self.duration_.predict(self._z)[:, 0]) * self.duration_margin, contexts.t_max)
        self._peaked = np.zeros(contexts.n, bool)
        self._t = 0

    def step(self, theta_t, f_t):
        theta_t = np.asarray(theta_t, float)
        given = np.column_stack([theta_t, np.asarray(f_t, float), self._z])
        omega = self.gmr_.predict(given, list(range(self.n_given_)))[:, 0]
        self._t += 1
        self._peaked |= theta_t > self._start + self.pour_angle
        nxt = theta_t + omega
        stop = (self._peaked & (nxt < self._start + self.return_angle)) | (self._t + 1 >= self._limit)
        return omega, stop
