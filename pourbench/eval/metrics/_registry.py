"""One definition per metric: the registry that the harness, tuning, report, figures,
compare and tests all read.

A job measures two kinds of metric: *trial* metrics are a statistic (median, median of
the absolute value, mean) over one value per test trial, which the job stores in its
record's ``per_trial`` so that intervals and paired tests can be computed from the records
alone; *set* metrics compare the generated set with the demonstrated set as a whole (the
DTW-histogram scores), with no per-trial value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Metric", "METRICS", "metric", "report_metrics", "units", "summarise", "not_available", "STATISTICS"]

#: how a trial metric's value is computed from its per-trial values
STATISTICS = {
    "median": np.median,
    "median_abs": lambda v: np.median(np.abs(v)),
    "mean": np.mean,
}


@dataclass(frozen=True)
class Metric:
    """What a metric is.

    Attributes
    ----------
    name, unit : str
    level : {"trial", "set"}  a statistic over per-trial values, or a score of the whole set
    statistic : {"median", "median_abs", "mean"} or None  (trial metrics)
    lower_is_better : bool
    interval : {"trial_bootstrap", "w1_bootstrap"} or None  how report.md's interval is made
        (the bootstrap over test trials of :mod:`~pourbench.eval.report`, or each job's
        bootstrap of its DTW matrices); None: no interval (summary.csv only)
    tolerance : float  ``pourbench compare``'s absolute tolerance across machines (unit of the metric)
    report_order : int or None  position of its table in report.md; None: not in report.md
    paired_test : bool  per-split Wilcoxon signed-rank tests on its per-trial values
    fraction : bool  a share of trials: its interval stays within [0, 1]
    needs_ground_truth : bool  computable only where the lab's ground truth is (the physical outcome)
    description : str  one line for the report's legend
    """

    name: str
    unit: str
    level: str
    statistic: str | None = None
    lower_is_better: bool = True
    interval: str | None = None
    tolerance: float = 1e-9
    report_order: int | None = None
    paired_test: bool = False
    fraction: bool = False
    needs_ground_truth: bool = False
    description: str = ""

    def value(self, per_trial_values) -> float:
        """The trial metric's statistic over ``per_trial_values``."""
        return float(STATISTICS[self.statistic](np.asarray(per_trial_values, float)))

    def trial_values(self, values) -> np.ndarray:
        """The per-trial values the statistic is taken of (absolute where it is of the absolute value)."""
        values = np.asarray(values, float)
        return np.abs(values) if self.statistic == "median_abs" else values

    @property
    def mean_statistic(self) -> bool:
        return self.statistic == "mean"


def _fraction(name, order, description, needs_ground_truth=False, lower_is_better=True):
    return Metric(name, "fraction", "trial", "mean", lower_is_better, "trial_bootstrap", 0.05, order, fraction=True,
                  needs_ground_truth=needs_ground_truth, description=description)


METRICS: dict[str, Metric] = {m.name: m for m in (
    Metric("w1", "deg", "set", tolerance=0.1,
           description="Wasserstein-1 distance between h1 and h2 (deg)"),
    Metric("w1_ratio", "1", "set", interval="w1_bootstrap", tolerance=0.05, report_order=0,
           description="Wasserstein-1 between h1 and h2 over the median of h1 (0 = same distribution)"),
    Metric("jsd", "bits", "set", tolerance=0.02,
           description="Jensen-Shannon distance between h1 and h2 on common bins"),
    Metric("ks", "1", "set", tolerance=0.02, description="Kolmogorov-Smirnov statistic between h1 and h2"),
    Metric("paired_dtw", "deg", "trial", "median", interval="trial_bootstrap", tolerance=0.05, report_order=1,
           paired_test=True, description="median DTW of each generated trajectory to its own demonstration (deg)"),
    Metric("pour_error_ml", "mL", "trial", "median_abs", tolerance=1.0, needs_ground_truth=True,
           description="median |poured - demonstrated| (mL)"),
    Metric("pour_error_pct", "%", "trial", "median_abs", interval="trial_bootstrap", tolerance=0.5, report_order=2,
           paired_test=True, needs_ground_truth=True, description="median |poured - demonstrated| (%)"),
    Metric("spill_ml", "mL", "trial", "mean", interval="trial_bootstrap", tolerance=0.5, report_order=3,
           needs_ground_truth=True, description="mean spill (mL)"),
    _fraction("success", 4, "fraction within 10 % and without spill", needs_ground_truth=True,
              lower_is_better=False),
    _fraction("stopped", 5, "fraction whose own stop fired with theta within 3 deg of theta_1",
              lower_is_better=False),
    _fraction("stopped_tilted", 6, "fraction whose stop fired anywhere else (a method's own time limit included)"),
    _fraction("cut", 7, "fraction that reached T_max (stopped, stopped_tilted and cut sum to 1)"),
    _fraction("out_of_range", 8, "fraction that left [-5 deg, the training demos' largest angle + 10 deg]"),
    Metric("length_ratio", "1", "trial", "median", tolerance=0.02,
           description="median generated length over the demonstration's"),
)}


def metric(name: str) -> Metric:
    """The registered metric ``name`` (``KeyError`` naming the known ones otherwise)."""
    try:
        return METRICS[name]
    except KeyError:
        raise KeyError(f"unknown metric {name!r}; known: {', '.join(METRICS)}") from None


def report_metrics() -> tuple[str, ...]:
    """The metrics with a table in report.md, in its order."""
    return tuple(m.name for m in sorted((m for m in METRICS.values() if m.report_order is not None),
                                        key=lambda m: m.report_order))


def units() -> dict[str, str]:
    """metric -> unit, as a job record stores them."""
    return {m.name: m.unit for m in METRICS.values()}


def summarise(set_scores: dict, per_trial: dict) -> dict:
    """A job's metrics: each set metric from ``set_scores``, each trial metric's statistic
    over its values in ``per_trial`` (name -> one value per test trial).

    A metric that needs the ground truth is ``None`` (not available) where ``per_trial``
    lacks it (recorded data); any other missing metric is an error."""
    out = {}
    for m in METRICS.values():
        if m.level == "set":
            out[m.name] = float(set_scores[m.name])
        elif m.name in per_trial:
            out[m.name] = m.value(per_trial[m.name])
        elif m.needs_ground_truth:
            out[m.name] = None
        else:
            raise KeyError(f"no per-trial values of {m.name!r}")
    return out


def not_available(metrics: dict) -> list[str]:
    """The metrics of a job's ``metrics`` that are not available (``None``)."""
    return [k for k, v in metrics.items() if v is None]
