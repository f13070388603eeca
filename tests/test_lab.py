from pathlib import Path

import numpy as np
import pytest

from pourbench.data import SPLITS, folds, split
from pourbench.data import ingest, roll_for_tilt, tilt_from_orientation
from pourbench.eval.metrics._outcome import SPILL_TOLERANCE_ML
from pourbench.sim import PhysicsEnv, static_weight_lbf

ROOT = Path(__file__).resolve().parents[1]


def test_default_dataset_is_designed_like_a_lab(default_dataset):
    ds = default_dataset
    m = ds.meta
    assert len(ds) == 1138 and ds.lab == "v2"
    assert m.subject.nunique() == 3 and m.cup.nunique() == 6
    assert m.container.nunique() == 10 and m.material.nunique() == 3
    combos = m.groupby(["cup", "container", "material"]).size()
    # not a balanced factorial: some combinations never recorded, uneven counts
    assert 120 <= len(combos) < 180 and combos.max() >= 5 * combos.min()
    assert m.subject.value_counts().max() > 1.3 * m.subject.value_counts().min()
    seconds = ds.lengths * ds.dt
    assert seconds.min() >= 3.0 and seconds.max() <= 12.0
    assert ds.as_array().shape == (1138, ds.t_max, 10)
    # every element of a kind that is not held out is in every default split's training set
    for name in SPLITS:
        train, _ = split(ds, name)
        for kind in ("cup", "container", "material"):
            held = 1 if kind in name.split("+") else 0
            assert train.meta[kind].nunique() == m[kind].nunique() - held


def test_demonstrations_end_at_rest_upright(default_dataset):
    ds = default_dataset
    for th in ds.theta_list():
        tail = th[-12:]  # the last 0.2 s
        # still to the tracker's noise (0.01 deg per angle, through the orientation)
        assert np.all(np.abs(tail) < 0.5) and np.ptp(tail) < 0.1
    starts = ds.theta[:, 0]
    assert starts.std() > 0.5  # theta_1 varies between trials


def test_some_demonstrations_spill_and_amounts_vary_like_people(default_dataset):
    m = default_dataset.meta
    spilled = (m.v_spilled_ml > SPILL_TOLERANCE_ML).mean()  # any material outside the container
    assert 0.005 < spilled < 0.2
    assert 0.005 < (m.v_spilled_ml > 0.5).mean() < 0.1  # a few of them more than ten drops
    ratio = m.v_poured_ml / m.v_target_ml
    q25, q75 = np.percentile(ratio, [25, 75])
    assert q25 < 0.97 and q75 > 1.03 and 0.9 < np.median(ratio) < 1.1


def test_lab_version_enters_the_hash(small_dataset):
    ds = small_dataset
    assert ds.lab == "v2"
    unversioned = ds.subset(np.arange(len(ds)))
    unversioned.lab = None
    assert unversioned.content_hash() != ds.content_hash()


@pytest.mark.slow
def test_lab_v1_reproduces_the_first_dataset_bit_for_bit():
    from pourbench.lab import synthetic_dataset

    # the same on every x86-64 CPU with AVX2 and FMA (see LAB_HASH in test_data_validation.py)
    assert synthetic_dataset(seed=0, lab="v1").content_hash() == "0cd1418c66f36a15"


def test_default_lab_is_bit_identical_to_its_array_code_version(default_dataset):
    """The compiled 1 kHz loop and physics step (numba) give the dataset the array code gave,
    bit for bit (the hash the numpy loop produced on an AVX2 CPU, pinned when it was replaced;
    the same on AVX-512 CPUs since the lab's functions are the C library's)."""
    assert default_dataset.content_hash() == "58595b585aa7345a"


def test_granular_pours_start_at_larger_angles(default_dataset):
    from pourbench.eval.card._card import flow_onsets

    # the card's per-material onset (card_stats' "onset_deg"), without its realism statistics
    onsets = flow_onsets(default_dataset)
    material = default_dataset.meta["material"].to_numpy()
    onset = {m: float(np.nanmedian(onsets[material == m])) for m in ("water", "beans", "ice")}
    assert onset["water"] + 10 < onset["beans"] < onset["ice"]


def test_mass_is_conserved(small_dataset):
    ds = small_dataset
    m = ds.meta
    # the level readings weigh the batch's true (bulk) density, not the nominal one in z
    lost_lbf = static_weight_lbf(m.v_poured_ml + m.v_spilled_ml) * m.rho_true
    diff = ds.context[:, 0] - ds.context[:, 2]
    # 500-sample means: noise ~ 4 mN / sqrt(500) per reading
    np.testing.assert_allclose(diff, lost_lbf, atol=2e-3)
    assert (m.v_poured_ml + m.v_spilled_ml <= m.v_init_ml + 1e-9).all()
    assert np.allclose(m.v_poured_ml + m.v_spilled_ml + m.v_final_ml, m.v_init_ml, rtol=1e-9)


def test_replay_reproduces_demonstrations(small_dataset):
    ds = small_dataset
    env = PhysicsEnv(ds, noise=False)
    f = env.replay(ds.theta, ds.lengths)
    poured_rel = np.abs(env.poured_ml - ds.meta.v_poured_ml) / ds.meta.v_poured_ml
    assert np.percentile(poured_rel, 95) < 0.02 and np.median(poured_rel) < 0.002
    err = np.concatenate([f[i, :L] - ds.force[i, :L] for i, L in enumerate(ds.lengths)])
    omega = np.concatenate([np.gradient(ds.theta[i, :L]) / ds.dt for i, L in enumerate(ds.lengths)])
    slow = np.abs(omega) < 15
    # where the cup moves slowly the force agrees to a few mlbf: the 60 Hz replay cannot
    # carry the inertial force of the 9.5 Hz tremor that the 1 kHz demonstration felt
    assert np.median(np.abs(err[slow])) < 2e-3
    rel_rms = np.array([np.sqrt(np.mean((f[i, :L] - ds.force[i, :L]) ** 2)) for i, L in enumerate(ds.lengths)])
    assert np.median(rel_rms / ds.context[:, 0]) < 0.02


def test_physics_env_replays_in_each_trials_hidden_conditions(small_dataset):
    ds = small_dataset.subset(np.flatnonzero(small_dataset.meta.material == "water")[:10])
    same = PhysicsEnv(ds, noise=False)
    same.replay(ds.theta, ds.lengths)
    np.testing.assert_allclose(same.poured_ml + same.spilled_ml, ds.meta.v_poured_ml + ds.meta.v_spilled_ml,
                               rtol=0.03, atol=1.0)
    other = ds.meta.copy()
    other["discharge_coeff"] = other["discharge_coeff"] * 0.6
    slower = PhysicsEnv(other, noise=False)
    slower.replay(ds.theta, ds.lengths)
    assert np.median(slower.poured_ml / same.poured_ml) < 0.95


def test_generation_is_deterministic():
    from pourbench.lab import simulate_lab

    a = simulate_lab(12, seed=5)[0]
    b = simulate_lab(12, seed=5)[0]
    c = simulate_lab(12, seed=6)[0]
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


def test_the_built_ins_keep_the_committed_keys(default_dataset):
    """Planning the committed run on lab draw 0 names exactly its committed job files (a
    built-in's key holds no code digest: pourbench's version stands for it)."""
    from pourbench.eval import build_config
    from pourbench.eval.harness._plan import plan_jobs
    from pourbench.methods import method_code_identity

    cfg = build_config(run_file=ROOT / "results" / "default" / "run.toml")
    specs = plan_jobs(default_dataset, "dataset.npz", default_dataset.content_hash(), cfg, ROOT / "results/default", 1)
    committed = {p.name for p in (ROOT / "results" / "default" / "jobs").glob("*.json")}
    assert len(specs) == len(committed) == 147
    assert {s.path.name for s in specs} == committed
    assert method_code_identity("mean") == {}
