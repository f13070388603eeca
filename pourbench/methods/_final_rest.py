"""Where a demonstration is over: its final rest, shared by the methods that learn a stop."""

from __future__ import annotations

import numpy as np

REST_DEG = 0.5  #: set down: within this of where the cup ends (deg)


def stop_labels(theta: np.ndarray, lengths: np.ndarray, min_window: int) -> np.ndarray:
    """Stop labels ``(n, T)``: 1 over each trial's final rest (the trailing steps within
    :data:`REST_DEG` of where the cup is set down) and at least its last ``min_window``
    steps; 0 before (why: the ``_lstm`` module docstring).

    theta : ndarray, shape (n, T); lengths : ndarray, shape (n,)
    """
    n, T = theta.shape
    t = np.arange(T)[None, :]
    valid = t < lengths[:, None]
    final = theta[np.arange(n), lengths - 1][:, None]
    moving = valid & (np.abs(theta - final) > REST_DEG)
    # the first step after the last one that moved
    last_move = np.where(moving.any(1), T - 1 - np.argmax(moving[:, ::-1], axis=1), -1)
    start = np.minimum(last_move + 1, lengths - min_window)
    return ((t >= start[:, None]) & valid).astype(np.int64)
