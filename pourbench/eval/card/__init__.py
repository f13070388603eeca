"""The dataset card (``pourbench data describe``): counts, distributions, and the realism
numbers a reader needs to judge whether a comparison on a lab is decided by the lab.

Modules: ``_outliers`` (trials far from the rest) <- ``_card`` (the numbers) <- ``_format``
(the text) and ``_plot`` (the figure).
"""

from .. import _deprecated

__all__: list[str] = []  # an internal layer: its names are imported from pourbench.eval or from their modules
__getattr__ = _deprecated.module_getattr(__name__)
