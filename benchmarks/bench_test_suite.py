"""Where ``make test``'s time goes, against its 4-minute budget (issue 35), in one run.

Runs the README's test command with the ``_suite_clock`` plugin and reports:

* the whole run's wall time against the budget, and the CPU time of every process it
  started (the pytest-xdist workers, the command-line runs the tests start, the loky and
  Dask workers) against what the machine's cores could give in that wall time: near 100 %,
  the suite is bound by its CPU work, and only less work (not more workers) shortens it;
* each test file's wall time, its tests' own CPU and the CPU of the subprocesses reaped
  during them, longest first: the order ``tests/conftest.py``'s ``LONGEST_FIRST`` should
  keep (files it names out of that order, or files over a second it leaves out, are
  listed).  A command-line run is counted at the test that started it; a loky pool's
  workers at the test during which the pool was shut down or resized, whichever tests
  used them (so a file's subprocess column can hold another file's jobs).

    python benchmarks/bench_test_suite.py [--out results/bench_test_suite.md] [--budget 240]
"""

import argparse
import ast
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMAND = ["-m", "pytest", "-q", "-n", "auto", "--dist", "loadfile", "--no-loadscope-reorder"]


def _children_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_suite(folder):
    """The suite run once: (exit code, wall seconds, CPU seconds of every reaped descendant)."""
    env = {**os.environ, "POURBENCH_SUITE_CLOCK": str(folder),
           "PYTHONPATH": os.pathsep.join([str(ROOT / "benchmarks"), os.environ.get("PYTHONPATH", "")])}
    cpu0, t0 = _children_cpu(), time.perf_counter()
    code = subprocess.run([sys.executable, *COMMAND, "-p", "_suite_clock"], cwd=ROOT, env=env).returncode
    return code, time.perf_counter() - t0, _children_cpu() - cpu0


def by_file(workers):
    files = {}
    for w in workers:
        for r in w["rows"]:
            f = files.setdefault(r["file"], {"tests": 0, "wall": 0.0, "self": 0.0, "children": 0.0})
            f["tests"] += 1
            for k in ("wall", "self", "children"):
                f[k] += r[k]
    return dict(sorted(files.items(), key=lambda kv: -kv[1]["wall"]))


def longest_first():
    """``LONGEST_FIRST`` as tests/conftest.py writes it (read, not imported)."""
    tree = ast.parse((ROOT / "tests" / "conftest.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "LONGEST_FIRST" for t in node.targets):
            return list(ast.literal_eval(node.value))
    raise LookupError("tests/conftest.py defines no LONGEST_FIRST")


def order_advice(files, named, over=1.0):
    measured = [f for f, v in files.items() if v["wall"] > over]
    missing = [f for f in measured if f not in named]
    ranked = [f for f in named if f in files]
    out_of_order = [f"{a} ({files[a]['wall']:.1f} s) before {b} ({files[b]['wall']:.1f} s)"
                    for a, b in zip(ranked, ranked[1:])
                    # a run's times drift (the machine's speed by a fifth within the hour): only a clear inversion
                    if files[a]["wall"] < 0.67 * files[b]["wall"] and files[b]["wall"] - files[a]["wall"] > 2.0]
    return missing, out_of_order


def cpu_model():
    """The CPU's name and whether it has AVX-512 (numpy, OpenBLAS and oneDNN take other paths there)."""
    try:
        info = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.processor() or platform.machine()
    name = next((ln.split(":", 1)[1].strip() for ln in info if ln.startswith("model name")), platform.machine())
    flags = set(next((ln.split(":", 1)[1].split() for ln in info if ln.startswith("flags")), []))
    return f"{name} ({'AVX-512' if 'avx512f' in flags else 'AVX2, no AVX-512' if 'avx2' in flags else 'no AVX2'})"


def report(code, wall, cpu, workers, budget):
    files = by_file(workers)
    cores = os.cpu_count()
    own = sum(v["self"] for v in files.values())
    reaped = sum(v["children"] for v in files.values())
    lines = ["# `make test`'s time (`benchmarks/bench_test_suite.py`)", "",
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {cpu_model()}: "
             f"{sum(v['tests'] for v in files.values())} tests on {len(workers)} pytest-xdist workers, {cores} cores"
             + ("" if code == 0 else f"; **pytest exited {code}**") + ".", "",
             f"- wall: **{wall:.1f} s**, {wall / budget:.2f} of the {budget:.0f}-s budget",
             f"- CPU of every process: {cpu:.1f} s, {cpu / (cores * wall):.0%} of what {cores} cores give in that wall "
             "time",
             f"- of which the tests' own {own:.1f} s, the subprocesses they reaped {reaped:.1f} s, and "
             f"{cpu - own - reaped:.1f} s the rest (the workers' start-up and collection, the pools' workers "
             "reaped at the end)", "",
             "| test file | tests | wall (s) | own CPU (s) | CPU of subprocesses reaped meanwhile (s) |",
             "|---|---|---|---|---|"]
    lines += [f"| {f} | {v['tests']} | {v['wall']:.1f} | {v['self']:.1f} | {v['children']:.1f} |"
              for f, v in files.items()]
    missing, out_of_order = order_advice(files, longest_first())
    verdict = "in order" if not (missing or out_of_order) else "to mend"
    lines += ["", f"`LONGEST_FIRST` (tests/conftest.py): {verdict}"]
    lines += [f"- over a second and not named: {f} ({files[f]['wall']:.1f} s)" for f in missing]
    lines += [f"- named out of order: {s}" for s in out_of_order]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="also write the report here (markdown)")
    ap.add_argument("--budget", type=float, default=240.0, help="seconds (default: issue 35's 4 minutes)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        code, wall, cpu = run_suite(folder)
        found = [json.loads(p.read_text()) for p in sorted(Path(folder).glob("*.json"))]
    workers = [w for w in found if w["worker"] != "main"] or found  # the xdist controller runs no test
    text = report(code, wall, cpu, workers, args.budget)
    print(text)
    if args.out:
        out = Path(args.out)
        part = out.with_name(out.name + ".part")
        part.write_text(text)
        part.replace(out)
    return code


if __name__ == "__main__":
    sys.exit(main())
