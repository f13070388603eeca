"""What the checks share: the check dataset, one observed fit per (class, parameters,
dataset, seed), the reference rollout, an environment with a force offset."""

from __future__ import annotations

import copy
import functools

import joblib
import numpy as np

from .. import _libm as libm
from ..data import PourDataset
from ..lab import simulate_lab
from ..methods import clone, rollout
from ..sim import Environment, PhysicsEnv

N_ROLLOUTS = 6


@functools.lru_cache(maxsize=2)
def conformance_dataset(n_trials: int = 40, seed: int = 11) -> PourDataset:
    """A small synthetic dataset for the checks (cached), with the lab's ground truth."""
    return simulate_lab(n_trials=n_trials, seed=seed)[0]


# -- shared machinery --------------------------------------------------------------------

def _name(generator) -> str:
    return getattr(generator, "name", type(generator).__name__)


def _data(dataset):
    return dataset if dataset is not None else conformance_dataset()


def _same(a, b) -> bool:
    """Parameters equal, compared by value (dicts, arrays, nested estimators)."""
    return joblib.hash(a) == joblib.hash(b)


_FITS: dict = {}  # (class, params hash, dataset id, seed) -> observed fit; holds the dataset alive
_MAX_FITS = 32


def _observed_fit(generator, dataset=None, seed: int = 0) -> dict:
    """One fit of a clone of ``generator`` on the check data's recorded part, observed
    (what it returned, what it changed); cached."""
    ds = _data(dataset)
    params = generator.get_params()
    key = (type(generator), joblib.hash(params), id(ds), seed)
    if key not in _FITS:
        if len(_FITS) >= _MAX_FITS:
            _FITS.pop(next(iter(_FITS)))
        g = clone(generator)
        train = ds.recorded()
        before = {a: getattr(train, a).copy() for a in ("theta", "force", "lengths", "context")}
        meta_before = train.meta.copy()
        params_before = copy.deepcopy(g.get_params())
        returned = g.fit(train, seed=seed)
        changed = [a for a, arr in before.items() if not np.array_equal(arr, getattr(train, a))]
        if not train.meta.equals(meta_before):
            changed.append("meta")
        _FITS[key] = {"generator": g, "returned_self": returned is g, "data_changed": changed,
                      "params_before": params_before, "params_after": copy.deepcopy(g.get_params()),
                      "dataset": ds}
    return _FITS[key]


def _fitted(generator, dataset=None, seed: int = 0):
    """A fitted copy of ``generator`` (the cached fit, deep-copied so checks cannot interfere)."""
    return copy.deepcopy(_observed_fit(generator, dataset, seed)["generator"])


def _reference_rollout(generator, dataset=None):
    """The cached fit's rollout of the check batch in the noise-free physics (cached)."""
    obs = _observed_fit(generator, dataset)
    if "rollout" not in obs:
        sub, t_max = _batch(dataset)
        obs["rollout"] = _rollout(copy.deepcopy(obs["generator"]), sub, t_max)
    return obs["rollout"]


def _batch(dataset, n=N_ROLLOUTS):
    ds = _data(dataset)
    sub = ds.subset(np.arange(min(n, len(ds))))
    return sub, int(1.5 * ds.lengths.max())


def _rollout(generator, sub, t_max, env: Environment | None = None, order=None):
    order = np.arange(len(sub)) if order is None else np.asarray(order)
    part = sub.subset(order)
    env = env if env is not None else PhysicsEnv(part, noise=False)
    return rollout(generator, env, part.context.copy(), part.theta[:, 0].copy(), t_max=t_max)


class _ForceOffset(Environment):
    """Another environment's force with a large, varying offset after the first step."""

    def __init__(self, env):
        self.env, self.n, self.dt = env, env.n, env.dt
        self._t = 0

    def reset(self, theta_1):
        self._t = 0
        return self.env.reset(theta_1)

    def step(self, theta):
        self._t += 1
        return self.env.step(theta) + 0.3 * libm.sin(0.05 * self._t + np.arange(self.n))
