"""The learned force-feedback policy: its features, its closed loop, and that it pours by the force."""

import numpy as np
import pytest

from pourbench.methods import Contexts, get_method
from pourbench.methods import flow_rate, lowpass, poured_fraction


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
    i = next(k for k, seg in enumerate(m._segments(rec)) if seg is not None)
    t0, peak, _ = m._segments(rec)[i]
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
    _, X, _, _, _, _ = m._rows(one, np.random.default_rng(0))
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


def test_it_pours_closed_loop_and_pours_worse_without_the_force(cup_fit):
    from pourbench.eval import outcome
    from pourbench.methods import rollout
    from pourbench.sim import PhysicsEnv

    m, train, _ = cup_fit
    contexts = train.subset(np.arange(0, len(train), 4))
    errors = {}
    for force_input in ("sensed", "frozen"):
        m.set_params(force_input=force_input)
        r = rollout(m, PhysicsEnv(contexts, seed=0), contexts.context, contexts.theta[:, 0], t_max=contexts.t_max)
        out = outcome(contexts, r.theta, r.lengths, r.stopped)
        errors[force_input] = float(np.median(np.abs(out["pour_error_pct"])))
        if force_input == "sensed":
            assert r.stopped.mean() >= 0.9
            # set down where it started, never below upright
            assert np.all(r.theta[np.arange(len(contexts)), r.lengths - 1] - contexts.theta[:, 0] > -1e-9)
    m.set_params(force_input="sensed")
    assert errors["sensed"] < 15.0 and errors["frozen"] > 2 * errors["sensed"], errors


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
