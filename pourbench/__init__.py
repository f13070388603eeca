"""pourbench: a benchmark of trajectory generators for robotic pouring.

Subpackages (each with a curated ``__all__``), in the order they depend on each other:
:mod:`pourbench.sim` (physics, demonstrators, environments) <- :mod:`pourbench.data`
(data model, the synthetic lab, files, splits) <- :mod:`pourbench.methods` (generators,
cores, registry) <- :mod:`pourbench.eval` (scores, harness, results, figures);
:mod:`pourbench.testing` holds the conformance checks.  See ``docs/design.md``.
"""

from ._utils import retain_freed_memory

__version__ = "0.5.0"
__all__ = ["__version__", "retain_freed_memory"]
