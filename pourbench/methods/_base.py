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
from ..units import DT
from ._validation import validate_params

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
    dt: float = DT

    @property
    def n(self) -> int:
        return self.z.shape[0]


#: every tag a method can declare: (the base class's default, what it means); the one source of
#: TAG_DEFAULTS and of the tags table of docs/methods.md (``pourbench docs`` fills it: tags_table)
TAGS = {
    "force_feedback": (False, "`step` reads the sensed force (a check holds a method that says not to it)"),
    "stochastic": (False, "`fit` draws random numbers from its seed: the harness runs it over every seed"),
    "learned": (True, "`fit` learns from the demonstrations (`False`: fixed constants, e.g. `force-servo`)"),
    "closed_loop": (True, "`False`: plans each whole trajectory in `reset` and plays it back "
                          "(`OpenLoopGenerator`)"),
    "checkpoint_selection": (False, "keeps `checkpoints_` and `use_checkpoint(i)`: the inner validation "
                                    "chooses the checkpoint closed loop"),
    "requires_torch": (False, "imports torch (the registry lists it; the CLI checks for it)"),
    "values_across_cpus": ("exact", "what `pourbench compare` promises on another kind of CPU: `\"exact\"` (the "
                                    "same values, or within 1e-9 relative where LAPACK rounds; call "
                                    "`pourbench.cpu.libm` for transcendental functions) or `\"tolerance\"` (each "
                                    "metric within its stated tolerance: torch's kernels are not pinned)"),
    "cost": ("light", "scheduling hint: `\"heavy\"` methods' jobs start first, largest training set first"),
    "run_options": ((), "run-level options the method takes as parameters (`\"preset\"`, `\"device\"`)"),
    "harness_defaults": ({}, "parameter defaults a benchmark run applies unless the user sets them"),
    "result_neutral_params": ((), "parameters that never change a result (left out of job keys)"),
    "recipe": (None, "what the method's named options stand for (e.g. each preset's epochs and learning rates) "
                     "and the algorithms its fit runs where they changed (e.g. its EM), JSON-able: part of its job "
                     "keys, so a record of another recipe is never reused"),
    "generation_params": ((), "parameters only `reset`/`step` read, never `fit`: the inner validation fits "
                              "candidates that differ only in them once (`check_generation_params_not_fitted` "
                              "holds it)"),
}
TAG_DEFAULTS = {tag: default for tag, (default, _) in TAGS.items()}


def tags_table() -> str:
    """The Markdown table of every tag: name, default, meaning (from :data:`TAGS`)."""
    rows = ["| tag | default | what it declares |", "|---|---|---|"]
    rows += [f"| `{tag}` | `{default!r}` | {meaning} |" for tag, (default, meaning) in TAGS.items()]
    return "\n".join(rows) + "\n"



class TrajectoryGenerator:
    """Base class of every method: a batched closed-loop policy.

    Subclasses set ``name``, declare what they are in ``_tags`` (see :data:`TAG_DEFAULTS`;
    read with :meth:`get_tag`, inherited and overridden key by key), take their
    hyperparameters as keyword arguments of ``__init__`` (stored under the same names),
    declare their accepted values in ``_parameter_constraints``
    (:mod:`~pourbench.methods._validation`), and implement ``fit``, ``reset`` and ``step``.
    Learned state ends in ``_``.  :meth:`search_space` lists the configurations the
    benchmark's inner validation may choose among; :meth:`get_test_params` those the
    conformance suite checks.

    ``step(theta_t, f_t)`` returns ``(omega_t, stop_t)`` with shapes ``(n,)``:
    the next rotation is ``theta_t + omega_t`` and ``stop_t`` says the movement ends
    after that step (the paper's Alg. 2).
    """

    name: str = "base"
    _tags: dict = {}
    _parameter_constraints: dict = {}

    def __init_subclass__(cls, **kwargs):
        # the framework, not each method, refuses to generate before fit and checks the
        # parameters before fitting
        super().__init_subclass__(**kwargs)
        unknown = sorted(set(cls.__dict__.get("_tags", {})) - set(TAG_DEFAULTS))
        if unknown:
            raise TypeError(f"{cls.__name__}: unknown tag(s) {', '.join(unknown)}; known: {', '.join(TAG_DEFAULTS)}")
        reset = cls.__dict__.get("reset")
        if reset is not None and not getattr(reset, "_checks_fitted", False):
            @functools.wraps(reset)
            def checked_reset(self, contexts):
                check_is_fitted(self)
                return reset(self, contexts)

            checked_reset._checks_fitted = True
            cls.reset = checked_reset
        fit = cls.__dict__.get("fit")
        if fit is not None and not getattr(fit, "_validates", False):
            @functools.wraps(fit)
            def validated_fit(self, train, *args, **kw):
                self.validate_params()
                return fit(self, train, *args, **kw)

            validated_fit._validates = True
            cls.fit = validated_fit

    # -- what the method is ---------------------------------------------------------------
    @classmethod
    def get_tags(cls) -> dict:
        """Every tag of the class: the defaults, overridden along the MRO (base first)."""
        tags = dict(TAG_DEFAULTS)
        for klass in reversed(cls.__mro__):
            tags.update(klass.__dict__.get("_tags", {}))
        return tags

    @classmethod
    def get_tag(cls, name: str, default=None):
        """The value of tag ``name`` (see :data:`TAG_DEFAULTS`); ``default`` for an unknown one."""
        return cls.get_tags().get(name, default)

    @classmethod
    def search_space(cls) -> list[dict]:
        """The configurations the inner validation chooses among (first: the defaults'
        equivalent); ``[{}]``: nothing to tune.  At most the tuning budget is searched."""
        return [{}]

    @classmethod
    def get_test_params(cls) -> list[dict]:
        """Parameter sets the conformance suite checks (each must fit in seconds on its
        small dataset)."""
        return [{}]

    def validate_params(self) -> None:
        """Raise :class:`~pourbench.methods.InvalidParameterError` for a parameter outside
        the class's ``_parameter_constraints``."""
        validate_params(self.name, self._parameter_constraints, self.get_params())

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
        """JSON-able identity of the method: its registry name and parameters (not its
        module path: files move, results do not)."""
        return {"method": self.name, "params": json.loads(json.dumps(self.get_params(), default=str))}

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

    # -- persistence -----------------------------------------------------------------------
    def save(self, directory: str | PathLike) -> Path:
        """Write the fitted method to ``directory`` (``model.joblib`` + ``config.json``)."""
        check_is_fitted(self)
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

    _tags = {"closed_loop": False}

    def plan(self, contexts: Contexts) -> list[np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def reset(self, contexts: Contexts) -> None:
        plans = self.plan(contexts)
        n = contexts.n
        if len(plans) != n or any(np.size(p) == 0 for p in plans):
            empty = [i for i, p in enumerate(plans) if np.size(p) == 0]
            raise ValueError(f"{self.name}.plan returned {len(plans)} plans for {n} contexts"
                             + (f", empty for trial(s) {empty[:5]}" if empty else "")
                             + "; expected one non-empty trajectory per context")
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
