"""A job's key holds what determines its result: a plugin's code is in its key, and the
parameters a method was built with count even where its ``get_params`` leaves them out
(that the built-ins keep the committed keys is tested on lab draw 0, in test_lab.py)."""

import importlib
import sys
from pathlib import Path

import numpy as np

from pourbench.eval import build_config
from pourbench.eval.harness._plan import plan_jobs
from pourbench.methods import TrajectoryGenerator, method_code_identity
from tests.fakes import install_entry_point



def _plugin(site: Path, version: str, scale: float, class_name: str = "edited") -> None:
    """An installed-looking plugin ``edited`` (a dist-info on ``sys.path``), whose omega is ``scale``."""
    install_entry_point(site, "edited-plugin", version, "edited", "edited_plugin:Plugin")
    (site / "edited_plugin").mkdir(exist_ok=True)
    (site / "edited_plugin" / "__init__.py").write_text("from ._core import Plugin\n")
    (site / "edited_plugin" / "_core.py").write_text(
        "import numpy as np\nfrom pourbench.methods import TrajectoryGenerator\n\n\n"
        f"class Plugin(TrajectoryGenerator):\n    name = {class_name!r}\n    SCALE = {scale!r}\n\n"
        "    def fit(self, train, seed=0):\n        self.fitted_ = True\n        return self\n\n"
        "    def reset(self, contexts):\n        self.n = contexts.n\n\n"
        "    def step(self, theta, f):\n        return np.full(self.n, self.SCALE), np.ones(self.n, bool)\n")


def _key(ds, tmp_path) -> str:
    method_code_identity.cache_clear()  # a new run is a new process: it hashes the code again
    cfg = build_config(methods=["edited"], splits=["cup"], tune=False, reference=False)
    return plan_jobs(ds, "d.npz", "h", cfg, tmp_path, 1)[0].key()


def test_editing_a_plugin_changes_its_jobs_keys(small_dataset, tmp_path, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    _plugin(site, "0.0.1", 1.0)
    importlib.invalidate_caches()
    first = _key(small_dataset, tmp_path)
    assert _key(small_dataset, tmp_path) == first  # the same code: the same key (its results are reused)
    ident = method_code_identity("edited")
    assert ident["origin"] == "edited-plugin 0.0.1" and len(ident["code"]) == 16
    _plugin(site, "0.0.1", 2.0)  # the code edited, the version not
    edited = _key(small_dataset, tmp_path)
    _plugin(site, "0.0.2", 2.0)  # and then the version too
    bumped = _key(small_dataset, tmp_path)
    assert len({first, edited, bumped}) == 3
    sys.modules.pop("edited_plugin", None)
    sys.modules.pop("edited_plugin._core", None)
    method_code_identity.cache_clear()


class _ForgetsScale(TrajectoryGenerator):
    """A ``get_params`` that leaves out ``scale`` (check_generator fails it; the harness must
    still keep its configurations apart)."""

    name = "forgetsscale"

    def __init__(self, scale=1.0):
        self.scale = scale

    def get_params(self, deep=True):
        return {}

    def fit(self, train, seed=0):
        return self

    def reset(self, contexts):
        self.n = contexts.n

    def step(self, theta, f):
        return np.full(self.n, self.scale), np.ones(self.n, bool)


def test_the_parameters_given_count_where_get_params_leaves_them_out(small_dataset, tmp_path, monkeypatch):
    from pourbench import methods

    monkeypatch.setitem(methods.BUILTINS, "forgetsscale", f"{__name__}:_ForgetsScale")
    keys = {}
    for scale in (1.0, 3.0):
        cfg = build_config(methods=["forgetsscale"], sets=[f"forgetsscale.scale={scale}"], splits=["cup"],
                           tune=False, reference=False)
        spec = plan_jobs(small_dataset, "d.npz", "h", cfg, tmp_path, 1)[0]
        keys[scale] = spec.key()
        assert spec.config["params"] == {"scale": scale}
    assert keys[1.0] != keys[3.0]


def test_an_entry_point_named_unlike_its_class_is_refused(tmp_path, monkeypatch):
    import pytest

    from pourbench.methods import get_method_class

    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    _plugin(site, "0.0.1", 1.0, class_name="other")
    importlib.invalidate_caches()
    with pytest.raises(ImportError, match="refused: the entry point 'edited' .* names a class whose `name` is 'other'"):
        get_method_class("edited")
    sys.modules.pop("edited_plugin", None)
    sys.modules.pop("edited_plugin._core", None)


def test_a_methods_recipe_is_in_its_job_keys_and_only_in_its_own(small_dataset, tmp_path, monkeypatch):
    from pourbench.methods import LSTMGenerator

    cfg = build_config(methods=["lstm", "dmp"], splits=["cup"], tune=False, reference=False)

    def keys():
        return {j.method: j.key() for j in plan_jobs(small_dataset, "d.npz", "h", cfg, tmp_path, 1)}

    before = keys()
    recipe = LSTMGenerator.get_tag("recipe")
    monkeypatch.setitem(LSTMGenerator._tags, "recipe", {**recipe, "minibatch": {"vel": [8, 0.02]}})
    after = keys()
    assert after["lstm"] != before["lstm"]
    assert after["dmp"] == before["dmp"]
