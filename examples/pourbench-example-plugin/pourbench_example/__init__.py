"""An example pourbench plugin: rotate up, hold, come back, with sizes regressed on z.

Install it (``pip install -e examples/pourbench-example-plugin``) and
``pourbench methods`` lists ``trapezoid``; ``pourbench run --methods trapezoid`` runs it.
"""

import numpy as np
from sklearn.linear_model import Ridge
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from pourbench.methods import Interval, OpenLoopGenerator


class TrapezoidGenerator(OpenLoopGenerator):
    """Open loop: ramp to a peak angle, hold, ramp back; peak and times from ridge on z."""

    name = "trapezoid"
    # what it is (OpenLoopGenerator already declares closed_loop False, no force feedback)
    _tags = {"learned": True, "stochastic": False}
    _parameter_constraints = {"alpha": [Interval(float, 0, None, "neither")]}

    @classmethod
    def search_space(cls):
        """The inner validation chooses the ridge's strength among these."""
        return [{"alpha": 1.0}, {"alpha": 0.1}, {"alpha": 10.0}]

    @classmethod
    def get_test_params(cls):
        return [{}, {"alpha": 0.1}]

    def __init__(self, alpha: float = 1.0):
        self.alpha = alpha

    def fit(self, train, seed: int = 0):
        feats = []
        for th in train.theta_list():
            k = int(np.argmax(th))
            feats.append([th[k], k, th.size])
        self.model_ = make_pipeline(StandardScaler(), Ridge(alpha=self.alpha)).fit(train.context, np.array(feats))
        return self

    def plan(self, contexts):
        peak, t_peak, length = self.model_.predict(contexts.z).T
        plans = []
        for p, tp, L in zip(peak, t_peak, length):
            L = int(max(L, 10))
            up = int(np.clip(tp, 2, L - 4))
            hold = max(1, (L - up) // 3)
            down = max(2, L - up - hold)
            plans.append(np.concatenate([np.linspace(0, p, up), np.full(hold, p), np.linspace(p, 0, down)]))
        return plans
