"""Small shared helpers: seeding, atomic file writes, the allocator of a worker process,
deferred imports."""

from __future__ import annotations

import contextlib
import importlib
import os
import re
import tempfile
from pathlib import Path

import numpy as np


def child_seeds(seed: int | np.random.SeedSequence, n: int) -> list[np.random.SeedSequence]:
    """Derive ``n`` independent child seed sequences from ``seed``."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    return ss.spawn(n)


def retain_freed_memory() -> bool:
    """Keep memory that the process frees for its next allocations (glibc only).

    Training the LSTM allocates and frees tens of MB of activations per bucket and
    epoch; by default glibc serves blocks that large with ``mmap`` and gives them back on
    free, so every epoch pays page faults on fresh zero pages (measured on the default
    ``cup`` split: 0.26 s -> 0.19 s per ``vel`` epoch, 548k -> 37k page faults, losses
    bitwise identical).  Raising the mmap and trim thresholds keeps the freed memory
    in the heap.  Results cannot change; the cost is that the resident size does not
    shrink after a peak.  Returns whether the allocator accepted the settings.
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False  # not glibc (macOS, Windows, musl): nothing to tune
    m_trim_threshold, m_mmap_threshold = -1, -3
    for size in (1 << 30, 1 << 25):  # older glibc caps the mmap threshold at 32 MiB
        if mallopt(m_mmap_threshold, size) == 1:
            return bool(mallopt(m_trim_threshold, 1 << 30))
    return False


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ""):
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    Nothing is left behind when the body raises: the temporary file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or ".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates 0600; a result file gets the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike):
    """Yield a temporary directory next to ``path``; it replaces ``path`` on success.

    When the body raises, the temporary directory is removed and ``path`` is untouched.
    """
    import shutil

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        if path.exists():
            shutil.rmtree(path)
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


#: what :func:`atomic_path` names its temporary files: ``.<name>.<mkstemp's 8 characters><suffix>``
_TEMPORARY = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.[A-Za-z0-9]+$")


def is_leftover_temporary(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a temporary file :func:`atomic_path` left behind (its process was
    killed mid-write): the only files a run removes that it did not write under their own
    name (a user's ``.gitkeep`` is not one)."""
    return bool(_TEMPORARY.match(Path(path).name))


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())


def import_deferred(package: str, deferred: dict, namespace: dict, name: str):
    """PEP 562's deferred import, for the packages that defer theirs (``pourbench.methods``,
    ``pourbench.eval``): ``name`` from the module ``deferred[name]`` (relative to
    ``package``), kept in ``namespace`` (the package's globals) so that its next lookup is
    a plain one."""
    value = getattr(importlib.import_module(deferred[name], package), name)
    namespace[name] = value
    return value
