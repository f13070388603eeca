"""What pourbench wrote into a folder, so that it never overwrites what it did not write.

Every folder a command writes outputs into (a results folder, a figures folder) keeps
``.pourbench-manifest.json``: the names of the files pourbench wrote there.  Before
writing a file, a command claims it (:func:`claim`): a file that exists and is not in its
folder's manifest was put there by someone else, and the command stops (exit 2) naming
it, unless the user said to overwrite such files (``--overwrite``, :func:`overwriting`).
A file pourbench writes for the first time is added to the manifest; so ``make results``,
``make paper`` and the other targets that share ``paper_figs/`` go on writing their own
files there.

Job records, caches and locks (``jobs/``, ``cache/``, ``locks/``) are not listed: their
names are their keys, written by many processes at once, and a file of any other name
there is never touched (the leftover-temporary rule of the run:
:func:`~pourbench._utils.is_leftover_temporary`).
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import os
from pathlib import Path

from filelock import FileLock

from ._utils import atomic_write_text

MANIFEST = ".pourbench-manifest.json"
_OVERWRITE = contextvars.ContextVar("pourbench_overwrite", default=False)


class ForeignFileError(RuntimeError):
    """A command would overwrite a file pourbench did not write (exit 2)."""


@contextlib.contextmanager
def overwriting(allowed: bool = True):
    """Within the block, :func:`claim` takes files that pourbench did not write too (and
    lists them as its own from then on): the command line's ``--overwrite``."""
    token = _OVERWRITE.set(bool(allowed))
    try:
        yield
    finally:
        _OVERWRITE.reset(token)


def written_by_pourbench(folder: str | os.PathLike) -> set[str]:
    """The names listed in ``folder``'s manifest (empty when it has none)."""
    path = Path(folder) / MANIFEST
    try:
        got = json.loads(path.read_text())
    except FileNotFoundError:
        return set()
    except (OSError, ValueError) as exc:
        raise ForeignFileError(f"{path}: unreadable manifest ({exc}); remove it only if every file beside it "
                               "was written by pourbench") from None
    return set(got.get("files", []))


def overwrite_allowed() -> bool:
    """Whether :func:`claim` takes files pourbench did not write here (inside :func:`overwriting`):
    what a worker process that writes for the caller must be told."""
    return _OVERWRITE.get()


def claim(path: str | os.PathLike) -> Path:
    """Make ``path`` pourbench's to write: raise :class:`ForeignFileError` naming it when it
    exists and its folder's manifest does not list it (unless :func:`overwriting`); else list
    it.  Returns ``path``."""
    path = Path(path)
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    with FileLock(str(folder / (MANIFEST + ".lock"))):
        listed = written_by_pourbench(folder)
        if path.name in listed:
            return path
        if path.exists() and not _OVERWRITE.get():
            raise ForeignFileError(f"{path} exists and was not written by pourbench (it is not in "
                                   f"{folder / MANIFEST}); move it away, or pass --overwrite to replace it")
        atomic_write_text(folder / MANIFEST, json.dumps({"written_by": "pourbench",
                                                         "files": sorted(listed | {path.name})}, indent=1) + "\n")
    return path
