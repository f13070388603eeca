"""What makes pourbench's numbers the same on every CPU (docs/lab.md, "Reproducibility across CPUs").

* :data:`libm`: the C library's transcendental functions, called like numpy's (``libm.exp``,
  ``libm.arccos``, ``libm.power``, ...), which pourbench's own code calls instead of numpy's
  (whose AVX-512 kernels round other bits);
* :func:`pin_cpu_paths` (run when pourbench is imported): the environment that pins numpy,
  numba and OpenBLAS to their AVX2 kernels before they load; ``POURBENCH_NATIVE_CPU=1``
  switches it off (torch is left alone: ``TORCH_SWITCHES`` says why);
* :func:`cpu_paths`: what this process's libraries actually run.
"""

from . import _libm as libm
from ._cpu import (NATIVE_SWITCH, NUMPY_DISABLED, PINNED_ENV, TORCH_SWITCHES, cpu_paths, has_avx2_fma,
                   numpy_avx512_active, pin_cpu_paths)

__all__ = ["libm", "NATIVE_SWITCH", "NUMPY_DISABLED", "PINNED_ENV", "TORCH_SWITCHES", "cpu_paths", "has_avx2_fma",
           "numpy_avx512_active", "pin_cpu_paths"]
