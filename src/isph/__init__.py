"""isph: truly incompressible SPH for violent free-surface water flows.

Implements the C1_KI ISPH method of Zheng, Ma, Shao & Khayyer (2017), Water 9:400.
"""

import os as _os
import time as _time

# Numba's OpenMP threads spin while idle by default; on a loaded machine that made the
# compiled loops 15-20x slower (docs/performance.md), so they sleep (PASSIVE). Sleeping costs a
# wake-up at every parallel loop, and the PPE solve of a laptop-sized run has dozens per
# iteration: on 2 threads it was no faster than on 1. When the machine has an idle core for
# each of our threads at start (no other runnable process in /proc/loadavg beyond the cores our
# threads leave free), a short spin (1e5 rounds) bridges those gaps: the solve at 7,800 unknowns
# 20.2 -> 16.0 ms; under load it would be 3x slower than sleeping, so it is not used then.
# Results do not depend on this (only timings); set OMP_WAIT_POLICY or GOMP_SPINCOUNT yourself to
# choose. BLAS threads fight the same cores in the Krylov solver's vector operations. Every
# default can be overridden by the user.


def _idle_cores_for_our_threads() -> bool:
    cores = _os.cpu_count() or 1
    try:
        threads = int(_os.environ.get("NUMBA_NUM_THREADS", cores))
        runnable = []  # processes running now, this one included; the least of a few looks (10 ms)
        for _ in range(5):
            with open("/proc/loadavg") as fh:
                runnable.append(int(fh.read().split()[3].split("/")[0]))
            _time.sleep(0.002)
        runnable = min(runnable)
    except (OSError, ValueError, IndexError):
        return False
    return threads > 1 and (runnable - 1) + threads <= cores


if "OMP_WAIT_POLICY" not in _os.environ and "GOMP_SPINCOUNT" not in _os.environ and _idle_cores_for_our_threads():
    _os.environ["GOMP_SPINCOUNT"] = "100000"
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
_os.environ.setdefault("MKL_NUM_THREADS", "1")


def _keep_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory for reuse instead of giving it back to the kernel.

    A step allocates and frees dozens of arrays of one entry per particle pair (1.8 MB each at
    1e4 particles, 50 MB at 3e5). By default glibc serves the large ones by mmap and returns
    freed memory at the top of its heap to the kernel, so the next step faults every page in
    again: 3,400 page faults a step at 1e4 particles and 8,300 at 3e5, 12 and 110 ms of kernel
    time a step on this project's machine (a quarter of a 1e4-particle step,
    docs/performance.md). With mmap off (M_MMAP_MAX = 0) and trimming off (M_TRIM_THRESHOLD
    at its largest) the heap keeps its pages: no faults after the first step, the same peak
    memory. Left alone when the user set any MALLOC_* variable, and where there is no mallopt
    (not glibc). Returns whether it was applied; results do not depend on it."""
    if any(k.startswith("MALLOC_") for k in _os.environ):
        return False
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_mmap_max = -1, -4  # glibc's <malloc.h>
    return bool(mallopt(m_mmap_max, 0)) and bool(mallopt(m_trim_threshold, 2**31 - 1))


MALLOC_TUNED = _keep_freed_memory()

from ._version import __version__  # noqa: E402

#: the public API (isph.api), imported on first use so that `import isph` and `isph --help` stay light
__all__ = ["load_case", "case_from_dict", "builtin_cases", "run", "Simulation", "Callback", "open_run", "RunResult",
           "CaseError", "SimulationError", "CallbackError", "RunDirectoryError", "__version__"]
_API = {"load_case": "api", "case_from_dict": "api", "builtin_cases": "api", "run": "api", "open_run": "api",
        "RunResult": "api", "Simulation": "runtime.simulation", "Callback": "runtime.callbacks",
        "CaseError": "setup.config", "SimulationError": "errors", "CallbackError": "runtime.callbacks",
        "RunDirectoryError": "runtime.rundir"}


def __getattr__(name):
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(f".{_API[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'isph' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
