"""Train the LSTM system with one preset on the default ``cup`` split and save it.

    python benchmarks/train_lstm_preset.py PRESET OUT_DIR

Writes the fitted model, its training curves (PNG) and ``training.json`` (epochs, seconds
per network, final training errors) into OUT_DIR.  Used to compare the ``default``
preset against ``paper``; ``benchmarks/compare_lstm_presets.py`` scores the saved models.
"""

import json
import sys
import time
from pathlib import Path

import torch

from pourbench import retain_freed_memory
from pourbench.data import split
from pourbench.lab import synthetic_dataset
from pourbench.methods import LSTMGenerator


def main(preset, out):
    torch.set_num_threads(1)
    retain_freed_memory()  # as in the harness's workers
    out = Path(out)
    train, _ = split(synthetic_dataset(), "cup")
    t0 = time.perf_counter()
    m = LSTMGenerator(preset=preset, progress=False).fit(train, seed=0)
    wall = time.perf_counter() - t0
    m.save(out / "model")
    m.plot_training_curves(out / "training_curves.png")
    info = {"preset": preset, "wall_s": wall, "train_trials": len(train),
            "seconds": {k: v.seconds for k, v in m.logs_.items()},
            "epochs": {k: len(v.loss) for k, v in m.logs_.items()},
            "final_loss": {k: v.loss[-1] for k, v in m.logs_.items()},
            "training_errors": m.training_errors_}
    (out / "training.json").write_text(json.dumps(info, indent=2))
    print(json.dumps(info, indent=2))


if __name__ == "__main__":
    main(*sys.argv[1:3])
