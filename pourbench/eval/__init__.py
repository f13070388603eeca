"""Evaluation: everything between a fitted method and a reader.

The names a user calls, and the one path to import them from (``from pourbench.eval
import run_benchmark``): running the benchmark, reading its results, reporting and
drawing them, the metrics, the dataset card.  Nothing else here is public.

Inside, four layers: ``metrics`` (DTW, histogram scores, outcome, the metric registry;
numerical) <- ``records`` (the job record, all result-file I/O) <- ``report`` (tables,
statistics, figures, compare, rank agreement; from records alone) <- ``harness`` (run
configuration, plan, jobs, tuning, runs, robustness); ``card`` (the dataset card) uses
``metrics``.  The layers are internal: their modules are private and their packages
export nothing; pourbench's own code (and its tests) import a name from the module that
defines it.  The command line is :mod:`pourbench.cli`.  What 0.6 exported here or from a
layer and is no longer public resolves until 0.8, with a warning (:mod:`._deprecated`).
"""

from .._manifest import ForeignFileError, overwriting
from . import _deprecated

# public name -> module that defines it, imported on first use: a job's worker process
# (loky, Dask) imports the harness, the metrics and the records, not the report, the card
# or the figures (half a second of imports per worker)
_LAZY = {
    "card_stats": ".card._card", "format_card": ".card._format", "plot_card": ".card._plot",
    "against_config": ".harness._against", "run_robustness": ".harness._robustness",
    "RunReport": ".harness._run", "run_benchmark": ".harness._run",
    "RunConfig": ".harness._runconfig", "UsageError": ".harness._runconfig",
    "build_config": ".harness._runfile", "read_run_file": ".harness._runfile",
    "dtw": ".metrics._dtw", "dtw_matrix": ".metrics._dtw", "outcome": ".metrics._outcome",
    "METRICS": ".metrics._registry", "Metric": ".metrics._registry", "metric": ".metrics._registry",
    "histogram_scores": ".metrics._scores", "matrix_scores": ".metrics._scores",
    "JobRecord": ".records._records", "NewerRecordError": ".records._records", "job_files": ".records._records",
    "load_records": ".records._records", "read_job": ".records._records",
    "RecordSelection": ".records._selection", "load_comparison": ".records._selection",
    "rank_agreement": ".report._agreement", "Comparison": ".report._compare", "compare_results": ".report._compare",
    "make_figures": ".report._figures", "paper_figures": ".report._figures",
    "report_markdown": ".report._report", "summary_frame": ".report._report", "write_outputs": ".report._report",
    "metric_intervals": ".report._stats", "paired_tests": ".report._stats", "rank_test": ".report._stats",
}

__all__ = [
    # running the benchmark
    "run_benchmark", "RunConfig", "build_config", "read_run_file", "against_config", "RunReport", "UsageError",
    "run_robustness",
    # reading its results
    "JobRecord", "read_job", "load_records", "job_files", "load_comparison", "RecordSelection", "NewerRecordError",
    # pourbench writes over no file it did not write (its manifest): the error, and the way to allow it
    "ForeignFileError", "overwriting",
    # reporting and drawing them
    "summary_frame", "report_markdown", "write_outputs", "metric_intervals", "paired_tests", "rank_test",
    "compare_results", "Comparison", "make_figures", "paper_figures", "rank_agreement",
    # the metrics
    "dtw", "dtw_matrix", "histogram_scores", "matrix_scores", "outcome", "METRICS", "Metric", "metric",
    # the dataset card
    "card_stats", "format_card", "plot_card",
]

__getattr__ = _deprecated.module_getattr(__name__, _LAZY, globals())


def __dir__():
    return sorted(set(globals()) | set(__all__))
