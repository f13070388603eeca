"""Evaluation: everything between a fitted method and a reader, in four layers.

``metrics`` (DTW, histogram scores, outcome, the metric registry; numerical) <- ``records``
(the job record, all result-file I/O) <- ``report`` (tables, statistics, figures,
compare, rank agreement; from records alone) <- ``harness`` (run configuration, plan,
jobs, tuning, runs, robustness).  ``card`` (the dataset card) uses ``metrics``.  The
command line is :mod:`pourbench.cli`.  Every public name of the subpackages is
re-exported here.
"""

from . import card, harness, metrics, records, report
from .card import *  # noqa: F401,F403
from .harness import *  # noqa: F401,F403
from .metrics import *  # noqa: F401,F403
from .records import *  # noqa: F401,F403
from .report import *  # noqa: F401,F403

__all__ = [*metrics.__all__, *records.__all__, *report.__all__, *harness.__all__, *card.__all__]
