"""The LSTM trainer: two kernels, one result; checkpoints; the robust variants' invariants."""

import numpy as np
import pytest
import torch

from pourbench.methods import (LSTMGenerator, NetworkTask, RobustLSTMGenerator, SeqNet, get_method, train_network,
                               train_networks)


def _tasks(seed, n=24, T=30, epochs=(4, 3)):
    """One seed's three networks; every seed's over the same trials, as in a job."""
    rng = np.random.default_rng(0)
    lengths = rng.integers(5, T + 1, n)
    x = rng.standard_normal((n, T, 10)).astype(np.float32)
    xf = rng.standard_normal((n, T, 9)).astype(np.float32)
    y = rng.standard_normal((n, T))
    labels = (np.arange(T)[None] >= lengths[:, None] - 4).astype(float)
    return [NetworkTask("vel", x, y, lengths - 1, "regression", 1, epochs[0], 100 + seed),
            NetworkTask("stp", x, labels, lengths, "classification", 2, epochs[1], 200 + seed),
            NetworkTask("frc", xf, y, lengths, "regression", 1, epochs[1], 300 + seed)]


def _same(a, b):
    sa, sb = a.state_dict(), b.state_dict()
    return all(sa[k].equal(sb[k]) for k in sa)


def test_batched_networks_train_alone_and_together_bit_for_bit():
    alone = train_networks(_tasks(0), batched=True, progress=False)
    together = train_networks(_tasks(1) + _tasks(0) + _tasks(2), batched=True, progress=False)
    assert not _same(together[0][0], alone[0][0])  # another seed, another network
    for (net_a, log_a, _), (net_b, log_b, _) in zip(alone, together[3:6]):
        assert _same(net_a, net_b)
        assert log_a.loss == log_b.loss


@pytest.mark.parametrize("schedule", ["full", "buckets"])
def test_the_two_kernels_agree(schedule):
    tasks = _tasks(0)
    one = train_networks(tasks, batched=False, schedule=schedule, buckets=3, progress=False)
    many = train_networks(tasks, batched=True, schedule=schedule, buckets=3, progress=False)
    for (a, la, _), (b, lb, _) in zip(one, many):
        np.testing.assert_allclose(la.loss, lb.loss, rtol=2e-4)
        for k, v in a.state_dict().items():
            np.testing.assert_allclose(v.numpy(), b.state_dict()[k].numpy(), atol=2e-4)


def test_networks_of_different_sizes_keep_their_own_shapes():
    nets = [net for net, _, _ in train_networks(_tasks(0), batched=True, progress=False)]
    assert [n.init.in_features for n in nets] == [10, 10, 9]
    assert [n.out.out_features for n in nets] == [1, 2, 1]


def test_a_checkpoint_is_the_network_trained_for_that_many_epochs():
    long = _tasks(0, epochs=(5, 5))[:1]
    long[0].checkpoints = (2, 5)
    (net, _, snaps), = train_networks(long, progress=False)
    short = _tasks(0, epochs=(2, 2))[:1]
    (net2, _, _), = train_networks(short, progress=False)
    assert _same(snaps[2], net2)
    assert _same(snaps[5], net)


def test_bucketed_full_batch_equals_the_padded_batch_and_the_papers_loss():
    torch.manual_seed(0)
    n, T = 24, 50
    lengths = np.random.default_rng(0).integers(5, T + 1, n)
    x = torch.randn(n, T, 10)
    y = torch.randn(n, T)
    losses = []
    for buckets in (1, 5):
        torch.manual_seed(1)
        net = SeqNet(10, 1)
        losses.append(train_network(net, x, y, lengths, "regression", 3, seed=0, progress=False,
                                    buckets=buckets).loss)
    np.testing.assert_allclose(losses[0], losses[1], rtol=1e-5)
    torch.manual_seed(1)
    net = SeqNet(10, 1)
    with torch.no_grad():
        out = net(x)[..., 0]
    ref = np.mean([((out[i, :L] - y[i, :L]) ** 2).mean().item() for i, L in enumerate(lengths)])
    assert losses[0][0] == pytest.approx(ref, rel=1e-5)


def test_the_batched_adam_is_torchs_adam():
    task = _tasks(0, epochs=(3, 3))[:1]
    (a, _, _), = train_networks(task, batched=False, progress=False)
    (b, _, _), = train_networks(task, batched=True, progress=False)
    for k, v in a.state_dict().items():
        np.testing.assert_allclose(v.numpy(), b.state_dict()[k].numpy(), atol=1e-5)


def test_tasks_over_different_trials_are_refused():
    t = _tasks(0)
    t[1].x = t[1].x[:10]
    with pytest.raises(ValueError, match="same 24 trials"):
        train_networks(t, progress=False)


@pytest.fixture(scope="module")
def lab(small_dataset):
    return small_dataset.subset(np.arange(24))


FAST = dict(preset="smoke", epochs={"vel": 8, "stp": 4, "frc": 4}, progress=False)


def test_checkpoints_switch_the_networks(lab):
    m = LSTMGenerator(train_frc=False, **FAST).fit(lab)
    assert [c["vel"] for c in m.checkpoints_] == [2, 4, 6, 8]
    last = m.vel_
    m.use_checkpoint(0)
    assert m.checkpoint_ == 0 and not _same(m.vel_, last)
    m.use_checkpoint(-1)
    assert _same(m.vel_, last)
    with pytest.raises(IndexError, match="kept 4"):
        m.use_checkpoint(4)


def test_dagger_without_rounds_is_the_papers_training(lab):
    base = LSTMGenerator(train_frc=False, **FAST).fit(lab, seed=3)
    robust = RobustLSTMGenerator(iterations=0, train_frc=False, **FAST).fit(lab, seed=3)
    assert _same(base.vel_, robust.vel_) and _same(base.stp_, robust.stp_)
    assert robust.force_model_ is None  # frc was needed for the rounds only


def test_dagger_rounds_are_checkpoints_and_move_the_networks(lab):
    m = RobustLSTMGenerator(iterations=2, dagger_epochs=2, train_frc=True, **FAST).fit(lab, seed=0)
    assert [c["dagger"] for c in m.checkpoints_] == [0, 1, 2]
    m.use_checkpoint(0)
    first = m.vel_.state_dict()["lstm.weight_hh_l0"].clone()
    m.use_checkpoint(2)
    assert not m.vel_.state_dict()["lstm.weight_hh_l0"].equal(first)
    assert m.force_model_ is not None


def test_noise_strategies_add_one_perturbed_copy(lab):
    m = RobustLSTMGenerator(strategy="dart", train_frc=False, **FAST)
    m.fit(lab)
    x, y, L, xs, ys, Ls = m.training_targets(lab, m.scaling_)
    xa, ya, xsa = m._augment(x, y, xs, 0)
    assert xa.shape[0] == 2 * x.shape[0]
    np.testing.assert_array_equal(xa[: len(x)], x)  # the clean demonstrations are kept
    assert not np.allclose(xa[len(x):, :, 0], x[..., 0])  # theta input perturbed
    np.testing.assert_array_equal(xa[len(x):, :, 1:], x[..., 1:])  # the force input is not
    with pytest.raises(ValueError, match="parameter strategy='magic' is not accepted"):
        RobustLSTMGenerator(strategy="magic", **FAST).fit(lab)


def test_max_trials_subsamples_by_seed(lab):
    m = get_method("lstm", max_trials=10, train_frc=False, **FAST).fit(lab, seed=1)
    assert m.n_train_trials_ == 10


def test_a_target_loss_ends_training_at_the_first_epoch_that_reaches_it():
    tasks = _tasks(0, epochs=(30, 3))[:1]
    free = train_networks(tasks, schedule="minibatch", buckets=3, progress=False)[0][1].loss
    reached = next(e for e, loss in enumerate(free) if loss <= free[9])  # the first epoch at or below epoch 10's loss
    target = NetworkTask(**{**tasks[0].__dict__, "target_loss": free[9]})
    stopped = train_networks([target], schedule="minibatch", buckets=3, progress=False)[0][1].loss
    assert len(stopped) == reached + 1 and stopped == free[: reached + 1]


def test_the_default_preset_trains_vel_to_the_papers_band_and_records_the_copy_baseline(lab):
    from pourbench.methods import VEL_TARGET_MSE

    m = LSTMGenerator(train_frc=False, progress=False).fit(lab, seed=0)
    err = m.training_errors_
    assert err["vel_mse"] <= VEL_TARGET_MSE["default"] or err["vel_epochs"] == 300
    # copy-the-last-velocity, computed here from the trials themselves
    per = [np.mean(np.diff(lab.theta[i, :L], 2) ** 2) for i, L in enumerate(lab.lengths)]
    assert err["copy_last_mse"] == pytest.approx(np.mean(per), rel=1e-4)


def test_a_tasks_own_batch_size_and_learning_rate_are_the_ones_it_trains_with():
    import dataclasses

    vel = _tasks(0, n=48)[0]
    own = dataclasses.replace(vel, batch_trials=16, lr=2e-2)
    by_call = train_networks([vel], lr=2e-2, schedule="minibatch", buckets=48 // 16, progress=False)[0][0]
    by_task = train_networks([own], schedule="minibatch", progress=False)[0][0]
    default = train_networks([vel], schedule="minibatch", progress=False)[0][0]  # 32 trials, lr 5e-3
    assert _same(by_task, by_call)
    assert not _same(by_task, default)


def test_the_default_recipe_is_the_lstm_tasks_and_in_its_tag():
    from pourbench.methods._presets import MINIBATCH, RECIPE

    assert LSTMGenerator.get_tag("recipe") == RECIPE
    assert RECIPE["minibatch"]["vel"] == list(MINIBATCH["vel"]) and RECIPE["epochs"]["default"]["stp"] == 20


def test_a_target_loss_stops_only_where_the_final_weights_reach_the_confirmation():
    import dataclasses

    from pourbench.methods._training import _loss_scale, bucket_loss

    vel = dataclasses.replace(_tasks(0, n=48)[0], epochs=60, target_loss=1e9)  # any epoch's mean reaches it
    assert len(train_networks([vel], schedule="minibatch", progress=False)[0][1].loss) == 1
    # the loss after one epoch, then a confirmation between it and the loss after 60
    one = train_networks([dataclasses.replace(vel, epochs=1, target_loss=None)], schedule="minibatch",
                         progress=False)[0][0]
    x, y = torch.as_tensor(vel.x), torch.as_tensor(vel.y, dtype=torch.float32)
    mask = (torch.arange(x.shape[1])[None] < torch.as_tensor(vel.lengths)[:, None]).float()
    scale = _loss_scale("regression", np.asarray(vel.lengths))

    def loss(net):
        with torch.no_grad():
            return float(bucket_loss(net(x), y, mask, "regression", scale))

    confirm = 0.8 * loss(one)
    net, log, _ = train_networks([dataclasses.replace(vel, confirm_loss=confirm)], schedule="minibatch",
                                 progress=False)[0]
    assert 1 < len(log.loss) < 60 and loss(net) <= confirm * (1 + 1e-5)
