"""Trajectory generators behind one interface, and the registry that finds them."""

from ._base import Contexts, NotFittedError, OpenLoopGenerator, TrajectoryGenerator
from ._registry import available_methods, get_method, get_method_class, method_infos, registry_report
from ._rollout import Rollout, RolloutError, rollout

__all__ = [
    "TrajectoryGenerator", "OpenLoopGenerator", "Contexts", "NotFittedError", "rollout",
    "Rollout", "RolloutError", "available_methods", "get_method", "get_method_class",
    "method_infos", "registry_report", "DMP", "GMR", "FPCA", "LearnedForceEnv",
]


def __getattr__(name):
    # the numerical cores and torch-backed pieces are imported on first use
    if name == "DMP":
        from ._dmp import DMP
        return DMP
    if name == "GMR":
        from ._gmr import GMR
        return GMR
    if name == "FPCA":
        from ._fpca import FPCA
        return FPCA
    if name == "LearnedForceEnv":
        from ._lstm import LearnedForceEnv
        return LearnedForceEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
