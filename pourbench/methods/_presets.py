"""The LSTM system's training presets and per-network seeds (no torch: the CLI checks a
preset name without importing it)."""

from __future__ import annotations

import numpy as np

PRESETS = {
    # the paper's epochs, one full-batch Adam step per epoch
    "paper": {"vel": 4000, "stp": 2000, "frc": 2000},
    # mini-batches: the most epochs; vel stops once it reaches VEL_TARGET_MSE
    "default": {"vel": 300, "stp": 40, "frc": 40},
    "smoke": {"vel": 150, "stp": 80, "frc": 80},  # full batch, for tests on small datasets
}
# "full": one full-batch Adam step per epoch (the paper); "minibatch": one Adam step per
# ~32 trials of similar length, lr 5e-3, gradients clipped to norm 1.  Measured on the cup
# split (975 trials): minibatches reach vel's teacher-forced 0.005 (deg/step)^2 in 75
# epochs and 36 s, full batch in ~1,000 epochs and 390 s (docs/design.md 5.4).
SCHEDULES = {"paper": "full", "default": "minibatch", "smoke": "full"}
LEARNING_RATES = {"full": 0.01, "buckets": 0.01, "minibatch": 5e-3}
#: vel trains until its teacher-forced error on the training trials is at most this,
#: (deg/step)^2 (the paper reports 0.002-0.005, writing the unit as "mm"); per preset
VEL_TARGET_MSE = {"default": 0.005}
MINIBATCH_TRIALS = 32
NETWORKS = ("vel", "stp", "frc")
N_CHECKPOINTS = 4  # per network, evenly spaced over its epochs; the closed-loop validation picks one


def preset_epochs(preset: str, epochs: dict | None = None) -> dict:
    """Epochs per network: the ``preset``'s, overridden by ``epochs``."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(sorted(PRESETS))}")
    unknown = set(epochs or {}) - set(NETWORKS)
    if unknown:
        raise ValueError(f"unknown network(s) {sorted(unknown)} in epochs; the networks are {', '.join(NETWORKS)}")
    return {**PRESETS[preset], **(epochs or {})}


def preset_schedule(preset: str) -> str:
    """The training schedule of ``preset`` (see :mod:`pourbench.methods._training`)."""
    preset_epochs(preset)
    return SCHEDULES[preset]


def checkpoint_epochs(epochs: int, n: int = N_CHECKPOINTS) -> tuple:
    """``n`` epochs evenly spaced over ``1..epochs``, the last one included."""
    if epochs <= 0:
        return ()
    return tuple(sorted({max(1, round(epochs * (i + 1) / n)) for i in range(n)}))


def network_seeds(seed: int) -> dict:
    """One seed per network, derived from ``seed``: each network keeps its own seed
    whichever subset of them is trained (``frc`` alone for the learned environment gives
    the same network as ``frc`` trained beside ``vel`` and ``stp``)."""
    return dict(zip(NETWORKS, (int(s) for s in np.random.SeedSequence(seed).generate_state(len(NETWORKS)))))
