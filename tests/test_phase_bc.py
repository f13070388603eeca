"""The learned force-feedback policy: its features, its closed loop, its controls (the
force-blind twin, another trial's force, the raw force), and that it pours by the force."""

import numpy as np
import pytest

from pourbench.methods import Contexts, get_method
from pourbench.methods import flow_rate, lowpass, poured_fraction
from pourbench.methods._phase_bc_rows import segments, training_rows


def test_lowpass_and_flow_rate_match_the_step_by_step_recursion():
    rng = np.random.default_rng(0)
    x = rng.normal(size=50).cumsum()
    y = np.empty_like(x)
    y[0] = x[0]
    for t in range(1, x.size):
        y[t] = y[t - 1] + 0.2 * (x[t] - y[t - 1])
    np.testing.assert_allclose(lowpass(x, 0.2), y, rtol=1e-12, atol=1e-12)
    k, dt = 5, 0.1
    expected = np.array([(x[t] - x[max(t - k, 0)]) / (k * dt) for t in range(x.size)])
    np.testing.assert_allclose(flow_rate(x, k, dt), expected, rtol=1e-12)
    z = np.array([[1.0, 0.2, 0.4, 0, 0, 0, 0, 1.0]])
    np.testing.assert_allclose(poured_fraction(np.array([1.0, 0.7, 0.4]), z), [0.0, 0.5, 1.0])


@pytest.fixture(scope="module")
def cup_fit(small_dataset):
    from pourbench.data import split

    train, test = split(small_dataset, "cup")
    m = get_method("phase-bc", epochs=8, progress=False).fit(train.recorded(), seed=0)
    return m, train, test


def test_a_rollout_reads_the_inputs_the_network_was_trained_on(cup_fit):
    # stepping the policy through a demonstration (teacher forced) must give the network's
    # prediction on that demonstration's training rows: one feature function for both
    m, train, _ = cup_fit
    rec = train.recorded()
    i = next(k for k, seg in enumerate(segments(rec)) if seg is not None)
    t0, peak, _ = segments(rec)[i]
    one = rec.subset([i])
    m.reset(Contexts(z=one.context, theta_1=one.theta[:, 0], f_1=one.force[:, 0], t_max=one.t_max))
    m._rest[:] = t0
    stepped, forward = [], []
    for t in range(peak - 1):
        omega, _ = m.step(one.theta[:, t], one.force[:, t])
        stepped.append(omega[0])
        forward.append(m._phase[0] == 1)
    import torch

    params = m.get_params()
    m.set_params(row_step=1, copies=0)  # the clean rows, every step
    _, X, _, _, _, _ = training_rows(m, one, np.random.default_rng(0))
    m.set_params(**params)
    with torch.no_grad():
        chunks = m.velocity_net_(torch.from_numpy(X[: peak - 1 - t0])).numpy() * m.omega_scale_
    # temporal ensembling, computed here: every prediction made for a step, older ones
    # weighted exp(decay * age)
    direct = np.empty(len(chunks))
    for j in range(len(chunks)):
        ages = np.arange(min(j, m.chunk - 1) + 1)
        w = np.exp(m.ensemble_decay * ages)
        direct[j] = np.sum(w * chunks[j - ages, ages]) / w.sum()
    # the rollout clips to the workspace; inside it the two agree to float32 rounding
    # (until its own switch turns it back, which may come before the demonstration's peak)
    keep = np.asarray(forward[t0:])
    assert keep.sum() > 0.5 * keep.size
    np.testing.assert_allclose(np.asarray(stepped[t0:])[keep], direct[keep], atol=1e-4)


def test_it_pours_closed_loop_and_pours_worse_with_another_trials_force(cup_fit):
    from pourbench.eval import outcome
    from pourbench.methods import rollout
    from pourbench.sim import PhysicsEnv

    m, train, _ = cup_fit
    contexts = train.subset(np.arange(0, len(train), 4))
    errors = {}
    for force_input in ("sensed", "shuffled"):
        m.set_params(force_input=force_input)
        r = rollout(m, PhysicsEnv(contexts, seed=0), contexts.context, contexts.theta[:, 0], t_max=contexts.t_max)
        out = outcome(contexts, r.theta, r.lengths, r.stopped)
        errors[force_input] = float(np.median(np.abs(out["pour_error_pct"])))
        if force_input == "sensed":
            assert r.stopped.mean() >= 0.9
            # set down where it started, never below upright
            assert np.all(r.theta[np.arange(len(contexts)), r.lengths - 1] - contexts.theta[:, 0] > -1e-9)
    m.set_params(force_input="sensed")
    assert errors["sensed"] < 15.0 and errors["shuffled"] > 2 * errors["sensed"], errors


def test_fit_is_deterministic_for_a_seed_and_records_the_copy_baseline(small_dataset):
    from pourbench.data import split

    train, _ = split(small_dataset, "cup")
    a = get_method("phase-bc", epochs=1, hidden=8, progress=False).fit(train.recorded(), seed=4)
    b = get_method("phase-bc", epochs=1, hidden=8, progress=False).fit(train.recorded(), seed=4)
    assert a.training_errors_ == b.training_errors_
    rec = train.recorded()
    omega = [np.diff(rec.theta[i, :L]) for i, L in enumerate(rec.lengths)]
    assert a.training_errors_["copy_last_mse"] > 0 and a.n_skipped_ >= 0
    assert a.rest_steps_.size + a.n_skipped_ == len(rec) and len(omega) == len(rec)


def _clean_rows(m, rec):
    """The rows without offset copies, every step (as the first of the fit's copies)."""
    params = m.get_params()
    m.set_params(row_step=1, copies=0)
    rows = training_rows(m, rec, np.random.default_rng(0))
    m.set_params(**params)
    return rows


def test_the_shuffled_force_is_the_nearest_other_demonstration_rescaled_to_this_trial(cup_fit):
    m, train, test = cup_fit
    rec = train.recorded()
    for data in (test, train.subset(np.arange(5))):  # unseen contexts, and training trials' own
        m.set_params(force_input="shuffled")
        m.reset(Contexts(z=data.context, theta_1=data.theta[:, 0], f_1=data.force[:, 0], t_max=data.t_max))
        m.set_params(force_input="sensed")
        # the donor computed here: the nearest valid training demonstration but itself
        valid = [i for i, seg in enumerate(segments(rec)) if seg is not None]
        zs = (rec.context[valid] - rec.context.mean(0)) / (rec.context.std(0) + 1e-9)
        for k in range(len(data)):
            zk = (data.context[k] - rec.context.mean(0)) / (rec.context.std(0) + 1e-9)
            d = ((zs - zk) ** 2).sum(1)
            d[d == 0] = np.inf
            j = int(np.argmin(d))
            t0 = segments(rec)[valid[j]][0]
            donor = rec.force[valid[j], t0:rec.lengths[valid[j]]]
            # its q under this trial's f_init and f_final is the donor's own q
            np.testing.assert_allclose(poured_fraction(m._donor_force[k, :donor.size], data.context[k]),
                                       poured_fraction(donor, rec.context[valid[j]]), atol=1e-5)
            assert not np.array_equal(rec.context[valid[j]], data.context[k])


def test_the_force_blind_twin_reads_the_training_average_progress_and_no_force(small_dataset):
    from pourbench.data import split
    from pourbench.methods import smoothing_gain

    train, test = split(small_dataset, "cup")
    rec = train.recorded()
    m = get_method("phase-bc", epochs=1, hidden=8, progress_input="average", progress=False).fit(rec, seed=0)
    # the average profile computed here: every valid demonstration's q from its rows' first
    # step, padded with its last value, averaged over the demonstrations
    gain = smoothing_gain(rec.dt, m.smooth_s)
    segs = [(i, s) for i, s in enumerate(segments(rec)) if s is not None]
    qs = [poured_fraction(lowpass(rec.force[i, :rec.lengths[i]], gain), rec.context[i])[s[0]:] for i, s in segs]
    width = max(q.size for q in qs)
    profile = np.mean([np.concatenate([q, np.full(width - q.size, q[-1])]) for q in qs], axis=0)
    np.testing.assert_allclose(m.average_progress_, profile, rtol=1e-12)
    _, X, _, _, _, _ = _clean_rows(m, rec)
    i, (t0, _, settle) = segs[0]
    np.testing.assert_allclose(X[:settle - t0, 1], profile[:settle - t0], rtol=1e-6)
    # in a rollout the sensed force changes nothing
    ctx = Contexts(z=test.context, theta_1=test.theta[:, 0], f_1=test.force[:, 0], t_max=test.t_max)
    out = []
    for scale in (1.0, 0.5):
        m.reset(ctx)
        m._rest[:] = 0
        out.append([m.step(test.theta[:, t], scale * test.force[:, t])[0] for t in range(60)])
    np.testing.assert_array_equal(out[0], out[1])


def test_the_raw_force_variant_reads_the_force_scaled_by_training_constants(small_dataset):
    from pourbench.data import split
    from pourbench.methods import smoothing_gain

    train, _ = split(small_dataset, "cup")
    rec = train.recorded()
    m = get_method("phase-bc", epochs=1, hidden=8, progress_input="raw", progress=False).fit(rec, seed=0)
    assert m.force_center_ == pytest.approx(rec.context[:, 0].mean())
    assert m.force_scale_ == pytest.approx((rec.context[:, 0] - rec.context[:, 2]).mean())
    _, X, _, _, _, _ = _clean_rows(m, rec)
    i, (t0, _, settle) = next((i, s) for i, s in enumerate(segments(rec)) if s is not None)
    smoothed = lowpass(rec.force[i, :rec.lengths[i]], smoothing_gain(rec.dt, m.smooth_s))
    np.testing.assert_allclose(X[:settle - t0, 1], ((smoothed - m.force_center_) / m.force_scale_)[t0:settle],
                               rtol=1e-5, atol=1e-6)
