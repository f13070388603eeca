"""Which differences between methods are real: intervals, paired tests, ranks (from job records).

Everything here is computed from the job records alone (the per-trial values every job
stores), so it can be redrawn for any results directory without rerunning a job.

* **Cell intervals** (:func:`cell_intervals`, :func:`w1_intervals`): a cell (method,
  split) is k seeds crossed with n test trials, so a resample draws both: the seeds with
  replacement (deviations scaled by sqrt(k/(k-1))) and the trials with replacement, the
  same trial draws for every seed, method and metric of the (split, fold)
  (:func:`~pourbench.eval.metrics._bootstrap.resample_counts`, 2,000 resamples); the resample's
  value is the mean over the drawn seeds of each seed's statistic on the drawn trials
  (:mod:`pourbench.eval.metrics._intervals`).  The per-trial metrics (median absolute
  pour error, median paired DTW, the means of spill, success and the rollout endings)
  are resampled here from the records' per-trial values; the W1-ratio needs the DTW
  matrices, so each job computes its replicates on the shared trial draws and records
  them (``extra["bootstrap"]``), and here they are combined over seeds.  Every cell gets
  the shifted percentile interval, which holds its estimate by construction (for the
  W1-ratio it targets the score's expected value at the split's n;
  ``benchmarks/bench_coverage.py`` measures why, against BCa).  Folds of a split are
  averaged (their resamples are independent).  No interval is widened, and none is cut
  except at the ends of its metric's range.
* **Paired tests per split** (:func:`paired_tests`): for every pair of methods, the
  Wilcoxon signed-rank test on the per-trial values (each trial's mean over seeds),
  Holm's correction over the pairs of the split.
* **Ranks over splits** (:func:`rank_test`): each block is a (split, fold); a method's
  value in a block is its mean over seeds; ranks within blocks (1 = best), average
  ranks, the Friedman test and the Nemenyi critical difference (Demšar 2006).  The
  blocks are not independent samples: the splits share trials (a trial is in the test
  set of several splits) and the training sets overlap, so the Friedman p-value is
  optimistic; read it as a summary, and the per-split paired tests as the evidence.
"""

from __future__ import annotations

import functools
import itertools
from collections import defaultdict

import numpy as np
from scipy import stats

from ...data import SPLITS
from ..metrics._bootstrap import N_BOOT, resample_counts, resample_key
from ..metrics._intervals import combine_seeds, seed_counts, shifted_percentile_interval, statistic_replicates
from ..metrics._registry import METRICS
from ..records._records import REFERENCE, JobRecord, contenders, with_metric

# the paired tests' metrics, and those whose cells get the test-trial bootstrap (the registry says)
PER_TRIAL = tuple(m.name for m in METRICS.values() if m.paired_test)
TRIAL_BOOTSTRAP = tuple(m.name for m in METRICS.values() if m.interval == "trial_bootstrap")
ALPHA = 0.05
# Studentised range / sqrt(2) at alpha 0.05 for k = 2..10 methods (Demšar 2006, table 5)
NEMENYI_Q05 = {2: 1.960, 3: 2.343, 4: 2.569, 5: 2.728, 6: 2.850, 7: 2.949, 8: 3.031, 9: 3.102, 10: 3.164,
               11: 3.219, 12: 3.268}


def _per_trial(rec: JobRecord, metric: str) -> np.ndarray:
    return METRICS[metric].trial_values(rec.per_trial[metric])


def _grouped(records):
    """(method, split, fold) -> {seed: record}."""
    out = defaultdict(dict)
    for r in records:
        out[r.method, r.split, r.fold_name][r.seed] = r
    return out


def _pool_folds(parts: list[tuple[float, np.ndarray]]) -> tuple[float, np.ndarray]:
    """A cell's (estimate, replicates) from its folds': the mean over folds (their trial
    resamples are independent)."""
    return float(np.mean([p[0] for p in parts])), np.mean([p[1] for p in parts], axis=0)


@functools.lru_cache(maxsize=32)
def _shared_counts(n: int, n_boot: int, key: int) -> np.ndarray:
    """The trial resamples of a (split, fold), drawn once for every method and metric of a report."""
    counts = resample_counts(n, n_boot, key)
    if n < np.iinfo(np.int16).max:  # the same counts, in the smallest type that holds them (faster to sort by)
        counts = counts.astype(np.int16)
    counts.flags.writeable = False
    return counts


def _cell_replicates(values: np.ndarray, split_name: str, fold: tuple, statistic: str, n_boot: int):
    """(estimate, replicates) of one (method, split, fold) from its per-trial values
    ``(n_seeds, n_trials)``: seeds and trials resampled together."""
    n = values.shape[1]
    key = resample_key(split_name, fold)
    counts = _shared_counts(n, n_boot, key)
    per_seed = np.array([statistic_replicates(v, counts, statistic) for v in values])
    reps = combine_seeds(per_seed, seed_counts(values.shape[0], n_boot, key))
    est = float(np.mean([np.mean(v) if statistic == "mean" else np.median(v) for v in values]))
    return est, reps


def cell_intervals(records: list[JobRecord], metric: str, n_boot: int = N_BOOT) -> dict:
    """``(method, split) -> (estimate, low, high)`` of a per-trial ``metric`` (one of
    ``TRIAL_BOOTSTRAP``): the estimate is the mean over the cell's seeds (and folds) of
    the statistic; the interval the shifted percentile interval of seeds and trials
    resampled together (see the module docstring), within the metric's range."""
    records = with_metric(records, metric)
    statistic = "mean" if METRICS[metric].mean_statistic else "median"
    by_cell = defaultdict(list)
    for (m, sp, _), seeds in _grouped(records).items():
        recs = [r for _, r in sorted(seeds.items())]
        values = np.array([_per_trial(r, metric) for r in recs])
        by_cell[m, sp].append(_cell_replicates(values, sp, tuple(recs[0].fold), statistic, n_boot))
    top = 1.0 if METRICS[metric].fraction else np.inf
    out = {}
    for key, parts in by_cell.items():
        est, reps = _pool_folds(parts)
        out[key] = (est, *shifted_percentile_interval(est, reps, ALPHA, bounds=(0.0, top)))
    return out


def job_w1_bootstrap(record: JobRecord) -> np.ndarray | None:
    """A job's recorded W1-ratio replicates (None where the record has none: written
    before 0.6.0)."""
    boot = ((record.extra or {}).get("bootstrap") or {}).get("w1_ratio")
    if not boot:
        return None
    return np.array([np.nan if x is None else x for x in boot["replicates"]], float)


def w1_interval(estimate: float, replicates) -> tuple[float, float]:
    """The W1-ratio's interval from its replicates: the shifted percentile interval, cut at 0."""
    return shifted_percentile_interval(estimate, replicates, ALPHA, bounds=(0.0, np.inf))


def w1_intervals(records: list[JobRecord]) -> dict:
    """``(method, split) -> (W1-ratio, low, high)``: the mean over the cell's seeds (and
    folds), and the interval of the jobs' recorded replicates combined over seeds (see
    the module docstring); cells with a record without replicates are left out."""
    by_cell = defaultdict(list)
    incomplete = set()
    for (m, sp, _), seeds in _grouped(records).items():
        recs = [r for _, r in sorted(seeds.items())]
        boots = [job_w1_bootstrap(r) for r in recs]
        if any(b is None for b in boots):
            incomplete.add((m, sp))
            continue
        key = resample_key(sp, tuple(recs[0].fold))
        reps = combine_seeds(np.array(boots), seed_counts(len(recs), boots[0].size, key))
        by_cell[m, sp].append((float(np.mean([r.metrics["w1_ratio"] for r in recs])), reps))
    out = {}
    for key, parts in by_cell.items():
        if key not in incomplete:
            est, reps = _pool_folds(parts)
            out[key] = (est, *w1_interval(est, reps))
    return out


def metric_intervals(records: list[JobRecord], metric: str) -> dict:
    """``(method, split) -> (value, low, high)`` for any metric that has intervals
    (:func:`w1_intervals` or :func:`cell_intervals`); ``{}`` for one that has none."""
    kind = METRICS[metric].interval
    if kind == "w1_bootstrap":
        return w1_intervals(records)
    return cell_intervals(records, metric) if kind == "trial_bootstrap" else {}


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjusted p-values (same order as given)."""
    p = np.asarray(p_values, float)
    order = np.argsort(p, kind="stable")
    m = p.size
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, (m - rank) * p[i])
        adj[i] = min(1.0, running)
    return adj


#: where scipy's ``wilcoxon`` (method ``"auto"``) turns to an exact permutation test: ties or
#: zeros among at most this many differences (2**13 sign flips are below its 9,999 resamples)
PERMUTATION_MAX_N = 13


def _zsplit_rank_sum(d: np.ndarray, axis: int = -1) -> np.ndarray:
    """The signed-rank statistic with zeros split: the ranks of ``|d|`` (ties averaged) summed
    over the positive differences, plus half the ranks of the zero ones."""
    d = np.moveaxis(d, axis, -1)
    r = stats.rankdata(np.abs(d), method="average", axis=-1)
    return (r * (d > 0)).sum(-1) + (r * (d == 0)).sum(-1) / 2


def signed_rank_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of the paired differences ``d (n,)``, zeros
    split: ``scipy.stats.wilcoxon(d, zero_method="zsplit").pvalue``, the same value.

    Where scipy takes its exact permutation path (ties or zeros, n <= 13) the statistic goes
    to ``scipy.stats.permutation_test`` vectorised: scipy's own ``wilcoxon`` hands it there
    one sign flip at a time (``apply_along_axis``), 4 s for each such pair, two thirds of the
    report's statistics on ``results/default``.  ``tests/test_stats.py`` holds the two equal.
    """
    d = np.asarray(d, float)
    if d.size <= PERMUTATION_MAX_N and ((d == 0).any() or np.unique(np.abs(d)).size < d.size):
        return float(stats.permutation_test((d,), _zsplit_rank_sum, vectorized=True, permutation_type="samples",
                                            alternative="two-sided", axis=-1).pvalue)
    return float(stats.wilcoxon(d, zero_method="zsplit").pvalue)


def paired_tests(records: list[JobRecord], metric: str) -> list[dict]:
    """Per split and pair of methods: Wilcoxon signed-rank on per-trial values, Holm-adjusted
    within the split.  Rows: split, a, b, median difference (a - b), p, p_holm, significant.
    The human reference takes no part (it is not a method)."""
    records = with_metric(contenders(records), metric)
    groups = _grouped(records)
    per = defaultdict(dict)  # split -> method -> (trial ids, values)
    for (m, sp, fold), seeds in groups.items():
        recs = [r for _, r in sorted(seeds.items())]
        vals = np.mean([_per_trial(r, metric) for r in recs], axis=0)
        ids = [f"{fold}/{t}" for t in recs[0].per_trial["trial_id"]]
        prev = per[sp].get(m, ([], []))
        per[sp][m] = (prev[0] + ids, list(prev[1]) + list(vals))
    rows = []
    for sp in [s for s in SPLITS if s in per]:
        methods = sorted(per[sp])
        block = []
        for a, b in itertools.combinations(methods, 2):
            ia, va = per[sp][a]
            ib, vb = per[sp][b]
            common = sorted(set(ia) & set(ib))
            xa = np.array([va[ia.index(t)] for t in common])
            xb = np.array([vb[ib.index(t)] for t in common])
            d = xa - xb
            p = 1.0 if np.allclose(d, 0) else signed_rank_p(d)
            block.append({"split": sp, "a": a, "b": b, "n": len(common), "median_diff": float(np.median(d)),
                          "p": p})
        for row, adj in zip(block, holm([r["p"] for r in block]) if block else []):
            row["p_holm"] = float(adj)
            row["significant"] = bool(adj < ALPHA)
        rows += block
    return rows


def rank_test(records: list[JobRecord], metric: str, lower_is_better: bool = True) -> dict:
    """Average ranks over (split, fold) blocks, Friedman test, Nemenyi critical difference.

    Only methods present in every block take part.  Returns ``methods``, ``avg_rank``
    (same order), ``n_blocks``, ``friedman_p``, ``cd`` and ``cliques`` (groups of methods
    whose average ranks differ by less than ``cd``).  The human reference is not ranked.
    """
    records = with_metric(contenders(records), metric)
    vals = defaultdict(dict)
    for r in records:
        vals[r.split, r.fold_name].setdefault(r.method, []).append(r.metrics[metric])
    blocks = sorted(vals)
    methods = sorted(set.intersection(*(set(vals[b]) for b in blocks))) if blocks else []
    if len(methods) < 2 or len(blocks) < 2:
        return {"methods": methods, "avg_rank": [], "n_blocks": len(blocks), "friedman_p": float("nan"),
                "cd": float("nan"), "cliques": []}
    X = np.array([[np.mean(vals[b][m]) for m in methods] for b in blocks])
    ranks = stats.rankdata(X if lower_is_better else -X, axis=1)
    avg = ranks.mean(0)
    k, n = len(methods), len(blocks)
    try:
        p = float(stats.friedmanchisquare(*X.T).pvalue) if k >= 3 else float("nan")
    except ValueError:
        p = float("nan")
    q = NEMENYI_Q05.get(k)
    cd = float(q * np.sqrt(k * (k + 1) / (6 * n))) if q else float("nan")
    order = np.argsort(avg, kind="stable")
    cliques = []
    for i in range(k):
        members = [methods[j] for j in order if avg[order[i]] <= avg[j] < avg[order[i]] + cd]
        if len(members) > 1 and not any(set(members) <= set(c) for c in cliques):
            cliques.append(members)
    return {"methods": methods, "avg_rank": avg.tolist(), "n_blocks": n, "friedman_p": p, "cd": cd,
            "cliques": cliques}


def rank_dominance(result: dict) -> list[tuple[list[str], list[str]]]:
    """The differences :func:`rank_test` resolves: ``(better, worse)`` groups such that
    every method of ``better`` has an average rank lower than every method of ``worse``
    by more than the critical difference (methods that beat the same set are grouped)."""
    methods, avg, cd = result["methods"], np.asarray(result["avg_rank"], float), result["cd"]
    if not len(avg) or not np.isfinite(cd):
        return []
    groups: dict[tuple, list[str]] = {}
    for i in np.argsort(avg, kind="stable"):
        beaten = tuple(methods[j] for j in np.argsort(avg, kind="stable") if avg[j] - avg[i] > cd)
        if beaten:
            groups.setdefault(beaten, []).append(methods[i])
    return [(better, list(worse)) for worse, better in groups.items()]


def resolved_pairs(records: list[JobRecord], metric: str, cells: dict | None = None,
                   tests: list | None = None) -> dict:
    """``split -> {frozenset((a, b)), ...}``: the pairs of methods whose order by
    ``metric`` the data resolve (the criterion of the report's *orderings per split*).

    ``w1_ratio`` (a set-level score): the two cells' intervals (:func:`w1_intervals`) do
    not overlap, a conservative criterion; cells without an interval take no part.
    Per-trial metrics: :func:`paired_tests` (Wilcoxon, Holm within the split) finds the
    pair significant and the median paired difference points the way of the cells'
    order (where the two disagree the order is not resolved); the test is on each
    trial's mean over seeds, so it conditions on the seeds drawn, and where either cell
    has several jobs (seeds, folds) their intervals, which carry the seeds' spread, must
    not overlap too.  ``cells``, ``tests``: the metric's intervals and :func:`paired_tests`
    rows where the caller has them already.
    """
    out = defaultdict(set)
    if metric == "w1_ratio":
        cells = cells if cells is not None else w1_intervals(records)
        for (a, sp), (_, la, ha) in cells.items():
            for (b, sp2), (_, lb, hb) in cells.items():
                if sp2 == sp and a < b and (ha < lb or hb < la):
                    out[sp].add(frozenset((a, b)))
        return dict(out)
    cells = cells if cells is not None else cell_intervals(records, metric)
    n_jobs = defaultdict(int)
    for r in records:
        n_jobs[r.method, r.split] += 1
    for r in tests if tests is not None else paired_tests(records, metric):
        sp, a, b = r["split"], r["a"], r["b"]
        if not r["significant"] or r["median_diff"] == 0 or (a, sp) not in cells or (b, sp) not in cells:
            continue
        better, worse = (a, b) if r["median_diff"] < 0 else (b, a)
        if cells[better, sp][0] > cells[worse, sp][0]:
            continue
        if (n_jobs[a, sp] > 1 or n_jobs[b, sp] > 1) and not cells[better, sp][2] < cells[worse, sp][1]:
            continue
        out[sp].add(frozenset((a, b)))
    return dict(out)


def split_orderings(records: list[JobRecord], metric: str, cells: dict | None = None,
                    tests: list | None = None) -> dict:
    """Per split, the methods ordered by ``metric`` (lower first) with, for each pair of
    neighbours, whether the data resolve their order (:func:`resolved_pairs`).  Returns
    ``split -> [(method, value), ...], [resolved, ...]`` (one flag per neighbour pair);
    cells without an interval are left out of the W1 ordering."""
    records = contenders(records)
    if cells is None:
        cells = metric_intervals(records, metric)
    cells = {k: v for k, v in cells.items() if k[0] != REFERENCE}
    resolved = resolved_pairs(records, metric, cells, tests)
    out = {}
    for sp in SPLITS:
        here = sorted((v[0], m) for (m, s), v in cells.items() if s == sp)
        if here:
            flags = [frozenset((a, b)) in resolved.get(sp, set()) for (_, a), (_, b) in zip(here, here[1:])]
            out[sp] = ([(m, v) for v, m in here], flags)
    return out


