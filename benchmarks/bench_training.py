"""Training speed of the LSTM system: one seed's three networks against three seeds' nine.

On the default ``cup`` split, with a tenth of the ``default`` preset's epochs (30 / 15 /
15; the time per epoch does not change with the epoch count), it times in this run:

* today's per-network training (``batched=False``: each network a ``torch.nn.LSTM``, one
  after another), for one seed and for three;
* the batched recurrence (``batched=True``: all networks in one ``baddbmm`` per step),
  for one seed and for three;

on the CPU (one thread, as a harness job runs) and, where torch sees one, on CUDA.  It
prints each time and its ratio to one seed's per-network training on the CPU (the
issue's target: three seeds within 1.5x of it), and checks that seed 0's networks are
bitwise the same trained alone and batched with the other seeds.  Validation rollouts
are not part of it (they are timed by the harness, per job).

    python benchmarks/bench_training.py [--epochs-fraction 0.1]
"""

import argparse
import time

import torch

from pourbench.data import default_fold, split
from pourbench.lab import synthetic_dataset
from pourbench.methods import PRESETS, ForceModel, LSTMGenerator, SequenceScaling, train_networks


def tasks_for(seed, train, fraction):
    """The three networks of one seed, exactly as :class:`LSTMGenerator` trains them."""
    ep = {k: max(1, round(v * fraction)) for k, v in PRESETS["default"].items()}
    sc = SequenceScaling.from_dataset(train)
    vel, stp = LSTMGenerator(epochs=ep).training_tasks(train, seed, sc)
    return [vel, stp, ForceModel(epochs=ep).task(train, seed, sc)]


def timed(tasks, device, batched):
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    out = train_networks(tasks, device=device, batched=batched, progress=False)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return time.perf_counter() - t0, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--epochs-fraction", type=float, default=0.1)
    args = ap.parse_args()
    torch.set_num_threads(1)
    ds = synthetic_dataset()
    train, _ = split(ds, "cup", default_fold("cup", ds))
    train = train.recorded()
    one = tasks_for(0, train, args.epochs_fraction)
    three = one + tasks_for(1, train, args.epochs_fraction) + tasks_for(2, train, args.epochs_fraction)
    print(f"cup split: {len(train)} training trials, T_max {train.t_max}; epochs vel/stp/frc "
          f"{one[0].epochs}/{one[1].epochs}/{one[2].epochs} per seed")
    base, _ = timed(one, "cpu", False)
    print(f"cpu, per network, 1 seed (today's training): {base:.1f} s  (reference)")
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    for device in devices:
        for batched in (False, True):
            for label, tasks in (("1 seed", one), ("3 seeds", three)):
                if device == "cpu" and not batched and label == "1 seed":
                    continue
                t, out = timed(tasks, device, batched)
                print(f"{device}, {'batched' if batched else 'per network'}, {label}: {t:.1f} s  "
                      f"-> {t / base:.2f}x the reference")
                if batched and label == "3 seeds":
                    _, alone = timed(one, device, True)
                    same = all(a[0].state_dict()[k].equal(b[0].state_dict()[k])
                               for a, b in zip(alone, out[:3]) for k in a[0].state_dict())
                    print(f"  seed 0 bitwise the same alone and batched with seeds 1, 2: {same}")


if __name__ == "__main__":
    main()
