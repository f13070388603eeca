"""What a run is asked to do: methods (and named variants), their parameters, the protocol.

From the command line (``--methods``, ``--set METHOD.PARAM=VALUE``, ...) and/or a TOML run
file (``--config run.toml``), combined by :func:`build_config` into one
:class:`~._runconfig.RunConfig`, checked before any data is built or any job starts (a
bad name or value is a :class:`~._runconfig.UsageError`).  The run file used is written
into the results directory (``run.toml``), so a results directory says how it was made.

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
from pathlib import Path

from ...methods import BUILTINS, available_methods, default_methods, get_method_class, is_import_path
from ._runconfig import RunConfig, UsageError, check_choice, check_method

RUN_KEYS = ("methods", "splits", "folds", "seeds", "preset", "env", "tune", "device", "lab_seed", "horizon_s",
            "reference", "data", "limits", "verdict")
DATA_KEYS = ("file", "hash", "lab")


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
    """The tables of the run file ``path``, unchecked but for its keys (:func:`build_config`
    checks the rest); a missing, unreadable or invalid file is a :class:`UsageError`."""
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


def _import_path_labels(labels: list, variants: dict) -> list:
    """Each ``package.module:Class`` among ``labels`` as a variant labelled with the class's
    ``name`` (results are filed and reported under it); ``variants`` is updated."""
    out = []
    for label in labels:
        if label not in variants and is_import_path(label):
            check_method(label, ())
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
        check_method(base, known)
        if base != label:
            variants[label] = base
        params[label] = spec
    labels = list(methods) if methods else (list(file_methods) or list(default_methods()))
    labels = _import_path_labels(labels, variants)
    for label in labels:
        if label not in variants:
            check_choice("method", label, sorted(set(known) | set(variants)))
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
