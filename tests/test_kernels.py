"""The compiled physics step against its array code (the specification): bit for bit."""

import numpy as np
import pytest

from pourbench.sim import (PhysicsEnv, PourParams, PourState, advance, advance_numpy, advance_substeps, sensor_force,
                           sensor_force_numpy)

FIELDS = PourState.FIELDS


@pytest.fixture(scope="module")
def mixed_meta(small_lab):
    """30 trials of every material (ice's pieces, beans' avalanches, water's meniscus)."""
    meta = small_lab[0].meta
    take = np.concatenate([np.flatnonzero(meta["material"] == m)[:10] for m in ("water", "beans", "ice")])
    return meta.iloc[take].reset_index(drop=True)


@pytest.fixture(scope="module")
def mixed(mixed_meta):
    return PourParams.from_table(mixed_meta)


def _pour(n, steps, seed):
    rng = np.random.default_rng(seed)
    top = rng.uniform(60, 150, n)
    t = np.linspace(0, 1, steps)[:, None]
    return top * np.sin(np.pi * np.clip(1.3 * t, 0, 1)) + rng.normal(0, 0.3, (steps, n))


def _assert_same(a: PourState, b: PourState):
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


def test_compiled_step_equals_the_array_code_bit_for_bit(mixed):
    theta = _pour(mixed.n, 3000, 0)
    a, b = PourState.initial(mixed, theta[0]), PourState.initial(mixed, theta[0])
    for k, th in enumerate(theta[1:]):
        advance_numpy(mixed, a, th, 1e-3)
        advance(mixed, b, th, 1e-3)
        if k % 250 == 0:
            _assert_same(a, b)
            np.testing.assert_array_equal(sensor_force_numpy(mixed, a), sensor_force(mixed, b))
    _assert_same(a, b)
    # the pour did what the test needs: every material left the cups, ice in pieces
    assert (a.in_container + a.spilled > 0).mean() > 0.8 and a.chunk_count.max() >= 3
    np.testing.assert_array_equal(sensor_force_numpy(mixed, a, 10.0, -5.0), sensor_force(mixed, b, 10.0, -5.0))


def test_substeps_equal_the_array_code_and_the_environment_uses_them(mixed, mixed_meta):
    theta = _pour(mixed.n, 120, 1)
    a, b = PourState.initial(mixed, theta[0]), PourState.initial(mixed, theta[0])
    for th in theta[1:]:
        start = a.theta.copy()
        for k in range(1, 9):
            advance_numpy(mixed, a, start + (th - start) * (k / 8), (1 / 60) / 8)
        advance_substeps(mixed, b, th, 8, 1 / 60)
    _assert_same(a, b)
    env = PhysicsEnv(mixed_meta, noise=False)
    env.reset(theta[0])
    for th in theta[1:]:
        env.step(th)
    _assert_same(a, env.state)


def test_state_fields_are_rows_of_one_array(mixed):
    s = PourState.initial(mixed, 5.0)
    assert s.values.shape == (14, mixed.n) and (s.theta == 5.0).all()
    # FIELDS names the rows in order: each field reads its own row
    rows = PourState(np.arange(14.0)[:, None] * np.ones(mixed.n))
    for row, name in enumerate(PourState.FIELDS):
        flag = name in ("flowing", "wet")
        assert (np.asarray(getattr(rows, name), float) == (1.0 if flag else row)).all(), name
    s.volume[0] = 1.0  # a float field is a view
    assert s.values[3, 0] == 1.0
    s.flowing = np.ones(mixed.n, bool)  # a flag is written through its setter
    assert s.flowing.dtype == bool and s.flowing.all()
    c = s.copy()
    c.theta = 0.0
    assert (s.theta == 5.0).all()


def test_a_state_of_another_batch_is_refused_before_the_unchecked_kernels(mixed):
    other = PourState(np.zeros((14, mixed.n - 1)))
    with pytest.raises(ValueError, match="trials"):
        advance(mixed, other, np.zeros(mixed.n), 1e-3)
    with pytest.raises(ValueError, match="trials"):
        sensor_force(mixed, other)


def test_every_kind_of_caller_array_reaches_the_kernels_as_one_array_type(mixed):
    """A scalar, a list, a read-only view and a writable array give the same results and
    compile no kernel variant for read-only or strided arrays (on a fresh clone each variant
    costs its compile again: 4 s for the substeps)."""
    from numba import types

    from pourbench.sim import _kernels

    theta = np.full(mixed.n, 40.0)
    readonly = np.broadcast_to(theta, (mixed.n,))
    states = []
    for target in (40.0, [40.0] * mixed.n, readonly, theta[::-1].copy()[::-1], theta):
        s = PourState.initial(mixed, 5.0)
        advance(mixed, s, 20.0, 1e-3)
        advance_substeps(mixed, s, target, 4, 1 / 60)
        states.append((s, sensor_force(mixed, s), sensor_force(mixed, s, readonly, target)))
    for s, f, g in states[1:]:
        _assert_same(states[0][0], s)
        np.testing.assert_array_equal(states[0][1], f)
        np.testing.assert_array_equal(states[0][2], g)
    for kernel in (_kernels.advance_batch, _kernels.interpolated_steps, _kernels.force_batch):
        arrays = [a for sig in kernel.signatures for a in sig if isinstance(a, types.Array)]
        assert arrays and all(a.layout == "C" and a.mutable for a in arrays), (kernel, kernel.signatures)
