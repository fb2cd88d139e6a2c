"""isph: truly incompressible SPH for violent free-surface water flows.

Implements the C1_KI ISPH method of Zheng, Ma, Shao & Khayyer (2017), Water 9:400.
"""

import os as _os

# Numba's OpenMP threads spin while idle by default; on a loaded machine that made the
# compiled loops 15-20x slower (docs/performance.md). BLAS threads fight the same cores
# in the Krylov solver's vector operations. Both defaults can be overridden by the user.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
_os.environ.setdefault("MKL_NUM_THREADS", "1")

__version__ = "0.1.0"
