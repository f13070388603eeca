"""pourbench: a benchmark of trajectory generators for robotic pouring.

Subpackages (each with a curated ``__all__``), in the order they depend on each other:
:mod:`pourbench.sim` (physics, demonstrators, environments) <- :mod:`pourbench.data`
(data model, the synthetic lab, files, splits) <- :mod:`pourbench.methods` (generators,
cores, registry) <- :mod:`pourbench.eval` (scores, harness, results, figures);
:mod:`pourbench.testing` holds the conformance checks.  See ``docs/design.md``.
"""

# first, before anything loads numpy or torch: their CPU dispatch is read when they load
from ._cpu import pin_cpu_paths

pin_cpu_paths()

from ._utils import retain_freed_memory  # noqa: E402

__version__ = "0.6.0"
__all__ = ["__version__", "retain_freed_memory"]
