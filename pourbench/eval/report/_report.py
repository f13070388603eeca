"""``summary.csv`` (tidy, one row per job and metric) and ``report.md`` from job files."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ..._manifest import claim
from ..._utils import atomic_write_text
from ...data import DEFAULT_FOLDS, SPLITS
from ..metrics._registry import METRICS, report_metrics
from ...units import PHYSICAL_LIMIT_DEG
from ..records._records import INVALID_MARK, REFERENCE, JobRecord, config_id, contenders, label_by_config
from ..records._selection import load_comparison
from ._stats import PER_TRIAL, metric_intervals, paired_tests
from ._tables import orderings_markdown, significance_markdown, summary_markdown
from ._verdict import verdict_markdown

PER_SEED_METRICS = ("stopped", "w1_ratio", "pour_error_pct")
# every table carries an interval; jsd and ks (set-level, not bootstrapped) are in summary.csv only
REPORT_METRICS = report_metrics()


def _legend() -> str:
    """What each metric is, from the metric registry: the report's tables, then the
    metrics that are in summary.csv only."""
    shown = "; ".join(f"{m}: {METRICS[m].description}" for m in REPORT_METRICS)
    csv_only = ", ".join(f"{m.name} ({m.description})" for m in METRICS.values() if m.name not in REPORT_METRICS)
    return f"{shown}.  In summary.csv only (no interval): {csv_only}."


def summary_frame(records: list[JobRecord]) -> pd.DataFrame:
    """Tidy table of finished records: one row per (job, metric)."""
    rows = []
    for r in records:
        for metric, value in r.metrics.items():
            if value is None:  # not available (no ground truth): no row, never a number
                continue
            rows.append({"method": r.method, "config": config_id(r), "split": r.split, "fold": r.fold_name,
                         "seed": r.seed, "metric": metric, "value": value,
                         "unit": r.units.get(metric, ""), "n_test": r.n_test, "n_train": r.n_train,
                         "env": r.env, "dataset_hash": r.dataset_hash, "version": r.version,
                         "key": r.key})
    df = pd.DataFrame(rows)
    if len(df):
        df = df.sort_values(["method", "split", "fold", "seed", "metric"]).reset_index(drop=True)
    return df


def _cell(values):
    values = np.asarray(values, float)
    if values.size == 1:
        return f"{values[0]:.3g}"
    half = stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / np.sqrt(values.size)
    return f"{values.mean():.3g} ± {half:.2g}"


def _seed_intervals(records: list[JobRecord], methods: list, metric: str) -> dict:
    """``(method, seed, split) -> (value, low, high)``: each seed's own interval (the
    test-trial bootstrap, or the job's W1 bootstrap), as in the main tables."""
    out = {}
    for seed in sorted({r.seed for r in records}):
        recs = [r for r in records if r.seed == seed and r.method in methods]
        cells = metric_intervals(recs, metric)
        out.update({(m, seed, sp): v for (m, sp), v in cells.items()})
    return out


def per_seed_tables(df: pd.DataFrame, splits: list, records: list[JobRecord] | None = None) -> list[str]:
    """Markdown lines: for each method run with several seeds, its value per seed and split
    (a fold's value; the mean over folds where there are several), with each seed's
    interval where ``records`` are given."""
    multi = [m for m in dict.fromkeys(df.method) if df[df.method == m].seed.nunique() > 1]
    if not multi:
        return []
    lines = ["## per seed", "", "Methods run with several seeds: each seed's value (mean over folds where there "
             "are several) with that seed's own 95 % interval over the test trials; the spread between seeds "
             "is the variance of the method's training.", ""]
    for metric in PER_SEED_METRICS:
        seed_iv = _seed_intervals(records, multi, metric) if records else {}
        sub = df[(df.metric == metric) & df.method.isin(multi)]
        lines += [f"### {metric}", "", "| method | seed | " + " | ".join(splits) + " |",
                  "|---|---" + "|---" * len(splits) + "|"]
        for m in multi:
            for seed in sorted(sub[sub.method == m].seed.unique()):
                cells = []
                for sp in splits:
                    v = sub[(sub.method == m) & (sub.split == sp) & (sub.seed == seed)].value
                    if (m, seed, sp) in seed_iv:
                        est, lo, hi = seed_iv[m, seed, sp]
                        cells.append(f"{est:.3g} [{lo:.3g}, {hi:.3g}]")
                    else:
                        cells.append(f"{v.mean():.3g}" if len(v) else "—")
                lines.append(f"| {m} | {seed} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _unavailable(records: list[JobRecord], metric: str) -> set:
    """``(method, split)`` cells whose jobs could not measure ``metric`` (no ground truth)."""
    return {(r.method, r.split) for r in records if (r.metrics or {}).get(metric, 0) is None}


def short_cells(records: list[JobRecord], failed: list[JobRecord]) -> dict:
    """``(method, split) -> (finished, planned)`` for the cells with a failed job: their
    values average fewer seeds (or folds) than the protocol asked for, and say so."""
    done = Counter((r.method, r.split) for r in records)
    lost = Counter((r.method, r.split) for r in failed)
    return {cell: (done[cell], done[cell] + n) for cell, n in lost.items()}


def other_folds_lines(records: list[JobRecord]) -> list[str]:
    """A line naming the folds that hold out other elements than the paper's (data without
    them, or a protocol of several folds), so that a table is never read as the default's."""
    other = sorted({(r.split, r.fold_name) for r in records
                    if r.split in DEFAULT_FOLDS and tuple(r.fold) != DEFAULT_FOLDS[r.split]},
                   key=lambda k: (SPLITS.index(k[0]), k[1]))
    if not other:
        return []
    return ["", "Held out other elements than the default (" + ", ".join(
        f"{sp}: {'+'.join(DEFAULT_FOLDS[sp])}" for sp in dict.fromkeys(sp for sp, _ in other)) + "): "
        + ", ".join(f"{sp} {fold}" for sp, fold in other) + "."]


def judge_lines(records: list[JobRecord]) -> list[str]:
    """What judged the jobs' closed loops, and which metrics are not available and why."""
    lines = []
    frc = [r for r in contenders(records) if r.env == "frc"]  # the reference's redo is judged by no frc
    if frc:
        judges = {(r.split, r.fold_name): (r.extra or {}).get("judge") or {} for r in frc}
        mse = [j["frc_training_mse_lbf2"] for j in judges.values() if "frc_training_mse_lbf2" in j]
        seed = next((j["frc_seed"] for j in judges.values() if "frc_seed" in j), "?")
        lines += ["", f"Closed loop judged in the learned force environment (the paper's Alg. 2): one `frc` per "
                  f"(split, fold), {len(judges)} in all, trained with seed {seed} on that split's training trials "
                  "only and shared by every method"
                  + (f"; their training error {min(mse):.3g}-{max(mse):.3g} lbf^2" if mse else "")
                  + ".  Its force is a model's, not a measurement: a method is judged by how its rotations "
                    "look beside the demonstrations in that simulator."]
        held_out = {k: j for k, j in judges.items() if "frc_test_mse_lbf2" in j}
        if held_out:
            lines += ["", "The judge where it judges (teacher-forced error, lbf^2: the force it predicts from the "
                      "recorded rotation against the recorded force):", "",
                      "| split | fold | training trials | training error | held-out trials | held-out error | ratio |",
                      "|---|---|---|---|---|---|---|"]
            for (sp, fold), j in sorted(held_out.items(), key=lambda kv: (SPLITS.index(kv[0][0])
                                                                          if kv[0][0] in SPLITS else 99, kv[0][1])):
                lines.append(f"| {sp} | {fold} | {j['frc_trained_on']} | {j['frc_training_mse_lbf2']:.3g} | "
                             f"{j['frc_tested_on']} | {j['frc_test_mse_lbf2']:.3g} | "
                             f"{j['frc_test_mse_lbf2'] / j['frc_training_mse_lbf2']:.1f}x |")
    missing = sorted({m for r in records for m, v in (r.metrics or {}).items() if v is None},
                     key=list(METRICS).index)
    if missing:
        lines += ["", f"Not available: {', '.join(missing)}; the data has no ground truth of how much a "
                  "pour delivers (recordings), so these cells read n/a and no number stands in for them."]
    return lines


def left_out_lines(notes: Iterable[str]) -> list[str]:
    """Markdown lines naming the records of the folder that the report left out (another
    dataset or version, a newer pourbench); none where nothing was."""
    notes = list(notes)
    if not notes:
        return []
    return ["", "Left out of this report and left in place (never averaged with the records reported):", ""] + [
        f"- {text}" for text in notes]


def report_markdown(df: pd.DataFrame, failed: list[JobRecord], records: list[JobRecord] | None = None,
                    verdict: dict | None = None, notes: Iterable[str] = ()) -> str:
    """``report.md``: one table per metric (methods x splits), the per-seed tables, the
    significance section (with ``records``), then the failed jobs; with a ``verdict``
    rule (``protocols/paper.toml``), the paper's verdicts beside the rule's first;
    ``notes``: what was left out of the folder (:func:`~pourbench.eval.load_comparison`)."""
    lines = ["# pourbench report", ""]
    if len(df):
        lines.append(f"dataset {df.dataset_hash.iloc[0]}, pourbench {df.version.iloc[0]}, "
                     f"environment {', '.join(sorted(set(df.env)))}")
    lines += left_out_lines(notes)
    if len(df):
        lines += judge_lines(records or [])
        lines += other_folds_lines(records or [])
        # no wall time here: a resumed run would overwrite it with its own, and the
        # report must depend on the results alone (the command prints the time)
        short = short_cells(records or [], failed)
        lines += ["", "Cells: `value [low, high]`: the mean over the cell's seeds (and folds) and a 95 % interval "
                  "that resamples the seeds and the test trials together (2,000 resamples; the same trial draws "
                  "for every seed, method and metric of a split), the shifted percentile interval (the "
                  "percentile interval moved so that the resamples' median sits on the value; it holds its value "
                  "by construction and is cut only at the metric's range, 0 or 1).  For the W1-ratio it targets "
                  "the score expected on a test set of the split's size (benchmarks/bench_coverage.py: why, and "
                  "how often it covers).  h2, the W1-ratio's, has no self-pairs: a generator that returns the "
                  f"demonstrations scores 0.  `{REFERENCE}`: each test trial demonstrated again by the lab (the "
                  "same subject, elements and amounts; fresh style and noise), scored as a method: the level no "
                  "method can be asked to beat; a row of every table, never ranked or tested."
                  + ("  `(k of n jobs)`: a cell with failed jobs (listed at the end) averages the k that "
                     "finished." if short else "")
                  + (f"  `{INVALID_MARK}`: a method with test trials that left the physically possible "
                     f"(non-finite, or |theta| > {PHYSICAL_LIMIT_DEG:g} deg), each scored as a failed pour "
                     "(nothing poured, the cup's content spilled); its records list them (extra.invalid_trials)."
                     if any(r.method.endswith(INVALID_MARK) for r in records or []) else ""),
                  _legend(), ""]
        # the intervals and paired tests every section below uses, computed once
        intervals, tests = {}, {}
        if records:
            intervals = {m: metric_intervals(records, m) for m in REPORT_METRICS}
            tests = {m: paired_tests(records, m) for m in PER_TRIAL}
            lines += summary_markdown(records, tests)
            if verdict:
                lines += verdict_markdown(records, verdict)
        # the human reference last: a row of every table, not a method
        methods = [m for m in dict.fromkeys(df.method) if m != REFERENCE] + [REFERENCE] * (REFERENCE in set(df.method))
        splits = [s for s in SPLITS if s in set(df.split)]
        for metric in REPORT_METRICS:
            sub = df[df.metric == metric]
            boot = intervals.get(metric) or None
            lines += [f"## {metric} ({METRICS[metric].unit})", "",
                      "| method | " + " | ".join(splits) + " |", "|---" * (len(splits) + 1) + "|"]
            unavailable = _unavailable(records or [], metric)
            for m in methods:
                cells = []
                for sp in splits:
                    v = sub[(sub.method == m) & (sub.split == sp)].value
                    if not len(v) and (m, sp) in unavailable:
                        cells.append("n/a")
                    elif boot is not None and (m, sp) in boot:
                        est, lo, hi = boot[m, sp]
                        cells.append(f"{est:.3g} [{lo:.3g}, {hi:.3g}]")
                    else:
                        cells.append(_cell(v) if len(v) else "—")
                    if len(v) and (m, sp) in short:
                        cells[-1] += " ({} of {} jobs)".format(*short[m, sp])
                lines.append(f"| {m} | " + " | ".join(cells) + " |")
            lines.append("")
        lines += per_seed_tables(df, splits, records)
        if records:
            lines += orderings_markdown(records, intervals, tests)
            lines += significance_markdown(records, tests)
    if failed:
        lines += ["## failed jobs", ""]
        for r in failed:
            lines.append(f"- {r.method} / {r.split} / {r.fold_name} / seed {r.seed}: {r.error}")
    return "\n".join(lines) + "\n"


def write_outputs(out_dir: str | PathLike, paths: Iterable[str | PathLike], verdict: dict | None = None,
                  dataset_hash: str | None = None, version: str | None = None) -> list[JobRecord]:
    """Write ``summary.csv`` and ``report.md`` of the results folder ``out_dir`` from the
    job files ``paths`` (with the ``verdict`` section where the run's protocol has a rule).

    One comparison only (:func:`~pourbench.eval.load_comparison`): the records of
    ``paths`` of ``dataset_hash`` (default: the one ``out_dir/run.toml`` records, a run's
    own; else the dataset with the most records) and ``version`` (default: its newest not
    newer than this pourbench), each configuration of a label apart; the report names
    every record of another comparison among ``paths`` or in the folder.  Returns the
    finished records reported."""
    sel = load_comparison(out_dir, paths, dataset_hash, version)
    labelled = label_by_config(sel.records + sel.failed)
    ok, failed = [r for r in labelled if r.ok], [r for r in labelled if not r.ok]
    df = summary_frame(ok)
    out_dir = Path(out_dir)
    atomic_write_text(claim(out_dir / "summary.csv"), df.to_csv(index=False))
    atomic_write_text(claim(out_dir / "report.md"), report_markdown(df, failed, ok, verdict, sel.notes))
    return ok


def time_breakdown(records: list[JobRecord], phases: dict | None = None) -> str:
    """Where a run's time went, as Markdown: the jobs' phases summed per method (CPU
    seconds of the workers, from the job files' ``timing``) and the parent's own steps
    (wall).  The columns are the phases the job files record; a job that lacks one
    (written by an older version) counts that time as "other".
    """
    columns = list(dict.fromkeys(k for r in records for k in r.timing))
    rows = []
    for r in records:
        wall = float(r.wall_s)
        parts = {k: float(r.timing.get(k, 0.0)) for k in columns}
        rows.append({"method": r.method, **parts, "other_s": max(wall - sum(parts.values()), 0.0),
                     "total_s": wall})
    lines = ["# where the time went", ""]
    if rows:
        df = pd.DataFrame(rows).groupby("method").sum().sort_values("total_s", ascending=False)
        grand = df.total_s.sum()
        cols = columns + ["other_s", "total_s"]
        lines += ["Jobs (seconds summed over each method's jobs; 'other' is loading, the split and "
                  "writing the result):", "",
                  "| method | " + " | ".join(c[:-2] for c in cols) + " | share |",
                  "|---|" + "---|" * (len(cols) + 1)]
        for name, row in df.iterrows():
            lines.append(f"| {name} | " + " | ".join(f"{row[c]:.2f}" for c in cols)
                         + f" | {row.total_s / grand:.0%} |")
        tot = df.sum()
        lines.append("| all | " + " | ".join(f"{tot[c]:.2f}" for c in cols) + " | 100% |")
    if phases:
        lines += ["", "Parent process (wall seconds): " + ", ".join(
            f"{k[:-2].replace('_', ' ')} {v:.1f}" for k, v in phases.items())]
    return "\n".join(lines) + "\n"
