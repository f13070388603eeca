"""The LSTM system's training presets and per-network seeds (no torch: the CLI checks a
preset name without importing it)."""

from __future__ import annotations

import numpy as np

PRESETS = {
    "paper": {"vel": 4000, "stp": 2000, "frc": 2000},
    "default": {"vel": 300, "stp": 150, "frc": 150},
    "smoke": {"vel": 150, "stp": 80, "frc": 80},  # for tests on small datasets
}
NETWORKS = ("vel", "stp", "frc")


def preset_epochs(preset: str, epochs: dict | None = None) -> dict:
    """Epochs per network: the ``preset``'s, overridden by ``epochs``."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(sorted(PRESETS))}")
    unknown = set(epochs or {}) - set(NETWORKS)
    if unknown:
        raise ValueError(f"unknown network(s) {sorted(unknown)} in epochs; the networks are {', '.join(NETWORKS)}")
    return {**PRESETS[preset], **(epochs or {})}


def network_seeds(seed: int) -> dict:
    """One seed per network, derived from ``seed``: each network keeps its own seed
    whichever subset of them is trained (``frc`` alone for the learned environment gives
    the same network as ``frc`` trained beside ``vel`` and ``stp``)."""
    return dict(zip(NETWORKS, (int(s) for s in np.random.SeedSequence(seed).generate_state(len(NETWORKS)))))
