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
from .card._card import card_stats
from .card._format import format_card
from .card._plot import plot_card
from .harness._against import against_config
from .harness._robustness import run_robustness
from .harness._run import RunReport, run_benchmark
from .harness._runconfig import RunConfig, UsageError
from .harness._runfile import build_config, read_run_file
from .metrics._dtw import dtw, dtw_matrix
from .metrics._outcome import outcome
from .metrics._registry import METRICS, Metric, metric
from .metrics._scores import histogram_scores, matrix_scores
from .records._records import JobRecord, NewerRecordError, job_files, load_records, read_job
from .records._selection import RecordSelection, load_comparison
from .report._agreement import rank_agreement
from .report._compare import Comparison, compare_results
from .report._figures import make_figures, paper_figures
from .report._report import report_markdown, summary_frame, write_outputs
from .report._stats import metric_intervals, paired_tests, rank_test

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

__getattr__ = _deprecated.module_getattr(__name__)
