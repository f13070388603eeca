"""What a job measures: DTW, the histogram scores, the physical outcome, and the registry
that defines every metric once (numerical; no result files, no pourbench state).

Modules: ``_dtw`` <- ``_scores`` (h1/h2 histograms, W1/JSD/KS); ``_bootstrap`` (the W1-ratio's
interval, compiled);
``_outcome`` (poured, spilled, how a rollout ended); ``_registry`` (name, unit, level,
direction, interval kind, tolerance, report order, ground truth).
"""

from ._dtw import dtw, dtw_matrix, dtw_pairs
from ._outcome import (GROUND_TRUTH_FIELDS, SUCCESS_TOLERANCE, UPRIGHT_TOLERANCE_DEG, ending, has_ground_truth,
                       missing_ground_truth, out_of_range, outcome, rollout_ending)
from ._bootstrap import bootstrap_w1_ratio, bootstrap_w1_ratio_reference
from ._registry import METRICS, STATISTICS, Metric, metric, not_available, report_metrics, summarise, units
from ._scores import N_BINS, common_edges, h1_distances, histogram, histogram_scores, matrix_scores

__all__ = [
    "dtw", "dtw_matrix", "dtw_pairs",
    "h1_distances", "common_edges", "histogram", "histogram_scores", "matrix_scores", "N_BINS", "bootstrap_w1_ratio",
    "bootstrap_w1_ratio_reference",
    "outcome", "ending", "out_of_range", "rollout_ending", "SUCCESS_TOLERANCE", "UPRIGHT_TOLERANCE_DEG",
    "GROUND_TRUTH_FIELDS", "has_ground_truth", "missing_ground_truth",
    "Metric", "METRICS", "STATISTICS", "metric", "report_metrics", "units", "summarise", "not_available",
]
