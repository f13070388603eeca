"""Declared parameter constraints, checked before any work (in the manner of scikit-learn's
``_parameter_constraints``).

A method declares, per ``__init__`` parameter, a list of the constraints a value may meet
(any one suffices)::

    _parameter_constraints = {
        "n_basis": [Interval(int, 2, 500)],
        "weights_fit": [Options({"lwr", "lsq"})],
        "max_trials": [Interval(int, 1, None), None],
    }

``None`` in the list accepts ``None``; a type (``bool``, ``str``, ``dict``) accepts its
instances.  scikit-learn's own validator lives in a private module
(``sklearn.utils._param_validation``) whose API changes between releases, so pourbench
keeps this small one; it also reports the method's registry name, which scikit-learn's
cannot.  A bound that depends on the data (more components than demonstrations) is
checked by the method's ``fit``, which names the parameter (:func:`check_data_bound`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

__all__ = ["Interval", "Options", "HasMethods", "Table", "InvalidParameterError", "validate_params", "check_data_bound"]


class InvalidParameterError(ValueError):
    """A parameter value outside what the method declares it accepts."""


@dataclass(frozen=True)
class Interval:
    """Numbers of ``kind`` (``int``: whole numbers, booleans excluded; ``float``: any real)
    between ``low`` and ``high`` (``None``: unbounded), ``closed`` on "both", "left",
    "right" or "neither" side."""

    kind: type
    low: float | None = None
    high: float | None = None
    closed: str = "both"

    def accepts(self, value) -> bool:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return False
        if self.kind is int and not isinstance(value, numbers.Integral):
            return False
        if not math.isfinite(value):
            return False
        lo_ok = self.low is None or (value >= self.low if self.closed in ("both", "left") else value > self.low)
        hi_ok = self.high is None or (value <= self.high if self.closed in ("both", "right") else value < self.high)
        return lo_ok and hi_ok

    def __str__(self) -> str:
        what = "an integer" if self.kind is int else "a number"
        left = "[" if self.closed in ("both", "left") else "("
        right = "]" if self.closed in ("both", "right") else ")"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return f"{what} in {left}{lo}, {hi}{right}"


@dataclass(frozen=True)
class Options:
    """One of a set of values (strings, usually)."""

    values: frozenset

    def __init__(self, values):
        object.__setattr__(self, "values", frozenset(values))

    def accepts(self, value) -> bool:
        try:
            return value in self.values and not isinstance(value, bool)
        except TypeError:  # unhashable
            return False

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(v) for v in sorted(self.values, key=str))


@dataclass(frozen=True)
class HasMethods:
    """An object with these methods (e.g. a scikit-learn regressor: ``fit``, ``predict``)."""

    methods: tuple

    def accepts(self, value) -> bool:
        return not isinstance(value, (str, bytes)) and all(callable(getattr(value, m, None)) for m in self.methods)

    def __str__(self) -> str:
        return "an object with " + ", ".join(f"{m}()" for m in self.methods)


@dataclass(frozen=True)
class Table:
    """A dict whose keys are among ``keys`` and whose values each meet ``values``."""

    keys: tuple
    values: object

    def accepts(self, value) -> bool:
        return (isinstance(value, dict) and set(value) <= set(self.keys)
                and all(_accepts(self.values, v) for v in value.values()))

    def __str__(self) -> str:
        return f"a table of {', '.join(self.keys)} (any of them), each {_describe(self.values)}"


def _accepts(constraint, value) -> bool:
    if constraint is None:
        return value is None
    if isinstance(constraint, type):
        if constraint is not bool and isinstance(value, bool):
            return False
        return isinstance(value, constraint)
    if callable(getattr(constraint, "accepts", None)):
        return constraint.accepts(value)
    raise TypeError(f"unknown constraint {constraint!r}")


def _describe(constraint) -> str:
    if constraint is None:
        return "None"
    if isinstance(constraint, type):
        return {"bool": "true or false", "str": "a string", "dict": "a table (dict)"}.get(
            constraint.__name__, f"a {constraint.__name__}")
    return str(constraint)


def validate_params(method: str, constraints: dict, params: dict) -> None:
    """Raise :class:`InvalidParameterError` for the first of ``params`` that meets none of
    its ``constraints``; the message names the method, the parameter, the value and what
    is accepted.  Parameters without a declared constraint are not checked."""
    for name, value in params.items():
        allowed = constraints.get(name)
        if allowed is None:
            continue
        if not any(_accepts(c, value) for c in allowed):
            accepted = " or ".join(_describe(c) for c in allowed)
            raise InvalidParameterError(f"method {method!r}: parameter {name}={value!r} is not accepted; "
                                        f"accepted: {accepted}")


def check_data_bound(method: str, name: str, value, bound: int, what: str) -> None:
    """Raise :class:`InvalidParameterError` when parameter ``name`` exceeds ``bound``, a
    limit the training data sets (``what`` says which, e.g. "the 12 training demonstrations")."""
    if value > bound:
        raise InvalidParameterError(f"method {method!r}: parameter {name}={value!r} exceeds {what} ({bound}); "
                                    f"use at most {bound}")
