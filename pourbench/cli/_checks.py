"""Command-line values checked before any work: lists, output places, numbers.

Each check raises :class:`~pourbench.eval.UsageError` (one line, exit 2) or
returns the cleaned value; notes (a duplicate removed) go to stderr as ``pourbench:
note: ...`` lines.  Nothing here imports torch.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..eval import UsageError


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a run: what was kept (``main`` prints it as one line, exit 130)."""


def note(text: str) -> None:
    print(f"pourbench: note: {text}", file=sys.stderr)


def name_list(value: str | None, option: str) -> list[str] | None:
    """A comma-separated option's names, in order, each once (a repeat is dropped with a
    note); ``None`` when the option was not given; an empty list is a usage error (an
    empty value never means "everything")."""
    if value is None:
        return None
    names = [v.strip() for v in value.split(",") if v.strip()]
    if not names:
        raise UsageError(f"{option} {value!r} names nothing; give at least one name, or leave {option} out "
                         "for the default")
    unique = list(dict.fromkeys(names))
    if len(unique) < len(names):
        repeated = sorted({n for n in names if names.count(n) > 1})
        note(f"{option} lists {', '.join(repeated)} more than once; each runs once")
    return unique


def _check_place(path: Path, option: str, shown: Path) -> None:
    """The nearest existing folder above ``path`` must be a writable directory."""
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{option} {shown}: {existing} is a file, so no directory can be made under it")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {shown}: {existing} is not writable")


def writable_dir(path: str | os.PathLike, option: str) -> Path:
    """``path`` as a directory that this process can create or write into: not a file,
    not under a file, in a writable place."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {path}: is a file, not a directory")
    _check_place(path, option, path)
    return path


def writable_file(path: str | os.PathLike, option: str) -> Path:
    """``path`` as a file this process can write: not a directory, its folder creatable."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a directory, not a file")
    _check_place(path.parent, option, path)
    return path


def at_least(value: int, low: int, option: str) -> int:
    if value < low:
        raise UsageError(f"{option} must be >= {low}, got {value}")
    return value
