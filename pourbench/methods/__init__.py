"""Trajectory generators behind one interface, the numerical cores, and the registry.

Modules, in the order they depend on each other: ``_base`` (the interface) <-
``_rollout`` (closed-loop execution); the cores ``_dmp``, ``_gmr``, ``_fpca``, ``_promp`` (no
pourbench imports); ``_contextual`` (regression on ``z``, the parametric open-loop base)
<- ``_baselines``; ``_presets`` <- ``_networks`` (the paper's LSTMs and their training) <-
``_learned_force`` (``frc`` and its environment) <- ``_lstm``; ``_final_rest`` (where a
demonstration is over: ``_lstm``, ``_phase_bc``); ``_progress`` (q and dq/dt from the
force) <- ``_phase_bc_rows`` (its training rows) <- ``_phase_bc``; ``_force_servo``;
``_validation`` (declared parameter constraints); ``_registry`` (names -> classes, imported
lazily; the one list of built-ins).

Importing this package does not import torch or the cores: every generator class is
resolved on first use.
"""

from .._utils import import_deferred
from ._base import (TAG_DEFAULTS, TAGS, Contexts, NotFittedError, OpenLoopGenerator, TrajectoryGenerator,
                    check_is_fitted, clone, is_fitted, tags_table)
from ._registry import (BUILTINS, NOT_IN_DEFAULT_RUN, MethodInfo, UnknownMethodError, available_methods,
                        builtin_class_modules, default_methods, get_method, get_method_class, is_builtin,
                        is_import_path, method_code_identity, method_infos, register_class, registered_class,
                        registry_report, TORCH_EXTRA, TORCH_METHODS, torch_available)
from ._rollout import Rollout, RolloutError, rollout
from ._validation import HasMethods, Interval, InvalidParameterError, Options, Table, check_data_bound, validate_params

# public name -> module that defines it (imported on first use: torch, tslearn, the cores)
_LAZY = {
    # the built-in generators (from the registry, the one list of them)
    **builtin_class_modules(),
    # shared machinery of the baselines
    "ContextRegressor": "._contextual", "ParametricOpenLoop": "._contextual", "time_normalise": "._contextual",
    # the numerical cores
    "DMP": "._dmp", "GMR": "._gmr", "FPCA": "._fpca", "integrate": "._dmp", "fit_forcing_weights": "._dmp",
    "canonical_alpha": "._dmp", "basis_centers_widths": "._dmp",
    "ProMP": "._promp",
    # the paper's networks and the learned environment
    "SeqNet": "._networks", "SequenceScaling": "._networks", "TrainingLog": "._networks",
    "train_network": "._training", "train_networks": "._training", "NetworkTask": "._training",
    "PRESETS": "._presets", "VEL_TARGET_MSE": "._presets", "network_seeds": "._presets", "stop_labels": "._final_rest",
    # what the force says about a pour's progress (phase-bc, gmr-ds)
    "poured_fraction": "._progress", "lowpass": "._progress", "flow_rate": "._progress",
    "smoothing_gain": "._progress",
    "RobustLSTMGenerator": "._lstm_robust",
    "ForceModel": "._learned_force", "LearnedForceEnv": "._learned_force",
}

__all__ = [
    # the interface
    "TrajectoryGenerator", "OpenLoopGenerator", "Contexts", "NotFittedError", "is_fitted", "check_is_fitted",
    "clone", "rollout", "Rollout", "RolloutError", "TAG_DEFAULTS", "TAGS", "tags_table",
    # declared parameter constraints
    "Interval", "Options", "HasMethods", "Table", "InvalidParameterError", "validate_params", "check_data_bound",
    # the registry
    "BUILTINS", "NOT_IN_DEFAULT_RUN", "MethodInfo", "UnknownMethodError", "available_methods", "default_methods",
    "get_method", "get_method_class", "is_builtin", "is_import_path", "register_class", "registered_class",
    "method_code_identity", "TORCH_EXTRA", "TORCH_METHODS", "torch_available",
    "method_infos", "registry_report",
    *_LAZY,
]


def __getattr__(name):
    if name in _LAZY:
        return import_deferred(__name__, _LAZY, globals(), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
