"""Intervals, paired tests and ranks of pourbench.eval._stats, against known answers."""

import numpy as np
import pytest
from scipy import stats

from pourbench.data import SPLITS
from pourbench.eval import JobRecord, paired_tests, rank_test
from pourbench.eval.report._stats import cell_intervals, holm, signed_rank_p
from pourbench.eval.report._tables import significance_markdown


def _rec(method, split, seed, pour, dtw, w1):
    n = len(pour)
    return JobRecord(key=f"{method}{split}{seed}", status="ok", method=method, split=split, fold=["f"], seed=seed,
                     env="physics", preset="default",
                     metrics={"w1_ratio": w1, "pour_error_pct": float(np.median(pour))},
                     per_trial={"trial_id": [f"t{i}" for i in range(n)], "pour_error_pct": list(pour),
                                "paired_dtw": list(dtw)})


def test_holm_known_answer():
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(holm([0.5, 0.9]), [1.0, 1.0])


def test_paired_test_finds_a_consistent_difference_and_not_a_null_one():
    rng = np.random.default_rng(0)
    base = rng.uniform(5, 20, 40)
    recs = [_rec("good", "cup", 0, base - 2 + rng.normal(0, 0.3, 40), base, 0.1),
            _rec("bad", "cup", 0, base, base, 0.2),
            _rec("same", "cup", 0, base, base, 0.2)]
    rows = {(r["a"], r["b"]): r for r in paired_tests(recs, "pour_error_pct")}
    assert rows["bad", "good"]["significant"] and rows["bad", "good"]["median_diff"] > 0
    assert rows["bad", "same"]["p"] == 1.0 and not rows["bad", "same"]["significant"]
    raw = stats.wilcoxon(base, recs[0].per_trial["pour_error_pct"], zero_method="zsplit").pvalue
    assert rows["bad", "good"]["p"] == pytest.approx(raw)
    assert rows["bad", "good"]["p_holm"] == pytest.approx(min(1, 3 * raw))


def test_ranks_friedman_and_critical_difference():
    recs = []
    for i, sp in enumerate(SPLITS):
        for m, w1 in (("a", 0.1), ("b", 0.2 + 0.01 * i), ("c", 0.3)):
            recs.append(_rec(m, sp, 0, [1.0, 2.0], [1.0, 1.0], w1))
    res = rank_test(recs, "w1_ratio")
    assert res["methods"] == ["a", "b", "c"] and res["avg_rank"] == [1.0, 2.0, 3.0]
    assert res["cd"] == pytest.approx(2.343 * np.sqrt(3 * 4 / (6 * 7)))
    assert res["friedman_p"] == pytest.approx(stats.friedmanchisquare([0.1] * 7, [0.2 + 0.01 * i for i in range(7)],
                                                                      [0.3] * 7).pvalue)
    # b is within CD of both neighbours: two unresolved groups
    assert res["cliques"] == [["a", "b"], ["b", "c"]]


def test_seeds_are_averaged_before_ranking_and_testing():
    recs = [_rec("a", "cup", s, [1.0 + s, 2.0], [1.0, 1.0], 0.1 + s) for s in range(3)]
    recs += [_rec("b", "cup", 0, [5.0, 5.0], [1.0, 1.0], 0.5), _rec("a", "material", 0, [1, 1], [1, 1], 0.1),
             _rec("b", "material", 0, [2, 2], [1, 1], 0.2)]
    res = rank_test(recs, "w1_ratio")
    assert res["avg_rank"] == [1.5, 1.5]  # a's mean W1 on cup is 1.1 > b's 0.5


def test_bootstrap_interval_brackets_the_estimate_and_collapses_on_constant_data():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 30, 50)
    recs = [_rec("a", "cup", s, x, rng.uniform(0, 1, 50), 0.1) for s in range(3)]  # seeds agree
    recs.append(_rec("c", "cup", 0, [4.0] * 50, [1.0] * 50, 0.1))
    ci = cell_intervals(recs, "pour_error_pct")
    est, lo, hi = ci["a", "cup"]
    assert lo < est < hi and hi - lo < 15
    assert ci["c", "cup"] == (4.0, 4.0, 4.0)
    assert ci == cell_intervals(recs, "pour_error_pct")  # deterministic


def _with_w1_bootstrap(rec, replicates):
    """A record as a job writes it: its W1-ratio replicates on the shared trial resamples."""
    rec.extra = {"bootstrap": {"w1_ratio": {"replicates": list(map(float, replicates))}}}
    return rec


def test_intervals_resample_the_seeds_with_the_trials_instead_of_widening():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 30, 50)
    same = [_rec("a", "cup", s, x, x, 0.1) for s in range(3)]
    # seeds that pour 0, 5 and 10 points worse on every trial: the cell's replicates are the
    # seed mean of a resample of seeds and trials together, not a trial interval plus a t term
    shifted = [_rec("b", "cup", s, x + 5 * s, x, 0.1) for s in range(3)]
    ci = cell_intervals(same + shifted, "pour_error_pct")
    est_a, lo_a, hi_a = ci["a", "cup"]
    est_b, lo_b, hi_b = ci["b", "cup"]
    assert est_b == pytest.approx(est_a + 5)
    assert hi_b - lo_b > hi_a - lo_a + 4  # the seeds' spread is in it
    assert lo_b <= est_b <= hi_b and lo_a <= est_a <= hi_a
    # an independent computation: draw seeds, draw trials, take medians, shift the percentiles
    from pourbench.eval.metrics._bootstrap import N_BOOT, resample_counts, resample_key
    from pourbench.eval.metrics._intervals import seed_counts, shifted_percentile_interval

    counts = resample_counts(50, N_BOOT, resample_key("cup", ("f",)))
    seeds = seed_counts(3, N_BOOT, resample_key("cup", ("f",)))
    per_seed = np.array([[np.median(np.repeat(x + 5 * s, c)) for c in counts] for s in range(3)])
    drawn = np.array([per_seed[np.repeat(np.arange(3), k), b].mean() for b, k in enumerate(seeds)])
    reps = per_seed.mean(0) + np.sqrt(3 / 2) * (drawn - per_seed.mean(0))
    assert (lo_b, hi_b) == pytest.approx(shifted_percentile_interval(est_b, reps, bounds=(0.0, np.inf)), rel=1e-12)


def test_w1_cell_interval_combines_the_jobs_replicates_and_holds_its_estimate():
    from pourbench.eval.metrics._intervals import seed_counts, shifted_percentile_interval
    from pourbench.eval.report._stats import w1_intervals

    rng = np.random.default_rng(0)
    recs = []
    for s in range(3):
        r = _rec("m", "cup", s, [1.0] * 5, [1.0] * 5, 0.1 * (s + 1))
        recs.append(_with_w1_bootstrap(r, 0.1 * (s + 1) + 0.05 + rng.exponential(0.02, 200)))
    est, lo, hi = w1_intervals(recs)["m", "cup"]
    assert est == pytest.approx(0.2) and lo <= est <= hi
    from pourbench.eval.metrics._bootstrap import resample_key

    k = seed_counts(3, 200, resample_key("cup", ("f",)))
    per_seed = np.array([r.extra["bootstrap"]["w1_ratio"]["replicates"] for r in recs])
    combined = per_seed.mean(0) + np.sqrt(3 / 2) * ((k * per_seed.T).sum(1) / 3 - per_seed.mean(0))
    assert (lo, hi) == pytest.approx(shifted_percentile_interval(0.2, combined, bounds=(0.0, np.inf)))
    # a record written before 0.6.0 (no replicates) leaves its cell without an interval
    recs[0].extra = {"intervals": {"w1_ratio": [0.0, 1.0]}}
    assert ("m", "cup") not in w1_intervals(recs)


def test_significance_section_names_only_significant_pairs():
    rng = np.random.default_rng(0)
    base = rng.uniform(5, 20, 40)
    recs = [_rec("good", "cup", 0, base - 3, base, 0.1), _rec("bad", "cup", 0, base, base, 0.2),
            _rec("good", "material", 0, base - 3, base, 0.1), _rec("bad", "material", 0, base, base, 0.2)]
    text = "\n".join(significance_markdown(recs))
    assert "| cup | good < bad | 0 |" in text


def test_rank_agreement_known_taus_and_the_orderings_that_hold():
    from pourbench.eval import rank_agreement

    draw0 = [_rec(m, "cup", 0, [1], [1], w) for m, w in (("a", 0.1), ("b", 0.2), ("c", 0.3))]
    draw1 = [_rec(m, "cup", 0, [1], [1], w) for m, w in (("a", 0.1), ("b", 0.4), ("c", 0.3))]
    res = rank_agreement({0: draw0, 1: draw1})
    assert res["per_split"]["cup"]["taus"]["0-1"] == pytest.approx(1 / 3)
    assert res["median_tau"] == pytest.approx(1 / 3)
    assert set(res["holds"]["cup"]) == {("a", "b"), ("a", "c")}  # b vs c flips between draws
    assert res["per_split"]["cup"]["flipped"] == [("b", "c")]
    assert not res["per_split"]["cup"]["intervals"]  # no job recorded a bootstrap
    # draw 0's intervals separate b (0.2) from c (0.3): that draw called a flip resolved
    for recs, ivs in ((draw0, ([0.05, 0.15], [0.18, 0.22], [0.25, 0.35])),
                      (draw1, ([0.05, 0.15], [0.2, 0.6], [0.2, 0.4]))):
        for r, iv in zip(recs, ivs):
            _with_w1_bootstrap(r, _replicates_spanning(r.metrics["w1_ratio"], *iv))
    res = rank_agreement({0: draw0, 1: draw1})
    assert res["per_split"]["cup"]["flipped_but_resolved"] == [("b", "c")]


def _replicates_spanning(estimate, lo, hi, n=400):
    """Replicates whose shifted percentile interval about ``estimate`` is ``[lo, hi]``
    (median at ``estimate``; 2.5 % and 97.5 % quantiles at the ends)."""
    q = np.linspace(0, 1, n)
    return np.interp(q, [0, 0.025, 0.5, 0.975, 1], [lo - 0.01, lo, estimate, hi, hi + 0.01])


def test_summary_names_exactly_the_rank_differences_beyond_the_cd():
    from pourbench.eval.report._stats import rank_dominance
    from pourbench.eval.report._tables import summary_markdown

    # c always last, b second but first once: with 7 blocks of 3 methods CD = 1.25, so
    # only a vs c (average rank 8/7 vs 3) is resolved, not b vs c (13/7 vs 3)
    recs = []
    for i, sp in enumerate(SPLITS):
        w1 = {"a": 0.1, "b": 0.05 if i == 0 else 0.25, "c": 0.3}
        for m in "abc":
            recs.append(_rec(m, sp, 0, [1.0, 2.0], [1.0, 1.0], w1[m]))
    res = rank_test(recs, "w1_ratio")
    assert res["avg_rank"] == pytest.approx([8 / 7, 13 / 7, 3.0])
    assert rank_dominance(res) == [(["a"], ["c"])]
    text = "\n".join(summary_markdown(recs))
    assert "by W1-ratio, a ranks above c;" in text
    assert "above b" not in text and "b ranks" not in text


def test_split_orderings_mark_only_what_the_intervals_and_tests_resolve():
    from pourbench.eval.report._stats import split_orderings

    rng = np.random.default_rng(0)
    base = rng.uniform(5, 20, 40)
    recs = [_rec("good", "cup", 0, base - 3, base, 0.1), _rec("bad", "cup", 0, base, base, 0.3),
            _rec("twin", "cup", 0, base + rng.normal(0, 0.01, 40), base, 0.35)]
    for r, iv in zip(recs, ([0.05, 0.2], [0.25, 0.5], [0.3, 0.6])):
        _with_w1_bootstrap(r, _replicates_spanning(r.metrics["w1_ratio"], *iv))
    ordered, flags = split_orderings(recs, "pour_error_pct")["cup"]
    assert [m for m, _ in ordered][0] == "good" and flags[0] and not flags[1]  # bad vs twin: noise
    ordered, flags = split_orderings(recs, "w1_ratio")["cup"]
    assert [m for m, _ in ordered] == ["good", "bad", "twin"] and flags == [True, False]


def test_an_ordering_the_paired_test_contradicts_is_not_resolved():
    from pourbench.eval.report._stats import split_orderings

    # b has the lower median, but a is better on 27 of 30 trials: the Wilcoxon test finds
    # a < b, so the medians' "b < a" is not marked resolved
    a = np.linspace(0, 10, 30)
    b = a + 0.5
    b[-3:] = 0.0
    recs = [_rec("a", "cup", 0, a, a, 0.1), _rec("b", "cup", 0, b, b, 0.1)]
    row = paired_tests(recs, "pour_error_pct")[0]
    assert row["significant"] and row["median_diff"] < 0  # a - b
    ordered, flags = split_orderings(recs, "pour_error_pct")["cup"]
    assert [m for m, _ in ordered] == ["b", "a"] and flags == [False]


def test_a_paired_difference_the_seeds_overturn_is_not_resolved():
    from pourbench.eval.report._stats import split_orderings

    rng = np.random.default_rng(2)
    base = rng.uniform(20, 40, 40)  # errors stay positive under every shift
    # "noisy" is better on average over its seeds, consistently trial by trial, but its
    # seeds disagree by 20 points: the paired test alone would call it resolved
    recs = [_rec("noisy", "cup", s, base + d, base, 0.1) for s, d in enumerate((-12.0, 8.0, -14.0))]
    recs.append(_rec("det", "cup", 0, base, base, 0.1))
    row = paired_tests(recs, "pour_error_pct")[0]
    assert row["significant"]
    ordered, flags = split_orderings(recs, "pour_error_pct")["cup"]
    assert [m for m, _ in ordered] == ["noisy", "det"] and flags == [False]
    # the same mean difference from seeds that agree is resolved
    agree = [_rec("steady", "cup", s, base - 6.0, base, 0.1) for s in range(3)] + recs[-1:]
    assert split_orderings(agree, "pour_error_pct")["cup"][1] == [True]


def test_resolved_pairs_cover_every_pair_not_only_neighbours():
    from pourbench.eval.report._stats import resolved_pairs, split_orderings

    recs = [_rec(m, "cup", 0, [1.0, 2.0], [1.0, 1.0], w) for m, w in (("a", 0.1), ("b", 0.3), ("c", 0.45))]
    for r, iv in zip(recs, ([0.05, 0.2], [0.15, 0.5], [0.3, 0.6])):
        _with_w1_bootstrap(r, _replicates_spanning(r.metrics["w1_ratio"], *iv))
    assert resolved_pairs(recs, "w1_ratio") == {"cup": {frozenset(("a", "c"))}}
    assert split_orderings(recs, "w1_ratio")["cup"][1] == [False, False]  # a ≈ b ≈ c, yet a < c


def test_mean_metrics_bootstrap_their_trial_mean():
    stopped = np.array([1.0] * 30 + [0.0] * 10)
    recs = [_rec("a", "cup", 0, [5.0] * 40, [1.0] * 40, 0.1), _rec("b", "cup", 0, [5.0] * 40, [1.0] * 40, 0.1)]
    recs[0].per_trial["stopped"] = list(stopped)
    recs[1].per_trial["stopped"] = [1.0] * 40
    ci = cell_intervals(recs, "stopped")
    est, lo, hi = ci["a", "cup"]
    assert est == pytest.approx(0.75) and lo < 0.75 < hi
    se = np.sqrt(0.75 * 0.25 / 40)  # the binomial standard error the bootstrap should approach
    assert hi - lo == pytest.approx(2 * 1.96 * se, rel=0.2)
    assert ci["b", "cup"] == (1.0, 1.0, 1.0)
    # seeds that disagree widen a fraction's interval (their draws are resampled), within [0, 1]
    recs = [_rec("c", "cup", s, [5.0] * 40, [1.0] * 40, 0.1) for s in range(3)]
    for r, p in zip(recs, (0.1, 0.9, 0.95)):
        r.per_trial["stopped"] = [1.0] * int(40 * p) + [0.0] * (40 - int(40 * p))
    est, lo, hi = cell_intervals(recs, "stopped")["c", "cup"]
    assert 0.0 <= lo <= est <= hi <= 1.0 and hi - lo > 0.5 and est == pytest.approx((4 + 36 + 38) / 120)


def test_the_signed_rank_p_value_is_scipys_wilcoxon_with_zeros_split():
    rng = np.random.default_rng(5)
    cases = [rng.integers(-3, 4, 13).astype(float)]  # the permutation path's largest n (2**13 flips)
    for n in (3, 5, 8, 10, 14, 30, 60):
        cases.append(rng.standard_normal(n))  # no ties: scipy's exact or asymptotic path
        tied = rng.integers(-3, 4, n).astype(float)  # ties and zeros: the permutation path up to n = 13
        cases.append(tied if np.any(tied) else tied + 1)
        cases.append(np.round(rng.standard_normal(n), 1) + 0.5)  # ties, no zeros
    for d in cases:
        assert signed_rank_p(d) == pytest.approx(stats.wilcoxon(d, zero_method="zsplit").pvalue, rel=1e-12, abs=0)
