"""What a job measures: DTW, the histogram scores, the physical outcome, and the registry
that defines every metric once (numerical; no result files, no pourbench state).

Modules: ``_dtw`` <- ``_scores`` (h1/h2 histograms, W1/JSD/KS); ``_bootstrap`` (the W1-ratio's
replicates and jackknife, compiled); ``_intervals`` (seeds and trials resampled together, BCa);
``_outcome`` (poured, spilled, how a rollout ended); ``_registry`` (name, unit, level,
direction, interval kind, tolerance, report order, ground truth).
"""

from ._dtw import dtw, dtw_matrix, dtw_pairs
from ._outcome import (GROUND_TRUTH_FIELDS, PHYSICAL_LIMIT_DEG, SPILL_TOLERANCE_ML, SUCCESS_TOLERANCE,
                       UPRIGHT_TOLERANCE_DEG, ending, has_ground_truth, invalid_trials, missing_ground_truth,
                       out_of_range, outcome, rollout_ending)
from ._bootstrap import (N_BOOT, resample_counts, resample_key, w1_ratio_jackknife, w1_ratio_replicates,
                         w1_ratio_replicates_reference)
from ._intervals import (bca_interval, combine_seeds, shifted_percentile_interval, seed_counts, statistic_jackknife,
                         statistic_replicates)
from ._registry import METRICS, STATISTICS, Metric, metric, not_available, report_metrics, summarise, units
from ._scores import (N_BINS, common_edges, h1_distances, h2_distances, h2_every_pair, histogram, histogram_scores,
                      matrix_scores)

__all__ = [
    "dtw", "dtw_matrix", "dtw_pairs",
    "h1_distances", "h2_distances", "h2_every_pair", "common_edges", "histogram", "histogram_scores",
    "matrix_scores", "N_BINS",
    "N_BOOT", "resample_counts", "resample_key", "w1_ratio_replicates", "w1_ratio_jackknife",
    "w1_ratio_replicates_reference", "bca_interval", "shifted_percentile_interval", "combine_seeds", "seed_counts",
    "statistic_replicates",
    "statistic_jackknife",
    "outcome", "ending", "out_of_range", "invalid_trials", "PHYSICAL_LIMIT_DEG", "rollout_ending",
    "SUCCESS_TOLERANCE", "SPILL_TOLERANCE_ML", "UPRIGHT_TOLERANCE_DEG",
    "GROUND_TRUTH_FIELDS", "has_ground_truth", "missing_ground_truth",
    "Metric", "METRICS", "STATISTICS", "metric", "report_metrics", "units", "summarise", "not_available",
]
