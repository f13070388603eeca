"""From job records to what a person reads: summary.csv and report.md, the statistics of
which differences are real, the figures, the comparison of two runs, the rank agreement
over lab draws.  Everything here reads records only (never reruns a job).

Modules: ``_stats`` (intervals, paired tests, ranks: numbers) <- ``_tables`` (their
Markdown) <- ``_report`` (summary.csv, report.md, time breakdown); ``_figures`` (every
figure, the CD diagrams and forest plots included); ``_compare`` (does a run reproduce
another); ``_agreement`` (Kendall's tau between lab draws); ``_verdict`` (the paper's
verdict per split beside a written rule's).
"""

from .. import _deprecated

__all__: list[str] = []  # an internal layer: its names are imported from pourbench.eval or from their modules
__getattr__ = _deprecated.module_getattr(__name__)
