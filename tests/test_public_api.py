"""The public API a newcomer reads: pourbench.eval's names, each from one path; what 0.6
exported there and from eval's layers, kept one release behind a warning; the names of
pourbench.testing, complete."""

import ast
import importlib
import inspect
import re
import warnings
from pathlib import Path

import pytest

import pourbench.eval as ev
from pourbench import testing
from tests.test_architecture import PUBLIC

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("metrics", "records", "report", "harness", "card")

#: what 0.6 exported from each of eval's layers (pourbench.eval exported them all)
EXPORTED_IN_0_6 = {
    "metrics": (
        "GROUND_TRUTH_FIELDS", "METRICS", "Metric", "N_BINS", "N_BOOT", "PHYSICAL_LIMIT_DEG", "SPILL_TOLERANCE_ML",
        "STATISTICS", "SUCCESS_TOLERANCE", "UPRIGHT_TOLERANCE_DEG", "bca_interval", "combine_seeds", "common_edges",
        "dtw", "dtw_matrix", "dtw_pairs", "ending", "h1_distances", "h2_distances", "h2_every_pair", "has_ground_truth",
        "histogram", "histogram_scores", "invalid_trials", "matrix_scores", "metric", "missing_ground_truth",
        "not_available", "out_of_range", "outcome", "report_metrics", "resample_counts", "resample_key",
        "rollout_ending", "seed_counts", "shifted_percentile_interval", "statistic_jackknife", "statistic_replicates",
        "summarise", "units", "w1_ratio_jackknife", "w1_ratio_replicates", "w1_ratio_replicates_reference"),
    "records": (
        "ForeignFileError", "INVALID_MARK", "JobRecord", "MANIFEST", "NewerRecordError", "REFERENCE", "RecordSelection",
        "SCHEMA_VERSION", "claim", "config_id", "contenders", "is_newer_version", "is_reference", "job_files",
        "label_by_config", "load_comparison", "load_records", "overwriting", "read_job", "reported_label",
        "select_comparison", "with_metric", "write_job", "written_by_pourbench"),
    "report": (
        "Comparison", "REPORT_METRICS", "RULE_VERDICTS", "TOLERANCES", "VERDICTS", "cell_intervals", "cell_means",
        "check_verdict_rule", "compare_results", "figures_up_to_date", "fill_blocks", "holm", "job_w1_bootstrap",
        "make_figures", "method_colors", "metric_intervals", "orderings_markdown", "paired_tests", "paper_figures",
        "plot_critical_difference", "plot_forest", "plot_rank_agreement", "rank_agreement", "rank_dominance",
        "rank_test", "report_markdown", "report_table", "resolved_pairs", "robustness_markdown",
        "significance_markdown", "split_orderings", "summary_frame", "summary_markdown", "time_breakdown",
        "verdict_markdown", "verdict_of", "w1_interval", "w1_intervals", "write_outputs"),
    "harness": (
        "DEFAULT_OUT", "ENVS", "HORIZON_S", "JUDGE_SEED", "JobSpec", "JobTimeout", "MIN_TEST_TRIALS", "MethodInterrupt",
        "RunConfig", "RunReport", "TUNING_BUDGET", "TUNING_SEED", "UsageError", "Validation", "against_config",
        "build_config", "candidates", "check_reference", "choose", "demo_dtw_matrix", "force_model", "horizon_steps",
        "inner_fold", "inner_split", "job_params", "judge_environment", "longest_first", "materialise_dataset",
        "parse_value", "plan_jobs", "read_run_file", "reference_labels", "resolve_env", "run_benchmark", "run_job",
        "run_robustness", "runnable_folds", "running_jobs_bar", "select_checkpoint", "spread_folds", "tune",
        "tuned_params", "validation_scores"),
    "card": (
        "card_stats", "combination_codes", "cross_validated_r2", "dtw_structure", "first_half_force", "flow_onsets",
        "format_card", "outlier_stats", "plot_card", "realism_stats", "robust_z"),
}
ALL_0_6 = {name for names in EXPORTED_IN_0_6.values() for name in names}


def test_pourbench_eval_is_forty_names_that_the_layers_do_not_repeat():
    assert len(ALL_0_6) == 160
    assert 35 <= len(ev.__all__) <= 45 and len(set(ev.__all__)) == len(ev.__all__)
    assert set(ev.__all__) <= ALL_0_6  # a trim: no name is new
    # each one imported on first use, but for the two of the manifest (nothing to defer)
    assert set(ev._LAZY) == set(ev.__all__) - {"ForeignFileError", "overwriting"}
    for layer in LAYERS:
        assert importlib.import_module(f"pourbench.eval.{layer}").__all__ == []


def test_a_public_name_resolves_without_a_warning_and_a_star_import_brings_no_other():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in ev.__all__:
            obj = getattr(ev, name)
            if inspect.isfunction(obj) or inspect.isclass(obj):  # defined in pourbench, not taken from a library
                assert obj.__module__.startswith("pourbench."), (name, obj.__module__)
        namespace = {}
        exec("from pourbench.eval import *", namespace)
    assert set(namespace) - {"__builtins__"} == set(ev.__all__)


def _private(module: str) -> bool:
    return any(part.startswith("_") for part in module.split("."))


@pytest.mark.parametrize("package", ["pourbench.eval", *(f"pourbench.eval.{layer}" for layer in LAYERS)])
def test_every_name_0_6_exported_resolves_with_a_warning_until_0_8(package):
    mod = importlib.import_module(package)
    layer = package.removeprefix("pourbench.eval").lstrip(".")
    old = set(EXPORTED_IN_0_6[layer]) if layer else ALL_0_6 - set(ev.__all__)
    message = re.compile(rf"{re.escape(package)}\.(\w+) is deprecated and will be removed in 0\.8: import it from "
                         r"([\w.]+)( \(a private module: it may change without notice\))?")
    for name in sorted(old):
        with pytest.warns(FutureWarning) as caught:
            obj = getattr(mod, name)
        [w] = caught
        got = message.fullmatch(str(w.message))
        assert got and got[1] == name, str(w.message)
        path = got[2]
        assert w.filename == __file__  # the warning points at the code that used the old path
        assert obj is getattr(importlib.import_module(path), name)
        if name in ev.__all__:
            assert path == "pourbench.eval" and not got[3]
        else:
            assert _private(path) and got[3], path
            if inspect.isfunction(obj) or inspect.isclass(obj):
                assert obj.__module__ == path  # where it is defined, not another re-export
        assert name not in dir(mod) and name not in mod.__all__


def test_a_name_no_release_exported_is_missing():
    with pytest.raises(AttributeError, match="'pourbench.eval' has no attribute 'no_such_name'"):
        _ = ev.no_such_name
    with pytest.raises(AttributeError, match="'pourbench.eval.metrics' has no attribute 'run_benchmark'"):
        _ = ev.metrics.run_benchmark  # a 0.6 name, but of another layer


def test_no_name_is_public_in_two_places():
    packages = {}
    for package in PUBLIC:
        for name in importlib.import_module(package).__all__:
            packages.setdefault(name, []).append(package)
    twice = {name: where for name, where in packages.items() if len(where) > 1}
    assert not {name for name, where in twice.items() if "pourbench.eval" in where}, twice
    # units re-exported by sim and data, older than the rule: left as they were
    assert set(twice) <= {"DT", "G_MM", "G_SI", "N_PER_LBF"}, twice


def test_testing_all_lists_every_public_function_and_class_of_the_package():
    defined = {node.name for path in (ROOT / "pourbench" / "testing").glob("*.py")
               for node in ast.parse(path.read_text()).body
               if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_")}
    assert defined <= set(testing.__all__), sorted(defined - set(testing.__all__))
    assert set(testing.__all__) - defined == {"CHECKS"}
    # a check written is a check run (parametrize_with_checks and check_generator run CHECKS)
    assert {check.__name__ for check in testing.CHECKS} == {n for n in defined if n.startswith("check_")} - {
        "check_generator"}
