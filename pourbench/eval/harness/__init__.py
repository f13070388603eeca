"""Running the benchmark: what a run is asked to do, its plan, its jobs, the inner
validation that tunes every method the same way, and robustness over lab draws.

Modules: ``_tuning`` (the inner validation) <- ``_plan`` (folds, jobs and their keys, the
schedule; reads the methods' tags); ``_judge`` (where closed loop is judged: the physics or
the shared learned ``frc``) <- ``_caches`` (the dataset, the test DTW matrix and the tuning's
choice, shared by jobs) <- ``_jobs`` (one job under supervision) <-
``_executors`` (this process, loky workers or Dask; the progress bar) <- ``_run`` (a whole
run: dataset, resume, outputs) <- ``_robustness``; ``_runconfig`` (the checked request of a
run: :class:`RunConfig`) <- ``_runfile`` (a run file and the command line combined:
:func:`build_config`) <- ``_against`` (a new method beside a reference folder).
"""

from ._against import against_config, check_reference, reference_labels
from ._caches import demo_dtw_matrix, tuned_params
from ._jobs import JobTimeout, MethodInterrupt, run_job
from ._judge import JUDGE_SEED, force_model, judge_environment, resolve_env
from ._plan import MIN_TEST_TRIALS, JobSpec, job_params, longest_first, plan_jobs, runnable_folds, spread_folds
from ._robustness import run_robustness
from ._executors import running_jobs_bar
from ._run import DEFAULT_OUT, RunReport, materialise_dataset, run_benchmark
from ._runconfig import ENVS, RunConfig, UsageError
from ._runfile import build_config, parse_value, read_run_file
from ._tuning import (HORIZON_S, TUNING_BUDGET, TUNING_SEED, Validation, candidates, choose, horizon_steps, inner_fold,
                      inner_split, select_checkpoint, tune, validation_scores)

__all__ = [
    "run_benchmark", "RunReport", "DEFAULT_OUT", "materialise_dataset", "plan_jobs", "job_params", "longest_first",
    "run_job", "runnable_folds", "spread_folds", "demo_dtw_matrix", "JobSpec", "tuned_params", "MIN_TEST_TRIALS",
    "RunConfig", "UsageError", "build_config", "parse_value", "read_run_file", "ENVS",
    "tune", "candidates", "choose", "inner_fold", "inner_split", "validation_scores", "select_checkpoint",
    "TUNING_BUDGET", "TUNING_SEED", "Validation", "HORIZON_S", "horizon_steps",
    "JUDGE_SEED", "resolve_env", "force_model", "judge_environment",
    "run_robustness", "running_jobs_bar", "against_config", "check_reference", "reference_labels", "JobTimeout",
    "MethodInterrupt",
]
