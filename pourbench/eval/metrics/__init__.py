"""What a job measures: DTW, the histogram scores, the physical outcome, and the registry
that defines every metric once (numerical; no result files, no pourbench state).

Modules: ``_dtw`` <- ``_scores`` (h1/h2 histograms, W1/JSD/KS, the W1 bootstrap);
``_outcome`` (poured, spilled, how a rollout ended); ``_registry`` (name, unit, level,
direction, interval kind, tolerance, report order, ground truth).
"""

from ._dtw import dtw, dtw_matrix, dtw_pairs
from ._outcome import SUCCESS_TOLERANCE, UPRIGHT_TOLERANCE_DEG, ending, out_of_range, outcome
from ._registry import METRICS, STATISTICS, Metric, metric, report_metrics, summarise, units
from ._scores import N_BINS, bootstrap_w1_ratio, common_edges, h1_distances, histogram, histogram_scores, matrix_scores

__all__ = [
    "dtw", "dtw_matrix", "dtw_pairs",
    "h1_distances", "common_edges", "histogram", "histogram_scores", "matrix_scores", "N_BINS", "bootstrap_w1_ratio",
    "outcome", "ending", "out_of_range", "SUCCESS_TOLERANCE", "UPRIGHT_TOLERANCE_DEG",
    "Metric", "METRICS", "STATISTICS", "metric", "report_metrics", "units", "summarise",
]
