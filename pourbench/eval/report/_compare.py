"""Does a run reproduce another?  Per metric, the largest difference and its tolerance.

Job files of the two results directories are matched on (method label, configuration,
split, fold, seed): records of another configuration of the same method never match.
Every value beyond its tolerance is named (method label, split, fold, seed, metric, both
values), and so is any difference of the two runs' setups (dataset, environment, version).
On one machine every computation is deterministic for its seeds, so the values agree
exactly; on another CPU, floating point can move a closed-loop rollout (most of all the
LSTM's, whose closed loop amplifies the last bits of its inputs), so each metric has a
stated absolute tolerance (:data:`TOLERANCES`, in the metric's unit).  A value within its
tolerance reproduces; the count of exact matches is reported beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from os import PathLike

import numpy as np
import pandas as pd

from ..metrics import METRICS
from ..records import job_files, load_records
from ._report import summary_frame

TOLERANCES = {m.name: m.tolerance for m in METRICS.values()}  # the registry's
DEFAULT_TOLERANCE = 1e-9
KEYS = ["method", "config", "split", "fold", "seed", "metric"]


@dataclass
class Comparison:
    table: pd.DataFrame  # metric, n, exact, max_abs_diff, tolerance, within
    missing: list  # (method, split, fold, seed) in the reference but not in the run
    extra: list  # in the run but not in the reference
    reference: str = "the reference"  # its path, as the summary names it
    common_only: bool = False  # judged on the jobs both hold (a partial run)
    cells: list = field(default_factory=list)  # every value beyond its tolerance: dicts, worst first
    differences: list = field(default_factory=list)  # what differs between the two runs' setups (data, env)
    run: str = "the run"

    @property
    def reproduces(self) -> bool:
        return (self.common_only or not self.missing) and bool(len(self.table)) and bool(self.table.within.all())

    def summary_line(self) -> str:
        n = int(self.table.n.sum()) if len(self.table) else 0
        exact = int(self.table.exact.sum()) if len(self.table) else 0
        if self.reproduces:
            part = f", on the {n} values of the jobs both hold" if self.common_only and self.missing else ""
            return f"reproduces {self.reference} ({n} values: {exact} exactly, all within tolerance{part})"
        parts = []
        if not len(self.table):
            parts.append(f"no job in common with {self.reference}")
        if self.missing and not self.common_only:
            parts.append(f"{len(self.missing)} job(s) of {self.reference} are missing from {self.run}")
        bad = self.table[~self.table.within] if len(self.table) else self.table
        parts += [f"{r.metric} differs by {r.max_abs_diff:.3g} (tolerance {r.tolerance:g})" for r in bad.itertuples()]
        return "does not reproduce: " + "; ".join(parts)

    def to_markdown(self) -> str:
        lines = ["| metric | values | exact | largest difference | tolerance | within |", "|---|---|---|---|---|---|"]
        for r in self.table.itertuples():
            lines.append(f"| {r.metric} | {r.n} | {r.exact} | {r.max_abs_diff:.3g} | {r.tolerance:g} | "
                         f"{'yes' if r.within else 'NO'} |")
        if self.differences:
            lines += ["", "Setups differ: " + "; ".join(self.differences)]
        if self.cells:
            lines += ["", f"Values beyond their tolerance ({len(self.cells)}; {self.run} against {self.reference}):",
                      "", "| method | split | fold | seed | metric | run | reference | difference |",
                      "|---|---|---|---|---|---|---|---|"]
            for c in self.cells:
                lines.append(f"| {c['method']} | {c['split']} | {c['fold']} | {c['seed']} | {c['metric']} | "
                             f"{_fmt(c['run'])} | {_fmt(c['reference'])} | {_fmt(c['diff'])} |")
        return "\n".join(lines)


def _fmt(v) -> str:
    return "n/a" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.6g}"


def _setup_differences(run: pd.DataFrame, ref: pd.DataFrame, run_dir, reference_dir) -> list[str]:
    """The columns of the two runs' job tables that should agree for a comparison to mean
    anything (the data, the environment, the version), where they do not."""
    out = []
    for column, what in (("dataset_hash", "dataset"), ("env", "environment"), ("version", "pourbench version")):
        a, b = sorted(set(run[column])), sorted(set(ref[column]))
        if a != b:
            out.append(f"{what} {', '.join(map(str, a))} in {run_dir} against {', '.join(map(str, b))} in "
                       f"{reference_dir}")
    return out


def compare_results(run_dir: str | PathLike, reference_dir: str | PathLike, common_only: bool = False) -> Comparison:
    """Compare the finished jobs of ``run_dir`` with those of ``reference_dir``
    (``common_only``: judge only the jobs both hold, for a run of part of the reference)."""
    run = summary_frame(load_records(job_files(run_dir))[0])
    ref = summary_frame(load_records(job_files(reference_dir))[0])
    if not len(ref):
        raise ValueError(f"no finished job files in {reference_dir}/jobs")
    if not len(run):
        raise ValueError(f"no finished job files in {run_dir}/jobs")
    jobs = KEYS[:-1]
    run_jobs = set(map(tuple, run[jobs].drop_duplicates().to_numpy().tolist()))
    ref_jobs = set(map(tuple, ref[jobs].drop_duplicates().to_numpy().tolist()))
    m = ref.merge(run, on=KEYS, suffixes=("_ref", "_run"))
    m["diff"] = (m.value_run - m.value_ref).abs()
    m.loc[m.value_run.isna() & m.value_ref.isna(), "diff"] = 0.0
    m["tolerance"] = [TOLERANCES.get(k, DEFAULT_TOLERANCE) for k in m.metric]
    rows = []
    for metric, g in m.groupby("metric", sort=False):
        tol = TOLERANCES.get(metric, DEFAULT_TOLERANCE)
        worst = float(np.nanmax(g["diff"].to_numpy())) if len(g) else 0.0
        rows.append({"metric": metric, "n": len(g), "exact": int((g["diff"] == 0).sum()), "max_abs_diff": worst,
                     "tolerance": tol, "within": bool(worst <= tol)})
    table = pd.DataFrame(rows, columns=["metric", "n", "exact", "max_abs_diff", "tolerance", "within"])
    beyond = m[~(m["diff"] <= m["tolerance"])].sort_values("diff", ascending=False)
    cells = [{"method": r.method, "split": r.split, "fold": r.fold, "seed": int(r.seed), "metric": r.metric,
              "run": r.value_run, "reference": r.value_ref, "diff": r.diff} for r in beyond.itertuples()]
    return Comparison(table, sorted(ref_jobs - run_jobs), sorted(run_jobs - ref_jobs), str(reference_dir), common_only,
                      cells, _setup_differences(run, ref, run_dir, reference_dir), str(run_dir))
