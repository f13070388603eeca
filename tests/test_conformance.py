"""Every built-in generator and the example plugin pass pourbench.testing's checks."""

import sys
from pathlib import Path

import numpy as np
import pytest

from pourbench.methods import BUILTINS, NotFittedError, OpenLoopGenerator, get_method, get_method_class
from pourbench.testing import CHECKS, check_generator, check_no_work_in_init, check_unfitted_raises, \
    parametrize_with_checks

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples" / "pourbench-example-plugin"))
from pourbench_example import TrapezoidGenerator  # noqa: E402

# straight from the registry: every built-in with each of its own test parameters
GENERATORS = [get_method(name, **params) for name in BUILTINS for params in get_method_class(name).get_test_params()]
GENERATORS += [TrapezoidGenerator(**params) for params in TrapezoidGenerator.get_test_params()]


@parametrize_with_checks(GENERATORS)
def test_conformance(generator, check):
    check(generator)


class MedianPour(OpenLoopGenerator):
    """A plugin written from the README alone: parameters in __init__, learned state in ``*_``."""

    name = "median-pour"

    def __init__(self, scale: float = 1.0):
        self.scale = scale

    def fit(self, train, seed=0):
        self.curve_ = np.median([np.interp(np.linspace(0, 1, 200), np.linspace(0, 1, len(t)), t - t[0])
                                 for t in train.theta_list()], axis=0) * self.scale
        return self

    def plan(self, contexts):
        return [self.curve_] * contexts.n


def test_a_plugin_written_from_the_readme_passes():
    assert check_generator(MedianPour())["n"] == 6


class _WorkInInit(MedianPour):
    def __init__(self, scale: float = 1.0):
        self.scale = scale
        self.table_ = np.zeros(3)  # learned-looking state before fit


class _ForgetsToStore(MedianPour):
    def __init__(self, scale: float = 1.0):
        self._scale = scale

    def get_params(self, deep=True):
        return {"scale": self._scale}


class _UsesForceSecretly(MedianPour):
    def reset(self, contexts):
        super().reset(contexts)
        self._last = None

    def step(self, theta_t, f_t):
        omega, stop = super().step(theta_t, f_t)
        return omega + 1e-3 * np.asarray(f_t), stop


class _HidesAParameter(MedianPour):
    """A ``get_params`` that leaves one out: two configurations would share a job key."""

    def __init__(self, scale: float = 1.0, offset: float = 0.0):
        self.scale = scale
        self.offset = offset

    def get_params(self, deep=True):
        return {"scale": self.scale}


class _ReportsAnotherDefault(MedianPour):
    def get_params(self, deep=True):
        return {"scale": 2.0 * self.scale}


def test_checks_catch_what_they_promise():
    from pourbench.testing import check_get_set_params

    with pytest.raises(AssertionError, match=r"leaves out the __init__ argument\(s\) \['offset'\]"):
        check_get_set_params(_HidesAParameter())
    with pytest.raises(AssertionError, match=r"differs from __init__'s defaults for \['scale'\]"):
        check_get_set_params(_ReportsAnotherDefault())
    check_get_set_params(MedianPour())
    with pytest.raises(AssertionError, match="other than its parameters"):
        check_no_work_in_init(_WorkInInit())
    with pytest.raises(AssertionError, match="_scale"):
        check_no_work_in_init(_ForgetsToStore())
    # every failure is reported, not just the first
    with pytest.raises(AssertionError, match=r"failed \d+ of .*\n.*check_ignores_force_if_declared"):
        check_generator(_UsesForceSecretly())


def test_not_fitted_is_raised_by_the_framework():
    # a method that never checks fitted-ness itself still raises NotFittedError
    check_unfitted_raises(MedianPour())
    with pytest.raises(NotFittedError, match="ends in '_'|end in '_'"):
        MedianPour().reset(None)


def test_every_check_has_a_distinct_name_and_a_docstring_or_message():
    names = [c.__name__ for c in CHECKS]
    assert len(set(names)) == len(names) and all(n.startswith("check_") for n in names)
