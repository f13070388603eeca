"""Conformance checks every trajectory generator must pass (built-in or plugin).

In the spirit of scikit-learn's ``check_estimator``::

    from pourbench.testing import check_generator
    check_generator(MyGenerator(some_param=3))

Each check raises ``AssertionError`` naming the method and what went wrong.
"""

from __future__ import annotations

import functools
import tempfile

import numpy as np

from .methods._base import NotFittedError, TrajectoryGenerator
from .methods._rollout import rollout
from .sim import PhysicsEnv


@functools.lru_cache(maxsize=2)
def conformance_dataset(n_trials: int = 40, seed: int = 11):
    """A small synthetic dataset for the checks (cached)."""
    from .data import simulate_lab

    return simulate_lab(n_trials=n_trials, seed=seed)[0]


def _fresh(gen):
    if isinstance(gen, type):
        return gen()
    return type(gen)(**gen.get_params())


def _contexts(ds, n=6):
    idx = np.arange(min(n, len(ds)))
    sub = ds.subset(idx)
    return sub, sub.context.copy(), sub.theta[:, 0].copy()


def _run(gen, sub, z, theta_1, t_max):
    env = PhysicsEnv(sub, noise=True, seed=0)
    return rollout(gen, env, z, theta_1, t_max=t_max)


def check_generator(generator, dataset=None, seed: int = 0) -> dict:
    """Run every conformance check on ``generator`` (a class or an unfitted instance).

    Returns a dict of what was measured (e.g. how many rollouts stopped).
    """
    ds = dataset if dataset is not None else conformance_dataset()
    name = getattr(generator, "name", repr(generator))
    gen = _fresh(generator)
    assert isinstance(gen, TrajectoryGenerator), f"{name}: must subclass pourbench.methods.TrajectoryGenerator"
    assert isinstance(gen.uses_force_feedback, bool), f"{name}: uses_force_feedback must be a bool"
    sub, z, theta_1 = _contexts(ds)
    t_max = int(1.5 * ds.lengths.max())

    # used before fit: a clear error
    try:
        _run(gen, sub, z, theta_1, 5)
    except NotFittedError:
        pass
    else:
        raise AssertionError(f"{name}: reset/step before fit must raise pourbench.methods.NotFittedError")

    # fit returns self and leaves the caller's data alone
    before = {a: getattr(ds, a).copy() for a in ("theta", "force", "lengths", "context")}
    meta_before = ds.meta.copy()
    out = gen.fit(ds, seed=seed)
    assert out is gen, f"{name}: fit must return self"
    for a, arr in before.items():
        assert np.array_equal(arr, getattr(ds, a)), f"{name}: fit modified the training data's {a!r}"
    assert ds.meta.equals(meta_before), f"{name}: fit modified the training metadata"

    # reset/step shapes and dtypes
    from .methods._base import Contexts

    z_copy, th_copy = z.copy(), theta_1.copy()
    gen.reset(Contexts(z=z, theta_1=theta_1, f_1=np.full(len(z), 0.5), t_max=t_max))
    omega, stop = gen.step(theta_1.copy(), np.full(len(z), 0.5))
    omega, stop = np.asarray(omega), np.asarray(stop)
    assert omega.shape == (len(z),) and np.issubdtype(omega.dtype, np.floating), \
        f"{name}: step must return float omega of shape ({len(z)},), got {omega.dtype} {omega.shape}"
    assert stop.shape == (len(z),) and stop.dtype == bool, \
        f"{name}: step must return bool stop of shape ({len(z)},), got {stop.dtype} {stop.shape}"
    assert np.array_equal(z, z_copy) and np.array_equal(theta_1, th_copy), f"{name}: reset modified its inputs"

    # rollouts: finite, stop eventually, deterministic for a seed, survive save/load
    r1 = _run(gen, sub, z, theta_1, t_max)
    assert np.isfinite(r1.theta).all(), f"{name}: rollout produced non-finite angles"
    stopped = int(r1.stopped.sum())
    # every rollout ends (the rollout cuts at t_max); the method's own stop must fire for
    # at least one of them, or it cannot end a pour at all
    assert stopped >= 1, f"{name}: none of {len(z)} rollouts stopped on its own within {t_max} steps"
    gen2 = _fresh(gen).fit(ds, seed=seed)
    r2 = _run(gen2, sub, z, theta_1, t_max)
    assert np.array_equal(r1.theta, r2.theta) and np.array_equal(r1.lengths, r2.lengths), \
        f"{name}: two fits with the same seed gave different rollouts"
    with tempfile.TemporaryDirectory() as d:
        gen.save(d)
        loaded = type(gen).load(d)
    r3 = _run(loaded, sub, z, theta_1, t_max)
    assert np.array_equal(r1.theta, r3.theta), f"{name}: save/load changed the rollouts"
    return {"stopped": stopped, "n": len(z), "mean_length": float(r1.lengths.mean())}
