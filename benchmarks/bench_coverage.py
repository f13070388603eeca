"""Coverage of the report's intervals on simulated cells whose true value is known.

The report's cell is (method, split): k seeds on n test trials; its estimate is the mean
over seeds of a statistic of the trials.  This benchmark simulates such cells many times
and counts how often a nominal 95 % interval (seeds and trials resampled together,
:mod:`pourbench.eval.metrics._intervals`) holds the true value, and how often it holds
its own estimate.  Two intervals are compared on the same resamples: Efron's BCa
(jackknife acceleration) and the shifted percentile interval (the percentile interval
moved so that the replicates' median sits on the estimate).

**The W1-ratio.**  A test trial is a point ``x ~ N(0, I_d)`` (d = 4) and the distance
between two trials is Euclidean (the score only ever sees the distance matrices, so any
metric stands in for DTW).  A method's generation for trial ``i`` under seed ``s`` is
``g = a x_i + sigma e + mu e_1 + delta_s``, ``e ~ N(0, I)``: ``a = 1, sigma = 0`` copies
the demonstrations, a small ``sigma`` nearly copies them, ``a = 0.8, sigma = 0.6`` draws
from the demonstrations' own distribution while following each trial (as the lab's own
redo does) and ``mu`` moves it off; ``delta_s ~ N(0, tau^2 I)`` is the seed's own error
(tau = 0: a method without seed spread).  Two estimands:

* *the large-sample value*: the mean over the seed distribution of W1 between the
  population distributions of ``|x - x'|`` (h1) and ``|g - x'|`` for distinct trials
  (h2), over the median of h1.  h2 is ``sqrt(a^2 + sigma^2 + 1)`` times a (non-central)
  chi with d degrees of freedom and stochastically larger than h1 (``sqrt 2`` times a
  chi), so W1 is the difference of their means (quadrature), the seed mean by 4,000 seed
  draws.  At a finite n the score sits above it by sampling noise alone (a method that
  draws from the demonstrations' distribution has large-sample value 0);
* *the expected score at n* (what the report estimates): the mean of the cell's W1-ratio
  over 2,000 simulated cells of that n (500 at n = 163): what the benchmark would score
  on average over other test sets of the split's size and other seeds.  It is 0 only for
  a method that copies the demonstrations.

**The median pour error.**  Trial ``i``'s error under seed ``s`` is ``t_i + v_s + w_si``
(trial effect ``t ~ N(m, 1)``, seed effect ``v ~ N(0, tau^2)``, noise ``w ~ N(0,
0.5^2)``); the statistic is the median of its absolute value over the trials;
*estimand*: its population value (the median of a folded normal) averaged over the seed
distribution (4,000 draws).

    python benchmarks/bench_coverage.py [--reps R] [--boot B] [--out results/bench_coverage.md]
"""

import argparse
import time
from pathlib import Path

import numpy as np
from scipy import integrate, optimize, stats

from pourbench.eval import matrix_scores
from pourbench.eval.metrics._bootstrap import resample_counts, w1_ratio_jackknife, w1_ratio_replicates
from pourbench.eval.metrics._intervals import (bca_interval, combine_seeds, seed_counts, shifted_percentile_interval,
                                               statistic_jackknife, statistic_replicates)

D = 4
SEEDS = 3
NS = (8, 12, 34, 163)
TAU = {"no seed spread": 0.0, "seed spread": 0.35}
PE_TAU = {"no seed spread": 0.0, "seed spread": 0.5}
#: (a, sigma, mu) of a generation g = a x + sigma e + mu e_1: a perfect copy, a near copy, a
#: method that draws from the demonstrations' own distribution, then ones shifted off it
W1_METHODS = ((1.0, 0.0, 0.0), (1.0, 0.03, 0.0), (1.0, 0.1, 0.0), (0.8, 0.6, 0.0), (0.8, 0.6, 0.3),
              (0.8, 0.6, 0.6), (0.8, 0.6, 1.2), (0.8, 0.6, 2.5))
PE_LEVELS = (0.0, 1.0, 3.0)  # the error level m (the truth is computed from it)
N_TRUTH = 2000  # simulated cells for the expected score at each n


def _mean_norm(r, s2):
    """E|N(r e_1, s2 I_d)|."""
    s = np.sqrt(s2)
    lam = (r / s) ** 2
    pdf = (lambda y: stats.ncx2.pdf(y, D, lam)) if lam > 0 else (lambda y: stats.chi2.pdf(y, D))
    return s * integrate.quad(lambda y: np.sqrt(y) * pdf(y), 0, np.inf, limit=200)[0]


H1_MEAN = _mean_norm(0.0, 2.0)
H1_MEDIAN = np.sqrt(2.0) * stats.chi(D).median()


def population_w1_ratio(a, sigma, mu, tau):
    """The estimand's large-sample limit: mean over seeds of W1(|x - x'|, |g - x'|) / median(h1).

    g - x' ~ N(u, (a^2 + sigma^2 + 1) I) with u = mu e_1 + delta; it is stochastically
    larger than h1's N(0, 2 I) (or equal), so W1 is the difference of the means."""
    s2 = a * a + sigma * sigma + 1.0
    if tau == 0:
        return (_mean_norm(abs(mu), s2) - H1_MEAN) / H1_MEDIAN
    rng = np.random.default_rng(123)
    delta = rng.normal(0.0, tau, (4000, D))
    delta[:, 0] += mu
    r = np.linalg.norm(delta, axis=1)
    grid = np.linspace(0, r.max() + 0.01, 200)
    vals = np.array([_mean_norm(g, s2) for g in grid])
    return float((np.interp(r, grid, vals).mean() - H1_MEAN) / H1_MEDIAN)


def pe_truth(m, tau):
    def folded_median(loc):
        s = np.sqrt(1.25)
        return optimize.brentq(lambda q: stats.norm.cdf(q, loc, s) - stats.norm.cdf(-q, loc, s) - 0.5, 0, 50)
    if tau == 0:
        return folded_median(m)
    v = np.random.default_rng(7).normal(0, tau, 4000)
    grid = np.linspace(m - 5 * tau, m + 5 * tau, 201)
    med = np.array([folded_median(g) for g in grid])
    return float(np.interp(m + v, grid, med).mean())


def distances(a, b):
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))


def w1_draw(n, method, tau, rng):
    """One simulated cell: D_test and each seed's D_generated."""
    a, sigma, mu = method
    x = rng.normal(size=(n, D))
    mats = []
    for _ in range(SEEDS if tau > 0 else 1):
        delta = rng.normal(0, tau, D)
        delta[0] += mu
        g = a * x + sigma * rng.normal(size=(n, D)) + delta
        mats.append(distances(g, x))
    return distances(x, x), mats


def w1_cell(n, method, tau, rng, n_boot, key):
    D_test, mats = w1_draw(n, method, tau, rng)
    counts = resample_counts(n, n_boot, key)
    est = np.mean([matrix_scores(D_test, G)[0]["w1_ratio"] for G in mats])
    reps = combine_seeds(np.array([w1_ratio_replicates(D_test, G, counts) for G in mats]),
                         seed_counts(len(mats), n_boot, key))
    return float(est), reps, np.mean([w1_ratio_jackknife(D_test, G) for G in mats], axis=0)


def expected_w1(n, method, tau):
    """The estimand at this n: the mean of the cell's score over N_TRUTH simulated cells."""
    rng = np.random.default_rng([n, 99])
    vals = []
    for _ in range(N_TRUTH if n < 100 else N_TRUTH // 4):
        D_test, mats = w1_draw(n, method, tau, rng)
        vals.append(np.mean([matrix_scores(D_test, G)[0]["w1_ratio"] for G in mats]))
    return float(np.mean(vals))


def pe_cell(n, m, tau, rng, n_boot, key):
    t = rng.normal(m, 1.0, n)
    counts = resample_counts(n, n_boot, key)
    est, reps, jacks = [], [], []
    for _ in range(SEEDS if tau > 0 else 1):
        e = np.abs(t + rng.normal(0, tau) + rng.normal(0, 0.5, n))
        est.append(np.median(e))
        reps.append(statistic_replicates(e, counts, "median"))
        jacks.append(statistic_jackknife(e, "median"))
    reps = combine_seeds(np.array(reps), seed_counts(len(est), n_boot, key))
    return float(np.mean(est)), reps, np.mean(jacks, axis=0)


def simulate(cell, n, param, tau, truths, reps, n_boot):
    """Per interval: the share of cells whose interval holds its truth, and its estimate.
    BCa is read against ``truths["bca"]``, the shifted percentile against ``truths["shifted"]``."""
    rng = np.random.default_rng([n, int(tau * 100), 5])
    hits = {"bca": [0, 0], "shifted": [0, 0]}
    for r in range(reps):
        est, boot, jack = cell(n, param, tau, rng, n_boot, r)
        for name, (lo, hi) in (("bca", bca_interval(est, boot, jack)),
                               ("shifted", shifted_percentile_interval(est, boot, bounds=(0.0, np.inf)))):
            hits[name][0] += lo <= truths[name] <= hi
            hits[name][1] += lo <= est <= hi
    return {k: (v[0] / reps, v[1] / reps) for k, v in hits.items()}


def _fmt(pair):
    return f"{pair[0]:.0%} ({pair[1]:.0%})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=400)
    ap.add_argument("--boot", type=int, default=1000)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    t0 = time.perf_counter()
    lines = ["# Coverage of nominal 95 % intervals on simulated cells (benchmarks/bench_coverage.py)", "",
             f"{args.reps} simulated cells per entry ({args.reps // 2} at n = 163; half as many for the W1-ratio "
             f"of a method with seed spread), {args.boot} resamples each; {SEEDS} seeds for a method with seed "
             "spread, 1 without.  Entry: coverage of the "
             "true value (share of cells whose interval holds its own estimate).  For the W1-ratio, BCa is read "
             "against the large-sample value, the shifted percentile interval (the report's) against the expected "
             "score at the cell's n; for the median pour error both against the population value (the estimands: "
             "the script's docstring).", ""]
    for label, tau in PE_TAU.items():
        lines += [f"## median pour error, {label}", "",
                  "| level m | true value | " + " | ".join(f"n = {n}: BCa; shifted" for n in NS) + " |",
                  "|---" * (len(NS) + 2) + "|"]
        for m in PE_LEVELS:
            truth = pe_truth(m, tau)
            cells = []
            for n in NS:
                reps = args.reps if n < 100 else max(50, args.reps // 2)
                res = simulate(pe_cell, n, m, tau, {"bca": truth, "shifted": truth}, reps, args.boot)
                cells.append(f"{_fmt(res['bca'])}; {_fmt(res['shifted'])}")
            lines.append(f"| {m} | {truth:.3g} | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
        lines.append("")
    for label, tau in TAU.items():
        lines += [f"## W1-ratio, {label}", "",
                  "| generation (a, sigma, mu) | large-sample value | " + " | ".join(
                      f"n = {n}: expected; BCa; shifted" for n in NS) + " |", "|---" * (len(NS) + 2) + "|"]
        for method in W1_METHODS:
            pop = population_w1_ratio(*method, tau)
            cells = []
            for n in NS:
                expected = expected_w1(n, method, tau)
                reps = (args.reps if tau == 0 else args.reps // 2) // (1 if n < 100 else 2)
                res = simulate(w1_cell, n, method, tau, {"bca": pop, "shifted": expected}, reps, args.boot)
                cells.append(f"{expected:.3g}; {_fmt(res['bca'])}; {_fmt(res['shifted'])}")
            lines.append(f"| {method} | {pop:.3g} | " + " | ".join(cells) + " |")
            print(lines[-1], flush=True)
        lines.append("")
    lines.append(f"({time.perf_counter() - t0:.0f} s)")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
