"""The same bits on every x86-64 CPU with AVX2 and FMA.

numpy on an AVX2 CPU already calls the C library, so comparing numbers on such a machine
proves nothing about an AVX-512 one.  These tests check what makes the numbers
CPU-independent instead: that pourbench's source calls no numpy function whose kernels
depend on the CPU's vector units except through :mod:`pourbench._libm` (the C library's,
everywhere), that :mod:`pourbench._libm` *is* the C library's (against ``ctypes``' libm,
bit for bit), and that importing pourbench pins the libraries' dispatch below AVX-512 in
this process and in the workers it starts.
"""

import ast
import ctypes
import ctypes.util
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pourbench import cpu as _cpu
from pourbench.cpu import libm as _libm

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pourbench"

# numpy's functions with SIMD kernels whose results can depend on the CPU (SVML on
# AVX-512): every one pourbench might call, mapped or not by _libm
CPU_DEPENDENT = set(_libm.FUNCTIONS) | {"exp2", "cbrt", "arcsinh", "arccosh", "arctanh", "float_power", "logaddexp",
                                     "logaddexp2", "emath", "sinc"}
# third-party helpers that call numpy's exp/log inside
INDIRECT = {"logsumexp", "softmax", "log_softmax", "expit", "rbf_kernel"}


def _violations(path: Path, root: Path = ROOT) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    numpy_names = {"np", "numpy"}
    uses_torch = any(isinstance(n, (ast.Import, ast.ImportFrom)) and any(
        (a.name if isinstance(n, ast.Import) else (n.module or "")).split(".")[0] == "torch" for a in n.names)
        for n in ast.walk(tree))
    out = []
    for node in ast.walk(tree):
        where = f"{path.relative_to(root)}:{getattr(node, 'lineno', '?')}"
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in numpy_names
                and node.attr in CPU_DEPENDENT):
            out.append(f"{where} np.{node.attr}")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in ("numpy", "scipy",
                                                                                               "sklearn"):
            out += [f"{where} from {node.module} import {a.name}" for a in node.names
                    if a.name in CPU_DEPENDENT | INDIRECT]
        elif isinstance(node, ast.BinOp | ast.AugAssign) and isinstance(node.op, ast.Pow) and not uses_torch:
            exponent = node.right if isinstance(node, ast.BinOp) else node.value
            if isinstance(exponent, ast.UnaryOp) and isinstance(exponent.op, ast.USub):
                exponent = exponent.operand
            integer = isinstance(exponent, ast.Constant) and type(exponent.value) is int
            if not integer:
                out.append(f"{where} ** {ast.unparse(exponent)}")
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "argsort"
              and not any(k.arg == "kind" for k in node.keywords)):
            # numpy's default argsort has AVX-512 and AVX2 variants: ties may come out in
            # another order; kind="stable" is one algorithm everywhere
            out.append(f"{where} argsort without kind=")
    return out


def test_the_package_calls_cpu_dependent_numpy_functions_only_through_libm():
    """What this would have caught at 0.5.0 (commit 4894ee6): 99 places, 32 in the lab, 26 in
    the physics, 28 in the methods, 8 in the readers (np.sin 28, np.cos 23, np.exp 17, np.log
    10, ``**`` 7 -- ``** 0.7`` in the lab's flow preference --, argsort 5, np.arccos in the
    cup tables, np.arctan2 in the tracker's ingest, scipy's logsumexp in GMR, ...): the lab
    drew another dataset on an AVX-512 CPU."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "_libm.py":
            continue
        found += _violations(path)
    assert not found, "call pourbench._libm's function instead (or give the sort kind='stable'):\n" + "\n".join(found)


def test_the_source_check_finds_what_it_looks_for(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import numpy as np\nfrom scipy.special import logsumexp\n"
                   "a = np.exp(1.0)\nb = x ** 0.7\nc = y ** 2\nd = np.argsort(v)\ne = np.argsort(v, kind='stable')\n")
    got = sorted(v.split(" ", 1)[1] for v in _violations(bad, root=tmp_path))
    assert got == sorted(["from scipy.special import logsumexp", "np.exp", "** 0.7", "argsort without kind="])


def _c_library():
    name = ctypes.util.find_library("m")
    if name is None:
        pytest.skip("no C math library found by ctypes")
    return ctypes.CDLL(name)


C_NAMES = {"arcsin": "asin", "arccos": "acos", "arctan": "atan", "arctan2": "atan2", "power": "pow"}


@pytest.mark.parametrize("name", _libm.FUNCTIONS)
def test_libm_is_the_c_library_bit_for_bit(name):
    lib = _c_library()
    fn = getattr(lib, C_NAMES.get(name, name))
    nargs = 2 if name in ("arctan2", "power", "hypot") else 1
    fn.restype, fn.argtypes = ctypes.c_double, [ctypes.c_double] * nargs
    rng = np.random.default_rng(7)
    lo, hi = {"arcsin": (-1, 1), "arccos": (-1, 1), "log": (1e-3, 60), "log2": (1e-3, 60), "log10": (1e-3, 60),
              "log1p": (-0.99, 60), "power": (0, 60)}.get(name, (-8, 8))
    args = [rng.uniform(lo, hi, 3000) for _ in range(nargs)]
    if name == "power":
        args[1] = rng.uniform(-3, 3, 3000)
    ours = getattr(_libm, name)(*args)
    ref = np.array([fn(*map(float, a)) for a in zip(*args)])
    assert ours.dtype == np.float64
    np.testing.assert_array_equal(ours, ref)
    # float32 stays float32 and is libm's float function (expf, ...), bit for bit
    fn32 = getattr(lib, C_NAMES.get(name, name) + "f")
    fn32.restype, fn32.argtypes = ctypes.c_float, [ctypes.c_float] * nargs
    args32 = [a[:500].astype(np.float32) for a in args]
    ours32 = getattr(_libm, name)(*args32)
    assert ours32.dtype == np.float32
    np.testing.assert_array_equal(ours32, np.array([fn32(*map(float, a)) for a in zip(*args32)], np.float32))
    # scalars come back as numpy scalars
    assert isinstance(getattr(_libm, name)(*[float(a[0]) for a in args]), np.float64)


def test_libm_broadcasts_and_writes_into_out_like_numpy():
    x = np.linspace(0.1, 2.0, 12).reshape(3, 4)
    out = np.empty_like(x)
    assert _libm.power(x, np.array([0.5, 1.5, 2.0, 3.0]), out=out) is out
    np.testing.assert_allclose(out, np.power(x, [0.5, 1.5, 2.0, 3.0]), rtol=1e-15)
    inplace = x.copy()
    assert _libm.exp(inplace, out=inplace) is inplace and np.array_equal(inplace, _libm.exp(x))
    np.testing.assert_array_equal(_libm.sin(x.T), _libm.sin(x).T)  # a strided view
    # the result's type is numpy's: a Python number is weak, float32 meets float64 in float64
    f32, f64 = np.float32(0.5), np.float64(0.5)
    for args in ([x.astype(np.float32), 2.0], [2.0, x.astype(np.float32)], [x.astype(np.float32), x],
                 [f32, f32], [f32, 2], [f64, 2], [2.0, 3], [x.astype(np.int64), 2.0]):
        ours, theirs = _libm.power(*args), np.power(*args)
        assert type(ours) is type(theirs) and np.asarray(ours).dtype == np.asarray(theirs).dtype, args
    for arg in (f32, np.float32([1.0, 2.0]), 1.0, 1, np.array(0.5), x[0]):
        ours, theirs = _libm.exp(arg), np.exp(arg)
        assert type(ours) is type(theirs) and np.asarray(ours).dtype == np.asarray(theirs).dtype, arg
    np.testing.assert_allclose(_libm.logsumexp(np.log(x), axis=1), np.log(x.sum(1)), rtol=1e-14)
    assert _libm.logsumexp(np.full(3, -np.inf)) == -np.inf
    assert math.isclose(_libm.logsumexp([1000.0, 1000.0]), 1000.0 + math.log(2.0))


def test_logsumexp_is_scipys_algorithm_bit_for_bit():
    """GMR's responsibilities: scipy 1.17 takes the maxima out of the sum (log1p); a plain
    log(sum(exp(a - max))) moved gmr-ds's W1 by 1.4e-9 relative.  With numpy on its AVX2
    kernels (pinned, or an AVX2 CPU) scipy's exp is the C library's, so the bits must agree;
    with numpy's AVX-512 kernels scipy's own differ, and only the algorithm is compared."""
    from scipy.special import logsumexp

    rng = np.random.default_rng(3)
    a = rng.normal(size=(200, 8)) * 30
    a[0] = -np.inf
    a[1, :3] = a[1, 3]  # tied maxima
    a[2, 0] = np.inf
    ours, theirs = _libm.logsumexp(a, axis=1), logsumexp(a, axis=1)
    if _cpu.numpy_avx512_active():
        np.testing.assert_allclose(ours, theirs, rtol=1e-15)
    else:
        np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_array_equal(_libm.logsumexp(a, axis=1, keepdims=True)[:, 0], ours)
    assert ours[0] == -np.inf and ours[2] == np.inf


def _child(code: str, **env) -> str:
    ours = {"NPY_DISABLE_CPU_FEATURES", "NUMBA_DISABLE_INTEL_SVML"}
    environ = {k: v for k, v in os.environ.items() if k not in ours}
    environ.update(env)
    return subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True, text=True, check=True,
                          cwd=ROOT).stdout.strip()


@pytest.mark.skipif(not _cpu.has_avx2_fma(), reason="the pinning acts on x86-64 CPUs with AVX2 and FMA")
def test_importing_pourbench_first_pins_numpy_below_avx512_here_and_in_children():
    code = ("import pourbench, os, subprocess, sys\n"
            "from pourbench.cpu import numpy_avx512_active\n"
            "child = subprocess.run([sys.executable, '-c', 'import numpy, os; "
            "from pourbench.cpu import numpy_avx512_active as a; "
            "print(a(), os.environ[\"NUMBA_DISABLE_INTEL_SVML\"])'],"
            " capture_output=True, text=True).stdout.strip()\n"
            "print(numpy_avx512_active(), os.environ['NPY_DISABLE_CPU_FEATURES'], '|', child)")
    parent, child = _child(code, NPY_DISABLE_CPU_FEATURES="AVX512F").split(" | ")
    assert parent == "False AVX512F X86_V4 AVX512_ICL AVX512_SPR"  # the user's entry kept, ours added
    assert child == "False 1"  # a worker started from here imports numpy first: pinned all the same


def test_the_switch_leaves_the_native_kernels_alone():
    got = _child("import pourbench, os; print(os.environ.get('NPY_DISABLE_CPU_FEATURES'), "
                 "os.environ.get('NUMBA_DISABLE_INTEL_SVML'))", POURBENCH_NATIVE_CPU="1")
    assert got == "None None"
    env = {"NUMBA_DISABLE_INTEL_SVML": "0", "POURBENCH_NATIVE_CPU": "0"}
    assert _cpu.pin_cpu_paths(env) == _cpu.has_avx2_fma()
    assert env["NUMBA_DISABLE_INTEL_SVML"] == "0"  # what the user set is kept
    assert not env.keys() & _cpu.TORCH_SWITCHES.keys()  # torch is left to its own kernels (measured)


def test_numba_runs_without_svml():
    assert not _cpu.cpu_paths()["numba_svml"]
