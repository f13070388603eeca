"""The names ``pourbench.eval`` and its layers exported in 0.6 that 0.7 no longer does.

0.6 re-exported every public name of the layers (``metrics``, ``records``, ``report``,
``harness``, ``card``) from ``pourbench.eval`` too: 160 names, each under two paths.  0.7
keeps the names a user calls, in ``pourbench.eval`` alone; the layers export nothing.
Until 0.8 every other name still resolves under its old paths, through a module
``__getattr__`` (PEP 562) that warns (``FutureWarning``, shown by default, as
scikit-learn's deprecations are) and names where to import it from; none of them is in
an ``__all__`` or in ``dir()``, so a star import never brings them.
"""

import importlib
import warnings

from .._utils import import_deferred

REMOVED_IN = "0.8"
PUBLIC_PATH = "pourbench.eval"

#: layer -> the module each name it exported in 0.6 lives in -> the names
EXPORTED_IN_0_6 = {
    "metrics": {
        "pourbench.eval.metrics._dtw": ("dtw", "dtw_matrix", "dtw_pairs"),
        "pourbench.eval.metrics._scores": ("N_BINS", "common_edges", "h1_distances", "h2_distances", "h2_every_pair",
                                           "histogram", "histogram_scores", "matrix_scores"),
        "pourbench.eval.metrics._bootstrap": ("N_BOOT", "resample_counts", "resample_key", "w1_ratio_jackknife",
                                              "w1_ratio_replicates", "w1_ratio_replicates_reference"),
        "pourbench.eval.metrics._intervals": ("bca_interval", "combine_seeds", "seed_counts",
                                              "shifted_percentile_interval", "statistic_jackknife",
                                              "statistic_replicates"),
        "pourbench.eval.metrics._outcome": ("GROUND_TRUTH_FIELDS", "PHYSICAL_LIMIT_DEG", "SPILL_TOLERANCE_ML",
                                            "SUCCESS_TOLERANCE", "UPRIGHT_TOLERANCE_DEG", "ending", "has_ground_truth",
                                            "invalid_trials", "missing_ground_truth", "out_of_range", "outcome",
                                            "rollout_ending"),
        "pourbench.eval.metrics._registry": ("METRICS", "STATISTICS", "Metric", "metric", "not_available",
                                             "report_metrics", "summarise", "units"),
    },
    "records": {
        "pourbench.eval.records._records": ("INVALID_MARK", "REFERENCE", "SCHEMA_VERSION", "JobRecord",
                                            "NewerRecordError", "config_id", "contenders", "is_reference", "job_files",
                                            "label_by_config", "load_records", "read_job", "reported_label",
                                            "with_metric", "write_job"),
        "pourbench.eval.records._selection": ("RecordSelection", "is_newer_version", "load_comparison",
                                              "select_comparison"),
        "pourbench._manifest": ("MANIFEST", "ForeignFileError", "claim", "overwriting", "written_by_pourbench"),
    },
    "report": {
        "pourbench.eval.report._report": ("REPORT_METRICS", "report_markdown", "summary_frame", "time_breakdown",
                                          "write_outputs"),
        "pourbench.eval.report._stats": ("cell_intervals", "holm", "job_w1_bootstrap", "metric_intervals",
                                         "paired_tests", "rank_dominance", "rank_test", "resolved_pairs",
                                         "split_orderings", "w1_interval", "w1_intervals"),
        "pourbench.eval.report._verdict": ("RULE_VERDICTS", "VERDICTS", "check_verdict_rule", "verdict_markdown",
                                           "verdict_of"),
        "pourbench.eval.report._tables": ("orderings_markdown", "significance_markdown", "summary_markdown"),
        "pourbench.eval.report._figures": ("figures_up_to_date", "make_figures", "method_colors", "paper_figures",
                                           "plot_critical_difference", "plot_forest"),
        "pourbench.eval.report._compare": ("TOLERANCES", "Comparison", "compare_results"),
        "pourbench.eval.report._agreement": ("cell_means", "plot_rank_agreement", "rank_agreement",
                                             "robustness_markdown"),
        "pourbench.eval.report._blocks": ("fill_blocks", "report_table"),
    },
    "harness": {
        "pourbench.eval.harness._run": ("DEFAULT_OUT", "RunReport", "materialise_dataset", "run_benchmark"),
        "pourbench.eval.harness._plan": ("MIN_TEST_TRIALS", "JobSpec", "job_params", "longest_first", "plan_jobs",
                                         "runnable_folds", "spread_folds"),
        "pourbench.eval.harness._jobs": ("JobTimeout", "MethodInterrupt", "run_job"),
        "pourbench.eval.harness._caches": ("demo_dtw_matrix", "tuned_params"),
        "pourbench.eval.harness._runconfig": ("ENVS", "RunConfig", "UsageError"),
        "pourbench.eval.harness._runfile": ("build_config", "parse_value", "read_run_file"),
        "pourbench.eval.harness._tuning": ("HORIZON_S", "TUNING_BUDGET", "TUNING_SEED", "Validation", "candidates",
                                           "choose", "horizon_steps", "inner_fold", "inner_split", "select_checkpoint",
                                           "tune", "validation_scores"),
        "pourbench.eval.harness._judge": ("JUDGE_SEED", "force_model", "judge_environment", "resolve_env"),
        "pourbench.eval.harness._robustness": ("run_robustness",),
        "pourbench.eval.harness._executors": ("running_jobs_bar",),
        "pourbench.eval.harness._against": ("against_config", "check_reference", "reference_labels"),
    },
    "card": {
        "pourbench.eval.card._card": ("card_stats", "combination_codes", "cross_validated_r2", "dtw_structure",
                                      "first_half_force", "flow_onsets", "realism_stats"),
        "pourbench.eval.card._format": ("format_card",),
        "pourbench.eval.card._plot": ("plot_card",),
        "pourbench.eval.card._outliers": ("outlier_stats", "robust_z"),
    },
}


def _homes(package: str) -> dict:
    """name -> its module, for the names ``package`` exported in 0.6."""
    layer = package.removeprefix(PUBLIC_PATH + ".") if package != PUBLIC_PATH else None
    return {name: module for key, modules in EXPORTED_IN_0_6.items() if layer in (None, key)
            for module, names in modules.items() for name in names}


def module_getattr(package: str, lazy: dict | None = None, namespace: dict | None = None):
    """The ``__getattr__`` of ``package`` (``pourbench.eval`` or one of its layers): a name
    in ``lazy`` (name -> module, relative to ``package``) is imported on first use and kept
    in ``namespace`` (the package's globals); a name it exported in 0.6 resolves, with a
    warning naming its path now; any other is missing."""
    homes = _homes(package)
    lazy = lazy or {}

    def __getattr__(name: str):
        if name in lazy:
            return import_deferred(package, lazy, namespace, name)
        if name not in homes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        public = name in importlib.import_module(PUBLIC_PATH).__all__
        path = PUBLIC_PATH if public else homes[name]
        warnings.warn(f"{package}.{name} is deprecated and will be removed in {REMOVED_IN}: import it from "
                      f"{path}" + ("" if public else " (a private module: it may change without notice)"),
                      FutureWarning, stacklevel=2)
        return getattr(importlib.import_module(path), name)

    return __getattr__
