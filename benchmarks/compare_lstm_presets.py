"""Score saved LSTM models (``train_lstm_preset.py``) on the default ``cup`` split's test set.

    python benchmarks/compare_lstm_presets.py results/lstm_presets/default results/lstm_presets/paper

For each: training errors, and closed-loop in PhysicsEnv: W1 ratio, JSD, KS, median paired
DTW, median |pour error| %, fraction stopped.  Writes ``comparison.md`` next to the first.
"""

import json
import sys
from pathlib import Path

import numpy as np
import torch

from pourbench.data import split
from pourbench.lab import synthetic_dataset
from pourbench.eval import dtw_matrix
from pourbench.eval import outcome
from pourbench.eval import h1_distances, histogram_scores
from pourbench.methods import rollout
from pourbench.methods import LSTMGenerator
from pourbench.sim import PhysicsEnv


def main(dirs):
    torch.set_num_threads(1)
    ds = synthetic_dataset()
    _, test = split(ds, "cup")
    h1 = h1_distances(dtw_matrix(test.theta_list()))
    lines = ["| preset | epochs vel/stp/frc | train s | vel MSE (deg/step)^2 | stp acc | frc MSE lbf^2 | "
             "W1 ratio | JSD | KS | paired DTW | pour err % | stopped |", "|---" * 12 + "|"]
    for d in dirs:
        d = Path(d)
        info = json.loads((d / "training.json").read_text())
        m = LSTMGenerator.load(d / "model")
        r = rollout(m, PhysicsEnv(test, seed=0), test.context, test.theta[:, 0], t_max=ds.t_max)
        D2 = dtw_matrix(r.theta_list(), test.theta_list())
        s = histogram_scores(h1, D2.ravel())
        out = outcome(test, r.theta, r.lengths, r.stopped)
        te = info["training_errors"]
        ep = info["epochs"]
        lines.append(f"| {info['preset']} | {ep['vel']}/{ep['stp']}/{ep.get('frc', 0)} | {info['wall_s']:.0f} | "
                     f"{te['vel_mse']:.4f} | {te['stp_accuracy']:.3f} | {te.get('frc_mse', float('nan')):.2e} | "
                     f"{s['w1_ratio']:.3f} | {s['jsd']:.3f} | {s['ks']:.3f} | {np.median(np.diag(D2)):.2f} | "
                     f"{np.median(np.abs(out['pour_error_pct'])):.1f} | {out['stopped'].mean():.2f} |")
    text = "\n".join(lines)
    print(text)
    (Path(dirs[0]).parent / "comparison.md").write_text(text + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
