"""Does a run reproduce another?  Per metric, the largest difference and its tolerance.

Job files of the two results directories are matched on (method, split, fold, seed).
On one machine every computation is deterministic for its seeds, so the values agree
exactly; on another CPU, floating point can move a closed-loop rollout (most of all the
LSTM's, whose closed loop amplifies the last bits of its inputs), so each metric has a
stated absolute tolerance (:data:`TOLERANCES`, in the metric's unit).  A value within its
tolerance reproduces; the count of exact matches is reported beside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike

import numpy as np
import pandas as pd

from ._records import job_files, load_records
from ._report import summary_frame

TOLERANCES = {
    "w1": 0.1, "w1_ratio": 0.05, "jsd": 0.02, "ks": 0.02, "paired_dtw": 0.05,  # deg or unitless
    "pour_error_ml": 1.0, "pour_error_pct": 0.5, "spill_ml": 0.5,  # mL, %
    "success": 0.05, "stopped": 0.05, "stopped_tilted": 0.05, "cut": 0.05, "out_of_range": 0.05,
    "length_ratio": 0.02,
}
DEFAULT_TOLERANCE = 1e-9
KEYS = ["method", "split", "fold", "seed", "metric"]


@dataclass
class Comparison:
    table: pd.DataFrame  # metric, n, exact, max_abs_diff, tolerance, within
    missing: list  # (method, split, fold, seed) in the reference but not in the run
    extra: list  # in the run but not in the reference

    @property
    def reproduces(self) -> bool:
        return not self.missing and bool(self.table.within.all())

    def summary_line(self) -> str:
        n, exact = int(self.table.n.sum()), int(self.table.exact.sum())
        if self.reproduces:
            return f"reproduces the committed results ({n} values: {exact} exactly, all within tolerance)"
        parts = []
        if self.missing:
            parts.append(f"{len(self.missing)} job(s) of the reference are missing")
        bad = self.table[~self.table.within]
        parts += [f"{r.metric} differs by {r.max_abs_diff:.3g} (tolerance {r.tolerance:g})" for r in bad.itertuples()]
        return "does not reproduce: " + "; ".join(parts)

    def to_markdown(self) -> str:
        lines = ["| metric | values | exact | largest difference | tolerance | within |", "|---|---|---|---|---|---|"]
        for r in self.table.itertuples():
            lines.append(f"| {r.metric} | {r.n} | {r.exact} | {r.max_abs_diff:.3g} | {r.tolerance:g} | "
                         f"{'yes' if r.within else 'NO'} |")
        return "\n".join(lines)


def compare_results(run_dir: str | PathLike, reference_dir: str | PathLike) -> Comparison:
    """Compare the finished jobs of ``run_dir`` with those of ``reference_dir``."""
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
    rows = []
    for metric, g in m.groupby("metric", sort=False):
        tol = TOLERANCES.get(metric, DEFAULT_TOLERANCE)
        worst = float(np.nanmax(g["diff"].to_numpy())) if len(g) else 0.0
        rows.append({"metric": metric, "n": len(g), "exact": int((g["diff"] == 0).sum()), "max_abs_diff": worst,
                     "tolerance": tol, "within": bool(worst <= tol)})
    return Comparison(pd.DataFrame(rows), sorted(ref_jobs - run_jobs), sorted(run_jobs - ref_jobs))
