"""The dataset card's realism section: hand-built datasets with known answers, and a
small synthetic lab for the wiring (text, JSON, plot)."""

import itertools
import json

import numpy as np
import pandas as pd
import pytest

from pourbench.data import PourDataset
from pourbench.eval import card_stats, format_card, plot_card
from pourbench.eval.card._card import (combination_codes, cross_validated_r2, dtw_structure, first_half_force,
                                       realism_stats, volume_stats)

CUPS, CONTAINERS, MATERIALS = ("cup1", "cup2", "cup3", "cup4"), ("ctn1", "ctn2", "ctn3"), ("water", "beans")
COMBINATIONS = list(itertools.product(CUPS, CONTAINERS, MATERIALS))  # 24


def _rise_and_fall(peak, length):
    """A tilt that rises linearly to ``peak`` and returns: its max is exactly ``peak``."""
    up = length // 2
    return np.concatenate([np.linspace(0.0, peak, up), np.linspace(peak, 0.0, length - up)])


def _dataset(thetas, forces, context, combos, subjects, extra_meta=None):
    n = len(thetas)
    t_max = max(len(t) for t in thetas)
    theta, force = np.zeros((n, t_max)), np.zeros((n, t_max))
    for i, (th, f) in enumerate(zip(thetas, forces)):
        theta[i, : len(th)], force[i, : len(f)] = th, f
    meta = pd.DataFrame({"trial_id": [f"H{i:04d}" for i in range(n)], "subject": subjects,
                         "cup": [c[0] for c in combos], "container": [c[1] for c in combos],
                         "material": [c[2] for c in combos], **(extra_meta or {})})
    return PourDataset(theta, force, np.array([len(t) for t in thetas]), context, meta)


@pytest.fixture(scope="module")
def known_answers():
    """10 trials per combination, each target driven by exactly one feature set:

    peak angle = a function of z; duration = the subject's; poured volume = how far the
    force has fallen by the middle of the pour (not in z: f_final is noise here).
    """
    rng = np.random.default_rng(11)
    n = 10 * len(COMBINATIONS)
    combos = [COMBINATIONS[i % len(COMBINATIONS)] for i in range(n)]
    subjects = rng.choice(["S1", "S2", "S3"], n)
    context = rng.uniform(0.0, 1.0, (n, 8))
    context[:, 0] += 1.0  # f_init above f_empty: content weighs context[:, 0] - context[:, 1]
    peak = 40.0 + 60.0 * context[:, 3]
    length = np.array([{"S1": 40, "S2": 70, "S3": 100}[s] for s in subjects])
    drop = rng.uniform(0.1, 0.9, n)  # share of the content gone by the pour's middle
    thetas, forces = [], []
    for i in range(n):
        thetas.append(_rise_and_fall(peak[i], length[i]))
        f_init, f_empty = context[i, 0], context[i, 1]
        share = np.minimum(np.arange(length[i]) / (length[i] / 2), 1.0) * drop[i]
        forces.append(f_init - share * (f_init - f_empty))
    ds = _dataset(thetas, forces, context, combos, subjects, {"v_poured_ml": 100.0 * drop})
    return ds, realism_stats(ds)


@pytest.fixture(scope="module")
def copies_and_noise():
    """Trials within a combination are identical copies; the peak is a random draw per
    combination, independent of z (which is drawn per trial)."""
    rng = np.random.default_rng(5)
    per_combination = 6
    peaks = rng.uniform(30.0, 120.0, len(COMBINATIONS))
    lengths = rng.integers(30, 90, len(COMBINATIONS))
    thetas, forces, combos = [], [], []
    for k, combo in enumerate(COMBINATIONS):
        for _ in range(per_combination):
            thetas.append(_rise_and_fall(peaks[k], lengths[k]))
            forces.append(np.linspace(1.0, 0.5, lengths[k]))
            combos.append(combo)
    n = len(thetas)
    context = rng.uniform(0.0, 1.0, (n, 8))
    ds = _dataset(thetas, forces, context, combos, ["S1"] * n)
    return ds, realism_stats(ds)


@pytest.fixture(scope="module")
def small_lab_card(small_dataset):
    ds = small_dataset
    stats, seconds, peak = card_stats(ds)
    return ds, stats, seconds, peak


# -- cross-validated R^2 ---------------------------------------------------------------

def test_r2_near_one_when_the_target_is_a_function_of_z(known_answers):
    _, r = known_answers
    assert r["r2"]["peak_deg"]["z"] > 0.9
    assert r["n_groups"] == len(COMBINATIONS) and r["n_folds"] == 5


def test_subject_one_hot_explains_what_z_cannot(known_answers):
    _, r = known_answers
    assert r["r2"]["duration_s"]["z"] < 0.2
    assert r["r2"]["duration_s"]["z+subject"] > 0.95


def test_first_half_force_explains_what_z_cannot(known_answers):
    _, r = known_answers
    assert r["r2"]["poured_ml"]["z"] < 0.2
    assert r["r2"]["poured_ml"]["z+force"] > 0.9


def test_r2_at_or_below_zero_for_a_target_independent_of_z(copies_and_noise):
    _, r = copies_and_noise
    assert r["r2"]["peak_deg"]["z"] < 0.1


def test_folds_hold_out_whole_combinations():
    # the feature names the combination and the target is a random value per
    # combination: ungrouped folds would memorise it, grouped folds cannot
    rng = np.random.default_rng(2)
    groups = np.repeat(np.arange(30), 8)
    X = np.column_stack([groups, rng.normal(size=groups.size)]).astype(float)
    y = rng.normal(size=30)[groups]
    r2, oof = cross_validated_r2(X, y, groups)
    assert r2 < 0.1
    assert oof.shape == y.shape and np.isfinite(oof).all()


def test_r2_skips_missing_targets_and_needs_two_groups():
    rng = np.random.default_rng(4)
    groups = np.repeat(np.arange(10), 6)
    X = rng.normal(size=(60, 3))
    y = 3.0 * X[:, 0]
    y[[0, 7, 30]] = np.nan
    r2, oof = cross_validated_r2(X, y, groups)
    missing = [0, 7, 30]
    assert np.isfinite(r2) and np.isnan(oof[missing]).all() and np.isfinite(np.delete(oof, missing)).all()
    assert cross_validated_r2(X, y, np.zeros(60)) == (None, None)


# -- features and DTW ------------------------------------------------------------------

def test_first_half_force_is_resampled_and_normalised():
    length, f_init, f_empty = 50, 1.2, 0.2
    k = np.arange(length)
    force = f_init - (f_init - f_empty) * k / length  # full at 0, empty at L
    context = np.zeros((2, 8))
    context[:, 0], context[:, 1] = f_init, f_empty
    context[1, 1] = f_init  # an empty container: weight zero, guarded
    ds = _dataset([np.ones(length)] * 2, [force] * 2, context, COMBINATIONS[:2], ["S1", "S2"])
    feats = first_half_force(ds)
    at = np.linspace(0, length // 2 - 1, 10)
    np.testing.assert_allclose(feats[0], 1.0 - at / length)
    assert feats.shape == (2, 10) and np.isfinite(feats[1]).all()


def test_identical_copies_have_zero_same_combination_dtw(copies_and_noise):
    _, r = copies_and_noise
    d = r["dtw"]
    assert d["same_median"] == 0.0
    assert d["different_median"] > 1.0
    assert d["nearest_z_median"] > 0.0
    # nothing beats a partner at DTW 0
    assert d["nearest_z_closer_fraction"] == 0.0
    assert d["n_same_pairs"] == len(COMBINATIONS) * 15  # 6 choose 2 per combination
    assert d["n_nearest_z"] == d["n_compared"] == 6 * len(COMBINATIONS)


def test_nearest_z_partner_is_in_another_combination(copies_and_noise):
    ds, _ = copies_and_noise
    groups = combination_codes(ds)
    _, arrays = dtw_structure(ds, groups)
    # copies differ only by combination, so every nearest-z pair straddles two of them
    # with different peaks: no zero DTW among them
    assert (arrays["dtw_nearest_z"] > 0).all()
    assert np.unique(groups).size == len(COMBINATIONS)


def test_dtw_pairs_are_capped_and_deterministic(copies_and_noise):
    ds, _ = copies_and_noise
    groups = combination_codes(ds)
    first, arrays = dtw_structure(ds, groups, seed=1, pair_cap=50)
    again, _ = dtw_structure(ds, groups, seed=1, pair_cap=50)
    assert first == again
    assert first["n_same_pairs"] == first["n_different_pairs"] == 50
    assert (arrays["dtw_same"] == 0).all() and (arrays["dtw_different"] > 0).all()


# -- volumes and graceful degradation ---------------------------------------------------

def test_spill_and_ratio_match_numpy(small_lab_card):
    ds, stats, _, _ = small_lab_card
    m, r = ds.meta, stats["realism"]
    assert r["spill_fraction"] == pytest.approx(np.mean(m.v_spilled_ml.to_numpy() > 1e-6))
    ratio = (m.v_poured_ml / m.v_target_ml).to_numpy()
    q = np.percentile(ratio, [5, 25, 50, 75, 95])
    got = r["ratio"]
    np.testing.assert_allclose([got["q05"], got["q25"], got["median"], got["q75"], got["q95"]], q)
    assert got["within_10pct"] == pytest.approx(np.mean(np.abs(ratio - 1) <= 0.1))
    assert got["n"] == len(ds)
    assert (r["spill_fraction"], r["ratio"]) == volume_stats(ds)[:2]  # the card's volume items are volume_stats'


def test_spill_counts_any_material_outside_the_container(known_answers):
    """The card's spill is the success metric's (SPILL_TOLERANCE_ML): float rounding is none."""
    ds, _ = known_answers
    spilled = np.zeros(len(ds))
    spilled[:4] = [1e-9, 0.01, 0.6, 5.0]
    target = np.full(len(ds), 50.0)
    target[0] = 0.0  # no target: left out of the ratio, not divided by
    meta = ds.meta.assign(v_spilled_ml=spilled, v_target_ml=target)
    other = PourDataset(ds.theta, ds.force, ds.lengths, ds.context, meta)
    # realism_stats' volume items (its R^2 and DTW parts, seconds of work, do not read them)
    spill_fraction, ratio, _ = volume_stats(other)
    assert spill_fraction == pytest.approx(3 / len(ds))
    assert ratio["n"] == len(ds) - 1
    assert ratio["median"] == pytest.approx(np.median(meta.v_poured_ml[1:] / 50.0))


def test_real_data_without_volumes_says_na(copies_and_noise, tmp_path):
    ds, r = copies_and_noise
    assert r["spill_fraction"] is None and r["ratio"] is None
    assert all(v is None for v in r["r2"]["poured_ml"].values())
    stats, seconds, peak = card_stats(ds)
    text = format_card(ds, stats)
    assert "R^2 of poured volume from z: n/a" in text
    assert "spilling trials (> 1e-06 mL): n/a" in text
    assert "poured / target volume: n/a" in text
    out = plot_card(ds, seconds, peak, tmp_path / "card.png")
    assert out.stat().st_size > 10_000


# -- the card on a small synthetic lab ---------------------------------------------------

def test_card_carries_the_realism_block(small_lab_card, tmp_path):
    ds, stats, seconds, peak = small_lab_card
    r = stats["realism"]
    for target in ("peak_deg", "duration_s", "poured_ml"):
        for features in ("z", "z+subject", "z+force"):
            assert np.isfinite(r["r2"][target][features]) and r["r2"][target][features] <= 1.0
    d = r["dtw"]
    # the lab's design decides how many trials share a combination: count it here
    sizes = ds.meta.groupby(["cup", "container", "material"]).size().to_numpy()
    assert d["n_same_pairs"] == min(int((sizes * (sizes - 1) // 2).sum()), 3000)
    assert d["different_median"] > 0 and d["nearest_z_median"] > 0 and d["n_nearest_z"] == len(ds)
    text = format_card(ds, stats)
    assert "## Realism" in text
    assert f"R^2 of peak angle from z: {r['r2']['peak_deg']['z']:.2f}" in text
    if d["n_same_pairs"]:
        assert d["same_median"] >= 0 and 0 <= d["nearest_z_closer_fraction"] <= 1
        assert f"same combination: {d['same_median']:.2f} ({d['n_same_pairs']} pairs)" in text
    else:
        assert d["same_median"] is None and d["nearest_z_closer_fraction"] is None
        assert "same combination: n/a (0 pairs)" in text
    realism_text = text.split("## Realism")[1]
    assert "spilling trials (> 1e-06 mL): n/a" not in realism_text and "volume: n/a" not in realism_text
    json.loads(json.dumps(stats, default=str))  # what `describe --json` writes
    # the realism numbers are not stringified arrays in the JSON
    assert isinstance(json.loads(json.dumps(r))["dtw"]["different_median"], float)
    out = plot_card(ds, seconds, peak, tmp_path / "card.png")
    assert out.exists() and out.stat().st_size > 10_000


def test_realism_stats_is_a_fresh_copy(small_lab_card):
    ds, stats, _, _ = small_lab_card
    r = realism_stats(ds)
    assert r == stats["realism"]
    r["dtw"]["same_median"] = -1.0
    assert realism_stats(ds)["dtw"]["same_median"] == stats["realism"]["dtw"]["same_median"]


def test_describe_writes_only_where_told(small_dataset, tmp_path, monkeypatch, capsys):
    from pourbench.cli import main
    from pourbench.data import save

    data = save(small_dataset, tmp_path / "d.npz")
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["data", "describe", str(data)]) == 0
    assert "Dataset card" in capsys.readouterr().out and not list(work.rglob("*"))
    assert main(["data", "describe", str(data), "--plot", "card.png", "--json", "card.json"]) == 0
    assert sorted(p.name for p in work.iterdir()) == ["card.json", "card.png"]
