"""Deliberately faulty methods for the harness tests, registered as built-ins by the tests,
and a minimal finished job record for the report's tests."""

import numpy as np

from pourbench.methods import OpenLoopGenerator, TrajectoryGenerator


class _Fake(TrajectoryGenerator):
    """Fits instantly; ``_step`` says what each misbehaving method returns."""

    def fit(self, train, seed=0):
        self.n_train_ = len(train)
        return self

    def reset(self, contexts):
        self.n = contexts.n

    def step(self, theta, f):
        return self._step()


class WrongShape(_Fake):
    name = "wrongshape"

    def _step(self):
        return np.zeros(self.n + 1), np.zeros(self.n, bool)


class Diverges(_Fake):
    """Training 'diverged': every prediction is NaN."""

    name = "diverges"

    def _step(self):
        return np.full(self.n, np.nan), np.zeros(self.n, bool)


class NeverStops(_Fake):
    name = "neverstops"

    def _step(self):
        return np.full(self.n, 0.1), np.zeros(self.n, bool)


class RaisesInFit(_Fake):
    name = "raisesinfit"

    def fit(self, train, seed=0):
        raise RuntimeError("plugin exploded inside fit")


class FloatStop(_Fake):
    """Stop flags of floats: 0.01 would be cast to True."""

    name = "floatstop"

    def _step(self):
        return np.full(self.n, 0.1), np.full(self.n, 0.01)


class ComplexOmega(_Fake):
    name = "complexomega"

    def _step(self):
        return np.full(self.n, 0.1 + 1j), np.zeros(self.n, bool)


class EmptyPlan(OpenLoopGenerator):
    name = "emptyplan"

    def fit(self, train, seed=0):
        self.fitted_ = True
        return self

    def plan(self, contexts):
        return [np.zeros(0)] * contexts.n


class ExitsInFit(_Fake):
    """A plugin that ends the process from ``fit`` (``sys.exit(0)``)."""

    name = "exitsinfit"

    def fit(self, train, seed=0):
        import sys

        sys.exit(0)


class StringStop(_Fake):
    """Stop flags of strings: "False" would be cast to True."""

    name = "stringstop"

    def _step(self):
        return np.full(self.n, 0.1), np.full(self.n, "False")


class HugeOmega(_Fake):
    """1e9 deg a step: finite numbers, no physically possible pour (theta reaches 1e10 deg)."""

    name = "hugeomega"

    def _step(self):
        return np.full(self.n, 1e9), np.zeros(self.n, bool)


class InterruptsInFit(_Fake):
    """Raises KeyboardInterrupt itself: no Ctrl-C reached the process."""

    name = "interruptsinfit"

    def fit(self, train, seed=0):
        raise KeyboardInterrupt


class HangsInFit(_Fake):
    """Never returns from ``fit`` (until the job's timeout)."""

    name = "hangsinfit"

    def fit(self, train, seed=0):
        import time

        time.sleep(3600)


class Spy(_Fake):
    """Keeps what ``fit`` and ``reset`` were given, to check what a method can see."""

    name = "spy"
    seen = {}
    fits = 0

    def fit(self, train, seed=0):
        Spy.seen["train"] = train
        Spy.fits += 1
        return super().fit(train, seed)

    def reset(self, contexts):
        Spy.seen["contexts"] = contexts
        super().reset(contexts)

    def _step(self):
        return np.zeros(self.n), np.ones(self.n, bool)


def install_entry_point(site, dist: str, version: str, name: str, target: str):
    """A distribution ``dist`` ``version`` that declares the method entry point ``name =
    target``, installed by a dist-info folder in ``site`` (put ``site`` on ``sys.path`` or
    ``PYTHONPATH``); any earlier version of it there is removed.  Returns ``site``."""
    import shutil

    for old in site.glob(f"{dist.replace('-', '_')}-*.dist-info"):
        shutil.rmtree(old)
    info = site / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[pourbench.methods]\n{name} = {target}\n")
    return site


def register(monkeypatch, *names):
    """Make the named fakes available through the registry for one test."""
    from pathlib import Path

    from pourbench import methods

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1]))
    classes = {c.name: c.__name__ for c in (WrongShape, Diverges, NeverStops, RaisesInFit, ExitsInFit, FloatStop,
                                            ComplexOmega, EmptyPlan, Spy, StringStop, HugeOmega, InterruptsInFit,
                                            HangsInFit)}
    for name in names:
        monkeypatch.setitem(methods.BUILTINS, name, f"tests.fakes:{classes[name]}")


_CONFIG_FIELDS = {"methods": "methods", "splits": "splits", "fold_mode": "folds", "folds": "folds", "seeds": "seeds",
                  "preset": "preset", "env": "env", "tune": "tune", "device": "device", "method_params": "params",
                  "variants": "variants", "reference": "reference"}


def run_config(**kw):
    """``run_benchmark`` with the request as keywords: the ``RunConfig`` fields (and the
    old names ``fold_mode``, ``method_params``) go into one ``RunConfig``, the rest to the
    harness.  The human reference is left out unless asked for (``reference=True``): the
    tests that count jobs count the methods' (tests/test_reference.py runs it)."""
    from pourbench.eval import RunConfig, run_benchmark

    kw.setdefault("reference", False)
    fields = {_CONFIG_FIELDS[k]: kw.pop(k) for k in list(kw) if k in _CONFIG_FIELDS}
    if "splits" in fields:
        fields["splits"] = list(fields["splits"])
    if "methods" in fields:
        fields["methods"] = list(fields["methods"])
    return run_benchmark(RunConfig(**fields), **kw)


SPLITS3 = ["cup+container+material", "cup+material", "container+material"]


def harness_run(data, out, **kw):
    """A small harness run for the harness tests: mean and knn on three splits, untuned
    (the inner validation has its own tests, test_tuning.py)."""
    kw.setdefault("methods", ["mean", "knn"])
    kw.setdefault("splits", SPLITS3)
    kw.setdefault("tune", False)
    return run_config(data=data, out_dir=out, progress=False, **kw)


def fake_record(method, split, seed, w1, pour, fold=("f",)):
    """A finished record with a W1-ratio and per-trial pour errors ``pour`` (every per-trial
    metric takes these values), for report tests that need no run."""
    from pourbench.eval import METRICS, JobRecord

    per_trial = {m.name: list(pour) for m in METRICS.values() if m.level == "trial"}
    return JobRecord(key=f"{method}{split}{seed}", status="ok", method=method, split=split, fold=list(fold),
                     seed=seed, env="physics", preset="default", dataset_hash="h", version="x",
                     metrics={"w1_ratio": w1, "pour_error_pct": float(np.median(pour))},
                     per_trial={"trial_id": [f"t{i}" for i in range(len(pour))], **per_trial})
