"""Evaluation: DTW, the histogram scores, outcome metrics, the harness, reports and figures.

Modules, in the order they depend on each other: ``_dtw``, ``_scores``, ``_outcome``
(numerical, no pourbench state); ``_records`` (the job record and all result-file I/O)
<- ``_report`` (``summary.csv``, ``report.md``) and ``_figures``; ``_harness`` (plans,
runs and resumes jobs) uses them all; ``_card`` (the dataset card, realism statistics)
uses ``_dtw``; ``_tuning`` (the inner validation every method's hyperparameters
are chosen by) uses the numerical modules; ``_runfile`` (a run's request, checked) and
``_compare`` (does a run reproduce another) read records; ``_cli`` is the command line
of ``run``, ``figures`` and ``compare``.
"""

from ._card import (card_stats, combination_codes, cross_validated_r2, dtw_structure, first_half_force, format_card,
                    plot_card, realism_stats)
from ._dtw import dtw, dtw_matrix, dtw_pairs
from ._figures import make_figures
from ._harness import (DEFAULT_METHODS, MIN_TEST_TRIALS, JobSpec, RunReport, demo_dtw_matrix, is_checkpointed,
                       longest_first, plan_jobs, run_benchmark, run_job, runnable_folds, tuned_params)
from ._outcome import SUCCESS_TOLERANCE, UPRIGHT_TOLERANCE_DEG, ending, out_of_range, outcome
from ._records import SCHEMA_VERSION, UNITS, JobRecord, job_files, load_records, read_job, write_job
from ._report import REPORT_METRICS, report_markdown, summary_frame, time_breakdown, write_outputs
from ._robustness import rank_agreement, robustness_markdown, run_robustness
from ._stats import (cell_intervals, holm, orderings_markdown, paired_tests, plot_critical_difference, rank_dominance,
                     rank_test, resolved_pairs, significance_markdown, split_orderings, summary_markdown,
                     w1_intervals)
from ._scores import N_BINS, bootstrap_w1_ratio, common_edges, h1_distances, histogram, histogram_scores, matrix_scores
from ._compare import TOLERANCES, Comparison, compare_results
from ._runfile import RunConfig, UsageError, build_config, parse_value, read_run_file
from ._tuning import (SEARCH_SPACES, TUNING_BUDGET, TUNING_SEED, candidates, choose, inner_fold, inner_split,
                      select_checkpoint, tune, validation_scores)

__all__ = [
    # distances
    "dtw", "dtw_matrix", "dtw_pairs",
    # scores and outcome metrics
    "h1_distances", "common_edges", "histogram", "histogram_scores", "matrix_scores", "N_BINS",
    "bootstrap_w1_ratio",
    "outcome", "ending", "out_of_range", "SUCCESS_TOLERANCE", "UPRIGHT_TOLERANCE_DEG",
    # the harness
    "run_benchmark", "plan_jobs", "longest_first", "run_job", "runnable_folds", "demo_dtw_matrix", "JobSpec",
    "tuned_params", "is_checkpointed", "RunReport", "DEFAULT_METHODS", "MIN_TEST_TRIALS",
    # what a run is asked to do, and whether it reproduces another
    "RunConfig", "UsageError", "build_config", "parse_value", "read_run_file", "compare_results", "Comparison",
    "TOLERANCES",
    # the shared inner validation
    "tune", "candidates", "choose", "inner_fold", "inner_split", "validation_scores", "select_checkpoint",
    "SEARCH_SPACES", "TUNING_BUDGET", "TUNING_SEED",
    # which differences are real, and whether they survive another lab draw
    "rank_agreement", "robustness_markdown", "run_robustness",
    "cell_intervals", "paired_tests", "rank_test", "holm", "plot_critical_difference", "significance_markdown",
    "rank_dominance", "split_orderings", "summary_markdown", "orderings_markdown", "w1_intervals",
    "resolved_pairs",
    # results: records, report, figures
    "JobRecord", "SCHEMA_VERSION", "UNITS", "read_job", "write_job", "load_records", "job_files",
    "summary_frame", "report_markdown", "write_outputs", "time_breakdown", "REPORT_METRICS", "make_figures",
    # the dataset card
    "card_stats", "format_card", "plot_card", "realism_stats", "combination_codes", "cross_validated_r2",
    "dtw_structure", "first_half_force",
]
