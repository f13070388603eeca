"""One comparison out of a results folder: the records of one dataset and one pourbench
version, and a note for every record left out.

A folder may hold the records of several runs: another dataset written into the same
folder, an older pourbench's records after an upgrade (the version is part of a job's key,
so a resume computes its own beside them), a newer pourbench's records, or files of a newer
schema.  No table, figure or comparison averages them together: each reader takes one
comparison (:func:`select_comparison`, :func:`load_comparison`) and says what it left out;
the files stay where they are.
"""

from __future__ import annotations

import tomllib
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

from packaging.version import InvalidVersion, Version

from ... import __version__
from ._records import SCHEMA_VERSION, JobRecord, NewerRecordError, job_files, read_job


@dataclass
class RecordSelection:
    """One comparison: its records, what they share, and what was left out.

    Attributes
    ----------
    records : list of JobRecord
        The comparison's finished records.
    failed : list of JobRecord
        Its failed records.
    dataset_hash, version : str or None
        The dataset and pourbench version every record of the comparison has (``None``
        where no record was chosen).
    notes : list of str
        One line per group of records left out (and per file that could not be read), and why.
    """

    records: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    dataset_hash: str | None = None
    version: str | None = None
    notes: list = field(default_factory=list)

    def holds(self, record: JobRecord) -> bool:
        """Whether ``record`` is of this comparison (its dataset and version)."""
        return (record.dataset_hash, record.version) == (self.dataset_hash, self.version)


def _version_key(version: str) -> tuple:
    """An order of versions: PEP 440 ones by :class:`~packaging.version.Version`, above any
    text that is not one (a placeholder), those among themselves by their text."""
    try:
        return (1, Version(version), "")
    except (InvalidVersion, TypeError):
        return (0, Version("0"), str(version))


def is_newer_version(version: str) -> bool:
    """Whether ``version`` (a record's) is newer than this pourbench: every reader leaves
    such a record out, and nothing removes it."""
    key = _version_key(version)
    return key[0] == 1 and key[1] > Version(__version__)


def _records(n: int) -> str:
    return f"{n} record{'s' if n != 1 else ''}"


def _choose(records: list[JobRecord], dataset_hash: str | None, version: str | None) -> tuple:
    """The comparison's (dataset, version): those given, else the dataset with the most
    records and its newest version, both among the records this pourbench may read."""
    readable = [r for r in records if not is_newer_version(r.version)]
    if dataset_hash is None:
        sizes = Counter(r.dataset_hash for r in readable)
        dataset_hash = max(sizes, key=lambda h: (sizes[h], h)) if sizes else None
    if version is None:
        versions = {r.version for r in readable if r.dataset_hash == dataset_hash}
        version = max(versions, key=_version_key) if versions else None
    return dataset_hash, version


def _left_out_notes(left: list[JobRecord], dataset_hash: str | None, version: str | None) -> list[str]:
    """One note per group of records left out: of a newer pourbench, of another dataset, of
    another version of the comparison's dataset."""
    newer, data, versions = Counter(), Counter(), Counter()
    for r in left:
        if is_newer_version(r.version):
            newer[r.version] += 1
        elif r.dataset_hash != dataset_hash:
            data[r.dataset_hash] += 1
        else:
            versions[r.version] += 1
    notes = [f"left out {_records(n)} of pourbench {v}, newer than this {__version__}: upgrade pourbench to read "
             "them" for v, n in sorted(newer.items(), key=lambda kv: _version_key(kv[0]))]
    notes += [f"left out {_records(n)} of dataset {h or '(none recorded)'} (another dataset than this "
              f"comparison's {dataset_hash})" for h, n in sorted(data.items())]
    for v, n in sorted(versions.items(), key=lambda kv: _version_key(kv[0])):
        older = version is not None and _version_key(v) < _version_key(version)
        why = f"older than the {version} ones, never averaged with them" if older else f"another version than {version}"
        notes.append(f"left out {_records(n)} of pourbench {v or '(none recorded)'} ({why})")
    return notes


def select_comparison(records: Iterable[JobRecord], dataset_hash: str | None = None,
                      version: str | None = None) -> RecordSelection:
    """The records of one comparison among ``records`` (finished and failed alike).

    Parameters
    ----------
    records : iterable of JobRecord
        A folder's records (or a run's).
    dataset_hash, version : str, optional
        The comparison's dataset and pourbench version (a run's: its dataset's hash and
        this pourbench's version).  Default: the dataset with the most records, and its
        newest version not newer than this pourbench.

    Returns
    -------
    RecordSelection
        The comparison's records, and a note per group left out: records of a newer
        pourbench (whatever their dataset), of another dataset, of another version.
    """
    records = list(records)
    dataset_hash, version = _choose(records, dataset_hash, version)
    sel = RecordSelection(dataset_hash=dataset_hash, version=version)
    sel.records = [r for r in records if sel.holds(r) and r.ok]
    sel.failed = [r for r in records if sel.holds(r) and not r.ok]
    sel.notes = _left_out_notes([r for r in records if not sel.holds(r)], sel.dataset_hash, sel.version)
    return sel


def _read(paths: Iterable[Path]) -> tuple[list[JobRecord], Counter, list[str]]:
    """The records among ``paths`` (missing files skipped), the count of files per newer
    schema, and a note per corrupt file."""
    records, schemas, corrupt = [], Counter(), []
    for p in paths:
        if not p.exists():
            continue
        try:
            records.append(read_job(p))
        except NewerRecordError as exc:
            schemas[exc.schema] += 1
        except ValueError as exc:
            corrupt.append(f"{exc}; left out")
    return records, schemas, corrupt


def _schema_notes(schemas: Counter) -> list[str]:
    return [f"left out {_records(n)} of schema {s} (this pourbench reads up to schema {SCHEMA_VERSION}): upgrade "
            "pourbench to read them" for s, n in sorted(schemas.items())]


def _run_file_dataset(results_dir: Path) -> str | None:
    """The dataset hash the folder's ``run.toml`` records (``[data] hash``, written by every
    run), or ``None``."""
    try:
        data = tomllib.loads((results_dir / "run.toml").read_text()).get("data", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None
    found = data.get("hash") if isinstance(data, dict) else None
    return found if isinstance(found, str) else None


def load_comparison(results_dir: str | PathLike, paths: Iterable[str | PathLike] | None = None,
                    dataset_hash: str | None = None, version: str | None = None) -> RecordSelection:
    """One comparison of the results folder ``results_dir``, and what it left out.

    Parameters
    ----------
    results_dir : path
        A results folder (its records are ``results_dir/jobs/*.json``).
    paths : iterable of paths, optional
        The records that make the comparison (a run's, wherever they lie); the folder's
        other files are read only to name those of another comparison in the notes.
        Default: every record of the folder.
    dataset_hash, version : str, optional
        As for :func:`select_comparison`, but the dataset defaults to the one the folder's
        ``run.toml`` records (the folder's last run: a run writes it before its first job,
        so a run's report is of its own dataset), where it has one.

    Returns
    -------
    RecordSelection
        With a note for each corrupt file, each newer schema's files and each group of
        records of another comparison.
    """
    results_dir = Path(results_dir)
    folder = job_files(results_dir)
    dataset_hash = dataset_hash or _run_file_dataset(results_dir)
    if paths is None:
        records, schemas, corrupt = _read(folder)
        sel = select_comparison(records, dataset_hash, version)
        sel.notes = corrupt + _schema_notes(schemas) + sel.notes
        return sel
    paths = [Path(p) for p in paths]
    records, schemas, corrupt = _read(paths)
    given = {p.resolve() for p in paths}
    others, other_schemas, other_corrupt = _read(p for p in folder if p.resolve() not in given)
    sel = select_comparison(records, dataset_hash, version)
    left = [r for r in records + others if not sel.holds(r)]
    sel.notes = corrupt + other_corrupt + _schema_notes(schemas + other_schemas) + _left_out_notes(
        left, sel.dataset_hash, sel.version)
    return sel
