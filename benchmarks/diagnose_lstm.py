"""Why the paper's LSTM fails in closed loop, and what ``lstm-robust`` changes: ``results/lstm/``.

For ``lstm`` and ``lstm-robust``, seeds 0-2, on one split (default ``cup``), each fitted
as the harness fits it (``lstm`` on every training trial; ``lstm-robust``'s checkpoint
chosen closed loop on held-out training elements):

* teacher-forced error (``vel`` fed the demonstration) against closed-loop error (the
  rollout in the physics) along the demonstration's normalised time, on the test trials;
* ``stp``'s stop probability along the closed-loop rollouts;
* per-seed closed-loop scores on training contexts (60 training trials) and on the test
  contexts: W1-ratio, stopped, median pour error.

Writes ``results/lstm/diagnosis.md``, ``diagnosis.json`` and ``diagnosis_<split>.png``.

    python benchmarks/diagnose_lstm.py [--split cup] [--seeds 0,1,2] [--jobs 2]
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

BINS = 10


def _binned(values, lengths, T):
    """Mean of ``values`` (n, T) over the valid steps of each normalised-time bin."""
    out = np.zeros(BINS)
    cnt = np.zeros(BINS)
    for i, L in enumerate(lengths):
        b = np.minimum((np.arange(L) / max(L, 1) * BINS).astype(int), BINS - 1)
        np.add.at(out, b, values[i, :L])
        np.add.at(cnt, b, 1)
    return (out / np.maximum(cnt, 1)).tolist()


class _Recorder:
    """Duck-typed wrapper that keeps stp's stop probability at every step of a rollout."""

    def __init__(self, method):
        self.method, self.name, self.p = method, method.name, []

    def reset(self, contexts):
        self.p = []
        self.method.reset(contexts)

    def step(self, theta, f):
        out = self.method.step(theta, f)
        self.p.append(self.method.stop_probability_.copy())
        return out


def closed_loop(method, data, seed):
    from pourbench.eval import dtw_matrix, matrix_scores, outcome
    from pourbench.methods import rollout
    from pourbench.sim import PhysicsEnv

    rec = _Recorder(method)
    r = rollout(rec, PhysicsEnv(data, noise=True, seed=seed), data.context, data.theta[:, 0], t_max=data.t_max)
    demos = data.theta_list()
    w1 = matrix_scores(dtw_matrix(demos, n_jobs=1), dtw_matrix(r.theta_list(), demos, n_jobs=1))[0]["w1_ratio"]
    out = outcome(data, r.theta, r.lengths, r.stopped)
    p = np.full((len(data), data.t_max), np.nan)
    P = np.array(rec.p).T  # (n, steps)
    p[:, : P.shape[1]] = P
    rel = r.theta - r.theta[:, :1]
    last_s = rel[:, -60:]  # the last second of each (padded) rollout
    still_tilted = ~r.stopped & (np.abs(np.diff(last_s, axis=1)).max(1) < 0.05) & (last_s[:, -1] > 10.0)
    return r, {"w1_ratio": float(w1), "stopped": float(np.mean(out["stopped"])),
               "pour_error_pct": float(np.median(np.abs(out["pour_error_pct"]))),
               "max_theta_median": float(np.median(r.theta.max(1))),
               # the copycat's two fixed points: never leaving upright, freezing tilted
               "never_started": float(np.mean(rel.max(1) < 10.0)), "frozen_tilted": float(np.mean(still_tilted))}, p


def one(name, seed, split_name):
    import torch

    from pourbench.data import default_fold, load, split
    from pourbench.lab import synthetic_dataset
    from pourbench.eval.harness._tuning import select_checkpoint
    from pourbench.methods import get_method

    torch.set_num_threads(1)
    path = Path("results/default/dataset.npz")
    ds = load(path) if path.exists() else synthetic_dataset()
    train, test = split(ds, split_name, default_fold(split_name, ds))
    t0 = time.perf_counter()
    m = get_method(name, train_frc=False, progress=False)
    if type(m).get_tag("checkpoint_selection"):
        sel = select_checkpoint(m, train, split_name, seed)
    else:  # fitted as the harness fits it: on every training trial
        m.fit(train.recorded(), seed=seed)
        sel = {"chosen": None, "table": []}
    fit_s = time.perf_counter() - t0
    # teacher-forced: vel fed the test demonstrations
    sc = m.scaling_
    x_vel, y_vel, L_vel, *_ = m.training_targets(test, sc)
    with torch.no_grad():
        pred = m.vel_(torch.tensor(x_vel, dtype=torch.float32))[..., 0].numpy() * sc.omega_std
    tf_err = np.abs(pred - y_vel * sc.omega_std)
    # closed loop: the rollout's theta against the demonstration's at the same step
    r, test_scores, p_stop = closed_loop(m, test, seed)
    T = test.t_max
    gen = np.pad(r.theta, ((0, 0), (0, max(0, T - r.theta.shape[1]))), mode="edge")[:, :T]
    cl_err = np.abs(gen - test.theta)
    idx = np.linspace(0, len(train) - 1, 60).round().astype(int)
    _, train_scores, _ = closed_loop(m, train.subset(idx), seed)
    return {"method": name, "seed": seed, "fit_s": fit_s, "checkpoint": sel["chosen"],
            "validation": sel["table"], "test": test_scores, "train": train_scores,
            "teacher_forced_abs_omega_err": _binned(tf_err, test.lengths - 1, T),
            "closed_loop_abs_theta_err": _binned(cl_err, test.lengths, T),
            "stop_probability": _binned(np.nan_to_num(p_stop, nan=1.0), np.minimum(r.lengths, test.t_max), T),
            "training_errors": m.training_errors_}


def plot(rows, path, split_name):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
    x = (np.arange(BINS) + 0.5) / BINS
    for r in rows:
        style = "-" if r["method"] == "lstm" else "--"
        lab = f"{r['method']} s{r['seed']}"
        axes[0].plot(x, r["teacher_forced_abs_omega_err"], style, label=lab)
        axes[1].plot(x, r["closed_loop_abs_theta_err"], style, label=lab)
        axes[2].plot(x, r["stop_probability"], style, label=lab)
    axes[0].set(title="teacher forced: |omega error| (deg/step)", xlabel="normalised time", yscale="log")
    axes[1].set(title="closed loop: |theta - demo| (deg)", xlabel="normalised time")
    axes[2].set(title="stp: P(stop) along the rollout", xlabel="normalised time of the rollout")
    axes[2].legend(fontsize=7)
    fig.suptitle(f"{split_name} split, test trials")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    from joblib import Parallel, delayed

    ap = argparse.ArgumentParser()
    ap.add_argument("--split", default="cup")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/lstm")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    todo = [(m, s) for m in ("lstm", "lstm-robust") for s in seeds]
    rows = Parallel(n_jobs=args.jobs)(delayed(one)(m, s, args.split) for m, s in todo)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "diagnosis.json").write_text(json.dumps(rows, indent=1, default=float))
    plot(rows, out / f"diagnosis_{args.split}.png", args.split)
    lines = [f"# LSTM diagnosis ({args.split} split, default fold)", "",
             "Made by `python benchmarks/diagnose_lstm.py`; each model fitted as the harness fits it "
             "(`lstm` on every training trial; `lstm-robust`'s checkpoint chosen closed loop on held-out "
             "training elements).  TF: teacher-forced error on the training trials, (deg/step)^2, beside "
             "the same error of copying the last velocity.  Never started: the tilt never passed 10 deg; "
             "frozen tilted: cut at T_max, still (< 0.05 deg/step over the last second) at more than 10 deg.", "",
             "| method | seed | checkpoint | vel_mse (TF, train) | copy-last (TF, train) | vel epochs | train W1 | "
             "train stopped | train pour err % | test W1 | test stopped | test pour err % | test never started | "
             "test frozen tilted | test max theta (median, deg) | fit s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        tr, te = r["train"], r["test"]
        err = r["training_errors"]
        lines.append(f"| {r['method']} | {r['seed']} | {r['checkpoint']} | {err['vel_mse']:.4f} | "
                     f"{err.get('copy_last_mse', float('nan')):.4f} | {err.get('vel_epochs', '')} | "
                     f"{tr['w1_ratio']:.3g} | {tr['stopped']:.2f} | {tr['pour_error_pct']:.1f} | "
                     f"{te['w1_ratio']:.3g} | {te['stopped']:.2f} | {te['pour_error_pct']:.1f} | "
                     f"{te['never_started']:.2f} | {te['frozen_tilted']:.2f} | "
                     f"{te['max_theta_median']:.1f} | {r['fit_s']:.0f} |")
    lines += ["", "Along the demonstration's normalised time (10 bins), test trials:", "",
              "| method | seed | quantity | " + " | ".join(f"{(i + 0.5) / BINS:.2f}" for i in range(BINS)) + " |",
              "|---|---|---|" + "---|" * BINS]
    for r in rows:
        for q in ("teacher_forced_abs_omega_err", "closed_loop_abs_theta_err", "stop_probability"):
            lines.append(f"| {r['method']} | {r['seed']} | {q} | " + " | ".join(f"{v:.3g}" for v in r[q]) + " |")
    lines += ["", f"![diagnosis](diagnosis_{args.split}.png)", ""]
    (out / "diagnosis.md").write_text("\n".join(lines))
    print("\n".join(lines[:12 + len(rows)]))


if __name__ == "__main__":
    main()
