import numpy as np
import pytest

from pourbench.methods import get_method


def test_knn_replays_nearest_demo(small_dataset):
    from pourbench.methods import rollout
    from pourbench.sim import PhysicsEnv

    sub = small_dataset.subset(np.arange(5))
    m = get_method("knn").fit(small_dataset)
    r = rollout(m, PhysicsEnv(sub, noise=False), sub.context, sub.theta[:, 0], t_max=2000)
    for i in range(5):
        assert r.lengths[i] == sub.lengths[i]
        np.testing.assert_allclose(r.theta[i, : sub.lengths[i]], sub.theta[i, : sub.lengths[i]], atol=1e-9)


def test_force_servo_pours_the_amount_that_f_final_asks_for(small_dataset):
    # the lab's hidden conditions change how fast material leaves; reading the force
    # gets the amount right where replaying the nearest demonstration does not
    from pourbench.data import split
    from pourbench.eval import outcome
    from pourbench.methods import rollout
    from pourbench.sim import PhysicsEnv

    train, test = split(small_dataset, "cup")
    errors = {}
    for name in ("force-servo", "knn"):
        m = get_method(name).fit(train.recorded())
        r = rollout(m, PhysicsEnv(test, seed=0), test.context, test.theta[:, 0], t_max=small_dataset.t_max)
        out = outcome(test, r.theta, r.lengths, r.stopped)
        errors[name] = np.median(np.abs(out["pour_error_pct"]))
        if name == "force-servo":
            assert r.stopped.all() and np.all(np.abs(r.theta[np.arange(len(test)), r.lengths - 1]
                                                     - test.theta[:, 0]) < 0.5)
    assert errors["force-servo"] < 5.0 and errors["force-servo"] < 0.5 * errors["knn"], errors


def _cup_rollouts(small_dataset, name, **params):
    from pourbench.data import split
    from pourbench.methods import rollout
    from pourbench.sim import PhysicsEnv

    train, test = split(small_dataset, "cup")
    m = get_method(name, **params).fit(train.recorded())
    r = rollout(m, PhysicsEnv(test, seed=0), test.context, test.theta[:, 0], t_max=small_dataset.t_max)
    return train, test, r


@pytest.mark.parametrize("name", ["gmr", "promp"])
def test_time_indexed_methods_pour_smoothly_from_upright_to_upright(small_dataset, name):
    from pourbench.eval.metrics._outcome import ending, out_of_range

    train, test, r = _cup_rollouts(small_dataset, name)
    top = max(t.max() for t in train.theta_list())
    assert ending(r.theta, r.lengths, r.stopped)["stopped"].mean() >= 0.95
    assert not out_of_range(r.theta, r.lengths, top).any()
    # smooth: no step-to-step change of speed larger than the demonstrations' own
    demo_jerk = max(np.abs(np.diff(t, 2)).max() for t in train.theta_list())
    gen_jerk = max(np.abs(np.diff(t, 2)).max() for t in r.theta_list())
    assert gen_jerk <= demo_jerk, (gen_jerk, demo_jerk)


def test_gmr_ds_returns_upright_and_stops_on_its_own(small_dataset):
    from pourbench.eval.metrics._outcome import ending, out_of_range

    train, test, r = _cup_rollouts(small_dataset, "gmr-ds")
    top = max(t.max() for t in train.theta_list())
    e = ending(r.theta, r.lengths, r.stopped)
    assert e["stopped"].mean() >= 0.95 and not e["cut"].any(), e
    assert not out_of_range(r.theta, r.lengths, top).any()
