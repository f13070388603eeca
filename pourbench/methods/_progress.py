"""What the sensed force says about a pour's progress, read the same way in training and rollout.

``q = (f_init - f) / (f_init - f_final)`` is the poured fraction the force shows: 0 before
the pour, 1 once the target weight has left the cup (``z`` holds ``f_init`` and
``f_final``).  Its rate ``dq/dt`` is the outflow the force shows.  Both are causal: a
rollout computes them step by step from the forces it has seen, and the training rows
are built by the same recursions over a whole demonstration at once.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter


def poured_fraction(f, z) -> np.ndarray:
    """``q`` for forces ``f`` (any shape) and contexts ``z`` (``(..., 8)``, broadcast)."""
    z = np.asarray(z, float)
    drop = np.maximum(z[..., 0] - z[..., 2], 1e-6)
    return (z[..., 0] - f) / drop


def smoothing_gain(dt: float, tau: float) -> float:
    """The gain of the first-order low-pass ``y += a (x - y)`` with time constant ``tau``."""
    return dt / tau if tau > dt else 1.0


def lowpass(x: np.ndarray, gain: float) -> np.ndarray:
    """``y[t] = y[t-1] + gain (x[t] - y[t-1])``, ``y[0] = x[0]``, along the last axis
    (scipy's ``lfilter``: the recursion a rollout runs one step at a time)."""
    x = np.asarray(x, float)
    zi = (1.0 - gain) * x[..., :1]
    return lfilter([gain], [1.0, gain - 1.0], x, axis=-1, zi=zi)[0]


def flow_rate(q: np.ndarray, steps: int, dt: float) -> np.ndarray:
    """``dq/dt`` over the last ``steps`` steps along the last axis (from the first sample
    while fewer have passed): the outflow the force shows, in 1/s."""
    q = np.asarray(q, float)
    past = np.maximum(np.arange(q.shape[-1]) - steps, 0)
    return (q - q[..., past]) / (steps * dt)


__all__ = ["poured_fraction", "smoothing_gain", "lowpass", "flow_rate"]
