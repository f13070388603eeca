"""The job record: what one (method, split, fold, seed) job produced, and its file I/O.

This module is the single place that reads and writes result files; the harness writes
them, the report and the figures read them.  A record is one JSON file
``OUT/jobs/<method>__<split>__<fold>__s<seed>__<key>.json``, written atomically.

Schema (version :data:`SCHEMA_VERSION`): the fields of :class:`JobRecord`.  Files
written before the ``schema`` field existed have the same layout and read as version 1;
a file from a newer schema is refused with the version it needs (:class:`NewerRecordError`,
a ``ValueError`` that is not corruption: such a file is left in place).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from os import PathLike
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from ..._utils import atomic_write_text
from ..metrics._registry import units

SCHEMA_VERSION = 1


@dataclass
class JobRecord:
    """One job's identity, outcome and measurements.

    Attributes
    ----------
    key : str  hash of everything that determines the result (see ``JobSpec.key``)
    status : {"ok", "failed"}
    method, split, fold, seed, env, preset : the job's coordinates
    params, config : the method's parameters and full identity (class + parameters)
    dataset_hash, version : the data and the pourbench version it ran on
    metrics : dict  metric -> value (see :data:`~pourbench.eval.METRICS`); ``None`` when failed
    n_train, n_test : int  trials on each side of the split
    histogram : dict  ``edges``, ``h1``, ``h2``, ``h2_overflow`` (the paper's figure)
    per_trial : dict  per test trial: ``trial_id``, ``paired_dtw``, outcome metrics, ``length``
    examples : dict  a few generated and demonstrated trajectories (for figures)
    extra : dict  method-specific diagnostics (e.g. training errors)
    timing : dict  seconds per phase of the job
    wall_s : float  the job's wall time
    error, traceback : str  why a failed job failed
    """

    key: str
    status: str
    method: str
    split: str
    fold: list
    seed: int
    env: str
    preset: str
    params: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    dataset_hash: str = ""
    version: str = ""
    units: dict = field(default_factory=units)
    metrics: dict | None = None
    n_train: int = 0
    n_test: int = 0
    histogram: dict | None = None
    per_trial: dict | None = None
    examples: dict | None = None
    extra: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    wall_s: float = 0.0
    error: str | None = None
    traceback: str | None = None
    schema: int = SCHEMA_VERSION

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def fold_name(self) -> str:
        return "-".join(self.fold)

    def to_json(self) -> str:
        return json.dumps(asdict(self), default=_json_default)

    @classmethod
    def from_dict(cls, d: dict, source="<dict>") -> JobRecord:
        if not isinstance(d, dict):
            raise ValueError(f"corrupt result file {source}: not a JSON object")
        schema = d.get("schema", 1)
        if isinstance(schema, bool) or not isinstance(schema, int):
            raise ValueError(f"corrupt result file {source}: schema {schema!r} is not a whole number")
        if schema > SCHEMA_VERSION:
            raise NewerRecordError(source, schema)
        names = {f.name for f in fields(cls)}
        required = [f.name for f in fields(cls) if f.default is f.default_factory is MISSING]
        missing = [k for k in required if k not in d]
        if missing:
            raise ValueError(f"corrupt result file {source}: missing {', '.join(missing)}")
        rec = cls(**{k: v for k, v in d.items() if k in names})
        if rec.status == "ok" and not isinstance(rec.metrics, dict):
            raise ValueError(f"corrupt result file {source}: no metrics")
        for name, value in (rec.metrics or {}).items():
            # a number, or None where a metric is not available (no ground truth)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                raise ValueError(f"corrupt result file {source}: metric {name!r} is {value!r}, not a number")
        return rec


class NewerRecordError(ValueError):
    """A result file of a newer schema than this pourbench reads: not corrupt, and never to
    be removed or overwritten (a newer pourbench reads it); ``path`` and ``schema`` name it."""

    def __init__(self, path, schema: int):
        self.path, self.schema = path, schema
        super().__init__(f"result file {path} has schema {schema!r}; this pourbench reads up to "
                         f"{SCHEMA_VERSION} (upgrade pourbench)")

    def __reduce__(self):  # raised in a worker, it crosses to the parent whole
        return type(self), (self.path, self.schema)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def write_job(record: JobRecord, path: str | PathLike) -> Path:
    """Write ``record`` to ``path`` atomically (a reader never sees half a file)."""
    atomic_write_text(path, record.to_json())
    return Path(path)


def read_job(path: str | PathLike) -> JobRecord:
    """Read a job file; raises ``ValueError`` naming the file when it is corrupt or incomplete,
    :class:`NewerRecordError` (a ``ValueError``) when its schema is newer than this pourbench reads."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"corrupt result file {path}: {exc}") from None
    rec = JobRecord.from_dict(d, source=path)
    if rec.key not in path.name:
        raise ValueError(f"corrupt result file {path}: key does not match its name")
    return rec


def job_files(results_dir: str | PathLike) -> list[Path]:
    """The job files of a results directory (``results_dir/jobs/*.json``), sorted."""
    return sorted((Path(results_dir) / "jobs").glob("*.json"))


def load_records(paths: Iterable[str | PathLike], corrupt: list | None = None
                 ) -> tuple[list[JobRecord], list[JobRecord]]:
    """The finished (ok) and failed records among ``paths``; missing or corrupt files are
    left out, and each corrupt one's message (naming the file) is appended to ``corrupt``
    where the caller passes a list, so that it can say so."""
    ok, failed = [], []
    for p in paths:
        p = Path(p)
        if not p.exists():
            continue
        try:
            rec = read_job(p)
        except ValueError as exc:
            if corrupt is not None:
                corrupt.append(str(exc))
            continue
        (ok if rec.ok else failed).append(rec)
    return ok, failed


#: the rows of the human reference (each test trial demonstrated again by the lab): reported in
#: every table, never ranked, tested or ordered among the methods
REFERENCE = "demonstrated-again"


def is_reference(record: JobRecord) -> bool:
    """Whether ``record`` is the human reference's (not a method's)."""
    return record.method == REFERENCE


def contenders(records: Iterable[JobRecord]) -> list[JobRecord]:
    """The methods' records: all but the human reference's."""
    return [r for r in records if not is_reference(r)]


def with_metric(records: Iterable[JobRecord], metric: str) -> list[JobRecord]:
    """The records less those that mark ``metric`` not available (``None``: the outcome
    metrics of a job on data without the lab's ground truth)."""
    return [r for r in records if not (metric in (r.metrics or {}) and r.metrics[metric] is None)]


def config_id(record: JobRecord) -> str:
    """A short digest of the method configuration a record was computed with (its
    registry name and parameters): two records of one label with different configs
    are different results."""
    cfg = record.config or {}
    ident = {"method": cfg.get("method", record.method), "params": cfg.get("params", record.params)}
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()[:8]


def _config_difference(configs: list[dict]) -> list[str]:
    """Per config, the parameters in which it differs from the others, as ``name=value``."""
    keys = sorted({k for c in configs for k in c.get("params", {})})
    varying = [k for k in keys if len({json.dumps(c.get("params", {}).get(k), sort_keys=True, default=str)
                                       for c in configs}) > 1]
    return [",".join(f"{k}={c.get('params', {}).get(k)!r}" for k in varying) or c.get("method", "?")
            for c in configs]


#: appended to the label of a method with any invalid trial (``extra["invalid_trials"]``: a
#: rollout beyond the physically possible, scored as a failed pour) in every table and figure
INVALID_MARK = "[invalid trials]"


def label_by_config(records: list[JobRecord]) -> list[JobRecord]:
    """The labels records are reported under: each label that holds several configurations
    split into one label per configuration (``mean [barycenter=True]``), so that no table
    or figure averages different configurations (a label with one configuration keeps it);
    then every label with an invalid trial in any of its records marked
    (:data:`INVALID_MARK`), wherever it is ranked.  Returns copies; the records given are
    left alone."""
    labelled = _split_configs(records)
    # idempotent: records labelled once (a report's) pass through the figures' labelling unchanged
    marked = {r.method for r in labelled
              if (r.extra or {}).get("invalid_trials") and not r.method.endswith(INVALID_MARK)}
    return [replace(r, method=f"{r.method} {INVALID_MARK}") if r.method in marked else r for r in labelled]


def reported_label(labels, method: str) -> str:
    """The label ``method`` is reported under among ``labels`` (its own, or marked with
    :data:`INVALID_MARK`); ``method`` where neither is there."""
    marked = f"{method} {INVALID_MARK}"
    return marked if method not in labels and marked in labels else method


def _split_configs(records: list[JobRecord]) -> list[JobRecord]:
    by_label: dict[str, dict[str, dict]] = {}
    for r in records:
        by_label.setdefault(r.method, {})[config_id(r)] = r.config or {}
    names = {}
    for label, configs in by_label.items():
        if len(configs) == 1:
            names.update({(label, cid): label for cid in configs})
            continue
        ids = sorted(configs)
        for cid, diff in zip(ids, _config_difference([configs[c] for c in ids])):
            names[label, cid] = f"{label} [{diff}]"
    return [r if names[r.method, config_id(r)] == r.method else replace(r, method=names[r.method, config_id(r)])
            for r in records]
