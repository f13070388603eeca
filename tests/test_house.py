"""The house as a plugin author and a maintainer meet it: a method declares what it is
(tags, its search space, its test parameters) and the harness, the tuning and the
conformance suite follow from that alone; one definition per metric; records of two
configurations of one method never mix; generated documentation tables are current."""

import re
from pathlib import Path

import numpy as np
import pytest

from pourbench.data import save
from pourbench.eval import METRICS, JobRecord, compare_results, read_job
from pourbench.eval.harness._tuning import candidates
from pourbench.eval.metrics._registry import report_metrics, units
from pourbench.eval.records._records import label_by_config, write_job
from pourbench.eval.report._blocks import fill_blocks
from pourbench.eval.report._compare import TOLERANCES
from pourbench.eval.report._report import REPORT_METRICS
from pourbench.methods import BUILTINS, Interval, OpenLoopGenerator, get_method_class
from pourbench.testing import check_generator
from tests.fakes import run_config

ROOT = Path(__file__).resolve().parents[1]


class ScaledMedian(OpenLoopGenerator):
    """A new method in one file: the median demonstration, scaled; declares itself."""

    name = "scaled-median"
    _tags = {"stochastic": True}  # run over seeds (its fit ignores the seed, which the seeds then show)
    _parameter_constraints = {"scale": [Interval(float, 0, 2, "neither")]}

    def __init__(self, scale: float = 1.0):
        self.scale = scale

    @classmethod
    def search_space(cls):
        return [{"scale": 1.0}, {"scale": 0.6}]

    @classmethod
    def get_test_params(cls):
        return [{"scale": 0.8}]

    def fit(self, train, seed=0):
        grid = np.linspace(0, 1, 100)
        curves = [np.interp(grid, np.linspace(0, 1, len(t)), t - t[0]) for t in train.theta_list()]
        self.curve_ = np.median(curves, axis=0) * self.scale
        return self

    def plan(self, contexts):
        return [self.curve_] * contexts.n


@pytest.fixture
def registered(monkeypatch):
    """One registry entry, nothing else edited."""
    monkeypatch.setitem(BUILTINS, "scaled-median", "tests.test_house:ScaledMedian")


def test_a_new_method_is_one_file_and_one_registry_entry(registered, bench_dataset, tmp_path):
    cls = get_method_class("scaled-median")
    assert cls.get_tag("stochastic") and not cls.get_tag("force_feedback") and not cls.get_tag("closed_loop")
    assert candidates("scaled-median", {}) == [{"scale": 1.0}, {"scale": 0.6}]
    # the conformance suite over its own test parameters
    for params in cls.get_test_params():
        assert check_generator(cls(**params))["n"] > 0
    # the harness tunes it over its own space and runs it over seeds because its tag says so
    data = save(bench_dataset, tmp_path / "d.npz")
    rep = run_config(methods=["scaled-median"], splits=["cup"], seeds=2, data=data, out_dir=tmp_path / "r",
                     progress=False)
    assert rep.ok and len(rep.done) == 2
    recs = [read_job(d["path"]) for d in rep.done]
    assert sorted(r.seed for r in recs) == [0, 1]
    tuning = recs[0].extra["tuning"]
    assert tuning["searched"] and [row["params"] for row in tuning["table"]] == [{"scale": 1.0}, {"scale": 0.6}]
    assert recs[0].extra["fitted_params"]["scale"] in (1.0, 0.6)


def test_a_value_outside_the_constraints_fails_before_any_work(registered, bench_dataset, tmp_path):
    from pourbench.methods import InvalidParameterError

    data = save(bench_dataset, tmp_path / "d.npz")
    # RunConfig.check names it (UsageError), before the dataset or any job
    with pytest.raises(ValueError, match=r"'scaled-median': parameter scale=5 .*\(0, 2\)"):
        run_config(methods=["scaled-median"], method_params={"scaled-median": {"scale": 5}}, splits=["cup"],
                   data=data, out_dir=tmp_path / "r", progress=False)
    assert not list((tmp_path / "r").glob("jobs/*.json"))
    with pytest.raises(InvalidParameterError, match="scale"):  # the Python API checks at fit too
        ScaledMedian(scale=-1).fit(bench_dataset)


def test_a_data_bound_is_a_clear_error_at_fit(bench_dataset):
    from pourbench.methods import InvalidParameterError, get_method

    small = bench_dataset.subset(np.arange(8))
    with pytest.raises(InvalidParameterError, match=r"n_components=10 exceeds the training demonstrations \(8\)"):
        get_method("fpca", n_components=10).fit(small.recorded())


def test_one_definition_per_metric():
    assert REPORT_METRICS == report_metrics() and REPORT_METRICS[0] == "w1_ratio"
    assert all(METRICS[m].interval for m in REPORT_METRICS)  # every report cell carries an interval
    assert TOLERANCES == {m: METRICS[m].tolerance for m in METRICS}
    assert units() == {m.name: m.unit for m in METRICS.values()}
    # what a committed job measured is exactly the registry's metrics
    rec = read_job(next((ROOT / "results" / "default" / "jobs").glob("dmp__cup__*.json")))
    assert set(rec.metrics) == set(METRICS)
    for name, m in METRICS.items():
        if m.level == "trial" and name in rec.per_trial:
            assert m.value(rec.per_trial[name]) == pytest.approx(rec.metrics[name], abs=1e-3), name


def _two_configs(tmp_path, which):
    base = dict(status="ok", method="mean", split="cup", fold=["cup3"], seed=0, env="physics", preset="default",
                n_train=10, n_test=3)
    paths = []
    for barycenter, w1 in ((False, 0.39), (True, 0.948)):
        if barycenter not in which:
            continue
        rec = JobRecord(key=f"k{int(barycenter)}", metrics={m: w1 for m in METRICS},
                        config={"method": "mean", "params": {"barycenter": barycenter}}, **base)
        paths.append(write_job(rec, tmp_path / "jobs" / f"mean__cup__cup3__s0__k{int(barycenter)}.json"))
    return [read_job(p) for p in paths]


def test_records_of_two_configurations_of_one_method_never_mix(tmp_path):
    recs = _two_configs(tmp_path / "both", (False, True))
    labels = sorted(r.method for r in label_by_config(recs))
    assert labels == ["mean [barycenter=False]", "mean [barycenter=True]"]
    assert [r.method for r in recs] == ["mean", "mean"]  # the caller's records are left alone
    _two_configs(tmp_path / "one", (True,))
    c = compare_results(tmp_path / "one", tmp_path / "both", common_only=True)
    assert c.reproduces and int(c.table.n.sum()) == len(METRICS)  # matched on the barycenter config only
    assert not compare_results(tmp_path / "one", tmp_path / "both").reproduces  # the other config is missing


def test_figures_draw_two_configurations_apart(tmp_path):
    from pourbench.eval import make_figures

    recs = _two_configs(tmp_path / "both", (False, True))
    for r in recs:
        r.histogram = {"edges": [0, 1, 2], "h1": [0.5, 0.5], "h2": [0.5, 0.5], "h2_overflow": 0.0}
        r.examples = {"generated": [[0, 1, 0]], "demo": [[0, 1, 0]]}
        r.per_trial = {"pour_error_pct": [1.0, 2.0, 3.0]}
    written = {p.name for p in make_figures(recs, tmp_path / "figs")}
    assert {"grid__mean [barycenter=False].png", "grid__mean [barycenter=True].png"} <= written


@pytest.mark.parametrize("doc", ["README.md", *sorted(p.relative_to(ROOT).as_posix()
                                                      for p in (ROOT / "docs").glob("*.md"))])
def test_result_tables_in_the_docs_are_generated_from_the_committed_report(doc):
    text = (ROOT / doc).read_text()
    assert fill_blocks(text, ROOT) == text, f"{doc} is stale: run make docs"


def test_no_result_table_is_copied_by_hand_into_the_readme():
    text = (ROOT / "README.md").read_text()
    outside = re.sub(r"<!-- pourbench:table .*?<!-- /pourbench:table -->", "", text, flags=re.S)
    assert "| dmp |" not in outside and "| lstm |" not in outside
    assert len(text.splitlines()) <= 200


def test_the_design_module_map_names_every_module():
    design = (ROOT / "docs" / "design.md").read_text()
    block = design.split("### 2.1", 1)[1].split("### 2.2", 1)[0]
    missing = []
    for path in sorted((ROOT / "pourbench").rglob("*.py")):
        rel = path.relative_to(ROOT / "pourbench")
        if "_lab_v1" in rel.parts or path.name == "__init__.py" or path.name == "__main__.py":
            continue
        if path.stem not in block:
            missing.append(rel.as_posix())
    assert not missing, f"docs/design.md section 2.1 does not name: {missing}"


def test_a_jobs_key_holds_only_what_changes_its_result():
    from pourbench.eval.harness._plan import JobSpec, job_params
    from pourbench.methods import get_method

    def spec(method, preset="default", env="physics", **user):
        params = job_params(method, user, {"preset": preset, "device": "cpu"})
        config = get_method(method, **params).config()
        return JobSpec(method, params, config, "cup", ("cup3",), 0, env, preset, "", "hash", "/tmp/x", 1, True)

    assert "class" not in spec("dmp").config  # files move, results do not
    assert spec("dmp").key() == spec("dmp", preset="paper").key()  # the LSTMs' preset is not dmp's business
    assert spec("lstm").key() != spec("lstm", preset="paper").key()
    assert spec("lstm").params == {"train_frc": False, "progress": False}  # the tags' harness defaults
    assert spec("lstm", progress=True).key() == spec("lstm").key()  # a progress bar changes no result
    assert spec("dmp", env="frc").key() != spec("dmp", env="frc", preset="paper").key()  # the frc judge's preset
    # the kernel its judge trains in (a judge trained in torch, as before, is not this one); physics keys hold none
    assert spec("dmp", env="frc").identity()["judge_kernel"] == "compiled"
    assert "judge_kernel" not in spec("dmp").identity()
    # lstm-robust rolls out against its own frc: that frc's kernels are in its recipe, so in its keys
    assert spec("lstm-robust").identity()["recipe"]["frc_kernels"] == {"cpu": "compiled", "cuda": "torch"}
    assert spec("dmp", n_basis=20).key() != spec("dmp").key()


def test_no_command_defaults_to_a_committed_folder():
    import subprocess

    from pourbench.cli import build_parser
    from pourbench.eval.harness._run import DEFAULT_OUT

    parser = build_parser()
    assert parser.parse_args(["figures", "results/default"]).out is None  # -> results/default/figures
    defaults = [DEFAULT_OUT, Path(parser.parse_args(["robustness"]).out), Path("results/default/figures/x.png")]
    for path in defaults:
        ignored = subprocess.run(["git", "check-ignore", "-q", str(path)], cwd=ROOT).returncode == 0
        assert ignored, f"{path} is not git-ignored"


def test_the_default_run_is_every_built_in_but_those_left_out_with_a_reason():
    from pourbench.methods import BUILTINS, default_methods
    from pourbench.methods import NOT_IN_DEFAULT_RUN

    assert set(NOT_IN_DEFAULT_RUN) <= set(BUILTINS) and all(NOT_IN_DEFAULT_RUN.values())
    assert default_methods() == tuple(n for n in BUILTINS if n not in NOT_IN_DEFAULT_RUN)
    assert "phase-bc" in default_methods() and "lstm-robust" not in default_methods()
