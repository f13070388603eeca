"""The common interface of trajectory generators."""

from __future__ import annotations

import copy
import functools
import inspect
import json
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import joblib
import numpy as np

from .._utils import atomic_path

if TYPE_CHECKING:  # the data model, for annotations only (methods see it, never import it)
    from ..data import PourDataset


class NotFittedError(RuntimeError):
    """A generator was used before ``fit``."""


def is_fitted(generator: object) -> bool:
    """Whether ``generator`` has learned state: an attribute whose name ends in ``_``
    (and does not start with ``_``), scikit-learn's convention."""
    return any(k.endswith("_") and not k.startswith("_") for k in vars(generator))


def check_is_fitted(generator: object) -> None:
    """Raise :class:`NotFittedError` unless ``generator`` :func:`is_fitted`."""
    if not is_fitted(generator):
        raise NotFittedError(f"{type(generator).__name__} is not fitted yet; call fit(train) first "
                             "(learned attributes end in '_')")


def clone(generator: TrajectoryGenerator) -> TrajectoryGenerator:
    """A new, unfitted generator with deep copies of ``generator``'s parameters."""
    return type(generator)(**copy.deepcopy(generator.get_params()))


@dataclass(frozen=True)
class Contexts:
    """What a generator knows about each rollout of a batch.

    Attributes
    ----------
    z : ndarray, shape (n, 8)  static features (f_init, f_empty, f_final, d_cup, h_cup, d_ctn, h_ctn, rho)
    theta_1 : ndarray, shape (n,)  initial rotation (deg)
    f_1 : ndarray, shape (n,)  initial sensed force (lbf)
    t_max : int  the most steps a rollout may take
    dt : float  step (s)
    """

    z: np.ndarray
    theta_1: np.ndarray
    f_1: np.ndarray
    t_max: int = 900
    dt: float = 1 / 60

    @property
    def n(self) -> int:
        return self.z.shape[0]


class TrajectoryGenerator:
    """Base class of every method: a batched closed-loop policy.

    Subclasses set ``name`` and ``uses_force_feedback``, take their hyperparameters as
    keyword arguments of ``__init__`` (stored under the same names), and implement
    ``fit``, ``reset`` and ``step``.  Learned state ends in ``_``.

    ``step(theta_t, f_t)`` returns ``(omega_t, stop_t)`` with shapes ``(n,)``:
    the next rotation is ``theta_t + omega_t`` and ``stop_t`` says the movement ends
    after that step (the paper's Alg. 2).
    """

    name: str = "base"
    uses_force_feedback: bool = False
    closed_loop: bool = True
    #: the fit draws random numbers from its seed (network initialisation, EM's start):
    #: the harness runs such a method with every seed, a deterministic one with seed 0
    stochastic: bool = False

    def __init_subclass__(cls, **kwargs):
        # the framework, not each method, refuses to generate before fit
        super().__init_subclass__(**kwargs)
        reset = cls.__dict__.get("reset")
        if reset is not None and not getattr(reset, "_checks_fitted", False):
            @functools.wraps(reset)
            def checked_reset(self, contexts):
                check_is_fitted(self)
                return reset(self, contexts)

            checked_reset._checks_fitted = True
            cls.reset = checked_reset

    # -- parameters, sklearn style ---------------------------------------------------
    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [name for name, p in sig.parameters.items()
                if name != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]

    def get_params(self, deep: bool = True) -> dict:
        """The ``__init__`` parameters and their current values."""
        return {k: getattr(self, k) for k in self._param_names()}

    def set_params(self, **params) -> TrajectoryGenerator:
        """Set parameters by name; unknown names raise ``ValueError``.  Returns ``self``."""
        valid = self._param_names()
        unknown = sorted(set(params) - set(valid))
        if unknown:
            raise ValueError(f"{type(self).__name__} has no parameter(s) {', '.join(unknown)}; "
                             f"its parameters are: {', '.join(valid) or '(none)'}")
        for k, v in params.items():
            setattr(self, k, v)
        return self

    def config(self) -> dict:
        """JSON-able identity of the method (its class and parameters)."""
        return {"method": self.name, "class": f"{type(self).__module__}.{type(self).__qualname__}",
                "params": json.loads(json.dumps(self.get_params(), default=str))}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    # -- the protocol -------------------------------------------------------------------
    def fit(self, train: PourDataset, seed: int = 0) -> TrajectoryGenerator:  # pragma: no cover - abstract
        raise NotImplementedError

    def reset(self, contexts: Contexts) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, theta_t: np.ndarray, f_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def check_fitted(self) -> None:
        """Raise :class:`NotFittedError` unless fitted (see :func:`is_fitted`)."""
        check_is_fitted(self)

    # -- persistence -----------------------------------------------------------------------
    def save(self, directory: str | PathLike) -> Path:
        """Write the fitted method to ``directory`` (``model.joblib`` + ``config.json``)."""
        self.check_fitted()
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        with atomic_path(d / "model.joblib") as tmp:
            joblib.dump(self, tmp)
        with atomic_path(d / "config.json") as tmp:
            tmp.write_text(json.dumps(self.config(), indent=2))
        return d

    @classmethod
    def load(cls, directory) -> TrajectoryGenerator:
        obj = joblib.load(Path(directory) / "model.joblib")
        if not isinstance(obj, cls):
            raise TypeError(f"{directory} holds a {type(obj).__name__}, not a {cls.__name__}")
        return obj


class OpenLoopGenerator(TrajectoryGenerator):
    """A method that plans each whole trajectory in ``reset`` and plays it back.

    Subclasses implement ``plan(contexts) -> list of n arrays`` (each starting anywhere;
    it is shifted to start at ``theta_1``).
    """

    closed_loop = False

    def plan(self, contexts: Contexts) -> list[np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def reset(self, contexts: Contexts) -> None:
        plans = self.plan(contexts)
        n = contexts.n
        lengths = np.array([max(2, min(len(p), contexts.t_max)) for p in plans])
        T = int(lengths.max())
        table = np.empty((n, T))
        for i, p in enumerate(plans):
            p = np.asarray(p, float)[: lengths[i]]
            p = p - p[0] + contexts.theta_1[i]
            table[i, : p.size] = p
            table[i, p.size:] = p[-1]
        self._plan, self._plan_len, self._t = table, lengths, 0

    def step(self, theta_t: np.ndarray, f_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = self._t
        nxt = self._plan[:, min(t + 1, self._plan.shape[1] - 1)]
        omega = nxt - np.asarray(theta_t, float)
        stop = t + 2 >= self._plan_len
        self._t += 1
        return omega, stop
