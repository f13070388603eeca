"""Exploration for the learned-force-feedback issue (not a method of the benchmark yet).

Does a behaviour-cloned policy that *cannot copy the motion it sees* pour?  A feed-forward
network (no history: the copycat remedy of limiting what the input carries) maps the
current state to the rotation velocity and a stop probability.  The state is what a test
trial gives: the tilt relative to its start, the poured fraction the (smoothed) force
shows, ``q = (f_init - f) / (f_init - f_final)``, the time since the trial began and since
the tilt began (seconds, never normalised by a trial's length), and ``z``.

Scored the way the benchmark's inner validation scores every method (held-out training
elements of the cup split's default fold; closed loop in the physics; W1-ratio, median
pour error, ``stopped``), beside dmp, knn and force-servo on the same fold, and with the
force frozen at its first value (does the policy use the force?).  Three seeds.

    python benchmarks/explore_feedback_policy.py [--epochs 12] [--seeds 0,1,2] [--noise-deg 3] [--baselines]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from torch import nn

from pourbench.data import default_fold, split
from pourbench.eval import inner_split, validation_scores
from pourbench.lab import synthetic_dataset
from pourbench.methods import TrajectoryGenerator, get_method, stop_labels
from pourbench.units import DT

SMOOTH_S = 0.1  # causal low-pass of the sensed force before q is read from it
TILT_DEG = 2.0  # the tilt has begun once theta is this far from its start


FLOW_STEPS = 15  # the flow the force shows: dq/dt over the last 0.25 s


def _clocked(t_s, tilt_s, clocks):
    """The time inputs a policy reads: off-distribution once a rollout lags its demos."""
    return (t_s if clocks in ("both", "trial") else 0 * t_s), (tilt_s if clocks == "both" else 0 * tilt_s)


def _features(rel, q, t_s, tilt_s, z_std, flow=None):
    """(n, 4 [+ 1] + 8) network inputs; the same function builds training rows and rollout
    inputs.  ``flow``: dq/dt (1/s) from the force, when the policy reads it."""
    cols = [rel / 90.0, q, t_s / 5.0, tilt_s / 5.0]
    if flow is not None:
        cols.append(flow)
    return np.column_stack([*cols, z_std])


def _flow(q, k=FLOW_STEPS):
    """dq/dt over the last ``k`` steps (0 before k steps have passed)."""
    out = np.zeros_like(q)
    out[k:] = (q[k:] - q[:-k]) / (k * DT)
    return out


def _progress(f_smooth, z):
    return (z[:, 0] - f_smooth) / np.maximum(z[:, 0] - z[:, 2], 1e-6)


class FeedForwardPolicy(TrajectoryGenerator):
    """omega_t, stop_t = MLP(theta_t - theta_1, q_t, t, t since tilt, z): no history."""

    name = "ff-policy"
    _tags = {"force_feedback": True, "stochastic": True, "requires_torch": True}

    def __init__(self, hidden: int = 64, epochs: int = 12, freeze_force: bool = False, noise_deg: float = 0.0,
                 copies: int = 2, correction_tau_s: float = 0.3, read_flow: bool = False, clocks: str = "both"):
        self.hidden = hidden
        self.epochs = epochs
        self.freeze_force = freeze_force
        self.noise_deg = noise_deg  # DART-style: tilt offsets in the inputs, targets that steer back
        self.copies = copies
        self.correction_tau_s = correction_tau_s
        self.read_flow = read_flow  # also the flow the force shows (a force history, not a motion one)
        self.clocks = clocks  # which time inputs: "both", "trial" (since the trial began), "none"

    def fit(self, train, seed: int = 0):
        torch.manual_seed(seed)
        rng = np.random.default_rng(seed)
        self.z_mean_, self.z_std_ = train.context.mean(0), train.context.std(0) + 1e-9
        alpha = DT / SMOOTH_S
        labels = stop_labels(train.theta, train.lengths, 6)
        X, Y, S = [], [], []
        for i, L in enumerate(train.lengths):
            th, f, z = train.theta[i, :L], train.force[i, :L], train.context[i:i + 1]
            fs = np.empty(L)
            fs[0] = f[0]
            for t in range(1, L):
                fs[t] = fs[t - 1] + alpha * (f[t] - fs[t - 1])
            rel = th - th[0]
            begun = np.flatnonzero(np.abs(rel) > TILT_DEG)
            t0 = begun[0] if begun.size else L
            t_s = np.arange(L) * DT
            tilt_s = np.clip(np.arange(L) - t0, 0, None) * DT
            q = _progress(fs, np.repeat(z, L, 0))
            t_s, tilt_s = _clocked(t_s, tilt_s, self.clocks)
            zz = np.repeat((z - self.z_mean_) / self.z_std_, L - 1, 0)
            flow = _flow(q)[:-1] if self.read_flow else None
            X.append(_features(rel[:-1], q[:-1], t_s[:-1], tilt_s[:-1], zz, flow))
            Y.append(np.diff(th))
            S.append(labels[i, : L - 1])
            gain = 1 - np.exp(-DT / self.correction_tau_s)
            keep = np.exp(-DT / 0.5)
            for _ in range(self.copies if self.noise_deg > 0 else 0):
                # an AR(1) offset of the tilt (0.5 s correlation); the target steers back toward the demo
                e = rng.normal(0.0, self.noise_deg * np.sqrt(1 - keep ** 2), L - 1)
                delta = np.empty(L - 1)
                delta[0] = rng.normal(0.0, self.noise_deg)
                for t in range(1, L - 1):
                    delta[t] = keep * delta[t - 1] + e[t]
                X.append(_features(rel[:-1] + delta, q[:-1], t_s[:-1], tilt_s[:-1], zz, flow))
                Y.append(np.diff(th) - gain * delta)
                S.append(labels[i, : L - 1] * (np.abs(delta) < 0.5))
        X = torch.tensor(np.concatenate(X), dtype=torch.float32)
        Y = torch.tensor(np.concatenate(Y), dtype=torch.float32)
        S = torch.tensor(np.concatenate(S), dtype=torch.float32)
        self.omega_scale_ = float(Y.std())
        self.net_ = nn.Sequential(nn.Linear(X.shape[1], self.hidden), nn.Tanh(), nn.Linear(self.hidden, self.hidden),
                                  nn.Tanh(), nn.Linear(self.hidden, 2))
        opt = torch.optim.Adam(self.net_.parameters(), lr=3e-3)
        for _ in range(self.epochs):
            for idx in np.array_split(rng.permutation(len(X)), max(1, len(X) // 1024)):
                out = self.net_(X[idx])
                loss = nn.functional.mse_loss(out[:, 0], Y[idx] / self.omega_scale_) + \
                    nn.functional.binary_cross_entropy_with_logits(out[:, 1], S[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
        return self

    def reset(self, contexts):
        self._z = (contexts.z - self.z_mean_) / self.z_std_
        self._zraw = np.array(contexts.z, float)
        self._theta_1 = np.array(contexts.theta_1, float)
        self._f1 = np.array(contexts.f_1, float)
        self._fs = self._f1.copy()
        self._t = 0
        self._t0 = np.full(contexts.n, -1)
        self._q_hist = []

    def step(self, theta_t, f_t):
        f = self._f1 if self.freeze_force else np.asarray(f_t, float)
        self._fs = self._fs + DT / SMOOTH_S * (f - self._fs)
        rel = np.asarray(theta_t, float) - self._theta_1
        self._t0 = np.where((self._t0 < 0) & (np.abs(rel) > TILT_DEG), self._t, self._t0)
        tilt_s = np.where(self._t0 >= 0, (self._t - self._t0) * DT, 0.0)
        q = _progress(self._fs, self._zraw)
        self._q_hist.append(q)
        flow = None
        if self.read_flow:
            flow = ((q - self._q_hist[-1 - FLOW_STEPS]) / (FLOW_STEPS * DT) if len(self._q_hist) > FLOW_STEPS
                    else np.zeros_like(q))
        t_s, tilt_s = _clocked(np.full(rel.size, self._t * DT), tilt_s, self.clocks)
        x = _features(rel, q, t_s, tilt_s, self._z, flow)
        with torch.no_grad():
            out = self.net_(torch.tensor(x, dtype=torch.float32)).double().numpy()
        self._t += 1
        return out[:, 0] * self.omega_scale_, out[:, 1] > 0.0


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--noise-deg", type=float, default=0.0, help="DART-style tilt offsets in training (deg)")
    ap.add_argument("--baselines", action="store_true", help="also score dmp, knn and force-servo")
    ap.add_argument("--flow", action="store_true", help="the policy also reads dq/dt from the force")
    ap.add_argument("--clocks", choices=("both", "trial", "none"), default="both", help="which time inputs")
    ap.add_argument("--out", default=None, help="write the table as JSON here")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    ds = synthetic_dataset(seed=0)
    train, _ = split(ds, "cup", default_fold("cup", ds))  # the test split is never looked at
    fold, inner_train, inner_test = inner_split(train, "cup")
    print(f"inner fold {fold}: {len(inner_train)} training trials, {len(inner_test)} held out")
    rows = []
    for name in ("dmp", "knn", "force-servo") if args.baselines else ():
        t0 = time.perf_counter()
        rows.append({"method": name, "seed": 0, **validation_scores(get_method(name), inner_train, inner_test, 0),
                     "s": time.perf_counter() - t0})
        print(rows[-1], flush=True)
    for seed in (int(s) for s in args.seeds.split(",")):
        t0 = time.perf_counter()
        m = FeedForwardPolicy(epochs=args.epochs, noise_deg=args.noise_deg, read_flow=args.flow, clocks=args.clocks)
        m.fit(inner_train.recorded(), seed=seed)
        fit_s = time.perf_counter() - t0
        rows.append({"method": "ff-policy", "seed": seed, **validation_scores(m, None, inner_test, seed),
                     "s": fit_s})
        print(rows[-1], flush=True)
        m.freeze_force = True
        rows.append({"method": "ff-policy, force frozen", "seed": seed, **validation_scores(m, None, inner_test, seed)})
        print(rows[-1], flush=True)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
