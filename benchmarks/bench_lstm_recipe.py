"""The ``default`` preset's minibatch recipe for ``vel`` and ``stp``: the old against the new.

For each split (one seed each; the epochs are deterministic, the seconds are CPU time of
one thread), ``vel`` is trained to the paper's teacher-forced band (at most 0.005
(deg/step)^2 on the training trials, at most 300 epochs) with

* the recipe of pourbench <= 0.6.0: 32 trials per Adam step, lr 5e-3;
* today's (:data:`pourbench.methods._presets.MINIBATCH`): 16 trials, lr 1e-2;

and ``stp`` for 40 epochs under today's recipe, its training accuracy read at the
checkpoints 10, 20, 30 and 40 and its loss at 10, 20 and 40 (the evidence for its 20
epochs).  It prints epochs, CPU seconds and the ratio new / old.

    python benchmarks/bench_lstm_recipe.py [--splits cup,material,cup+container+material] [--seed 0]
"""

import argparse
import dataclasses
import time

import numpy as np
import torch

from pourbench.data import default_fold, split
from pourbench.lab import synthetic_dataset
from pourbench.methods import LSTMGenerator, SequenceScaling, train_networks

OLD = (32, 5e-3)


def vel_to_target(train, sc, seed, batch_trials, lr):
    vel, _ = LSTMGenerator().training_tasks(train, seed, sc)
    vel = dataclasses.replace(vel, batch_trials=batch_trials, lr=lr, checkpoints=())
    t0 = time.process_time()
    net, log, _ = train_networks([vel], schedule="minibatch", progress=False)[0]
    return len(log.loss), time.process_time() - t0, log.loss[-1] * sc.omega_std ** 2


def stp_curve(train, sc, seed):
    _, stp = LSTMGenerator().training_tasks(train, seed, sc)
    stp = dataclasses.replace(stp, epochs=40, checkpoints=(10, 20, 30, 40))
    net, log, snaps = train_networks([stp], schedule="minibatch", progress=False)[0]
    x = torch.tensor(stp.x)
    mask = np.arange(stp.y.shape[1])[None, :] < np.asarray(stp.lengths)[:, None]
    acc = {}
    with torch.no_grad():
        for epoch, snap in snaps.items():
            acc[epoch] = float((snap(x).argmax(-1).numpy() == stp.y)[mask].mean())
    return acc, {e: log.loss[e - 1] for e in (10, 20, 40)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--splits", default="cup,material,cup+container+material")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    ds = synthetic_dataset()
    print("| split | trials | vel epochs old -> new | vel CPU s old -> new | ratio | last epoch loss old / new "
          "| stp accuracy @10/20/30/40 | stp loss @10/20/40 |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.splits.split(","):
        train, _ = split(ds, name, default_fold(name, ds))
        train = train.recorded()
        sc = SequenceScaling.from_dataset(train)
        vel_task = LSTMGenerator().training_tasks(train, args.seed, sc)[0]
        e_old, s_old, l_old = vel_to_target(train, sc, args.seed, *OLD)
        e_new, s_new, l_new = vel_to_target(train, sc, args.seed, vel_task.batch_trials, vel_task.lr)
        acc, loss = stp_curve(train, sc, args.seed)
        print(f"| {name} | {len(train)} | {e_old} -> {e_new} | {s_old:.1f} -> {s_new:.1f} | {s_new / s_old:.2f} "
              f"| {l_old:.4f} / {l_new:.4f} | {' / '.join(f'{acc[e]:.4f}' for e in sorted(acc))} "
              f"| {' / '.join(f'{loss[e]:.4f}' for e in (10, 20, 40))} |", flush=True)


if __name__ == "__main__":
    main()
