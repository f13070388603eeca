"""The compiled 16-unit LSTM (``pourbench.methods._lstm_kernel``) against torch's, and its
independence of the CPU's vector units."""

import contextlib
import io
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch

from pourbench.methods import NetworkTask, SeqNet, train_networks
from pourbench.methods._float32 import exp32, sigmoid32, tanh32
from pourbench.methods._lstm_kernel import KernelNet, KernelTrainer
from pourbench.methods._training import bucket_loss

N_IN = 10


def _batch(kind, n=7, T=45, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, T, N_IN)).astype(np.float32)
    L = rng.integers(1, T + 1, n)
    L[0] = T
    y = (rng.normal(size=(n, T)) if kind == "regression" else rng.random((n, T)) < 0.3).astype(np.float32)
    return x, y, L


def _net(n_out, seed=0):
    torch.manual_seed(seed)
    return SeqNet(N_IN, n_out)


def test_weights_go_to_the_kernel_and_back_unchanged():
    net = _net(2)
    back = KernelNet.from_seqnet(net).to_seqnet()
    for (k, a), (_, b) in zip(net.state_dict().items(), back.state_dict().items()):
        assert torch.equal(a, b), k
    state = torch.get_rng_state()
    KernelNet.from_seqnet(net).to_seqnet()
    assert torch.equal(state, torch.get_rng_state())  # making a SeqNet leaves torch's generator alone


@pytest.mark.parametrize("n_out", [1, 2])
def test_forward_equals_torch_within_1e_5(n_out):
    x, _, L = _batch("regression")
    net = _net(n_out)
    with torch.no_grad():
        ref = net(torch.tensor(x)).numpy()
    out = KernelNet.from_seqnet(net).forward(x, L)
    valid = np.arange(x.shape[1])[None, :] < L[:, None]
    assert np.abs(out - ref)[valid].max() <= 1e-5
    assert np.all(out[~valid] == 0)  # no step past a trial's length is computed


def test_step_by_step_equals_the_whole_sequence_and_torchs_step():
    x, _, _ = _batch("regression", n=4, T=30)
    net = _net(2)
    kn = KernelNet.from_seqnet(net)
    whole = kn.forward(x)
    h, c = kn.initial_state(x[:, 0])
    state = net.initial_state(torch.tensor(x[:, 0]))
    for t in range(x.shape[1]):
        out = kn.step(x[:, t], h, c)
        np.testing.assert_array_equal(out, whole[:, t])  # the same arithmetic, bit for bit
        with torch.no_grad():
            ref, state = net.step(torch.tensor(x[:, t]), state)
        assert np.abs(out - ref.numpy()).max() <= 1e-5


@pytest.mark.parametrize("kind", ["regression", "classification"])
def test_loss_and_gradients_equal_torch_autograd_within_1e_5(kind):
    x, y, L = _batch(kind)
    n_out = 1 if kind == "regression" else 2
    net = _net(n_out, seed=3)
    mask = torch.tensor((np.arange(x.shape[1])[None, :] < L[:, None]).astype(np.float32))
    loss = bucket_loss(net(torch.tensor(x)), torch.tensor(y), mask, kind, 3.0)
    loss.backward()
    kn = KernelNet.from_seqnet(net)
    trainer = KernelTrainer(kn, lr=1e-2)
    idx = np.arange(len(L))
    value, grad = trainer.loss_and_gradient(x, y, L.astype(np.int64), idx, kind == "classification", 3.0)
    assert value == pytest.approx(float(loss.detach()), rel=1e-6)
    assert kn.loss(x, y, L, kind == "classification", 3.0) == pytest.approx(value, rel=1e-6)
    back = KernelNet(N_IN, 16, n_out, grad.astype(np.float32)).to_seqnet()
    for (name, p), (_, g) in zip(net.named_parameters(), back.named_parameters()):
        err = np.abs(p.grad.numpy() - g.detach().numpy()).max()
        assert err <= 1e-5 * max(1.0, np.abs(p.grad.numpy()).max()), (name, err)
    # a gradient is the sum of its trials' gradients, added into the buffer given
    _, first = trainer.loss_and_gradient(x, y, L.astype(np.int64), idx[:3], kind == "classification", 3.0)
    _, both = trainer.loss_and_gradient(x, y, L.astype(np.int64), idx[3:], kind == "classification", 3.0,
                                        first.copy())
    np.testing.assert_allclose(both, grad, rtol=1e-12, atol=1e-12)


def test_clipping_and_adam_follow_torch_over_ten_steps():
    x, y, L = _batch("regression")
    net = _net(1, seed=5)
    kn = KernelNet.from_seqnet(net)
    trainer = KernelTrainer(kn, lr=1e-2, max_norm=0.05)  # small enough that every step is clipped
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    mask = torch.tensor((np.arange(x.shape[1])[None, :] < L[:, None]).astype(np.float32))
    for _ in range(10):
        opt.zero_grad()
        bucket_loss(net(torch.tensor(x)), torch.tensor(y), mask, "regression", float(len(L))).backward()
        norm = float(torch.nn.utils.clip_grad_norm_(net.parameters(), 0.05))
        assert norm > 0.05
        opt.step()
        _, grad = trainer.loss_and_gradient(x, y, L.astype(np.int64), np.arange(len(L)), False, float(len(L)))
        trainer.step(grad)
    for (name, p), (_, q) in zip(net.state_dict().items(), kn.to_seqnet().state_dict().items()):
        assert torch.allclose(p, q, atol=2e-5, rtol=0), name


def test_a_compiled_task_trains_as_the_torch_one_does():
    x, y, L = _batch("regression", n=40, T=30, seed=2)
    tasks = [NetworkTask("vel", x, y, L, "regression", 1, 6, 11, checkpoints=(3,), batch_trials=8, lr=1e-2,
                         kernel=k) for k in ("torch", "compiled")]
    (net_t, log_t, snap_t), (net_c, log_c, snap_c) = train_networks(tasks, schedule="minibatch", progress=False)
    np.testing.assert_allclose(log_c.loss, log_t.loss, rtol=1e-4)
    assert sorted(snap_c) == [3]
    for (name, p), (_, q) in zip(net_t.state_dict().items(), net_c.state_dict().items()):
        assert torch.allclose(p, q, atol=1e-4, rtol=0), name
    with pytest.raises(ValueError, match="unknown kernel 'numba'"):
        train_networks([NetworkTask("vel", x, y, L, "regression", 1, 1, 0, kernel="numba")], progress=False)


def test_the_learned_force_trains_and_steps_in_the_kernel(small_dataset):
    """frc, the learned environment's network, trains in the compiled kernel on the CPU (torch on
    CUDA); its environment, stepped in the kernel, gives torch's forward of the same network
    within 1e-5 lbf, and its error is the one torch's forward gives."""
    from pourbench.methods import ForceModel, SequenceScaling

    ds = small_dataset.subset(np.arange(24))
    sc = SequenceScaling.from_dataset(ds)
    assert ForceModel(device="cpu").task(ds, 0, sc).kernel == "compiled"
    assert ForceModel(device="cuda").task(ds, 0, sc).kernel == "torch"
    fm = ForceModel(preset="smoke", epochs={"frc": 3}, progress=False).fit(ds, seed=0)
    (expected, _, _), = train_networks([ForceModel(preset="smoke", epochs={"frc": 3}).task(ds, 0, fm.scaling_)],
                                       progress=False)
    for (name, p), (_, q) in zip(expected.state_dict().items(), fm.net_.state_dict().items()):
        assert torch.equal(p, q), name
    x = torch.tensor(fm.scaling_.force_inputs(ds.padded("theta", "last"), ds.context), dtype=torch.float32)
    with torch.no_grad():
        by_torch = fm.net_(x)[..., 0].double().numpy() * fm.scaling_.f_std + fm.scaling_.f_mean
    env = fm.force_env(ds.context)
    theta = ds.padded("theta", "last")
    stepped = np.stack([env.reset(theta[:, 0])] + [env.step(theta[:, t]) for t in range(1, 60)], axis=1)
    np.testing.assert_allclose(stepped, by_torch[:, :60], rtol=0, atol=1e-5)
    valid = np.arange(ds.t_max)[None, :] < ds.lengths[:, None]
    with torch.no_grad():
        zeros = torch.tensor(fm.scaling_.force_inputs(ds.padded("theta", "zero"), ds.context), dtype=torch.float32)
        pf = fm.net_(zeros)[..., 0].double().numpy() * fm.scaling_.f_std + fm.scaling_.f_mean
    torch_error = float((((pf - ds.padded("force", "zero")) ** 2 * valid).sum(1) / ds.lengths).mean())
    assert fm.error(ds) == pytest.approx(torch_error, rel=1e-4)


def _ulps(f, x, ref):
    out = np.array([f(v) for v in x], dtype=np.float64)
    exact = ref(x.astype(np.float64))
    return np.abs(out - exact) / np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)


def test_the_activations_are_within_a_few_ulp_of_the_exact_values():
    rng = np.random.default_rng(0)
    wide = np.concatenate([rng.uniform(-87, 88, 20_000), [-87.0, 0.0, 1e-30, 88.0]]).astype(np.float32)
    narrow = np.concatenate([rng.uniform(-20, 20, 20_000), rng.uniform(-0.6, 0.6, 20_000),
                             np.float32(10.0) ** -np.arange(1, 30)]).astype(np.float32)
    narrow = np.concatenate([narrow, -narrow])
    assert _ulps(exp32, wide, np.exp).max() <= 1.5
    assert _ulps(tanh32, narrow, np.tanh).max() <= 1.5
    assert _ulps(sigmoid32, narrow, lambda v: 1 / (1 + np.exp(-v))).max() <= 2.5
    assert exp32(np.float32(-200.0)) > 0 and np.isfinite(exp32(np.float32(200.0)))  # clamped, not 0 or inf
    assert tanh32(np.float32(50.0)) == 1.0 and tanh32(np.float32(-50.0)) == -1.0
    assert np.isnan(exp32(np.float32("nan"))) and np.isnan(tanh32(np.float32("nan")))


_TRAIN_SCRIPT = textwrap.dedent("""
    import hashlib, sys
    import numpy as np
    import pourbench
    from pourbench.methods import NetworkTask, train_networks
    rng = np.random.default_rng(1)
    x = rng.normal(size=(24, 40, 10)).astype(np.float32)
    L = rng.integers(5, 41, 24)
    y = rng.normal(size=(24, 40)).astype(np.float32)
    c = (rng.random((24, 40)) < 0.3).astype(np.float32)
    tasks = [NetworkTask("vel", x, y, L, "regression", 1, 3, 4, batch_trials=8, lr=1e-2, kernel="compiled"),
             NetworkTask("stp", x, c, L, "classification", 2, 3, 5, batch_trials=8, lr=1e-2, kernel="compiled")]
    h = hashlib.sha256()
    for net, log, _ in train_networks(tasks, schedule="minibatch", progress=False):
        for v in net.state_dict().values():
            h.update(v.numpy().tobytes())
        h.update(np.asarray(log.loss).tobytes())
    print(h.hexdigest())
""")


def test_training_gives_the_same_bits_when_numba_compiles_for_another_cpu(tmp_path):
    """Compiled for this CPU's vector units (here) and for a generic x86-64 (SSE2, no AVX, no
    FMA; in a process of its own, with a cache of its own), the kernel trains to the same
    bits: its arithmetic does not depend on the vector width."""
    here = io.StringIO()
    with contextlib.redirect_stdout(here):
        exec(_TRAIN_SCRIPT, {})
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp_path)}
    generic = subprocess.run([sys.executable, "-c", _TRAIN_SCRIPT], env=env, capture_output=True, text=True,
                             timeout=600)
    assert generic.returncode == 0, generic.stderr
    assert len(here.getvalue().strip()) == 64
    assert generic.stdout.strip() == here.getvalue().strip()
