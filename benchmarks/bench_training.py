"""Training speed of the LSTM system: one seed's three networks against three seeds' nine.

On the default ``cup`` split, with a tenth of the ``default`` preset's epochs (the time per
epoch does not change with the epoch count), it times in this run:

* the default recipe (mini-batches, ``vel``'s target loss) per network, in each kernel:
  the compiled kernel (``methods._lstm_kernel``: what ``vel``, ``stp`` and ``frc`` train
  with on the CPU) and torch's ``nn.LSTM`` (what they train with on CUDA), for one seed
  and for three;
* the batched recurrence (``batched=True``: all networks in one ``baddbmm`` per step).  It
  applies only where every network takes the same full-batch step (no mini-batches, no
  target loss: the ``paper`` preset's schedule), so it is timed on that schedule against
  torch per network on the same schedule, and seed 0's networks are checked to be
  bitwise the same trained alone and batched with the other seeds;

on the CPU (one thread, as a harness job runs) and, where torch sees one, on CUDA.  Each
time is printed with its ratio to the reference measured first in the same run: one
seed's default-recipe training in the compiled kernel, today's CPU training.
Validation rollouts are not part of it (the harness times them, per job).

    python benchmarks/bench_training.py [--epochs-fraction 0.1] [--out results/bench_training.txt]
"""

import argparse
import dataclasses
import time
from pathlib import Path

import torch

from pourbench.data import default_fold, split
from pourbench.lab import synthetic_dataset
from pourbench.methods import PRESETS, ForceModel, LSTMGenerator, SequenceScaling, train_networks


def tasks_for(seed, train, fraction, kernel):
    """The three networks of one seed as :class:`LSTMGenerator` and :class:`ForceModel`
    build them (the default recipe), trained in ``kernel``."""
    ep = {k: max(1, round(v * fraction)) for k, v in PRESETS["default"].items()}
    sc = SequenceScaling.from_dataset(train)
    vel, stp = LSTMGenerator(epochs=ep).training_tasks(train, seed, sc)
    return [dataclasses.replace(t, kernel=kernel) for t in (vel, stp, ForceModel(epochs=ep).task(train, seed, sc))]


def full_batch(tasks):
    """The same networks on the full-batch schedule (no mini-batches, no target loss), the
    one the batched recurrence runs."""
    return [dataclasses.replace(t, target_loss=None, confirm_loss=None, batch_trials=None, lr=None, checkpoints=())
            for t in tasks]


def timed(tasks, device, schedule, batched):
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    out = train_networks(tasks, schedule=schedule, device=device, batched=batched, progress=False)
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return time.perf_counter() - t0, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--epochs-fraction", type=float, default=0.1)
    ap.add_argument("--out", help="also write the lines to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    lines = []

    def say(line):
        print(line, flush=True)
        lines.append(line)

    ds = synthetic_dataset()
    train, _ = split(ds, "cup", default_fold("cup", ds))
    train = train.recorded()
    f = args.epochs_fraction
    seeds = {k: [tasks_for(s, train, f, k) for s in range(3)] for k in ("compiled", "torch")}
    one = seeds["compiled"][0]
    say(f"cup split: {len(train)} training trials, T_max {train.t_max}; epochs vel/stp/frc "
        f"{one[0].epochs}/{one[1].epochs}/{one[2].epochs} per seed (vel stops earlier at its target)")
    base, _ = timed(one, "cpu", "minibatch", False)
    say(f"cpu, default recipe, compiled, 1 seed (today's CPU training): {base:.1f} s  (reference)")

    def report(label, t):
        say(f"{label}: {t:.1f} s  -> {t / base:.2f}x the reference")

    report("cpu, default recipe, compiled, 3 seeds", timed(sum(seeds["compiled"], []), "cpu", "minibatch", False)[0])
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    for device in devices:
        for label, tasks in (("1 seed", seeds["torch"][0]), ("3 seeds", sum(seeds["torch"], []))):
            report(f"{device}, default recipe, torch per network, {label}", timed(tasks, device, "minibatch", False)[0])
        one_full, three_full = full_batch(seeds["torch"][0]), full_batch(sum(seeds["torch"], []))
        for label, tasks in (("1 seed", one_full), ("3 seeds", three_full)):
            report(f"{device}, full batch, torch per network, {label}", timed(tasks, device, "full", False)[0])
        t, alone = timed(one_full, device, "full", True)
        report(f"{device}, full batch, torch batched, 1 seed", t)
        t, out = timed(three_full, device, "full", True)
        report(f"{device}, full batch, torch batched, 3 seeds", t)
        same = all(a[0].state_dict()[k].equal(b[0].state_dict()[k]) for a, b in zip(alone, out[:3])
                   for k in a[0].state_dict())
        say(f"  seed 0 bitwise the same batched alone and batched with seeds 1, 2: {same}")
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
