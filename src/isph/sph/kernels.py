"""Smoothing kernels W(r, h) and their radial derivatives dW/dr, in 2D.

Each kernel is a small object with a support radius (in units of h) and two
compiled scalar functions. New kernels are added to :data:`KERNELS`.

References: docs/method.md §3.1 (cubic spline, Monaghan 1992);
Wendland (1995) for the C2 kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

_CUBIC_SIGMA_2D = 10.0 / (7.0 * math.pi)
_WENDLAND_SIGMA_2D = 7.0 / (4.0 * math.pi)


@numba.njit(cache=True, inline="always")
def cubic_spline_w(r: float, h: float) -> float:
    """2D cubic spline, docs/method.md §3.1: sigma2 = 10/(7 pi h^2), support 2h."""
    q = r / h
    s = _CUBIC_SIGMA_2D / (h * h)
    if q < 1.0:
        return s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
    if q < 2.0:
        t = 2.0 - q
        return s * 0.25 * t * t * t
    return 0.0


@numba.njit(cache=True, inline="always")
def cubic_spline_dwdr(r: float, h: float) -> float:
    """dW/dr of the 2D cubic spline, docs/method.md §3.1."""
    q = r / h
    s = _CUBIC_SIGMA_2D / (h * h * h)
    if q < 1.0:
        return s * (-3.0 * q + 2.25 * q * q)
    if q < 2.0:
        t = 2.0 - q
        return -s * 0.75 * t * t
    return 0.0


@numba.njit(cache=True, inline="always")
def wendland_c2_w(r: float, h: float) -> float:
    """2D Wendland C2: 7/(4 pi h^2) (1 - q/2)^4 (2q + 1), support 2h."""
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return _WENDLAND_SIGMA_2D / (h * h) * t * t * t * t * (2.0 * q + 1.0)


@numba.njit(cache=True, inline="always")
def wendland_c2_dwdr(r: float, h: float) -> float:
    """dW/dr of the 2D Wendland C2: -5 q (1 - q/2)^3 sigma / h^3."""
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return -_WENDLAND_SIGMA_2D / (h * h * h) * 5.0 * q * t * t * t


@numba.njit(cache=True, parallel=True)
def _cubic_pairs(r, h, w_out, dwdr_out):
    for k in numba.prange(r.shape[0]):
        w_out[k] = cubic_spline_w(r[k], h)
        dwdr_out[k] = cubic_spline_dwdr(r[k], h)


@numba.njit(cache=True, parallel=True)
def _wendland_pairs(r, h, w_out, dwdr_out):
    for k in numba.prange(r.shape[0]):
        w_out[k] = wendland_c2_w(r[k], h)
        dwdr_out[k] = wendland_c2_dwdr(r[k], h)


@dataclass(frozen=True)
class Kernel:
    """A radially symmetric 2D smoothing kernel.

    Attributes:
        name: registry key.
        support: support radius in units of h (W = 0 for r >= support * h).
        w_scalar, dwdr_scalar: compiled scalar functions ``f(r, h)``, usable
            inside other Numba kernels.
    """

    name: str
    support: float
    w_scalar: Callable[[float, float], float]
    dwdr_scalar: Callable[[float, float], float]
    _pairs: Callable

    def radius(self, h: float) -> float:
        """Support radius in metres for smoothing length ``h``."""
        return self.support * h

    def evaluate(self, r: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (W, dW/dr) for an array of distances ``r`` (m)."""
        r = np.ascontiguousarray(r, dtype=np.float64)
        w = np.empty_like(r)
        dwdr = np.empty_like(r)
        self._pairs(r, float(h), w, dwdr)
        return w, dwdr


KERNELS: dict[str, Kernel] = {
    "cubic_spline": Kernel("cubic_spline", 2.0, cubic_spline_w, cubic_spline_dwdr, _cubic_pairs),
    "wendland_c2": Kernel("wendland_c2", 2.0, wendland_c2_w, wendland_c2_dwdr, _wendland_pairs),
}


def get_kernel(name: str) -> Kernel:
    """Look a kernel up by name; raise ``ValueError`` naming the choices."""
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(f"unknown kernel {name!r}; choose one of {', '.join(sorted(KERNELS))}") from None
