import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from pourbench.lab import simulate_lab
from pourbench.methods import available_methods, get_method, method_infos, rollout
from pourbench.methods import LSTMGenerator, MeanGenerator
from pourbench.sim import PhysicsEnv

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "pourbench-example-plugin"


def test_registry_lists_builtins():
    from pourbench.methods import BUILTINS

    assert list(BUILTINS) == available_methods()[:len(BUILTINS)]  # built-ins first, in the registry's order
    assert isinstance(get_method("lstm", preset="smoke"), LSTMGenerator)
    with pytest.raises(KeyError, match="unknown method"):
        get_method("nope")


def test_lstm_learns_to_pour_and_stop():
    torch.set_num_threads(1)
    ds = simulate_lab(60, seed=21)[0]
    results = []
    # closed loop varies a lot between seeds (the LSTM issue measures it): of two seeds,
    # at least one must pour within 25 % and stop on its own in most rollouts (the second
    # is trained only when the first does not)
    for seed in (0, 1):
        m = LSTMGenerator(epochs={"vel": 200, "stp": 100}, train_frc=False, progress=False).fit(ds, seed=seed)
        env = PhysicsEnv(ds)
        r = rollout(m, env, ds.context, ds.theta[:, 0], t_max=int(ds.lengths.max() * 1.5))
        err = np.abs(env.poured_ml - ds.meta.v_poured_ml) / ds.meta.v_poured_ml
        assert m.training_errors_["stp_accuracy"] > 0.9
        results.append((r.stopped.mean(), (err < 0.25).mean()))
        if min(results[-1]) > 0.5:
            break
    assert max(min(stopped, within) for stopped, within in results) > 0.5, results


def test_learned_force_env_follows_the_data():
    torch.set_num_threads(1)
    ds = simulate_lab(40, seed=5)[0]
    m = LSTMGenerator(epochs={"vel": 5, "stp": 5, "frc": 150}, progress=False).fit(ds)
    env = m.force_env(ds.context)
    f = np.empty_like(ds.theta)
    f[:, 0] = env.reset(ds.theta[:, 0])
    for t in range(1, ds.t_max):
        f[:, t] = env.step(ds.theta[:, t])
    valid = np.arange(ds.t_max)[None] < ds.lengths[:, None]
    rmse = np.sqrt(np.mean((f - ds.force)[valid] ** 2))
    spread = ds.force[valid].std()
    assert rmse < 0.3 * spread


def _install_plugin(target: Path):
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(PLUGIN)], check=True)


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory):
    target = tmp_path_factory.mktemp("plugin")
    _install_plugin(target)
    return target


def test_example_plugin_through_entry_point(plugin_path):
    env = dict(os.environ, PYTHONPATH=f"{plugin_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    out = subprocess.run([sys.executable, "-m", "pourbench.cli", "methods"], capture_output=True, text=True,
                         env=env, check=True).stdout
    line = [row for row in out.splitlines() if row.startswith("trapezoid")]
    assert line and "pourbench-example-plugin 0.1.0" in line[0] and line[0].endswith("ok")


def _fake_plugin(tmp_path, name, target, module_src):
    dist = tmp_path / f"fake_{name.replace('-', '_')}-1.2.3.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: fake-{name}\nVersion: 1.2.3\n")
    (dist / "entry_points.txt").write_text(f"[pourbench.methods]\n{name} = {target}\n")
    if module_src is not None:
        (tmp_path / f"{target.split(':')[0]}.py").write_text(module_src)


def test_broken_and_shadowing_plugins_are_reported(tmp_path, monkeypatch):
    _fake_plugin(tmp_path, "broken", "broken_mod:Gen", "raise RuntimeError('boom at import')\n")
    _fake_plugin(tmp_path, "dmp", "shadow_mod:Gen", "Gen = object\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    infos = {(i.name, i.origin): i for i in method_infos(load=True)}
    broken = infos[("broken", "fake-broken 1.2.3")]
    assert "boom at import" in broken.error and "fake-broken 1.2.3" in broken.error
    shadow = infos[("dmp", "fake-dmp 1.2.3")]
    assert "built-in" in shadow.error
    assert infos[("dmp", "built-in")].error is None  # the built-in still works
    with pytest.raises(ImportError, match="boom at import"):
        get_method("broken")


def test_stop_label_covers_the_final_rest():
    from pourbench.methods import stop_labels

    theta = np.zeros((2, 12))
    theta[0, :8] = [0, 5, 20, 30, 20, 5, 2, 0.8]  # back at rest from step 8 on (length 11)
    theta[1, :6] = [0, 10, 30, 10, 3, 1.0]  # ends while moving: the last 2 steps
    lab = stop_labels(theta, np.array([11, 6]), 2)
    np.testing.assert_array_equal(lab[0], [0] * 8 + [1] * 3 + [0])
    np.testing.assert_array_equal(lab[1], [0] * 4 + [1] * 2 + [0] * 6)


@pytest.mark.parametrize("fake, fragment", [
    ("Diverges", "check_rollouts_finite_and_stop: raised RolloutError: diverges.step returned non-finite omega"),
    ("FloatStop", "check_step_shapes: floatstop: step must return bool stop"),
    ("StringStop", "check_step_shapes: stringstop: step must return bool stop"),
    ("ComplexOmega", "check_step_shapes: complexomega: step must return float omega"),
    ("EmptyPlan", "check_step_shapes: raised ValueError: emptyplan.plan returned 6 plans for 6 contexts"),
    ("HugeOmega", "check_rollouts_finite_and_stop: hugeomega: a rollout reached |theta| = 9.86e+11 deg, beyond the "
                  "physically possible 360"),
    ("ExitsInFit", "check_fit_returns_self: raised SystemExit: 0"),
])
def test_check_generator_fails_each_misbehaving_class(fake, fragment):
    """What the harness records as a failed job or an invalid trial, the conformance checks
    fail (a check that raises is listed as a failure, never stops the others)."""
    from pourbench.testing import check_generator
    from tests import fakes

    with pytest.raises(AssertionError) as err:
        check_generator(getattr(fakes, fake)())
    assert fragment in str(err.value), str(err.value)


class _FiveCandidates(MeanGenerator):
    name = "fivecandidates"

    @classmethod
    def search_space(cls):
        return [{}] * 5


class _TunedFirst(MeanGenerator):
    name = "tunedfirst"

    @classmethod
    def search_space(cls):
        return [{"barycenter": True}, {"barycenter": False}]


class _BadSecondSet(MeanGenerator):
    name = "badsecondset"

    @classmethod
    def get_test_params(cls):
        return [{}, {"barycenter": "yes"}]  # not a bool: its fit refuses it


def test_check_generator_holds_the_search_space_and_runs_every_test_parameter_set():
    from pourbench.testing import check_generator, check_interface

    with pytest.raises(AssertionError, match="search_space.. has 5 entries; the inner validation searches the first 4"):
        check_interface(_FiveCandidates())
    with pytest.raises(AssertionError, match=r"search_space\(\)\[0\] must be the defaults' .* barycenter=True "
                                             r"\(default False\)"):
        check_interface(_TunedFirst())
    check_generator(_BadSecondSet())  # the instance: its own (default) parameters only
    with pytest.raises(AssertionError, match="badsecondset failed"):
        check_generator(_BadSecondSet)  # the class: every set of get_test_params


def test_without_torch_a_torch_method_and_the_learned_environment_name_the_extra(monkeypatch):
    """torch is an optional extra: without it, a method tagged requires_torch (known by name,
    not imported) and ``--env frc`` are refused before any work, naming what to install."""
    from pourbench.eval import UsageError, build_config
    from pourbench.methods import BUILTINS, TORCH_METHODS, get_method_class

    assert TORCH_METHODS == tuple(n for n in BUILTINS if get_method_class(n).get_tag("requires_torch"))
    monkeypatch.setattr("pourbench.eval.harness._runconfig.torch_available", lambda: False)
    with pytest.raises(UsageError, match=r"method 'lstm' needs torch, which is not installed: pip install "
                                         r"'pourbench\[torch\]'"):
        build_config(methods=["dmp", "lstm"], splits=["cup"])
    with pytest.raises(UsageError, match=r"--env frc .* needs torch"):
        build_config(methods=["dmp"], env="frc")
    assert build_config(methods=["dmp", "knn"], splits=["cup"]).methods == ["dmp", "knn"]
