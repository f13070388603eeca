import numpy as np
import pytest

from pourbench.methods import get_method
from pourbench.testing import check_generator


@pytest.mark.parametrize("name,params", [
    ("dmp", {}), ("gmr", {"n_components": 5}), ("gmr-ds", {"n_components": 5}), ("fpca", {}),
    ("knn", {}), ("mean", {}), ("mean", {"barycenter": True}),
])
def test_builtin_conforms(name, params):
    check_generator(get_method(name, **params))


def test_knn_replays_nearest_demo(small_dataset):
    from pourbench.methods import rollout
    from pourbench.sim import PhysicsEnv

    sub = small_dataset.subset(np.arange(5))
    m = get_method("knn").fit(small_dataset)
    r = rollout(m, PhysicsEnv(sub, noise=False), sub.context, sub.theta[:, 0], t_max=2000)
    for i in range(5):
        assert r.lengths[i] == sub.lengths[i]
        np.testing.assert_allclose(r.theta[i, : sub.lengths[i]], sub.theta[i, : sub.lengths[i]], atol=1e-9)
