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

from .. import _deprecated

__all__: list[str] = []  # an internal layer: its names are imported from pourbench.eval or from their modules
__getattr__ = _deprecated.module_getattr(__name__)
