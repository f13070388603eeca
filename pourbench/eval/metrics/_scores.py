"""Histogram scores between the DTW distances of h1 (demo vs demo) and h2 (generated vs other demos)."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.distance import jensenshannon
from scipy.stats import ks_2samp, wasserstein_distance

N_BINS = 40


def h1_distances(D_test: np.ndarray) -> np.ndarray:
    """Distances between distinct test trials (each unordered pair once)."""
    iu = np.triu_indices(D_test.shape[0], k=1)
    return D_test[iu]


def common_edges(h1: np.ndarray, n_bins: int = N_BINS) -> np.ndarray:
    """Bin edges shared by every method on a split: [0, 2 max(h1)]; larger h2 values
    fall into the last bin (the figures mark it as overflow)."""
    top = 2.0 * float(np.max(h1)) if h1.size and np.max(h1) > 0 else 1.0
    return np.linspace(0.0, top, n_bins + 1)


def histogram(values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Normalised histogram (sums to 1) with out-of-range values clipped into the end bins."""
    v = np.clip(np.asarray(values, float), edges[0], edges[-1])
    counts, _ = np.histogram(v, bins=edges)
    total = counts.sum()
    return counts / total if total else counts.astype(float)


def histogram_scores(h1: np.ndarray, h2: np.ndarray, edges: np.ndarray | None = None) -> dict:
    """W1 (and W1 / median(h1)), Jensen-Shannon distance on common bins, KS statistic."""
    h1 = np.asarray(h1, float)
    h2 = np.asarray(h2, float)
    edges = common_edges(h1) if edges is None else edges
    w1 = float(wasserstein_distance(h1, h2))
    med = float(np.median(h1))
    p, q = histogram(h1, edges), histogram(h2, edges)
    with warnings.catch_warnings():
        # scipy falls back from the exact to the asymptotic p-value; the statistic is the same
        warnings.filterwarnings("ignore", "ks_2samp: Exact calculation unsuccessful", RuntimeWarning)
        ks = float(ks_2samp(h1, h2).statistic)
    return {
        "w1": w1,
        "w1_ratio": w1 / med if med > 0 else float("nan"),
        "jsd": float(jensenshannon(p, q, base=2)),
        "ks": ks,
    }


def h2_distances(D_generated: np.ndarray) -> np.ndarray:
    """The score's h2: each generated trajectory against every *other* trial's
    demonstration (pairs i != j, row-major).  Like h1, it has no pair of a trial with
    itself, so a generator that returns the test demonstrations exactly has h2 = h1 (each
    pair twice) and scores 0; the self-pairs are the paired DTW metric."""
    D_generated = np.asarray(D_generated)
    return D_generated[~np.eye(D_generated.shape[0], dtype=bool)]


def h2_every_pair(D_generated: np.ndarray) -> np.ndarray:
    """The paper's h2: every (generated, demonstration) pair, the self-pairs included
    (the paper-layout figures draw it; no score is computed from it)."""
    return np.asarray(D_generated).ravel()


def matrix_scores(D_test: np.ndarray, D_generated: np.ndarray) -> tuple[dict, np.ndarray, np.ndarray]:
    """The histogram scores of one closed-loop evaluation, from its two DTW matrices.

    D_test : (n, n) DTW between the test demonstrations; D_generated : (n, n) DTW of each
    generated trajectory (row) against each demonstration (column).  h1: the pairs of
    distinct test trials; h2: :func:`h2_distances` (pairs of distinct trials too).
    Returns the scores, ``h1`` and the common bin edges.
    """
    h1 = h1_distances(D_test)
    edges = common_edges(h1)
    return histogram_scores(h1, h2_distances(D_generated), edges), h1, edges
