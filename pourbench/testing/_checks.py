"""The conformance checks, one function each: ``check_<what>(generator, dataset=None)``
raises ``AssertionError`` naming the method and what went wrong; :data:`CHECKS` in order."""

from __future__ import annotations

import copy
import inspect
import tempfile

import numpy as np

from ..data import PourDataset
from ..methods import TAG_DEFAULTS, Contexts, NotFittedError, TrajectoryGenerator, clone, is_fitted
from ..sim import PhysicsEnv
from ..units import PHYSICAL_LIMIT_DEG
from ._machinery import (_batch, _data, _fitted, _ForceOffset, _name, _observed_fit, _reference_rollout, _rollout,
                         _same)

# -- the checks ----------------------------------------------------------------------------

def check_interface(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """A subclass of TrajectoryGenerator with a string name, known tags of the right kinds,
    a search space and test parameters that name real parameters, and constraints on
    parameters it has."""
    name = _name(generator)
    assert isinstance(generator, TrajectoryGenerator), \
        f"{name}: must subclass pourbench.methods.TrajectoryGenerator"
    assert isinstance(generator.name, str) and generator.name != "base", f"{name}: must set a class attribute `name`"
    cls = type(generator)
    tags = cls.get_tags()
    for tag in (k for k, v in TAG_DEFAULTS.items() if isinstance(v, bool)):
        assert isinstance(tags[tag], bool), f"{name}: tag {tag} must be a bool, got {tags[tag]!r}"
    assert tags["cost"] in ("light", "heavy"), f"{name}: tag cost must be 'light' or 'heavy', got {tags['cost']!r}"
    params = set(generator.get_params())
    for what, sets in (("search_space()", cls.search_space()), ("get_test_params()", cls.get_test_params())):
        assert isinstance(sets, list) and sets and all(isinstance(s, dict) for s in sets), \
            f"{name}: {what} must be a non-empty list of parameter dicts"
        unknown = sorted({k for s in sets for k in s} - params)
        assert not unknown, f"{name}: {what} names parameters it does not have: {unknown}"
    unknown = sorted(set(cls._parameter_constraints) - params)
    assert not unknown, f"{name}: _parameter_constraints names parameters it does not have: {unknown}"
    from ..eval.harness._tuning import TUNING_BUDGET  # the protocol's, defined once

    space = cls.search_space()
    assert len(space) <= TUNING_BUDGET, \
        f"{name}: search_space() has {len(space)} entries; the inner validation searches the first {TUNING_BUDGET}"
    defaults = type(generator)().get_params() if _all_defaulted(cls) else None
    off = sorted(k for k, v in space[0].items() if defaults is not None and not _same(defaults[k], v))
    assert not off, (f"{name}: search_space()[0] must be the defaults' configuration (the tuning's fallback); "
                     f"it sets {', '.join(f'{k}={space[0][k]!r} (default {defaults[k]!r})' for k in off)}")
    if tags["checkpoint_selection"]:
        assert callable(getattr(generator, "use_checkpoint", None)), \
            f"{name}: tagged checkpoint_selection but has no use_checkpoint(i)"


def _all_defaulted(cls) -> bool:
    """Whether every ``__init__`` argument of ``cls`` has a default."""
    return all(p.default is not p.empty for p in inspect.signature(cls.__init__).parameters.values()
               if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD))


def check_no_work_in_init(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """``__init__`` only stores its parameters, under their own names (no learned state)."""
    name = _name(generator)
    params = generator.get_params()
    fresh = type(generator)(**copy.deepcopy(params))
    extra = sorted(set(vars(fresh)) - set(params))
    assert not extra, f"{name}: __init__ sets attributes other than its parameters: {extra}"
    missing = sorted(set(params) - set(vars(fresh)))
    assert not missing, f"{name}: __init__ does not store parameter(s) {missing} under their own names"
    assert not is_fitted(fresh), f"{name}: is fitted before fit (an attribute ending in '_' set in __init__)"


def check_get_set_params(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """``get_params`` reports every argument of ``__init__`` with the value it was given (an
    override that leaves one out would let two configurations share a job key), and
    round-trips through the constructor and ``set_params``; unknown names raise."""
    name = _name(generator)
    params = generator.get_params()
    signature = [p for p in inspect.signature(type(generator).__init__).parameters.values()
                 if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    missing = sorted({p.name for p in signature} - set(params))
    assert not missing, f"{name}: get_params() leaves out the __init__ argument(s) {missing}"
    defaults = {p.name: p.default for p in signature if p.default is not p.empty}
    built = type(generator)(**copy.deepcopy(defaults)) if len(defaults) == len(signature) else None
    if built is not None:
        got = built.get_params()
        changed = sorted(k for k, v in defaults.items() if not _same(got[k], v))
        assert not changed, f"{name}: get_params() of a default instance differs from __init__'s defaults for {changed}"
    rebuilt = type(generator)(**copy.deepcopy(params))
    assert _same(rebuilt.get_params(), params), f"{name}: type(g)(**g.get_params()).get_params() differs"
    other = clone(generator)
    assert other.set_params(**copy.deepcopy(params)) is other, f"{name}: set_params must return self"
    assert _same(other.get_params(), params), f"{name}: set_params(**get_params()) changed the parameters"
    try:
        other.set_params(no_such_parameter_=1)
    except ValueError:
        pass
    else:
        raise AssertionError(f"{name}: set_params accepted an unknown parameter")


def check_unfitted_raises(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """Used before ``fit``, a generator raises NotFittedError (from the framework)."""
    name = _name(generator)
    g = clone(generator)
    sub, _ = _batch(dataset)
    for what, call in (("rollout", lambda: _rollout(g, sub, 5)),
                       ("reset", lambda: g.reset(Contexts(sub.context, sub.theta[:, 0], sub.force[:, 0], 5))),
                       ("save", lambda: g.save(tempfile.mkdtemp()))):
        try:
            call()
        except NotFittedError:
            continue
        except Exception as exc:
            raise AssertionError(f"{name}: {what} before fit raised {type(exc).__name__}: {exc}; "
                                 "expected pourbench.methods.NotFittedError") from None
        raise AssertionError(f"{name}: {what} before fit did not raise NotFittedError")


def check_fit_returns_self(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    assert _observed_fit(generator, dataset)["returned_self"], f"{_name(generator)}: fit must return self"


def check_fit_leaves_data_alone(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """``fit`` does not modify the caller's training data."""
    changed = _observed_fit(generator, dataset)["data_changed"]
    assert not changed, f"{_name(generator)}: fit modified the training data's {changed}"


def check_params_unchanged_by_fit(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """``fit`` leaves the parameters as they were set (learned state goes to ``*_``)."""
    obs = _observed_fit(generator, dataset)
    assert _same(obs["params_before"], obs["params_after"]), \
        f"{_name(generator)}: fit changed its parameters: {obs['params_before']} -> {obs['params_after']}"


def check_fitted_by_convention(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """After ``fit``, learned state is in attributes ending in ``_`` (how fitted-ness is judged)."""
    assert is_fitted(_fitted(generator, dataset)), \
        f"{_name(generator)}: fit stored no attribute ending in '_'; learned state must end in '_'"


def check_step_shapes(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """``step`` returns float omega and bool stop, both of shape (n,)."""
    name = _name(generator)
    g = _fitted(generator, dataset)
    sub, t_max = _batch(dataset)
    n = len(sub)
    g.reset(Contexts(z=sub.context.copy(), theta_1=sub.theta[:, 0].copy(), f_1=sub.force[:, 0].copy(), t_max=t_max))
    omega, stop = g.step(sub.theta[:, 0].copy(), sub.force[:, 0].copy())
    omega, stop = np.asarray(omega), np.asarray(stop)
    assert omega.shape == (n,) and np.issubdtype(omega.dtype, np.floating), \
        f"{name}: step must return float omega of shape ({n},), got {omega.dtype} {omega.shape}"
    assert stop.shape == (n,) and stop.dtype == bool, \
        f"{name}: step must return bool stop of shape ({n},), got {stop.dtype} {stop.shape}"


def check_reset_leaves_inputs_alone(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """``reset`` and ``step`` do not modify the arrays they are given."""
    name = _name(generator)
    g = _fitted(generator, dataset)
    sub, t_max = _batch(dataset)
    z, th, f = sub.context.copy(), sub.theta[:, 0].copy(), sub.force[:, 0].copy()
    g.reset(Contexts(z=z, theta_1=th, f_1=f, t_max=t_max))
    g.step(th, f)
    assert np.array_equal(z, sub.context) and np.array_equal(th, sub.theta[:, 0]) \
        and np.array_equal(f, sub.force[:, 0]), f"{name}: reset/step modified its inputs"


def check_rollouts_finite_and_stop(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> dict:
    """Rollouts in the physics stay physically possible (finite, ``|theta|`` within
    :data:`~pourbench.units.PHYSICAL_LIMIT_DEG`) and the method's own stop fires for
    at least one."""
    name = _name(generator)
    sub, t_max = _batch(dataset)
    r = _reference_rollout(generator, dataset)
    assert np.isfinite(r.theta).all(), f"{name}: rollout produced non-finite angles"
    beyond = float(np.abs(r.theta).max())
    assert beyond <= PHYSICAL_LIMIT_DEG, \
        f"{name}: a rollout reached |theta| = {beyond:.3g} deg, beyond the physically possible {PHYSICAL_LIMIT_DEG:g}"
    stopped = int(r.stopped.sum())
    assert stopped >= 1, f"{name}: none of {len(sub)} rollouts stopped on its own within {t_max} steps"
    return {"stopped": stopped, "n": len(sub), "mean_length": float(r.lengths.mean())}


def check_deterministic_for_seed(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """Two fits with the same seed give the same rollouts."""
    name = _name(generator)
    sub, t_max = _batch(dataset)
    r1 = _reference_rollout(generator, dataset)
    r2 = _rollout(clone(generator).fit(_data(dataset).recorded(), seed=0), sub, t_max)
    assert np.array_equal(r1.theta, r2.theta) and np.array_equal(r1.lengths, r2.lengths), \
        f"{name}: two fits with the same seed gave different rollouts"


def check_fit_idempotent(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """Fitting a fitted generator again gives the same model as fitting it once."""
    name = _name(generator)
    sub, t_max = _batch(dataset)
    twice = _fitted(generator, dataset).fit(_data(dataset).recorded(), seed=0)
    r1, r2 = _reference_rollout(generator, dataset), _rollout(twice, sub, t_max)
    assert np.array_equal(r1.theta, r2.theta) and np.array_equal(r1.lengths, r2.lengths), \
        f"{name}: a second fit changed the model (fit must start from scratch)"


def check_batch_order_independent(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """A batch's rollouts do not depend on the order of its rows (no mixing between trials)."""
    name = _name(generator)
    g = _fitted(generator, dataset)
    sub, t_max = _batch(dataset)
    order = np.arange(len(sub))[::-1]
    r1 = _reference_rollout(generator, dataset)
    r2 = _rollout(g, sub, t_max, order=order)
    back = np.argsort(order, kind="stable")
    T = min(r1.theta.shape[1], r2.theta.shape[1])
    # float32 networks round a row by its place in the batch (blocked matrix products), and a
    # closed loop carries that rounding on: over ~1000 steps it moved theta by up to 2.3e-4 deg
    # (the LSTM, one thread, AVX2); rows that interact move it by degrees
    assert np.array_equal(r1.lengths, r2.lengths[back]) and \
        np.allclose(r1.theta[:, :T], r2.theta[back, :T], rtol=0, atol=1e-2), \
        f"{name}: reordering the batch changed the rollouts (rows must not interact)"


def check_ignores_force_if_declared(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """A method whose tag ``force_feedback`` is False is unaffected by the force after the first step."""
    if type(generator).get_tag("force_feedback"):
        return
    name = _name(generator)
    g = _fitted(generator, dataset)
    sub, t_max = _batch(dataset)
    r1 = _reference_rollout(generator, dataset)
    r2 = _rollout(g, sub, t_max, env=_ForceOffset(PhysicsEnv(sub, noise=False)))
    assert np.array_equal(r1.theta, r2.theta), \
        f"{name}: declares force_feedback = False but its rollouts change with the force"


def check_save_load(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """``save`` then ``load`` gives the same rollouts."""
    name = _name(generator)
    g = _fitted(generator, dataset)
    sub, t_max = _batch(dataset)
    r1 = _reference_rollout(generator, dataset)
    with tempfile.TemporaryDirectory() as d:
        g.save(d)
        loaded = type(g).load(d)
    r2 = _rollout(loaded, sub, t_max)
    assert np.array_equal(r1.theta, r2.theta), f"{name}: save/load changed the rollouts"


def check_generation_params_not_fitted(generator: TrajectoryGenerator, dataset: PourDataset | None = None) -> None:
    """A parameter tagged ``generation_params`` changes nothing that ``fit`` learns: fitting
    with another value and setting the value after the fit give the same rollouts."""
    names = type(generator).get_tag("generation_params")
    if not names:
        return
    name = _name(generator)
    sub, t_max = _batch(dataset)
    params = generator.get_params()
    for p in names:
        value = params[p]
        other = value * 1.5 if isinstance(value, float) else value
        refit = clone(generator).set_params(**{p: other}).fit(_data(dataset).recorded(), seed=0)
        moved = _fitted(generator, dataset).set_params(**{p: other})
        r1, r2 = _rollout(refit, sub, t_max), _rollout(moved, sub, t_max)
        assert np.array_equal(r1.theta, r2.theta) and np.array_equal(r1.lengths, r2.lengths), \
            f"{name}: {p} is tagged generation_params, but fitting with {p}={other!r} differs from setting it after fit"


CHECKS = (check_interface, check_no_work_in_init, check_get_set_params, check_unfitted_raises,
          check_fit_returns_self, check_fit_leaves_data_alone, check_params_unchanged_by_fit,
          check_fitted_by_convention, check_step_shapes, check_reset_leaves_inputs_alone,
          check_rollouts_finite_and_stop, check_deterministic_for_seed, check_fit_idempotent,
          check_batch_order_independent, check_ignores_force_if_declared, check_save_load,
          check_generation_params_not_fitted)
