"""LSTM training speed: one full-batch epoch of ``vel`` on the default ``cup`` split.

Compares, in this run and on one thread: the straightforward padded full batch
(``buckets=1``), ``pack_padded_sequence`` (on a subset: it is very slow on CPU), and
pourbench's length buckets, with and without the harness's allocator setting
(``retain_freed_memory``); checks the losses agree.  Also prints the single-step
closed-loop latency (batch of 1) of a fitted ``lstm`` and ``gmr-ds``.

    python benchmarks/bench_lstm.py
"""

import time

import numpy as np
import torch

from pourbench import retain_freed_memory
from pourbench.data import split
from pourbench.lab import synthetic_dataset
from pourbench.methods import Contexts, get_method
from pourbench.methods import LSTMGenerator, SeqNet, train_network


def epoch_time(x, y, L, buckets, epochs=3):
    torch.manual_seed(0)
    net = SeqNet(x.shape[-1], 1)
    log = train_network(net, x, y, L, "regression", epochs, seed=0, progress=False, buckets=buckets)
    return log.seconds / epochs, log.loss


def packed_epoch(x, y, L):
    torch.manual_seed(0)
    net = SeqNet(x.shape[-1], 1)
    t0 = time.perf_counter()
    packed = torch.nn.utils.rnn.pack_padded_sequence(x, torch.as_tensor(L), batch_first=True, enforce_sorted=False)
    h, _ = net.lstm(packed, net.initial_state(x[:, 0]))
    h, _ = torch.nn.utils.rnn.pad_packed_sequence(h, batch_first=True, total_length=x.shape[1])
    out = net.out(h)[..., 0]
    mask = (torch.arange(x.shape[1])[None] < torch.as_tensor(L)[:, None]).float()
    loss = (((out - y) ** 2 * mask).sum(1) / mask.sum(1)).mean()
    loss.backward()
    return time.perf_counter() - t0


def latency(method, ds, n=300):
    c = Contexts(z=ds.context[:1], theta_1=ds.theta[:1, 0], f_1=ds.force[:1, 0], t_max=ds.t_max)
    method.reset(c)
    th, f = ds.theta[:1, 0].copy(), ds.force[:1, 0].copy()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        method.step(th, f)
        times.append(time.perf_counter() - t0)
    return np.median(times) * 1e3


def main():
    torch.set_num_threads(1)
    train, test = split(synthetic_dataset(), "cup")
    m = LSTMGenerator(epochs={"vel": 0, "stp": 0}, train_frc=False, progress=False)
    m.fit(train.subset(np.arange(20)))  # only to set the input standardisation
    x = torch.tensor(m.scaling_.inputs(train.padded("theta"), train.padded("force"), train.context),
                     dtype=torch.float32)
    y = torch.tensor(np.diff(train.padded("theta"), axis=1, append=0.0) / 0.5, dtype=torch.float32)
    L = train.lengths - 1
    t_pad, loss_pad = epoch_time(x, y, L, buckets=1)
    print(f"vel, {len(L)} trials, T_max {x.shape[1]}: padded full batch {t_pad:.2f} s/epoch")
    for b in (2, 4, 8):
        t_b, loss_b = epoch_time(x, y, L, buckets=b)
        same = np.allclose(loss_pad, loss_b, rtol=1e-4)
        print(f"  {b} length buckets: {t_b:.2f} s/epoch -> {t_pad / t_b:.2f}x faster; same losses: {same}")
    t_default_alloc, loss_default_alloc = epoch_time(x, y, L, buckets=8)
    kept = retain_freed_memory()
    t_pad_kept, _ = epoch_time(x, y, L, buckets=1)
    t_kept, loss_kept = epoch_time(x, y, L, buckets=8)
    print(f"freed memory kept by the allocator ({'on' if kept else 'not available'}), as in the harness:")
    print(f"  padded full batch {t_pad_kept:.2f} s/epoch; 8 buckets {t_kept:.2f} s/epoch -> "
          f"{t_pad_kept / t_kept:.2f}x faster (same allocator), {t_pad / t_kept:.2f}x against the padded "
          f"batch on the default allocator; 8 buckets {t_default_alloc / t_kept:.2f}x faster than on the "
          f"default allocator, losses bitwise identical: {loss_kept == loss_default_alloc}")
    k = 100
    t_packed = packed_epoch(x[:k], y[:k], L[:k])
    t_small, _ = epoch_time(x[:k], y[:k], L[:k], buckets=1, epochs=2)
    print(f"  pack_padded_sequence on {k} trials: {t_packed:.2f} s vs padded {t_small:.2f} s "
          f"({t_packed / t_small:.0f}x slower)")
    lstm = LSTMGenerator(preset="smoke", train_frc=False, progress=False).fit(train.subset(np.arange(60)))
    gds = get_method("gmr-ds").fit(train.subset(np.arange(200)))
    print(f"single closed-loop step, batch of 1 (median of 300): lstm {latency(lstm, test):.3f} ms, "
          f"gmr-ds {latency(gds, test):.3f} ms (a 60 Hz robot allows 16.7 ms)")


if __name__ == "__main__":
    main()
