"""From job records to what a person reads: summary.csv and report.md, the statistics of
which differences are real, the figures, the comparison of two runs, the rank agreement
over lab draws.  Everything here reads records only (never reruns a job).

Modules: ``_stats`` (intervals, paired tests, ranks: numbers) <- ``_tables`` (their
Markdown) <- ``_report`` (summary.csv, report.md, time breakdown); ``_figures`` (every
figure, the CD diagrams and forest plots included); ``_compare`` (does a run reproduce
another); ``_agreement`` (Kendall's tau between lab draws); ``_verdict`` (the paper's
verdict per split beside a written rule's).
"""

from ._blocks import fill_blocks, report_table
from ._agreement import cell_means, plot_rank_agreement, rank_agreement, robustness_markdown
from ._compare import TOLERANCES, Comparison, compare_results
from ._figures import (figures_up_to_date, make_figures, method_colors, paper_figures, plot_critical_difference,
                       plot_forest)
from ._report import REPORT_METRICS, report_markdown, summary_frame, time_breakdown, write_outputs
from ._stats import (cell_intervals, holm, job_w1_bootstrap, metric_intervals, paired_tests, rank_dominance, rank_test,
                     resolved_pairs, split_orderings, w1_interval, w1_intervals)
from ._tables import orderings_markdown, significance_markdown, summary_markdown
from ._verdict import RULE_VERDICTS, VERDICTS, check_verdict_rule, verdict_markdown, verdict_of

__all__ = [
    "summary_frame", "report_markdown", "write_outputs", "time_breakdown", "REPORT_METRICS",
    "cell_intervals", "w1_intervals", "w1_interval", "job_w1_bootstrap", "RULE_VERDICTS",
    "metric_intervals", "paired_tests", "rank_test", "holm", "rank_dominance",
    "resolved_pairs", "split_orderings", "summary_markdown", "orderings_markdown", "significance_markdown",
    "make_figures", "figures_up_to_date", "method_colors", "plot_forest", "plot_critical_difference",
    "compare_results", "Comparison", "TOLERANCES",
    "rank_agreement", "robustness_markdown", "plot_rank_agreement", "cell_means",
    "fill_blocks", "report_table",
    "paper_figures", "verdict_markdown", "verdict_of", "check_verdict_rule", "VERDICTS",
]
