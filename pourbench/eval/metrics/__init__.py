"""What a job measures: DTW, the histogram scores, the physical outcome, and the registry
that defines every metric once (numerical; no result files, no pourbench state).

Modules: ``_dtw`` <- ``_scores`` (h1/h2 histograms, W1/JSD/KS); ``_bootstrap`` (the W1-ratio's
replicates and jackknife, compiled); ``_intervals`` (seeds and trials resampled together, BCa);
``_outcome`` (poured, spilled, how a rollout ended); ``_registry`` (name, unit, level,
direction, interval kind, tolerance, report order, ground truth).
"""

from .. import _deprecated

__all__: list[str] = []  # an internal layer: its names are imported from pourbench.eval or from their modules
__getattr__ = _deprecated.module_getattr(__name__)
