"""A new method beside a reference results folder (``pourbench run --against DIR``).

The protocol (splits, folds, seeds, environment, horizon, data) is the reference's
``run.toml``; its methods' jobs are taken from its records (referred to, never copied and
never computed again: one it lacks is left out with a note); only the new methods' jobs
run; the report, the critical-difference diagrams and the figures rank the new methods
among the reference's.  A reference of another dataset or pourbench version is refused
(exit 2) naming both: its records could not be compared.
"""

from __future__ import annotations

from os import PathLike
from pathlib import Path

from ... import __version__
from ._runconfig import RunConfig, UsageError
from ._runfile import build_config, read_run_file

__all__ = ["against_config", "check_reference", "reference_labels"]


def _run_file(reference: str | PathLike) -> Path:
    path = Path(reference) / "run.toml"
    if not path.is_file():
        raise UsageError(f"--against {reference}: no run.toml there (a results folder of pourbench run holds one)")
    return path


def reference_labels(reference: str | PathLike) -> list[str]:
    """The labels the reference folder's run ran (its ``run.toml``'s ``[methods.*]``)."""
    return list(read_run_file(_run_file(reference)).get("methods", {}))


def against_config(folder: str | PathLike, methods=None, sets=(), **options) -> RunConfig:
    """The run of ``methods`` (labels, ``package.module:Class`` paths or registered names)
    beside the reference ``folder``: its ``run.toml``'s protocol and methods, then the new
    ones; ``options`` (as :func:`~pourbench.eval.build_config`'s) narrow or change
    the protocol where given (a reference job then missing is left out, with a note)."""
    labels = reference_labels(folder)
    new = [m for m in (methods or []) if m not in labels]
    if not new:
        raise UsageError(f"--against {folder}: name the new method(s) with --methods (the reference already "
                         f"runs {', '.join(labels)})")
    return build_config(methods=labels + new, sets=sets, run_file=_run_file(folder), **options)


def check_reference(reference: str | PathLike, dataset_hash: str) -> None:
    """Refuse a reference whose records cannot be compared with this run's: another dataset
    (its ``run.toml``'s ``[data] hash``) or another pourbench version (its records')."""
    from ..records._selection import load_comparison

    ref_hash = read_run_file(_run_file(reference)).get("data", {}).get("hash")
    if ref_hash is not None and ref_hash != dataset_hash:
        from ...cpu import cpu_paths

        why = ("; numpy was imported before pourbench, so its AVX-512 kernels drew another lab: import pourbench "
               "first (before numpy)" if cpu_paths().get("numpy_avx512") else "")
        raise UsageError(f"--against {reference} holds results of dataset {ref_hash}; this run's data is "
                         f"{dataset_hash}: their numbers cannot be compared{why}")
    version = load_comparison(reference, dataset_hash=dataset_hash).version
    if version is not None and version != __version__:
        raise UsageError(f"--against {reference} holds results of pourbench {version}; this is pourbench "
                         f"{__version__}: regenerate the reference, or use pourbench {version}")
