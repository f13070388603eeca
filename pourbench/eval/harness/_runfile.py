"""What a run is asked to do: methods (and named variants), their parameters, the protocol.

From the command line (``--methods``, ``--set METHOD.PARAM=VALUE``, ...) and/or a TOML run
file (``--config run.toml``); every name and value is checked here, before any data is
built or any job starts, and a bad one is a :class:`UsageError` that says what was wrong
and what is accepted.  The run file used is written into the results directory
(``run.toml``), so a results directory says how it was made.

Run file::

    splits = ["cup", "material"]      # default: all seven
    folds = "default"                 # or "all", or K (K folds spread over the elements)
    seeds = 3                         # of each stochastic method (deterministic ones: 1)
    preset = "default"                # the LSTM's training preset
    device = "cpu"                    # where the LSTMs train ("cuda": a GPU)
    env = "auto"                      # "physics" (needs the lab's ground truth), "frc" (the
                                      # learned force environment), or auto: physics where it can
    tune = true                       # the inner validation of each job's parameters
    lab_seed = 0                      # the synthetic lab's draw (when no data file is given)
    horizon_s = 12.0                  # how long a rollout may run, s (the protocol's constant;
                                      # the lab's pours last 3-12 s)
    reference = true                  # score the lab's own redo of every test trial beside
                                      # the methods ("demonstrated-again"; lab data only)

    [data]                            # optional: a dataset file instead of the synthetic lab
    file = "recordings/"              # (relative to the run file); a run writes `hash` beside
                                      # it, for the record (a different hash is a warning)

    [limits]                          # optional: widen the data's plausibility limits
    theta_deg = [-90, 270]            # (pourbench.data.DataLimits; --limit NAME=LO,HI)

    [methods.dmp-20]                  # a variant: its own name, a method and parameters
    method = "dmp"
    n_basis = 20

    [methods.dmp-40]
    method = "dmp"
    n_basis = 40

    [methods.lstm]                    # a method under its own name (no parameters: its defaults)

Command-line options given explicitly override the file's values.
"""

from __future__ import annotations

import tomllib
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
RUN_KEYS = ("methods", "splits", "folds", "seeds", "preset", "env", "tune", "device", "lab_seed", "horizon_s",
            "reference", "data", "limits", "verdict")
DATA_KEYS = ("file", "hash", "lab")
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
            _check_method(base, known)
            if label in known:
                raise UsageError(f"variant {label!r} ({base}) may not take the name of the method {label!r}; "
                                 "give it a name of its own, e.g. [methods." + f"{base}-custom]")
        for label in self.methods:
            if label not in self.variants:
                _check_choice("method", label, sorted(set(known) | set(self.variants)))
            _check_params(label, self.base(label), self.params.get(label, {}))
        for sp in self.splits:
            _check_choice("split", sp, SPLITS)
        if isinstance(self.folds, bool) or not (self.folds in FOLD_MODES
                                                or (isinstance(self.folds, int) and self.folds >= 1)):
            raise UsageError(f"unknown fold mode {self.folds!r}; accepted: default, all, or a number K >= 1 (K folds "
                             "spread over the elements)")
        _check_choice("environment", self.env, ENVS)
        if not isinstance(self.seeds, int) or isinstance(self.seeds, bool) or self.seeds < 1:
            raise UsageError(f"seeds must be a whole number >= 1, got {self.seeds!r}")
        if not isinstance(self.tune, bool):
            raise UsageError(f"tune must be true or false, got {self.tune!r}")
        if not isinstance(self.reference, bool):
            raise UsageError(f"reference must be true or false, got {self.reference!r}")
        _check_choice("preset", self.preset, sorted(PRESETS))
        _check_choice("device", self.device, DEVICES)
        if not isinstance(self.lab_seed, int) or isinstance(self.lab_seed, bool) or self.lab_seed < 0:
            raise UsageError(f"lab seed must be a whole number >= 0, got {self.lab_seed!r}")
        if isinstance(self.horizon_s, bool) or not isinstance(self.horizon_s, (int, float)) or not (
                0 < self.horizon_s <= 600):
            raise UsageError(f"horizon_s must be a number of seconds in (0, 600], got {self.horizon_s!r}")
        self.horizon_s = float(self.horizon_s)
        self.data_limits()
        if self.verdict:
            from ..report import check_verdict_rule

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


def parse_value(text: str):
    """A ``--set`` value: TOML syntax (``30``, ``0.5``, ``true``, ``"lsq"``, ``{vel = 500}``,
    ``[1, 2]``), else the text itself as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as exc:
        # a table, an array or a quoted string that does not parse is a typo, not a word
        if text.strip()[:1] in ('[', '{', '"', "'"):
            raise UsageError(f"--set value {text!r} is not valid TOML ({exc})") from None
        return text


def read_run_file(path) -> dict:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"run file {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"run file {path}: cannot be read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"run file {path}: not valid TOML ({exc})") from None
    unknown = sorted(set(data) - set(RUN_KEYS))
    if unknown:
        raise UsageError(f"run file {path}: unknown key(s) {', '.join(unknown)}; accepted: {', '.join(RUN_KEYS)}")
    return data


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


def _data_table(table, run_file) -> tuple[str | None, str | None]:
    """A run file's ``[data]``: the dataset file (relative to the run file) and its recorded hash."""
    if not isinstance(table, dict):
        raise UsageError(f"run file {run_file}: 'data' must be a table [data] with file = \"PATH\"")
    unknown = sorted(set(table) - set(DATA_KEYS))
    if unknown:
        raise UsageError(f"run file {run_file}: unknown key(s) {', '.join(unknown)} in [data]; accepted: "
                         f"{', '.join(DATA_KEYS)}")
    file = table.get("file")
    if file is not None and not isinstance(file, str):
        raise UsageError(f"run file {run_file}: [data] file must be a path in quotes, got {file!r}")
    if file is not None and run_file is not None and not Path(file).is_absolute():
        file = str(Path(run_file).parent / file)
    return file, table.get("hash") if file is not None else None


def _limit_items(items) -> dict:
    """``--limit NAME=LO,HI`` strings (parsed and checked by
    :func:`~pourbench.data.parse_limit_items`) as ``{NAME: [LO, HI]}``, the ranges they change."""
    from ...data import DEFAULT_LIMITS, DataLimits, PourDataError, parse_limit_items

    if not items:
        return {}
    try:
        limits = parse_limit_items(items)
    except PourDataError as exc:
        raise UsageError(str(exc)) from None
    return {name: list(getattr(limits, name)) for name in DataLimits.names()
            if getattr(limits, name) != getattr(DEFAULT_LIMITS, name)}


def _check_choice(what, value, accepted):
    if value not in accepted:
        raise UsageError(f"unknown {what} {value!r}; accepted: {', '.join(map(str, accepted))}")


def _check_method(base, known):
    """A method a label may run: a known name, or a ``package.module:Class`` that imports
    to a generator class (imported now, not inside a job)."""
    if not is_import_path(base) or base in known:
        _check_choice("method", base, known)
        return
    try:
        get_method_class(base)
    except (ImportError, TypeError) as exc:
        raise UsageError(str(exc)) from None


def _import_path_labels(labels: list, variants: dict) -> list:
    """Each ``package.module:Class`` among ``labels`` as a variant labelled with the class's
    ``name`` (results are filed and reported under it); ``variants`` is updated."""
    out = []
    for label in labels:
        if label not in variants and is_import_path(label):
            _check_method(label, ())
            name = get_method_class(label).name
            if name in BUILTINS:
                raise UsageError(f"{label}: its name {name!r} is a built-in method's; give the class another name")
            variants[name] = label
            label = name
        out.append(label)
    return out


def build_config(methods=None, sets=(), run_file=None, splits=None, folds=None, seeds=None, preset=None,
                 env=None, tune=None, device=None, lab_seed=None, data=None, limits=(), reference=None) -> RunConfig:
    """Combine a run file and command-line values (the latter win) and check everything.

    ``methods``: labels (a label is a method's name or a variant defined in the run file);
    ``sets``: ``"LABEL.PARAM=VALUE"`` strings; ``data``: a dataset path (else the run
    file's ``[data] file``, else the synthetic lab's draw ``lab_seed``); ``limits``:
    ``"NAME=LO,HI"`` strings widening the data's plausibility limits.
    """
    run_data = read_run_file(run_file) if run_file else {}
    data_file, data_hash = _data_table(run_data.get("data", {}), run_file)
    if data is not None:
        data_file, data_hash = str(data), None
    if data is not None and lab_seed is not None:
        raise UsageError(f"--lab-seed draws the synthetic lab; it has no meaning with --data {data}: leave one out")
    if data is None and data_file is not None and "lab_seed" in run_data:
        raise UsageError(f"run file {run_file}: lab_seed draws the synthetic lab; it has no meaning with [data] "
                         f"file = {data_file!r}: leave one out")
    file_limits = run_data.get("limits", {})
    if not isinstance(file_limits, dict):
        raise UsageError(f"run file {run_file}: 'limits' must be a table [limits] of NAME = [LO, HI]")
    limits = {**file_limits, **_limit_items(limits)}
    source = f"run file {run_file}: " if run_file else ""
    variants, params = {}, {}
    file_methods = run_data.get("methods", {})
    if not isinstance(file_methods, dict):
        raise UsageError(f"{source}'methods' must be tables [methods.NAME]")
    known = available_methods()
    for label, spec in file_methods.items():
        spec = dict(spec)
        base = spec.pop("method", label)
        _check_method(base, known)
        if base != label:
            variants[label] = base
        params[label] = spec
    labels = list(methods) if methods else (list(file_methods) or list(default_methods()))
    labels = _import_path_labels(labels, variants)
    for label in labels:
        if label not in variants:
            _check_choice("method", label, sorted(set(known) | set(variants)))
    for item in sets:
        target, eq, value = item.partition("=")
        label, dot, name = target.partition(".")
        if not eq or not dot or not name:
            raise UsageError(f"--set {item!r}: expected METHOD.PARAM=VALUE, e.g. dmp.n_basis=30")
        if label not in labels:
            raise UsageError(f"--set {item!r}: {label!r} is not among the methods of this run ({', '.join(labels)})")
        params.setdefault(label, {})[name] = parse_value(value)
    cfg = RunConfig(methods=labels, variants={k: v for k, v in variants.items() if k in labels},
                    params={k: v for k, v in params.items() if k in labels and v})
    given = {"splits": splits, "folds": folds, "seeds": seeds, "preset": preset, "env": env, "tune": tune,
             "device": device, "lab_seed": lab_seed, "horizon_s": None, "reference": reference}
    for key, value in given.items():
        value = value if value is not None else run_data.get(key)
        if key == "lab_seed" and data_file is not None:
            continue  # a data file given on the command line outranks the run file's lab draw
        if value is not None:
            setattr(cfg, key, list(value) if key == "splits" else value)
    cfg.data, cfg.data_hash, cfg.limits = data_file, data_hash, limits
    verdict = run_data.get("verdict", {})
    if not isinstance(verdict, dict):
        raise UsageError(f"run file {run_file}: 'verdict' must be a table [verdict]")
    cfg.verdict = verdict
    if isinstance(cfg.folds, str) and cfg.folds.isdigit():
        cfg.folds = int(cfg.folds)
    cfg.check()
    if cfg.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise UsageError("device 'cuda' asked for, but torch sees no CUDA device here (torch "
                             f"{torch.__version__}); leave --device out to train on the CPU")
    return cfg
