"""Running the checks: all at once with every failure listed (:func:`check_generator`), or
one pytest test per generator and check (:func:`parametrize_with_checks`)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

from ..data import PourDataset
from ..methods import TrajectoryGenerator
from ._checks import CHECKS
from ._machinery import _name

def check_generator(generator: TrajectoryGenerator | type, dataset: PourDataset | None = None) -> dict:
    """Run every check in :data:`CHECKS` on ``generator`` (an instance; or a class, checked
    with each of its :meth:`get_test_params` sets); raise one ``AssertionError`` listing
    every failure.

    Returns what the rollout check measured (``stopped``, ``n``, ``mean_length``; a class:
    its last parameter set's).
    """
    if isinstance(generator, type):  # every parameter set it declares for the checks
        out = {}
        for params in generator.get_test_params():
            out = check_generator(generator(**params), dataset)
        return out
    failures, measured = [], {}
    for check in CHECKS:
        try:
            out = check(generator, dataset)
        except AssertionError as exc:
            failures.append(f"{check.__name__}: {exc}")
            continue
        except (Exception, SystemExit) as exc:  # what the harness would record as the job's failure
            failures.append(f"{check.__name__}: raised {type(exc).__name__}: {exc}")
            continue
        if isinstance(out, dict):
            measured.update(out)
    if failures:
        raise AssertionError(f"{_name(generator)} failed {len(failures)} of {len(CHECKS)} checks:\n  "
                             + "\n  ".join(failures))
    return measured


def parametrize_with_checks(generators: Sequence[TrajectoryGenerator | type], checks: Sequence[Callable] = CHECKS):
    """A ``pytest.mark.parametrize`` over (generator, check): one test id per method and check,
    e.g. ``dmp-check_fit_idempotent``.  Generators are given as unfitted instances, or as
    classes: a class stands for one instance per :meth:`get_test_params` set."""
    import pytest

    generators = [g(**p) if isinstance(g, type) else g for g in generators
                  for p in (g.get_test_params() if isinstance(g, type) else [None])]
    names = [_name(g) for g in generators]
    ids_for = {}
    for i, n in enumerate(names):
        ids_for[i] = n if names.count(n) == 1 else f"{n}{names[:i + 1].count(n)}"
    params, ids = [], []
    for i, g in enumerate(generators):
        for check in checks:
            params.append((g, functools.partial(check)))
            ids.append(f"{ids_for[i]}-{check.__name__}")
    return pytest.mark.parametrize("generator, check", params, ids=ids)
