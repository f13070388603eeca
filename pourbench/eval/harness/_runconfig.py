"""The checked request of one run: :class:`RunConfig`, whatever it came from (the command
line, a run file, :func:`~pourbench.eval.build_config`, the Python API).

:meth:`RunConfig.check` validates every name and value before any data is built or any
job starts; a bad one is a :class:`UsageError` that says what was wrong and what is
accepted.  The run file a run used is written into its results directory (``run.toml``,
:meth:`RunConfig.write`), so a results directory says how it was made.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..._manifest import claim
from ..._utils import atomic_write_text
from ...data import SPLITS
from ...methods import (BUILTINS, PRESETS, TORCH_EXTRA, TORCH_METHODS, InvalidParameterError, available_methods,
                        default_methods, get_method_class, is_import_path, torch_available)
from ._tuning import HORIZON_S

FOLD_MODES = ("default", "all")
ENVS = ("auto", "physics", "frc")
DEVICES = ("cpu", "cuda")


class UsageError(ValueError):
    """A usage or input error: the CLI prints it as one line and exits with code 2."""


@dataclass
class RunConfig:
    """The checked request of one run.

    methods : list of labels, in order (default: every built-in); variants : label ->
    registry name; params : label -> parameters (the user's; never searched by the
    tuning).  :meth:`check` validates it all (the harness calls it before any work).
    """

    methods: list = field(default_factory=lambda: list(default_methods()))
    variants: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    splits: list = field(default_factory=lambda: list(SPLITS))
    folds: str = "default"
    seeds: int = 3
    preset: str = "default"
    env: str = "auto"
    tune: bool = True
    device: str = "cpu"
    lab_seed: int = 0
    horizon_s: float = HORIZON_S  # how long a rollout may run, s (jobs and their tuning alike)
    reference: bool = True  # the lab demonstrates every test trial again (lab data only)
    data: str | None = None  # a dataset path; None: the synthetic lab's draw ``lab_seed``
    data_hash: str | None = None  # the content hash a run file recorded for ``data`` (checked, warned)
    limits: dict = field(default_factory=dict)  # DataLimits fields widened by the user
    verdict: dict = field(default_factory=dict)  # the rule that calls a split a success (protocols/paper.toml)

    def base(self, label: str) -> str:
        return self.variants.get(label, label)

    def check(self) -> RunConfig:
        """Raise :class:`UsageError` for anything a run could not do (an unknown method,
        split, fold mode, environment, preset or device; a parameter its method does not
        declare or accept; a variant named like a method).  Returns ``self``."""
        known = available_methods()
        for base in dict.fromkeys(self.base(label) for label in self.methods):
            if base in BUILTINS and not torch_available() and base in TORCH_METHODS:
                raise UsageError(f"method {base!r} needs torch, which is not installed: {TORCH_EXTRA}")
            if base in known and base not in BUILTINS:  # a plugin: import it now, not inside a job
                try:
                    get_method_class(base)
                except ImportError as exc:
                    raise UsageError(f"method {base!r} (a plugin) cannot be imported: {exc}") from None
        if self.env == "frc" and not torch_available():
            raise UsageError(f"--env frc (the learned force environment) needs torch, which is not installed: "
                             f"{TORCH_EXTRA}")
        for label, base in self.variants.items():
            check_method(base, known)
            if label in known:
                raise UsageError(f"variant {label!r} ({base}) may not take the name of the method {label!r}; "
                                 "give it a name of its own, e.g. [methods." + f"{base}-custom]")
        for label in self.methods:
            if label not in self.variants:
                check_choice("method", label, sorted(set(known) | set(self.variants)))
            _check_params(label, self.base(label), self.params.get(label, {}))
        for sp in self.splits:
            check_choice("split", sp, SPLITS)
        if isinstance(self.folds, bool) or not (self.folds in FOLD_MODES
                                                or (isinstance(self.folds, int) and self.folds >= 1)):
            raise UsageError(f"unknown fold mode {self.folds!r}; accepted: default, all, or a number K >= 1 (K folds "
                             "spread over the elements)")
        check_choice("environment", self.env, ENVS)
        if not isinstance(self.seeds, int) or isinstance(self.seeds, bool) or self.seeds < 1:
            raise UsageError(f"seeds must be a whole number >= 1, got {self.seeds!r}")
        if not isinstance(self.tune, bool):
            raise UsageError(f"tune must be true or false, got {self.tune!r}")
        if not isinstance(self.reference, bool):
            raise UsageError(f"reference must be true or false, got {self.reference!r}")
        check_choice("preset", self.preset, sorted(PRESETS))
        check_choice("device", self.device, DEVICES)
        if not isinstance(self.lab_seed, int) or isinstance(self.lab_seed, bool) or self.lab_seed < 0:
            raise UsageError(f"lab seed must be a whole number >= 0, got {self.lab_seed!r}")
        if isinstance(self.horizon_s, bool) or not isinstance(self.horizon_s, (int, float)) or not (
                0 < self.horizon_s <= 600):
            raise UsageError(f"horizon_s must be a number of seconds in (0, 600], got {self.horizon_s!r}")
        self.horizon_s = float(self.horizon_s)
        self.data_limits()
        if self.verdict:
            from ..report._verdict import check_verdict_rule

            problems = check_verdict_rule(self.verdict)
            if problems:
                raise UsageError("[verdict]: " + "; ".join(problems))
            if self.verdict["method"] not in self.methods:
                raise UsageError(f"[verdict]: method {self.verdict['method']!r} is not among the methods of this "
                                 f"run ({', '.join(self.methods)})")
        return self

    def data_limits(self):
        """The data's plausibility limits: the defaults, widened by :attr:`limits`."""
        from ...data import DataLimits, PourDataError

        try:
            return DataLimits.from_mapping(self.limits)
        except PourDataError as exc:
            raise UsageError(f"limits: {exc}") from None

    def data_source(self, dataset=None) -> dict:
        """What the run's data is, for ``run.toml``: the file and its content hash, or the
        lab's version and seed (and the hash, once the dataset is built)."""
        if self.data is not None:
            src = {"file": str(self.data)}
        else:
            from ...lab import LAB_VERSION

            src = {"lab": LAB_VERSION}
        if dataset is not None:
            src["hash"] = dataset.content_hash()
        return src

    def to_toml(self, dataset=None) -> str:
        """The run file of this run; ``dataset``: the data it ran on, recorded in ``[data]``."""
        lines = ["# the run that produced this results directory (pourbench run --config run.toml)"]
        for key in ("splits", "folds", "seeds", "preset", "env", "tune", "device", "horizon_s", "reference"):
            lines.append(f"{key} = {_toml_value(getattr(self, key))}")
        if self.data is None:
            lines.append(f"lab_seed = {self.lab_seed}")
        lines += ["", "[data]"] + [f"{k} = {_toml_value(v)}" for k, v in self.data_source(dataset).items()]
        if self.limits:
            lines += ["", "[limits]"] + [f"{_toml_key(k)} = {_toml_value(list(v))}" for k, v in self.limits.items()]
        if self.verdict:
            lines += ["", "[verdict]"] + [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in self.verdict.items()]
        for label in self.methods:
            lines += ["", f"[methods.{_toml_key(label)}]"]
            if self.base(label) != label:
                lines.append(f'method = {_toml_value(self.base(label))}')
            for k, v in self.params.get(label, {}).items():
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        return "\n".join(lines) + "\n"

    def write(self, out_dir, dataset=None) -> Path:
        path = Path(out_dir) / "run.toml"
        atomic_write_text(claim(path), self.to_toml(dataset))
        return path


def _toml_key(k: str) -> str:
    return k if all(c.isalnum() or c in "-_" for c in k) else f'"{k}"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if v is None:
        raise UsageError("a parameter cannot be set to None in a run file; leave it out for its default")
    raise UsageError(f"cannot write {v!r} ({type(v).__name__}) into a run file")


def _check_params(label: str, base: str, params: dict) -> None:
    """A method's parameters: names it has, values its constraints accept (no work done:
    the class is imported, nothing is fitted)."""
    if not params:
        return  # nothing to check: the class (and torch, for the LSTM) is imported later
    cls = get_method_class(base)
    accepted = cls._param_names()
    for name in params:
        if name not in accepted:
            raise UsageError(f"unknown parameter {name!r} of method {label!r} ({base}); "
                             f"accepted: {', '.join(accepted) or '(none)'}")
    try:
        cls(**params).validate_params()
    except InvalidParameterError as exc:
        raise UsageError(str(exc).replace(f"method {cls.name!r}", f"method {label!r}", 1)) from None
    except (TypeError, ValueError) as exc:
        raise UsageError(f"method {label!r}: {exc}") from None


def check_choice(what, value, accepted):
    if value not in accepted:
        raise UsageError(f"unknown {what} {value!r}; accepted: {', '.join(map(str, accepted))}")


def check_method(base, known):
    """A method a label may run: a known name, or a ``package.module:Class`` that imports
    to a generator class (imported now, not inside a job)."""
    if not is_import_path(base) or base in known:
        check_choice("method", base, known)
        return
    try:
        get_method_class(base)
    except (ImportError, TypeError) as exc:
        raise UsageError(str(exc)) from None
