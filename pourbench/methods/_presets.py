"""The LSTM system's training presets and per-network seeds (no torch: the CLI checks a
preset name without importing it)."""

from __future__ import annotations

import numpy as np

PRESETS = {
    # the paper's epochs, one full-batch Adam step per epoch
    "paper": {"vel": 4000, "stp": 2000, "frc": 2000},
    # mini-batches: the most epochs; vel stops once it reaches VEL_TARGET_MSE
    "default": {"vel": 300, "stp": 20, "frc": 40},
    "smoke": {"vel": 150, "stp": 80, "frc": 80},  # full batch, for tests on small datasets
}
# "full": one full-batch Adam step per epoch (the paper); "minibatch": one Adam step per
# bucket of trials of similar length, gradients clipped to norm 1, at each network's own
# batch size and learning rate (MINIBATCH).  Measured on the cup split (975 trials,
# docs/design.md 5.4): full batch reaches vel's teacher-forced 0.005 (deg/step)^2 in ~1,000
# epochs and 390 s; 32 trials at lr 5e-3 in 81 epochs and 33 s; 16 trials at lr 1e-2 in 25.
SCHEDULES = {"paper": "full", "default": "minibatch", "smoke": "full"}
LEARNING_RATES = {"full": 0.01, "buckets": 0.01, "minibatch": 5e-3}
#: vel trains until its teacher-forced error on the training trials is at most this,
#: (deg/step)^2 (the paper reports 0.002-0.005, writing the unit as "mm"); per preset
VEL_TARGET_MSE = {"default": 0.005}
MINIBATCH_TRIALS = 32  # the "minibatch" schedule's trials per step where a network names none
#: the "minibatch" schedule per network: (trials per Adam step, learning rate).  vel and stp:
#: 16 trials at 1e-2 reach vel's target in 25-61 epochs where 32 at 5e-3 took 81-141, in
#: 0.38-0.53x the CPU time (cup, material, cup+container+material, seed 0:
#: benchmarks/bench_lstm_recipe.py); stp's teacher-forced accuracy after 20 epochs is
#: 0.993-0.994 there, within 0.15 points of the old recipe's 40 epochs (0.993-0.995) and
#: 0.1-0.2 below its own 40.  frc (the learned environment: no job of the default run
#: trains it) keeps the recipe its judges were first trained with.
MINIBATCH = {"vel": (16, 1e-2), "stp": (16, 1e-2), "frc": (MINIBATCH_TRIALS, LEARNING_RATES["minibatch"])}
NETWORKS = ("vel", "stp", "frc")
#: how vel, stp and frc train, by device: the compiled kernel on the CPU
#: (pourbench.methods._lstm_kernel: the same bits on every CPU), torch's nn.LSTM on CUDA
KERNELS = {"cpu": "compiled", "cuda": "torch"}
N_CHECKPOINTS = 4  # per network, evenly spaced over its epochs; the closed-loop validation picks one
#: everything a preset's name stands for, JSON-able: the LSTM methods' ``recipe`` tag, so
#: that a job key changes with the recipe (a record of another recipe is never reused)
RECIPE = {"epochs": PRESETS, "schedules": SCHEDULES, "learning_rates": LEARNING_RATES,
          "vel_target_mse": VEL_TARGET_MSE, "minibatch": {k: list(v) for k, v in MINIBATCH.items()},
          "checkpoints": N_CHECKPOINTS, "kernels": KERNELS}


def preset_epochs(preset: str, epochs: dict | None = None) -> dict:
    """Epochs per network: the ``preset``'s, overridden by ``epochs``."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(sorted(PRESETS))}")
    unknown = set(epochs or {}) - set(NETWORKS)
    if unknown:
        raise ValueError(f"unknown network(s) {sorted(unknown)} in epochs; the networks are {', '.join(NETWORKS)}")
    return {**PRESETS[preset], **(epochs or {})}


def training_kernel(device) -> str:
    """The kernel a network trains with on ``device`` (:data:`KERNELS`)."""
    return KERNELS["cuda" if str(device).startswith("cuda") else "cpu"]


def minibatch_recipe(key: str, schedule: str) -> tuple[int | None, float | None]:
    """Network ``key``'s (trials per step, learning rate) under ``schedule`` (``None``: the
    schedule's own, for every schedule but ``"minibatch"``)."""
    return MINIBATCH.get(key, (None, None)) if schedule == "minibatch" else (None, None)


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
