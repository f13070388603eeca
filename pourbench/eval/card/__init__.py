"""The dataset card (``pourbench data describe``): counts, distributions, and the realism
numbers a reader needs to judge whether a comparison on a lab is decided by the lab.

Modules: ``_outliers`` (trials far from the rest) <- ``_card`` (the numbers) <- ``_format``
(the text) and ``_plot`` (the figure).
"""

from ._card import (card_stats, combination_codes, cross_validated_r2, dtw_structure, first_half_force, flow_onsets,
                    realism_stats)
from ._format import format_card
from ._outliers import outlier_stats, robust_z
from ._plot import plot_card

__all__ = ["card_stats", "flow_onsets", "format_card", "plot_card", "realism_stats", "combination_codes",
           "cross_validated_r2",
           "dtw_structure", "first_half_force", "outlier_stats", "robust_z"]
