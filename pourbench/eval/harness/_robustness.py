"""``pourbench robustness``: the same protocol on several lab draws (the rank agreement
itself is computed from records, in :mod:`pourbench.eval.report`)."""

from __future__ import annotations

from pathlib import Path

from ..._manifest import claim
from ..._utils import atomic_write_text
from ..records._records import load_records
from ..report._agreement import plot_rank_agreement, rank_agreement, robustness_markdown
from ._run import run_benchmark


def run_robustness(lab_seeds, out_dir, metrics=("w1_ratio", "pour_error_pct"), figures_dir=None,
                   datasets: dict | None = None, reuse: dict | None = None, **run_kwargs) -> dict:
    """Run the benchmark once per lab seed into ``out_dir/lab-<seed>`` (resumable) and
    write ``out_dir/robustness.md`` (a section per metric, the first the headline);
    returns ``metric -> rank_agreement result``.  With ``figures_dir``, one rank plot per
    metric, ``robustness_<metric>.png``.  ``datasets`` (draw -> dataset file) compares
    recorded datasets instead of synthetic labs (e.g. two recording sessions); its keys
    then name the draws.  ``reuse`` (draw -> results folders): finished records of that
    draw's jobs that already exist elsewhere (e.g. ``{0: ["results/default"]}``) are
    referred to, not recomputed or copied; ``run_kwargs`` go to :func:`run_benchmark`
    (``config``, ``jobs``, ``progress``)."""

    if isinstance(metrics, str):
        metrics = (metrics,)
    out = Path(out_dir)
    runs = {}
    for seed in (list(datasets) if datasets is not None else lab_seeds):
        d = out / f"lab-{seed}"
        where = tuple((reuse or {}).get(seed, ()))
        if datasets is not None:
            report = run_benchmark(out_dir=d, data=datasets[seed], reuse=where, **run_kwargs)
        else:
            report = run_benchmark(out_dir=d, data_seed=seed, reuse=where, **run_kwargs)
        runs[seed] = load_records(report.record_paths())[0]
    results = {m: rank_agreement(runs, m) for m in dict.fromkeys(metrics)}
    atomic_write_text(claim(out / "robustness.md"), "\n".join(robustness_markdown(r) for r in results.values()))
    if figures_dir is not None:
        Path(figures_dir).mkdir(parents=True, exist_ok=True)
        for m, r in results.items():
            if r["per_split"]:
                plot_rank_agreement(r, Path(figures_dir) / f"robustness_{m}.png")
    return results
