"""The classical baselines as pouring methods, each generalising over the context ``z``:
DMP, time-indexed GMR, dynamical GMR (with force feedback), functional PCA, contextual
ProMP, and the two floors (nearest-neighbour replay, mean trajectory).

In a benchmark run each method's hyperparameters are chosen per job by the shared inner
validation (:mod:`pourbench.eval.harness._tuning`: held-out training elements, closed-loop
W1-ratio and pour error, the same budget for every method); the defaults here are the
first candidate of each search space.
"""

from __future__ import annotations

import numpy as np
from sklearn.preprocessing import StandardScaler

from .. import _libm as libm
from ._base import OpenLoopGenerator, TrajectoryGenerator
from ._contextual import (N_NORMALISED, ContextRegressor, ParametricOpenLoop, duration_steps, nearest_demos, resample,
                          time_normalise)
from ._dba import dba
from ._dmp import DMP, integrate
from ._em import ALGORITHM as EM_ALGORITHM
from ._progress import poured_fraction
from ._fpca import FPCA
from ._gmr import GMR
from ._promp import ProMP
from ._validation import HasMethods, Interval, Options, check_data_bound

# the context regressor of the parametric methods (ContextRegressor's kinds, or an estimator)
REGRESSOR = [Options({"kernel_ridge", "ridge", "knn"}), HasMethods(("fit", "predict"))]


class DMPGenerator(ParametricOpenLoop):
    """One DMP per demonstration; weights, goal, peak and duration regressed on ``z``.

    The start is the rollout's own ``theta_1``.  The predicted peak rescales the DMP's
    excursion (the weights already carry the shape).
    """

    name = "dmp"
    _parameter_constraints = {"n_basis": [Interval(int, 2, 200)], "alpha_z": [Interval(float, 0, 200, "neither")],
                              "weights_fit": [Options({"lwr", "lsq"})], "regressor": REGRESSOR}

    @classmethod
    def search_space(cls):
        return [{"n_basis": 40, "weights_fit": "lwr"}, {"n_basis": 20, "weights_fit": "lwr"},
                {"n_basis": 40, "weights_fit": "lsq"}, {"n_basis": 20, "weights_fit": "lsq"}]

    def __init__(self, n_basis: int = 40, alpha_z: float = 25.0, weights_fit: str = "lwr",
                 regressor="kernel_ridge"):
        self.n_basis = n_basis
        self.alpha_z = alpha_z
        self.weights_fit = weights_fit
        self.regressor = regressor

    def _demo_parameters(self, train, seed):
        rows = []
        for th in train.theta_list():
            y = th - th[0]
            dmp = DMP(self.n_basis, self.alpha_z, weights_fit=self.weights_fit).fit(y[:, None],
                                                                                   np.arange(y.size) * train.dt)
            rows.append(np.concatenate([dmp.weights_[:, 0], [y[-1], y.max(), libm.log(y.size)]]))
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
    """Time-indexed GMR per context neighbourhood.

    For a test context, the ``n_neighbors`` training demonstrations nearest in
    standardised ``z`` are pooled as points ``[s, theta - theta_1]`` (``s`` normalised time,
    ``n_time`` samples per demo) and a GMM with ``n_components`` is fitted to them; the
    trajectory is its GMR conditional mean of theta given ``s``.  The duration is regressed
    on ``z``.

    Why not one GMM over ``[s, z, theta]`` conditioned on ``[s, z]``: ``z`` takes a few
    dozen distinct values (one per cup x container x material), so EM spends the
    components on the context's clusters and few are left along time; the conditional
    means came out as straight ramps.  Within a neighbourhood the context is nearly
    constant and every component lies along the time axis, which is the setting GMR's
    time-indexed form was made for.  The conditional mean blends Gaussians, so the curve is
    smooth, starts where the demos start (upright) and stays within their range.
    Neighbourhoods shared by several test contexts are fitted once.
    """

    name = "gmr"
    _tags = {"stochastic": True, "recipe": {"em": EM_ALGORITHM}}
    _parameter_constraints = {"n_components": [Interval(int, 1, 64)], "n_neighbors": [Interval(int, 1, None)],
                              "n_time": [Interval(int, 10, 1000)], "reg_covar": [Interval(float, 0, 1, "right")],
                              "regressor": REGRESSOR}

    @classmethod
    def search_space(cls):
        return [{"n_neighbors": 15, "n_components": 8}, {"n_neighbors": 8, "n_components": 8},
                {"n_neighbors": 30, "n_components": 8}, {"n_neighbors": 15, "n_components": 12}]

    @classmethod
    def get_test_params(cls):
        return [{"n_components": 5}]

    def __init__(self, n_components: int = 8, n_neighbors: int = 15, n_time: int = 50, reg_covar: float = 1e-3,
                 regressor="kernel_ridge"):
        self.n_components = n_components
        self.n_neighbors = n_neighbors
        self.n_time = n_time
        self.reg_covar = reg_covar
        self.regressor = regressor

    def _demo_parameters(self, train, seed):
        self.curves_ = time_normalise([t - t[0] for t in train.theta_list()], self.n_time)
        self.z_scaler_ = StandardScaler().fit(train.context)
        self.z_ = self.z_scaler_.transform(train.context)
        self.seed_ = int(seed)
        self._local = {}
        return libm.log(train.lengths)[:, None]

    def _local_curve(self, neighbours) -> np.ndarray:
        key = tuple(sorted(int(i) for i in neighbours))
        if key not in self._local:
            # each curve is extended by its own rest before s = 0 and after s = 1, so the
            # components at the ends are anchored (a component's linear regression on s
            # would otherwise overshoot at the clock's boundary, where the demos rest)
            pad = max(2, self.n_time // 10)
            step = 1.0 / (self.n_time - 1)
            s = np.linspace(-pad * step, 1.0 + pad * step, self.n_time + 2 * pad)
            curves = self.curves_[list(key)]
            ext = np.concatenate([np.repeat(curves[:, :1], pad, 1), curves, np.repeat(curves[:, -1:], pad, 1)], 1)
            X = np.column_stack([np.tile(s, len(key)), ext.ravel()])
            k = min(self.n_components, len(key) * self.n_time // 10)
            gmr = GMR(k, reg_covar=self.reg_covar, random_state=self.seed_).fit(X)
            grid = np.linspace(0.0, 1.0, N_NORMALISED)
            self._local[key] = gmr.predict(grid[:, None], [0])[:, 0]
        return self._local[key]

    def _trajectories(self, P, contexts):
        steps = duration_steps(P[:, 0], contexts.t_max)
        nearest = nearest_demos(self.z_, self.z_scaler_.transform(contexts.z), self.n_neighbors)
        return [resample(self._local_curve(nb), n) for nb, n in zip(nearest, steps)]

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_local", None)  # a cache, rebuilt on use
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._local = {}


class FPCAGenerator(ParametricOpenLoop):
    """Functional PCA of the time-normalised demos; scores and duration regressed on ``z``."""

    name = "fpca"
    _parameter_constraints = {"n_components": [Interval(int, 1, 100)], "n_basis": [Interval(int, 4, 200)],
                              "regressor": REGRESSOR}

    @classmethod
    def search_space(cls):
        return [{"n_components": 6}, {"n_components": 3}, {"n_components": 10}, {"n_components": 15}]

    def __init__(self, n_components: int = 6, n_basis: int = 25, regressor="kernel_ridge"):
        self.n_components = n_components
        self.n_basis = n_basis
        self.regressor = regressor

    def _demo_parameters(self, train, seed):
        check_data_bound(self.name, "n_components", self.n_components, min(len(train), self.n_basis),
                         f"the training demonstrations ({len(train)}) or n_basis ({self.n_basis}), the smaller")
        curves = time_normalise([t - t[0] for t in train.theta_list()])
        self.fpca_ = FPCA(self.n_components, self.n_basis).fit(curves)
        return np.column_stack([self.fpca_.transform(curves), libm.log(train.lengths)])

    def _trajectories(self, P, contexts):
        steps = duration_steps(P[:, -1], contexts.t_max)
        curves = self.fpca_.inverse_transform(P[:, :-1], N_NORMALISED)
        return [resample(c, k) for c, k in zip(curves, steps)]


class ProMPGenerator(OpenLoopGenerator):
    """Contextual ProMP: a joint Gaussian over the basis weights of each time-normalised
    demo (relative to its start), its log duration and ``z``, conditioned on the test
    context; the trajectory is the conditional mean (Paraschos et al.; core:
    :class:`~pourbench.methods.ProMP`)."""

    name = "promp"
    _parameter_constraints = {"n_basis": [Interval(int, 2, 200)], "reg_covar": [Interval(float, 0, 1, "right")],
                              "shrinkage": [Interval(float, 0, 1)]}

    @classmethod
    def search_space(cls):
        return [{"n_basis": 20, "reg_covar": 1e-4}, {"n_basis": 10, "reg_covar": 1e-4},
                {"n_basis": 30, "reg_covar": 1e-4}, {"n_basis": 20, "reg_covar": 1e-2}]

    @classmethod
    def get_test_params(cls):
        return [{"n_basis": 10}]

    def __init__(self, n_basis: int = 20, reg_covar: float = 1e-4, shrinkage=0.0):
        self.n_basis = n_basis
        self.reg_covar = reg_covar
        self.shrinkage = shrinkage

    def fit(self, train, seed: int = 0):
        curves = time_normalise([t - t[0] for t in train.theta_list()])
        self.promp_ = ProMP(self.n_basis, reg_covar=self.reg_covar, shrinkage=self.shrinkage).fit(
            curves, context=train.context, outputs=libm.log(train.lengths)[:, None])
        return self

    def plan(self, contexts):
        weights, log_steps, _ = self.promp_.condition(contexts.z)
        curves = self.promp_.trajectory(weights, N_NORMALISED)
        steps = duration_steps(log_steps[:, 0], contexts.t_max)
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
        nearest = nearest_demos(self.z_, self.scaler_.transform(contexts.z), 1)[:, 0]
        return [self.demos_[j] for j in nearest]


class MeanGenerator(OpenLoopGenerator):
    """The mean time-normalised trajectory played over the mean duration (or, with
    ``barycenter=True``, the demos' DTW barycenter: :func:`~pourbench.methods._dba.dba`,
    tslearn's DBA iterations bit for bit, compiled once)."""

    name = "mean"
    _parameter_constraints = {"barycenter": [bool]}

    @classmethod
    def search_space(cls):
        return [{"barycenter": False}, {"barycenter": True}]

    @classmethod
    def get_test_params(cls):
        return [{}, {"barycenter": True}]

    def __init__(self, barycenter: bool = False):
        self.barycenter = barycenter

    def fit(self, train, seed: int = 0):
        demos = [t - t[0] for t in train.theta_list()]
        steps = int(round(train.lengths.mean()))
        if self.barycenter:
            sub = [resample(d, max(20, len(d) // 4)) for d in demos]
            size = int(round(np.mean([len(d) for d in sub])))
            # start from the time-normalised mean: deterministic, and DBA only refines it
            init = time_normalise(sub, size).mean(0)
            self.curve_ = resample(dba(sub, init, max_iter=10), steps)
        else:
            self.curve_ = resample(time_normalise(demos).mean(0), steps)
        return self

    def plan(self, contexts):
        return [self.curve_] * contexts.n


class GMRDynamicGenerator(TrajectoryGenerator):
    """Dynamical GMR with force feedback: ``omega = GMR(theta - theta_1, q)``, where
    ``q = (f_init - f) / (f_init - f_final)`` is the poured fraction the sensed force
    shows (0 before the pour, 1 once the target weight has left), plus an attractor that
    brings the cup back upright.

    The flow is learned from the demonstrations' moving phases as a GMM over
    ``[theta - theta_1, q, omega]`` conditioned on the first two.  Using the force's
    progress ``q`` instead of raw ``f`` and ``z`` keeps the state two-dimensional and
    normalised across cups and amounts, so the mixture's components cover the pour's
    phases rather than the contexts' clusters.

    Stability by construction (the state is bounded and the pour ends):

    * before the return the state stays in ``[theta_1, theta_1 + max excursion of the
      training demos]`` (the demonstrated workspace; the flow is cut at its edges);
    * the return starts once ``q`` reaches ``q_return`` (learned: the median of ``q`` at
      each demo's peak) or once the duration regressed on ``z`` times
      ``duration_margin`` has passed;
    * while returning, ``omega = clip(min(omega_GMR, -(theta - theta_1) dt / return_tau),
      -(theta - theta_1), 0)``: at least an exponential approach to ``theta_1`` with time
      constant ``return_tau``, faster where the demonstrations return faster, never past
      upright;
    * it stops once back within ``stop_tolerance`` deg of ``theta_1``.
    """

    name = "gmr-ds"
    _tags = {"stochastic": True, "force_feedback": True, "recipe": {"em": EM_ALGORITHM},
             "generation_params": ("return_tau", "stop_tolerance", "duration_margin")}
    _parameter_constraints = {"n_components": [Interval(int, 1, 64)], "reg_covar": [Interval(float, 0, 1, "right")],
                              "subsample": [Interval(int, 1, 100)], "return_tau": [Interval(float, 0, 10, "right")],
                              "stop_tolerance": [Interval(float, 0, 10, "right")],
                              "duration_margin": [Interval(float, 0, 10, "right")], "regressor": REGRESSOR}

    @classmethod
    def search_space(cls):
        return [{"n_components": 10, "return_tau": 0.3}, {"n_components": 6, "return_tau": 0.3},
                {"n_components": 16, "return_tau": 0.3}, {"n_components": 10, "return_tau": 0.6}]

    @classmethod
    def get_test_params(cls):
        return [{"n_components": 5}]

    def __init__(self, n_components: int = 10, reg_covar: float = 1e-3, subsample: int = 2,
                 return_tau: float = 0.3, stop_tolerance: float = 0.5, duration_margin: float = 1.3,
                 regressor="kernel_ridge"):
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.subsample = subsample
        self.return_tau = return_tau
        self.stop_tolerance = stop_tolerance
        self.duration_margin = duration_margin
        self.regressor = regressor

    def fit(self, train, seed: int = 0):
        rows, q_peak, excursion = [], [], []
        for i, L in enumerate(train.lengths):
            th, f = train.theta[i, :L], train.force[i, :L]
            rel = th - th[0]
            q = poured_fraction(f, train.context[i])
            omega = np.diff(th)
            # leave out the still phases before and after the motion: there omega = 0
            # at the very states where the motion must start, a fixed point of the flow
            moving = np.flatnonzero(np.abs(rel) > 0.5)
            first = moving[0] if moving.size else 0
            last = min(moving[-1] if moving.size else L - 2, L - 2)
            k = np.arange(first, last + 1, self.subsample)
            rows.append(np.column_stack([rel[k], q[k], omega[k]]))
            q_peak.append(q[int(np.argmax(rel))])
            excursion.append(rel.max())
        self.gmr_ = GMR(self.n_components, reg_covar=self.reg_covar, random_state=seed).fit(np.concatenate(rows))
        self.q_return_ = float(np.median(q_peak))
        self.max_excursion_ = float(np.max(excursion))
        self.duration_ = ContextRegressor(self.regressor, seed).fit(train.context, libm.log(train.lengths)[:, None])
        return self

    def reset(self, contexts):
        self._z = np.array(contexts.z, float, copy=True)
        self._start = np.array(contexts.theta_1, float, copy=True)
        self._dt = contexts.dt
        # the return must fit before T_max: 6 time constants take any tilt to within 0.5 deg
        latest = contexts.t_max - 1 - int(np.ceil(6 * self.return_tau / contexts.dt))
        self._limit = np.minimum(libm.exp(self.duration_.predict(self._z)[:, 0]) * self.duration_margin,
                                 max(latest, 1))
        self._returning = np.zeros(contexts.n, bool)
        self._t = 0

    def step(self, theta_t, f_t):
        theta_t = np.asarray(theta_t, float)
        rel = theta_t - self._start
        q = poured_fraction(np.asarray(f_t, float), self._z)
        omega = self.gmr_.predict(np.column_stack([rel, q]), [0, 1])[:, 0]
        self._t += 1
        self._returning |= (q >= self.q_return_) | (self._t >= self._limit)
        # pour phase: within the demonstrated workspace [theta_1, theta_1 + max excursion]
        pour = np.clip(omega, -rel, self.max_excursion_ - rel)
        back = np.clip(np.minimum(omega, -rel * self._dt / self.return_tau), -rel, 0.0)
        omega = np.where(self._returning, back, pour)
        stop = self._returning & (np.abs(rel + omega) <= self.stop_tolerance)
        return omega, stop
