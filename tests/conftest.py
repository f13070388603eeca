import os

# pytest-xdist runs one process per core: each job of the harness tests uses one thread
# (the harness reads OMP_NUM_THREADS), as the committed runs' jobs do
os.environ.setdefault("OMP_NUM_THREADS", "1")

import pickle
import shutil

import pytest
from filelock import FileLock

from pourbench.lab import simulate_lab, synthetic_dataset


#: the test files, longest first (seconds of one worker, measured on the 2-core machine by
#: ``make test-budget``: they start processes, train networks or draw a whole lab); the files
#: not named, each under a second, come after them.  ``make test`` passes
#: ``--no-loadscope-reorder`` so that pytest-xdist hands the files out in this order, the
#: short ones last; by default it orders them by their number of tests, and a file of four
#: 5-second tests came last and ran alone on one core.
LONGEST_FIRST = ("test_harness.py", "test_conformance.py", "test_reliability.py", "test_lab.py", "test_cli.py",
                 "test_interrupts.py", "test_ctrl_c.py", "test_methods_interface.py", "test_card.py",
                 "test_plugin_path.py", "test_recordings.py", "test_baselines.py", "test_lstm_kernel.py",
                 "test_reference.py", "test_tuning.py", "test_training.py", "test_data_validation.py",
                 "test_dmp_reference.py", "test_house.py", "test_phase_bc.py", "test_manifest.py",
                 "test_architecture.py", "test_stats.py", "test_committed_results.py", "test_cpu_independence.py",
                 "test_kernels.py", "test_io.py", "test_cores.py", "test_one_comparison.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file's own order is kept


def _built_once(tmp_path_factory, name, build):
    """The path ``name`` under this session's shared temporary folder, built by the first
    pytest-xdist worker that needs it (``build(path)`` writes a file or a folder at a
    temporary name, renamed once whole) and found built by the others."""
    path = tmp_path_factory.getbasetemp().parent / name
    with FileLock(str(path) + ".lock"):
        if not path.exists():
            part = path.with_name(name + ".part")
            if part.is_dir():
                shutil.rmtree(part)
            part.unlink(missing_ok=True)
            build(part)
            part.rename(path)
    return path


def _made_once(tmp_path_factory, name, make):
    """``make()``, computed by the first pytest-xdist worker that needs it and read back by
    the others (a pickle, :func:`_built_once`).  Without xdist each session computes it: the
    parent of a lone session's temp folder outlives the session, and a lab drawn by older
    code must never stand in."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return make()
    made = []

    def build(path):
        made.append(make())
        path.write_bytes(pickle.dumps(made[0], protocol=pickle.HIGHEST_PROTOCOL))

    path = _built_once(tmp_path_factory, f"{name}.pickle", build)
    return made[0] if made else pickle.loads(path.read_bytes())


@pytest.fixture(scope="session")
def default_dataset(tmp_path_factory):
    return _made_once(tmp_path_factory, "default_dataset", lambda: synthetic_dataset(seed=0))


@pytest.fixture(scope="session")
def small_lab(tmp_path_factory):
    """A small synthetic dataset with its raw streams (every combination once over 180)."""
    return _made_once(tmp_path_factory, "small_lab", lambda: simulate_lab(n_trials=180, seed=3, keep_raw=True))


@pytest.fixture(scope="session")
def small_dataset(small_lab):
    return small_lab[0]


@pytest.fixture(scope="session")
def bench_dataset(tmp_path_factory):
    """360 trials for the harness and reliability tests (a few splits' worth of test trials)."""
    return _made_once(tmp_path_factory, "bench_dataset", lambda: simulate_lab(n_trials=360, seed=8)[0])


@pytest.fixture(scope="session")
def bench_data(bench_dataset, tmp_path_factory):
    """``bench_dataset`` saved as a file, for runs through the command line."""
    from pourbench.data import save

    return save(bench_dataset, tmp_path_factory.mktemp("data") / "d.npz")


@pytest.fixture(scope="session")
def reference_run(bench_data, tmp_path_factory):
    """The uninterrupted run that interrupted ones must reproduce (mean, knn, three splits),
    computed once per session and shared by the workers: read it, or copy it to change it."""
    from tests.fakes import harness_run

    def build(path):
        harness_run(bench_data, path, methods=["mean", "knn"])

    if not os.environ.get("PYTEST_XDIST_WORKER"):
        ref = tmp_path_factory.mktemp("ref")
        build(ref)
        return ref
    return _built_once(tmp_path_factory, "reference_run", build)


@pytest.fixture(autouse=True, scope="session")
def _single_torch_thread():
    # two cores: torch's own thread pool fights pytest-spawned work and the harness' workers
    import torch

    torch.set_num_threads(1)


@pytest.fixture(autouse=True, scope="session")
def _numba_kernels_compiled_once(tmp_path_factory, _single_torch_thread):
    """On a fresh clone, the two workers compile numba's kernels half each (tests/_compiled_once.py)."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        from tests._compiled_once import compile_once

        compile_once(tmp_path_factory.getbasetemp().parent)
