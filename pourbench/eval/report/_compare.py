"""Does a run reproduce another?  Per method, what was promised and whether it held.

Job files of the two results directories are matched on (method label, configuration,
split, fold, seed): records of another configuration of the same method never match.
What a method's values promise on another machine is its tag ``values_across_cpus``:

* ``"exact"`` (every method without torch): the same values on every x86-64 CPU with AVX2
  and FMA (pourbench's transcendental functions are the C library's; numpy, numba and
  OpenBLAS are pinned to their AVX2 kernels: :mod:`pourbench._cpu`), compared within
  :data:`EXACT_RTOL` relative because the fits call LAPACK (least squares, Cholesky,
  eigendecompositions), whose kernels may round another way under another BLAS;
* ``"tolerance"`` (the torch methods): each metric within its absolute tolerance, stated in
  the metric registry before any cross-CPU run (:data:`TOLERANCES`) and never widened
  after one.  torch's GEMMs are MKL's, whose code path on a CPU of another vendor or
  generation no switch of torch's or MKL's pins (``pourbench._cpu.TORCH_SWITCHES``).

A method reproduces when every one of its values keeps its promise; the run reproduces
when every method does and no job is missing.  Every value that breaks its promise is
named (method label, split, fold, seed, metric, both values), and so is any difference
of the two runs' setups (dataset, environment, version).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd

from ..metrics._registry import METRICS
from ..records._selection import load_comparison
from ._report import summary_frame

TOLERANCES = {m.name: m.tolerance for m in METRICS.values()}  # the registry's
DEFAULT_TOLERANCE = 1e-9
EXACT_RTOL = 1e-9
KEYS = ["method", "config", "split", "fold", "seed", "metric"]


def values_promise(method_name: str) -> str:
    """A registered method's ``values_across_cpus`` tag; ``"exact"`` for one this
    installation does not know (the strict promise)."""
    from ...methods import get_method_class

    try:
        return get_method_class(method_name).get_tag("values_across_cpus")
    except (KeyError, ValueError, ImportError):
        return "exact"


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
    # per method label: promise ("exact" / "tolerance"), values, exact, kept (bool)
    methods: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=["method", "promise", "n", "exact",
                                                                                 "kept"]))
    notes: list = field(default_factory=list)  # per folder, the records of another comparison left out

    @property
    def reproduces(self) -> bool:
        return (self.common_only or not self.missing) and bool(len(self.table)) and bool(self.table.within.all())

    def _promised(self, promise: str) -> str:
        g = self.methods[self.methods.promise == promise]
        if not len(g):
            return ""
        what = f"within {EXACT_RTOL:g} relative" if promise == "exact" else "within each metric's tolerance"
        return f"{', '.join(g.method)}: {int(g.n.sum())} values, {int(g.exact.sum())} exactly, {what}"

    def summary_line(self) -> str:
        n = int(self.table.n.sum()) if len(self.table) else 0
        if self.reproduces:
            part = f", on the {n} values of the jobs both hold" if self.common_only and self.missing else ""
            kept = "; ".join(p for p in (self._promised("exact"), self._promised("tolerance")) if p)
            return f"reproduces {self.reference}{part} ({kept})"
        parts = []
        if not len(self.table):
            parts.append(f"no job in common with {self.reference}")
        if self.missing and not self.common_only:
            parts.append(f"{len(self.missing)} job(s) of {self.reference} are missing from {self.run}")
        for r in self.methods[~self.methods.kept.astype(bool)].itertuples():
            promise = f"exact to {EXACT_RTOL:g} relative" if r.promise == "exact" else "within its tolerances"
            worst = [c for c in self.cells if c["method"] == r.method][:3]
            parts.append(f"{r.method} NOT reproduced (promised {promise}; "
                         + ", ".join(f"{c['metric']} differs by {c['diff']:.3g}" for c in worst) + ")")
        return "does not reproduce: " + "; ".join(parts)

    def to_markdown(self) -> str:
        lines = ["| method | promise | values | exact | kept |", "|---|---|---|---|---|"]
        for r in self.methods.itertuples():
            promise = f"exact ({EXACT_RTOL:g} relative)" if r.promise == "exact" else "tolerance"
            lines.append(f"| {r.method} | {promise} | {r.n} | {r.exact} | {'yes' if r.kept else 'NOT reproduced'} |")
        lines += ["", "| promise | metric | values | exact | largest difference | tolerance | within |",
                  "|---|---|---|---|---|---|---|"]
        for r in self.table.itertuples():
            tol = f"{EXACT_RTOL:g} rel" if r.promise == "exact" else f"{r.tolerance:g}"
            lines.append(f"| {r.promise} | {r.metric} | {r.n} | {r.exact} | {r.max_abs_diff:.3g} | {tol} | "
                         f"{'yes' if r.within else 'NO'} |")
        if self.differences:
            lines += ["", "Setups differ: " + "; ".join(self.differences)]
        if self.cells:
            lines += ["", f"Values that break their promise ({len(self.cells)}; {self.run} against {self.reference}):",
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
    (``common_only``: judge only the jobs both hold, for a run of part of the reference).
    Each folder gives one comparison (:func:`~pourbench.eval.load_comparison`:
    one dataset and version); what either left out is in :attr:`Comparison.notes`,
    each note led by its folder, the first saying so where both name one folder."""
    same = Path(run_dir).resolve() == Path(reference_dir).resolve()
    run_sel = load_comparison(run_dir)
    ref_sel = run_sel if same else load_comparison(reference_dir)
    run_records, ref_records = run_sel.records, ref_sel.records
    run, ref = summary_frame(run_records), summary_frame(ref_records)
    # a label's registered method (a run-file variant is labelled by its own name)
    registered = {r.method: (r.config or {}).get("method", r.method) for r in [*ref_records, *run_records]}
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
    promises = {label: values_promise(name) for label, name in registered.items()}
    m["promise"] = [promises[label] for label in m.method]
    scale = np.maximum(m.value_run.abs(), m.value_ref.abs()).fillna(0.0)
    m["kept"] = np.where(m.promise == "exact", m["diff"] <= EXACT_RTOL * scale, m["diff"] <= m["tolerance"])
    rows = []
    for (promise, metric), g in m.groupby(["promise", "metric"], sort=False):
        rows.append({"promise": promise, "metric": metric, "n": len(g), "exact": int((g["diff"] == 0).sum()),
                     "max_abs_diff": float(np.nanmax(g["diff"].to_numpy())) if len(g) else 0.0,
                     "tolerance": TOLERANCES.get(metric, DEFAULT_TOLERANCE), "within": bool(g.kept.all())})
    table = pd.DataFrame(rows, columns=["promise", "metric", "n", "exact", "max_abs_diff", "tolerance", "within"])
    methods = pd.DataFrame([{"method": label, "promise": g.promise.iloc[0], "n": len(g),
                             "exact": int((g["diff"] == 0).sum()), "kept": bool(g.kept.all())}
                            for label, g in m.groupby("method", sort=True)],
                           columns=["method", "promise", "n", "exact", "kept"])
    beyond = m[~m.kept.astype(bool)].sort_values("diff", ascending=False)
    cells = [{"method": r.method, "split": r.split, "fold": r.fold, "seed": int(r.seed), "metric": r.metric,
              "run": r.value_run, "reference": r.value_ref, "diff": r.diff} for r in beyond.itertuples()]
    differences = _setup_differences(run, ref, run_dir, reference_dir)
    for records, where in ((run_records, run_dir), (ref_records, reference_dir)):
        native = sorted({r.method for r in records if ((r.extra or {}).get("cpu") or {}).get("numpy_avx512")})
        if native:
            differences.append(f"{', '.join(native)} in {where} ran numpy's AVX-512 kernels (POURBENCH_NATIVE_CPU, "
                               "or numpy loaded before pourbench): the exact promise assumes the AVX2 ones")
    notes = [f"comparing a folder with itself ({run_dir}): every value matches by construction"] if same else []
    folders = [(run_dir, run_sel)] + ([] if same else [(reference_dir, ref_sel)])
    notes += [f"{where}: {text}" for where, sel in folders for text in sel.notes]
    return Comparison(table, sorted(ref_jobs - run_jobs), sorted(run_jobs - ref_jobs), str(reference_dir), common_only,
                      cells, differences, str(run_dir), methods, notes)
