"""A pytest plugin for ``benchmarks/bench_test_suite.py``: each test's wall time and the CPU
time of its process and of the subprocesses it waited for, one JSON file per pytest-xdist
worker in ``$POURBENCH_SUITE_CLOCK``.

CPU is read from ``getrusage`` around each test (setup, call and teardown), so a test's
``children`` are the processes reaped while it ran: the command-line runs and pip it
started, and a loky pool's workers if their pool was shut down or resized during it
(whichever tests used them).
"""

import json
import os
import resource
import time

import pytest

_ROWS = []


def _cpu(who):
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    t0, self0, children0 = time.perf_counter(), _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
    yield
    _ROWS.append({"file": item.path.name, "test": item.nodeid, "wall": time.perf_counter() - t0,
                  "self": _cpu(resource.RUSAGE_SELF) - self0, "children": _cpu(resource.RUSAGE_CHILDREN) - children0})


def pytest_sessionfinish(session):
    folder = os.environ.get("POURBENCH_SUITE_CLOCK")
    if folder:
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        rows = {"worker": worker, "self_total": _cpu(resource.RUSAGE_SELF), "rows": _ROWS}
        path = os.path.join(folder, f"{worker}.json")
        with open(path + ".part", "w") as f:  # whole or absent: the driver reads every *.json
            json.dump(rows, f)
        os.replace(path + ".part", path)
