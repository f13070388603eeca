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


def _dba_cases():
    rng = np.random.default_rng(7)
    for case in range(12):
        n = int(rng.integers(2, 25))
        if case % 3 == 0:  # small integers: many tied paths, where the tie-breaking shows
            series = [rng.integers(0, 4, size=rng.integers(3, 15)).astype(float) for _ in range(n)]
        else:
            series = [np.cumsum(rng.normal(size=rng.integers(20, 90))) for _ in range(n)]
        size = int(rng.integers(3, 50))
        init = np.interp(np.linspace(0, 1, size), np.linspace(0, 1, len(series[0])), series[0])
        yield series, init


def test_dba_is_tslearns_barycenter_bit_for_bit():
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from tslearn.barycenters import dtw_barycenter_averaging
    from tslearn.utils import to_time_series_dataset

    from pourbench.methods._dba import dba

    for series, init in _dba_cases():
        with warnings.catch_warnings(record=True) as theirs:
            warnings.simplefilter("always", ConvergenceWarning)
            want = dtw_barycenter_averaging(to_time_series_dataset(series), barycenter_size=init.size,
                                            init_barycenter=init[:, None], max_iter=10)[:, 0]
        with warnings.catch_warnings(record=True) as ours:
            warnings.simplefilter("always", ConvergenceWarning)
            got = dba(series, init, max_iter=10)
        assert np.array_equal(got, want)
        assert len(ours) == len(theirs)


def test_dba_of_copies_of_one_series_is_that_series():
    from pourbench.methods._dba import dba

    s = np.sin(np.linspace(0, 3, 40)) * 50
    np.testing.assert_allclose(dba([s, s, s], np.zeros(40)), s, atol=1e-12)


def test_a_context_fit_is_shared_only_within_the_scope_and_is_the_fit_it_would_make(monkeypatch):
    from pourbench.methods import ContextRegressor, _contextual
    from pourbench.methods._contextual import shared_context_fits

    rng = np.random.default_rng(0)
    z, y = rng.normal(size=(40, 3)), rng.normal(size=(40, 1))
    alone = ContextRegressor("kernel_ridge", 1).fit(z, y)
    fits = []
    real = ContextRegressor._estimator
    monkeypatch.setattr(ContextRegressor, "_estimator", lambda self, n: fits.append(n) or real(self, n))
    with shared_context_fits():
        a = ContextRegressor("kernel_ridge", 1).fit(z, y)
        b = ContextRegressor("kernel_ridge", 1).fit(z, y)
        ContextRegressor("kernel_ridge", 2).fit(z, y)  # another seed: other folds, its own fit
        ContextRegressor("kernel_ridge", 1).fit(z, y + 1)  # other targets: its own fit
    assert len(fits) == 3
    assert b.model_ is not a.model_  # a copy: refitting one leaves the other
    for m in (a, b):
        np.testing.assert_array_equal(m.predict(z[:7]), alone.predict(z[:7]))
    assert _contextual._SHARED_FITS.get() is None
    ContextRegressor("kernel_ridge", 1).fit(z, y)
    assert len(fits) == 4  # outside the scope every fit is made
