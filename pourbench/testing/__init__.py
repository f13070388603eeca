"""Conformance checks every trajectory generator must pass, built-in or plugin.

Modelled on scikit-learn's estimator checks: each check is its own function
``check_<what>(generator, dataset=None)`` that raises ``AssertionError`` naming the method
and what went wrong.  For pytest, one test per generator and check::

    from pourbench.testing import parametrize_with_checks

    @parametrize_with_checks([MyGenerator(), MyGenerator(alpha=3.0)])
    def test_conformance(generator, check):
        check(generator)

Or all at once, with every failure reported (not just the first)::

    from pourbench.testing import check_generator
    check_generator(MyGenerator())

A check never modifies the generator it is given: it works on clones.  Fits on the
check dataset are cached per (class, parameters, dataset, seed), so a suite of checks
fits each generator a handful of times, not once per check.

Modules: ``_machinery`` (the check dataset, the cached observed fit, the reference rollout)
<- ``_checks`` (one function per check, :data:`CHECKS`) <- ``_runner`` (check_generator,
parametrize_with_checks).
"""

from ._checks import (CHECKS, check_batch_order_independent, check_deterministic_for_seed, check_fit_idempotent,
                      check_fit_leaves_data_alone, check_fit_returns_self, check_fitted_by_convention,
                      check_generation_params_not_fitted, check_get_set_params, check_ignores_force_if_declared,
                      check_interface, check_no_work_in_init, check_params_unchanged_by_fit,
                      check_reset_leaves_inputs_alone, check_rollouts_finite_and_stop, check_save_load,
                      check_step_shapes, check_unfitted_raises)
from ._machinery import conformance_dataset
from ._runner import check_generator, parametrize_with_checks

__all__ = [
    "CHECKS", "check_generator", "parametrize_with_checks", "conformance_dataset",
    "check_interface", "check_no_work_in_init", "check_get_set_params", "check_unfitted_raises",
    "check_fit_returns_self", "check_fit_leaves_data_alone", "check_params_unchanged_by_fit",
    "check_fitted_by_convention", "check_step_shapes", "check_reset_leaves_inputs_alone",
    "check_rollouts_finite_and_stop", "check_deterministic_for_seed", "check_fit_idempotent",
    "check_batch_order_independent", "check_ignores_force_if_declared", "check_save_load",
    "check_generation_params_not_fitted",
]
