"""DTW barycenter averaging (DBA; Petitjean, Ketterlin & Gancarski 2011) of 1-D series, the
majorize-minimize iterations tslearn's ``dtw_barycenter_averaging`` computes (Schultz &
Jain 2018, Algorithm 2), with the alignment compiled by numba and cached.

Hand-written rather than tslearn's function, which gives the same barycenter bit for bit
(tested): its alignment kernel is a numba closure, which numba cannot cache, so every new
process compiles it again (about 11 s on both this project's machines, an AMD Zen 1 and a
Zen 5; a benchmark run's workers each pay it), and its Python around the kernel dominates
after that (the cup split's 975 series, 10 iterations, on the Zen 1: 25.8 s, against 1.0 s
here).  Here the alignment (the squared-difference DTW recursion and its path) is one cached
kernel; the update keeps tslearn's numpy operations (each series' warping matrix times the
series, the valences, the diagonal solve) in tslearn's order, so the sums round the same way.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numba
import numpy as np
from sklearn.exceptions import ConvergenceWarning


@numba.njit(cache=True, nogil=True, fastmath=False)
def _align(b, x, cum, path_i, path_j):
    """The DTW alignment of barycenter ``b (B,)`` and series ``x (m,)``, squared
    differences, steps (1, 1), (1, 0), (0, 1): fills ``cum[:B, :m]`` with the accumulated
    cost and ``path_i``/``path_j`` with the optimal path from its end back to (0, 0) (ties
    to the diagonal, then ``i - 1``, then ``j - 1``, as tslearn's ``argmin``).  Returns
    the accumulated cost at the end and the path's length."""
    n_b, m = b.size, x.size
    for i in range(n_b):
        for j in range(m):
            diff = b[i] - x[j]
            d = 0.0
            d += diff * diff
            if i == 0 and j == 0:
                best = 0.0
            elif i == 0:
                best = cum[0, j - 1]
            elif j == 0:
                best = cum[i - 1, 0]
            else:
                best = min(cum[i - 1, j], cum[i, j - 1], cum[i - 1, j - 1])
            cum[i, j] = d + best
    i, j, k = n_b - 1, m - 1, 0
    path_i[0], path_j[0] = i, j
    while i != 0 or j != 0:
        if i == 0:
            j -= 1
        elif j == 0:
            i -= 1
        else:
            diag, up, left = cum[i - 1, j - 1], cum[i - 1, j], cum[i, j - 1]
            if diag <= up and diag <= left:
                i -= 1
                j -= 1
            elif up <= left:
                i -= 1
            else:
                j -= 1
        k += 1
        path_i[k], path_j[k] = i, j
    return cum[n_b - 1, m - 1], k + 1


def dba(series: Sequence[np.ndarray], init: np.ndarray, max_iter: int = 30, tol: float = 1e-5) -> np.ndarray:
    """The DTW barycenter of ``series`` (1-D arrays of any lengths), started from ``init``.

    Parameters
    ----------
    series : sequence of ndarray, each shape (m_k,)
    init : ndarray, shape (n_points,) or (n_points, 1)
        The starting barycenter; its length is the barycenter's.
    max_iter : int
        At most this many alignment-and-update iterations.
    tol : float
        Stop once the mean alignment cost changes by less than ``tol``; stop (with a
        ``ConvergenceWarning``) if it grows.

    Returns
    -------
    barycenter : ndarray, shape (n_points,)
    """
    xs = [np.ascontiguousarray(s, dtype=float).reshape(-1, 1) for s in series]
    bary = np.array(init, float).reshape(-1, 1)
    n_b = bary.shape[0]
    longest = max(x.shape[0] for x in xs)
    cum = np.empty((n_b, longest))
    path_i = np.empty(n_b + longest, np.int64)
    path_j = np.empty(n_b + longest, np.int64)
    weights = np.ones(len(xs))
    cost_prev = np.inf
    for _ in range(max_iter):
        b = np.ascontiguousarray(bary[:, 0])
        cost = 0.0
        valence = np.zeros(n_b)
        sum_wx = np.zeros((n_b, 1))
        for k, x in enumerate(xs):
            end, n_path = _align(b, x[:, 0], cum, path_i, path_j)
            cost += np.sqrt(end) ** 2 * weights[k]
            w = np.zeros((n_b, x.shape[0]))
            w[path_i[:n_path], path_j[:n_path]] = 1.0
            valence += w.sum(axis=1)
            sum_wx += w.dot(x)
        cost /= weights.sum()
        bary = np.diag(1.0 / valence).dot(sum_wx)
        if abs(cost_prev - cost) < tol:
            break
        if cost_prev < cost:
            warnings.warn("DBA loss is increasing while it should not be. Stopping optimization.",
                          ConvergenceWarning, stacklevel=2)
            break
        cost_prev = cost
    return bary[:, 0]
