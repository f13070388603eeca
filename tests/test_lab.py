import numpy as np
import pandas as pd
import pytest

from pourbench.data import SPLITS, folds, split
from pourbench.data._ingest import ingest, tilt_from_orientation, roll_for_tilt
from pourbench.sim import MATERIALS, PhysicsEnv, PourParams, PourState, advance, cup_table, static_weight_lbf


def test_default_dataset_counts(default_dataset):
    ds = default_dataset
    m = ds.meta
    assert len(ds) == 1138
    assert m.subject.nunique() == 3 and m.cup.nunique() == 6
    assert m.container.nunique() == 10 and m.material.nunique() == 3
    combos = m.groupby(["cup", "container", "material"]).size()
    assert len(combos) == 180 and combos.min() >= 6
    seconds = ds.lengths * ds.dt
    assert seconds.min() >= 3.0 and seconds.max() <= 12.0
    assert ds.as_array().shape == (1138, ds.t_max, 10)


def test_granular_pours_start_at_larger_angles(default_dataset):
    from pourbench.data._card import card_stats

    stats, _, _ = card_stats(default_dataset)
    onset = {k: v["onset_deg"] for k, v in stats["by_material"].items()}
    assert onset["water"] + 10 < onset["beans"] < onset["ice"]


def test_mass_is_conserved(small_dataset):
    ds = small_dataset
    m = ds.meta
    lost_lbf = static_weight_lbf(m.v_poured_ml + m.v_spilled_ml) * ds.context[:, 7]
    diff = ds.context[:, 0] - ds.context[:, 2]
    # 500-sample means: noise ~ 4 mN / sqrt(500) per reading
    np.testing.assert_allclose(diff, lost_lbf, atol=2e-3)
    assert (m.v_poured_ml + m.v_spilled_ml <= m.v_init_ml + 1e-9).all()


def test_no_flow_below_the_critical_angle():
    meta = pd.DataFrame(dict(r_bottom_mm=[30.0] * 3, r_top_mm=[36.0] * 3, height_mm=[95.0] * 3,
                             mass_g=[100.0] * 3, material=["water", "beans", "ice"],
                             capacity_ml=[500.0] * 3, v_init_ml=[200.0] * 3, lever_m=[0.08] * 3,
                             physics_seed=[1, 2, 3]))
    params = PourParams.from_table(meta)
    crit = cup_table(30, 36, 95).critical_angle(200e3)
    for material_extra, i in ((0.0, 0), (MATERIALS["beans"].stability_deg, 1), (MATERIALS["ice"].stability_deg, 2)):
        state = PourState.initial(params, 0.0)
        for th in np.linspace(0, crit + material_extra - 0.5, 400):
            advance(params, state, np.full(3, th), 1e-3)
        assert state.volume[i] == pytest.approx(200e3)
        for _ in range(1500):  # past the critical angle it flows (ice: whole chunks)
            advance(params, state, np.full(3, crit + material_extra + 8), 1e-3)
        assert state.volume[i] < 200e3 - 1e3


def test_ice_leaves_in_chunks():
    meta = pd.DataFrame(dict(r_bottom_mm=[30.0], r_top_mm=[36.0], height_mm=[95.0], mass_g=[100.0],
                             material=["ice"], capacity_ml=[500.0], v_init_ml=[200.0], lever_m=[0.08],
                             physics_seed=[7]))
    params = PourParams.from_table(meta)
    state = PourState.initial(params, 100.0)
    drops = []
    for _ in range(2000):
        before = state.volume[0]
        advance(params, state, np.array([100.0]), 1e-3)
        if state.volume[0] < before:
            drops.append(before - state.volume[0])
    drops = np.array(drops) / 1000
    assert len(drops) > 3 and drops.min() >= 8 - 1e-9 and drops.max() <= 15 + 1e-9


def test_replay_reproduces_demonstrations(small_dataset):
    ds = small_dataset
    env = PhysicsEnv(ds, noise=False)
    f = env.replay(ds.theta, ds.lengths)
    poured_rel = np.abs(env.poured_ml - ds.meta.v_poured_ml) / ds.meta.v_poured_ml
    assert np.percentile(poured_rel, 95) < 0.02 and np.median(poured_rel) < 0.002
    err = np.concatenate([f[i, :L] - ds.force[i, :L] for i, L in enumerate(ds.lengths)])
    omega = np.concatenate([np.gradient(ds.theta[i, :L]) / ds.dt for i, L in enumerate(ds.lengths)])
    slow = np.abs(omega) < 15
    # where the cup moves slowly the force agrees to the sensor's resolution
    assert np.median(np.abs(err[slow])) < 1e-3
    rel_rms = np.array([np.sqrt(np.mean((f[i, :L] - ds.force[i, :L]) ** 2)) for i, L in enumerate(ds.lengths)])
    assert np.median(rel_rms / ds.context[:, 0]) < 0.02


def test_generation_is_deterministic():
    from pourbench.data import simulate_lab

    a = simulate_lab(60, seed=5)[0]
    b = simulate_lab(60, seed=5)[0]
    c = simulate_lab(60, seed=6)[0]
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.force, b.force)
    assert a.content_hash() == b.content_hash() != c.content_hash()


def test_orientation_roundtrip():
    th = np.linspace(-10, 120, 50)
    pitch = np.linspace(-3, 3, 50)
    np.testing.assert_allclose(tilt_from_orientation(5.0, pitch, roll_for_tilt(th, pitch)), th, atol=1e-9)


def test_ingest_reproduces_ground_truth_levels(small_lab):
    ds, raws = small_lab
    again = ingest(raws[:10])
    np.testing.assert_allclose(again.theta[:, : again.t_max], ds.theta[:10, : again.t_max])
    # f_empty is the cup's weight
    np.testing.assert_allclose(ds.context[:, 1], static_weight_lbf(ds.meta.mass_g), atol=1e-3)


@pytest.mark.parametrize("name", SPLITS)
def test_splits_hold_out_elements(default_dataset, name):
    train, test = split(default_dataset, name)
    kinds = name.split("+")
    for k in kinds:
        held = set(test.meta[k])
        assert len(held) == 1
        assert not (set(train.meta[k]) & held)
    assert len(train) + len(test) <= len(default_dataset)
    if name == "cup+container+material":
        assert 6 <= len(test) <= 10
    assert len(folds(name, default_dataset)) == np.prod(
        [default_dataset.meta[k].nunique() for k in kinds])
