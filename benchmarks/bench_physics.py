"""The physics step: compiled (``pourbench.sim.advance``) against its array code
(``advance_numpy``, the implementation before the kernels), in the same run.

For batches of 1, 100 and 1,138 trials of the default lab (cups, containers and materials
mixed, ice included), both advance the same states through the same 1 ms rotation steps of
a pour (rest, tilt, outflow, return); the script prints microseconds per step and the
ratio, and checks that the two stay equal (the largest absolute difference of every state
field and of the sensed force, expected 0: the kernels repeat the array code's floating-
point operations).

    python benchmarks/bench_physics.py [--steps N] [--out results/bench_physics.txt]
"""

from __future__ import annotations

import argparse

import numpy as np
from _timing import timed

from pourbench.lab import synthetic_dataset
from pourbench.sim import PourParams, PourState, advance, advance_numpy, sensor_force, sensor_force_numpy


def pour_angles(n: int, steps: int, seed: int = 0) -> np.ndarray:
    """(steps, n) angles of a pour at 1 kHz: up to 70-140 deg and back, with jitter."""
    rng = np.random.default_rng(seed)
    top = rng.uniform(70, 140, n)
    t = np.linspace(0.0, 1.0, steps)[:, None]
    shape = np.sin(np.pi * np.clip(t * 1.2, 0, 1)) ** 0.6
    return top * shape + rng.normal(0, 0.05, (steps, n))


def time_steps(params, theta, step, force, repeats=1):
    """Seconds per step (best of ``repeats``) of ``step`` and ``force`` over ``theta (steps, n)``,
    and the final state."""
    states = []

    def run():
        states.append(PourState.initial(params, theta[0]))
        for th in theta[1:]:
            step(params, states[-1], th, 1e-3)
            force(params, states[-1])

    return timed(run, repeats) / (len(theta) - 1), states[-1]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    meta = synthetic_dataset().meta
    lines = [f"physics step (advance + sensed force), {args.steps} steps of 1 ms; best of 3 (compiled), 1 (numpy)",
             f"{'batch':>6} {'numpy us':>10} {'compiled us':>12} {'speed-up':>9} {'max |diff|':>11}"]
    for n in (1, 100, len(meta)):
        idx = np.linspace(0, len(meta) - 1, n).round().astype(int)
        params = PourParams.from_table(meta.iloc[idx].reset_index(drop=True))
        theta = pour_angles(n, args.steps)
        advance(params, PourState.initial(params, theta[0]), theta[1], 1e-3)  # compile outside the timing
        t_np, s_np = time_steps(params, theta, advance_numpy, sensor_force_numpy)
        t_jit, s_jit = time_steps(params, theta, advance, sensor_force, repeats=3)
        diff = max(float(np.max(np.abs(np.asarray(getattr(s_np, f), float) - np.asarray(getattr(s_jit, f), float))))
                   for f in PourState.FIELDS)
        diff = max(diff, float(np.max(np.abs(sensor_force_numpy(params, s_np) - sensor_force(params, s_jit)))))
        lines.append(f"{n:>6} {t_np * 1e6:>10.1f} {t_jit * 1e6:>12.2f} {t_np / t_jit:>8.1f}x {diff:>11.1e}")
    text = "\n".join(lines)
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
