"""Pin the numeric code paths that depend on the CPU's vector units, before the libraries load.

numpy, numba and OpenBLAS each pick kernels by the CPU they find; on a CPU with AVX-512
they round differently in the last bit from their AVX2 kernels (numpy's SVML ``exp``,
OpenBLAS's SkylakeX GEMMs), and a closed-loop pour's thresholds carry such a bit into
whole trajectories.  The committed reference is computed on the AVX2 path (x86-64-v3):
:func:`pin_cpu_paths` makes every x86-64 CPU with AVX2 and FMA take that path, by
environment variables that the libraries read when they load, so they hold in this
process (when pourbench is imported before numpy, as the ``pourbench`` command does) and
in every worker it starts (environment is inherited).  ``POURBENCH_NATIVE_CPU=1``
switches the pinning off (native kernels: faster on AVX-512 for numpy's transcendental
functions, other bits).  torch is not pinned: :data:`TORCH_SWITCHES` says why.

pourbench's own code does not depend on this for numpy: its transcendental functions go
through :mod:`pourbench._libm` (the C library's, on every CPU), which also holds in a
session that imported numpy first.  What only the pinning covers: third-party code that
calls numpy's functions (scikit-learn's GaussianMixture, which ``gmr`` and ``gmr-ds`` fit),
numpy's AVX-512 sorts, and the BLAS under LAPACK.  :func:`cpu_paths` says what this process actually got.

This module imports nothing heavy: it must run before numpy does.
"""

from __future__ import annotations

import os
import platform
import sys

NATIVE_SWITCH = "POURBENCH_NATIVE_CPU"

# numpy >= 2.4's names for its AVX-512 dispatch targets (the SVML transcendental loops and
# the AVX-512 sorts live under them); disabling a target the CPU lacks is a no-op
NUMPY_DISABLED = ("X86_V4", "AVX512_ICL", "AVX512_SPR")

# set unless the user set them: the AVX2 path of numba (no SVML) and of OpenBLAS (its Haswell
# kernels, which it takes on AVX2 CPUs; on AVX-512 ones its SkylakeX GEMMs round other bits:
# a GaussianMixture fit moved)
PINNED_ENV = {
    "NUMBA_DISABLE_INTEL_SVML": "1",
    "OPENBLAS_CORETYPE": "Haswell",
}

# torch's own switches, measured and left unset: on the AVX-512 machine every GEMM of the two
# torch methods is MKL's (SGEMM, SGEMM_BATCH), whose default path there already equals its
# MKL_CBWR=AVX2 branch for their shapes; ATEN_CPU_CAPABILITY=avx2 with ONEDNN_MAX_CPU_ISA=AVX2
# and MKL_CBWR=AVX2 made phase-bc no more exact (it matched the AVX2 machine without them)
# and lstm no less different (training error apart in the 2nd digit on all 21 jobs either
# way), and cost 1.55x in lstm's training time (docs/protocol.md)
TORCH_SWITCHES = {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_CBWR": "AVX2"}


def has_avx2_fma() -> bool:
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return {"avx2", "fma"} <= flags
    except OSError:
        pass
    return False


def pin_cpu_paths(environ=None) -> bool:
    """Set the environment that pins the AVX2 kernels; True when it did.

    Does nothing when ``POURBENCH_NATIVE_CPU`` is set (to anything but ``0``) or on a CPU
    that is not x86-64 with AVX2 and FMA (arm64 has other kernels; asking an older CPU
    for Haswell kernels would crash OpenBLAS).  Values the user set are kept; numpy's list of
    disabled targets is extended, not replaced.
    """
    env = os.environ if environ is None else environ
    if env.get(NATIVE_SWITCH, "0") != "0" or not has_avx2_fma():
        return False
    disabled = env.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()
    env["NPY_DISABLE_CPU_FEATURES"] = " ".join(dict.fromkeys(disabled + list(NUMPY_DISABLED)))
    for name, value in PINNED_ENV.items():
        env.setdefault(name, value)
    return True


def numpy_avx512_active() -> bool:
    """Whether numpy in this process dispatches to any of its AVX-512 targets."""
    from numpy._core._multiarray_umath import __cpu_features__

    return any(__cpu_features__.get(name, False) for name in NUMPY_DISABLED)


def cpu_paths() -> dict:
    """What this process's libraries run: numpy's AVX-512 dispatch on or off, numba's SVML,
    torch's ATen capability (when torch is loaded), and the pinning variables in force."""
    import numba

    out = {"machine": platform.machine(),
           "pinned": "X86_V4" in os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split(),
           "numpy_avx512": numpy_avx512_active(), "numba_svml": bool(numba.config.USING_SVML)}
    if "torch" in sys.modules:
        out["torch_capability"] = sys.modules["torch"].backends.cpu.get_cpu_capability()
    out["env"] = {k: os.environ[k] for k in ("NPY_DISABLE_CPU_FEATURES", *PINNED_ENV, *TORCH_SWITCHES)
                  if k in os.environ}
    return out
