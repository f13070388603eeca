"""Every hot path of a run beside its bound on this machine, in one run (``make bench``).

Each row times one hot path as a job runs it (one thread) and divides by a *bound*: the
time its essential work would take at this machine's own rates, measured in the same run.

Rates (measured first):

* ``add``: float64 vector operations (add, min) per second of a compiled elementwise loop
  over arrays in L1 (what one core's vector units sustain, as the DTW lanes use them);
* ``flop_scalar``: dependent-free scalar float64 multiply-adds per second (a loop the
  compiler cannot vectorise: the physics' per-trial arithmetic);
* ``bandwidth``: bytes per second of ``numpy.copyto`` on 256 MB (memory traffic);
* ``gemm``: float32 flop/s of a 1-thread ``torch.mm`` of 512 x 512 matrices.

Bounds (stated per row): the physics step counts its floating-point operations per trial
(``PHYSICS_OPS``, counted off ``pourbench/sim/_kernels.py``: square roots and sines count
as one each, so the bound is optimistic); a rollout step is eight physics substeps plus the
force; a DTW cell is 7 operations of the lock-step recursion, at the vector add rate; the
W1 bootstrap is memory traffic (each resample reads the six sorted arrays and writes the
weights); an LSTM epoch is the flops of its matrix products (forward 2 x 4H (n_in + H) per
trial-step, backward twice that) at the GEMM rate; the report's bound is reading and
parsing the job records (``json.loads``, timed in the run): the rest is its statistics
(paired tests and bootstrap intervals per split).  A ratio of 10 means ten times slower than the
bound.

    python benchmarks/bench_hot_paths.py [--out results/bench_hot_paths.md]

The README quotes the table (a generated block: ``pourbench docs README.md``).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import tempfile

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numba  # noqa: E402
from _timing import timed  # noqa: E402
from bench_physics import pour_angles, time_steps  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

# per trial and physics step, off _kernels.py: advance_one ~60, two table lookups 2 x 16,
# the outflow quadrature 16 x 9 + 2 x 15, the landing ~12, the force ~30 (sqrt, sin, cos as one)
PHYSICS_OPS = 60 + 32 + 16 * 9 + 30 + 12 + 30
DTW_OPS_PER_CELL = 7


@numba.njit(cache=True)
def _adds(x, y, reps):
    # x[k] = min(x[k] + y[k], y[k] + 1): two vector operations per element, as the DTW
    # recursion's lanes do them (contiguous, independent, in L1)
    for _ in range(reps):
        for k in range(x.size):
            x[k] = min(x[k] + y[k], y[k] + 1.0)
    return x[0]


@numba.njit(cache=True)
def _scalar_fma(reps):
    # four independent chains of a*x + b with a data-dependent step: no vectorisation
    x0, x1, x2, x3 = 1.0, 1.1, 1.2, 1.3
    for k in range(reps):
        c = 0.999999 + (k & 1) * 1e-9
        x0 = x0 * c + 1e-7
        x1 = x1 * c + 1e-7
        x2 = x2 * c + 1e-7
        x3 = x3 * c + 1e-7
    return x0 + x1 + x2 + x3


def best(f, repeats=3):
    return timed(f, repeats)


def machine_rates() -> dict:
    numba.set_num_threads(1)
    torch.set_num_threads(1)
    x, y = np.zeros(1024), np.random.default_rng(0).random(1024)
    _adds(x, y, 1)
    _scalar_fma(10)
    reps = 40000
    rates = {"add": 3 * x.size * reps / best(lambda: _adds(x, y, reps))}  # two adds and a min
    n = 50_000_000
    rates["flop_scalar"] = 8 * n / best(lambda: _scalar_fma(n))  # 4 chains x (mul + add)
    a = np.ones(32_000_000)
    b = np.empty_like(a)
    rates["bandwidth"] = 2 * a.nbytes / best(lambda: np.copyto(b, a))
    m = torch.randn(512, 512)
    rates["gemm"] = 2 * 512**3 * 10 / best(lambda: [torch.mm(m, m) for _ in range(10)])
    return rates


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    from pourbench.data import split
    from pourbench.eval import dtw_matrix
    from pourbench.eval.metrics._bootstrap import N_BOOT, resample_counts, w1_ratio_replicates
    from pourbench.lab import synthetic_dataset
    from pourbench.methods import LSTMGenerator, SequenceScaling, get_method, rollout, train_networks
    from pourbench.sim import PhysicsEnv, PourParams, advance, sensor_force

    rates = machine_rates()
    ds = synthetic_dataset()
    rows = []

    # physics step: 100 trials of the cup split's test set, 2000 steps of 1 ms
    train, test = split(ds, "cup")
    params = PourParams.from_table(test.subset(np.arange(100)).meta)
    theta = pour_angles(100, 2000)
    time_steps(params, theta[:2], advance, sensor_force)  # compile outside the timing
    t = time_steps(params, theta, advance, sensor_force, repeats=3)[0] / params.n
    rows.append(("physics step (compiled, batch 100)", f"{t * 1e9:.0f} ns per trial-step",
                 f"{PHYSICS_OPS} ops at the scalar rate", PHYSICS_OPS / rates["flop_scalar"], t))

    # rollout: the knn replay of the cup split's 163 test contexts in the physics (8 substeps a step)
    knn = get_method("knn").fit(train.recorded())
    steps = [0]

    def roll():
        r = rollout(knn, PhysicsEnv(test), test.context, test.theta[:, 0], t_max=test.t_max)
        steps[0] = int(r.theta.shape[1]) * len(test)

    tr = best(roll, 2)
    per = tr / steps[0]
    rows.append(("rollout step (knn in PhysicsEnv, batch 163)", f"{per * 1e9:.0f} ns per trial-step",
                 f"8 x {PHYSICS_OPS} + 30 ops at the scalar rate", (8 * PHYSICS_OPS + 30) / rates["flop_scalar"], per))

    # DTW matrix: the cup split's 163 x 163 demonstrations, one thread
    series = test.theta_list()
    dtw_matrix(series[:4], series[:4], n_jobs=1)
    td = best(lambda: dtw_matrix(series, series, n_jobs=1), 2)
    cells = float(sum(len(s) for s in series)) ** 2
    rows.append(("DTW matrix (163 x 163, 1 thread)", f"{td / cells * 1e9:.2f} ns per cell",
                 f"{DTW_OPS_PER_CELL} ops per cell at the vector add rate", DTW_OPS_PER_CELL / rates["add"],
                 td / cells))

    # W1 bootstrap: the material split's 389 test trials (the largest), 200 resamples
    _, mat = split(ds, "material")
    ms = mat.theta_list()
    D = dtw_matrix(ms, n_jobs=1)
    G = D + np.random.default_rng(0).uniform(0, 1, D.shape)
    n = D.shape[0]
    counts = resample_counts(n, N_BOOT, 0)
    w1_ratio_replicates(D[:5, :5], G[:5, :5], counts[:2, :5])
    tb = best(lambda: w1_ratio_replicates(D, G, counts), 2)
    # per resample: the h1 walk to its median (half of h1) and one pass over h1 and h2 merged
    elems = 0.5 * n * (n - 1) / 2 + n * (n - 1) / 2 + n * (n - 1)
    traffic = N_BOOT * elems * (8 + 2 * 8 + 8)  # value, two trial indices, which histogram
    rows.append((f"W1 bootstrap ({n} trials, {N_BOOT} resamples)", f"{tb:.2f} s",
                 f"{traffic / 1e9:.1f} GB of traffic", traffic / rates["bandwidth"], tb))

    # LSTM epoch: vel on the cup split's training trials (one epoch of the default preset), in
    # the compiled kernel lstm trains with on the CPU and in torch's nn.LSTM (the kernel before it)
    import dataclasses

    sc = SequenceScaling.from_dataset(train.recorded())
    vel = LSTMGenerator(epochs={"vel": 1, "stp": 1}).training_tasks(train.recorded(), 0, sc)[0]
    vel = dataclasses.replace(vel, target_loss=None, checkpoints=())
    H, n_in = 16, vel.x.shape[2]
    trial_steps = float(vel.lengths.sum())
    flops = 3 * 2 * 4 * H * (n_in + H) * trial_steps
    for kernel, label in (("compiled", "compiled kernel"), ("torch", "torch's nn.LSTM, same recipe")):
        task = dataclasses.replace(vel, kernel=kernel)
        train_networks([dataclasses.replace(task, epochs=1, x=task.x[:16], y=task.y[:16], lengths=task.lengths[:16])],
                       schedule="minibatch", progress=False)  # compiled (or loaded) before it is timed
        te = best(lambda t=task: train_networks([t], schedule="minibatch", progress=False), 2)
        rows.append((f"LSTM epoch (vel, cup split, 975 trials; {label})", f"{te:.2f} s",
                     f"{flops / 1e9:.2f} GFLOP of products", flops / rates["gemm"], te))

    # the report: summary.csv and report.md from the committed default run's 126 records
    from pourbench.eval import write_outputs

    paths = sorted(glob.glob("results/default/jobs/*.json"))
    if paths:
        size = sum(os.path.getsize(p) for p in paths)
        parse = best(lambda: [json.loads(open(p).read()) for p in paths], 2)
        with tempfile.TemporaryDirectory() as d:
            tp = best(lambda: write_outputs(d, paths), 2)
        rows.append((f"report ({len(paths)} records -> report.md)", f"{tp:.2f} s",
                     f"reading and parsing {size / 1e6:.1f} MB of records", parse, tp))

    lines = ["| hot path | measured | bound (work) | bound time | ratio |", "|---|---|---|---|---|"]
    for name, shown, work, bound, measured in rows:
        lines.append(f"| {name} | {shown} | {work} | {_fmt(bound)} | {measured / bound:,.1f}x |")
    head = (f"Rates of this machine, measured in this run (one thread): vector adds {rates['add'] / 1e9:.2f} G/s, "
            f"scalar multiply-adds {rates['flop_scalar'] / 1e9:.2f} Gflop/s, "
            f"memory {rates['bandwidth'] / 1e9:.1f} GB/s, "
            f"float32 GEMM {rates['gemm'] / 1e9:.1f} Gflop/s.")
    text = ("# Hot paths against their bounds (`make bench`)\n\n" + head + "\n\n"
            "## hot_paths (ratio = measured / bound; one thread)\n\n" + "\n".join(lines))
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


def _fmt(seconds: float) -> str:
    if seconds >= 1:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e9:.1f} ns"


if __name__ == "__main__":
    main()
