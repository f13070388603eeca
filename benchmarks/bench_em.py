"""Gaussian-mixture EM: pourbench's compiled EM against scikit-learn's ``GaussianMixture``
on the two shapes GMR fits in a benchmark run, timed in this same run, one thread.

* ``gmr-ds``: ~100,000 points x 3 columns, 6/10/16 components (its search space);
* ``gmr``: a neighbourhood's curves, ~900 points x 2 columns, 8 components, 50 fits.

Both start from the same k-means++ seeds and take the same number of steps (``tol=0``), so
the work is the same; the printed difference of the parameters shows they computed the
same fit.

    python benchmarks/bench_em.py
"""

import warnings

import numpy as np
from _timing import timed
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from threadpoolctl import threadpool_limits

from pourbench.methods._em import fit_gaussian_mixture


def _both(X, k, steps):
    def ours():
        return fit_gaussian_mixture(X, k, reg_covar=1e-3, random_state=0, max_iter=steps, tol=0)

    def theirs():
        return GaussianMixture(k, covariance_type="full", reg_covar=1e-3, init_params="k-means++", random_state=0,
                               max_iter=steps, tol=0).fit(X)

    return ours, theirs


def main():
    warnings.simplefilter("ignore", ConvergenceWarning)
    rng = np.random.default_rng(0)
    flow = rng.normal(size=(100_000, 3)) * [1.0, 0.3, 0.05]
    curves = rng.normal(size=(900, 2))
    fit_gaussian_mixture(curves, 8, random_state=0)  # compile (or load the cache)
    print("| data | components | steps | scikit-learn s | pourbench s | ratio | max abs diff of means |")
    print("|---|---|---|---|---|---|---|")
    with threadpool_limits(1):
        for k in (6, 10, 16):
            ours, theirs = _both(flow, k, 25)
            t_ours, t_theirs = timed(ours), timed(theirs)
            diff = np.abs(ours().means_ - theirs().means_).max()
            print(f"| 100,000 x 3 | {k} | 25 | {t_theirs:.2f} | {t_ours:.2f} | {t_theirs / t_ours:.1f}x | {diff:.1e} |")
        ours, theirs = _both(curves, 8, 15)
        t_ours = timed(lambda: [ours() for _ in range(50)])
        t_theirs = timed(lambda: [theirs() for _ in range(50)])
        diff = np.abs(ours().means_ - theirs().means_).max()
        print(f"| 900 x 2, 50 fits | 8 | 15 | {t_theirs:.2f} | {t_ours:.2f} | {t_theirs / t_ours:.1f}x | {diff:.1e} |")


if __name__ == "__main__":
    main()
