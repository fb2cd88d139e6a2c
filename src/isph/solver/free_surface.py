"""Free-surface detection (docs/method.md §5), behind one interface.

A detector marks the fluid particles that get the Dirichlet condition p = 0 in the PPE.
It sees the stencil at the intermediate positions r*, with wall and dummy particles as
neighbours so that particles next to walls are not flagged.

* ``mpam`` (default): the number-density ratio lambda = n_i / n0 screens, and in the
  uncertain band beta1 <= lambda <= beta2 the auxiliary functions decide: the
  kernel-weighted centroid offsets F_x, F_y (in units of dx) and the position
  divergence D (Ma & Zhou 2009; Zheng et al. 2012; calibrated in docs/method.md §5.4).
* ``density``: lambda < beta2 alone (the classic ISPH rule), for comparison.

Particles with fewer than three neighbours are always surface (splash).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..operators.stencil import Stencil
from ..operators.sums import surface_indicators
from ..registry import Registry
from ..sph.geometry import fill_rectangle
from ..sph.kernels import Kernel

#: unsigned indices in the pair loops: Numba then skips its negative-index wrap-around test
U = numba.uint64


def reference_number_density(kernel: Kernel, dx: float, h: float) -> float:
    """n0 = sum_j W(|r_j|) over a full square lattice of spacing dx around a lattice node."""
    m = int(np.ceil(kernel.support * h / dx)) + 1
    side = (2 * m + 1) * dx
    pts = fill_rectangle((-side / 2, -side / 2), (side / 2, side / 2), dx)
    r = np.hypot(pts[:, 0], pts[:, 1])
    w, _ = kernel.evaluate(r, h)
    return float(w.sum())


@dataclass(frozen=True)
class SurfaceReport:
    """Flags and the indicators behind them, for the first n_fluid particles."""

    flags: np.ndarray
    ratio: np.ndarray  # lambda = n / n0
    fx: np.ndarray  # kernel-weighted centroid offset (units of dx), pointing into the fluid
    fy: np.ndarray


class MPAMDetector:
    """Number density ratio plus three auxiliary functions (docs/method.md §5.3)."""

    def __init__(self, beta1=0.85, beta2=0.97, a_f=0.15, d_c=1.5):
        self.beta1, self.beta2, self.a_f, self.d_c = beta1, beta2, a_f, d_c

    def detect(self, stencil: Stencil, n_fluid: int, n0: float, dx: float) -> SurfaceReport:
        n_sum, fx, fy, div_r, count = surface_indicators(stencil, dx, n_fluid)
        ratio = n_sum / n0
        uncertain = (ratio >= self.beta1) & (ratio <= self.beta2)
        asymmetric = (np.maximum(np.abs(fx), np.abs(fy)) > self.a_f) | (div_r < self.d_c)
        flags = (ratio < self.beta1) | (uncertain & asymmetric) | (count < 3)
        return SurfaceReport(flags, ratio, fx, fy)


class DensityDetector:
    """lambda < beta2 only."""

    def __init__(self, beta2=0.97, **_):
        self.beta2 = beta2

    def detect(self, stencil: Stencil, n_fluid: int, n0: float, dx: float) -> SurfaceReport:
        n_sum, fx, fy, _, count = surface_indicators(stencil, dx, n_fluid)
        ratio = n_sum / n0
        return SurfaceReport((ratio < self.beta2) | (count < 3), ratio, fx, fy)


#: ``solver.free_surface.detector``: classes built with (beta1, beta2, a_f, d_c), each with
#: ``detect(stencil, n_fluid, n0, dx) -> SurfaceReport``
DETECTORS = Registry("free-surface detector", "solver.free_surface.detector")
DETECTORS.add("mpam", MPAMDetector)
DETECTORS.add("density", DensityDetector)


def make_detector(name: str, beta1: float, beta2: float, a_f: float, d_c: float):
    """Instantiate the detector registered as ``name``."""
    return DETECTORS.get(name)(beta1=beta1, beta2=beta2, a_f=a_f, d_c=d_c)


def _zero_pressure(report: SurfaceReport, grad_p: np.ndarray, dx: float, cap: float = np.inf) -> np.ndarray:
    """``zero``: p = 0 at the particle centres (the paper's condition)."""
    return np.zeros(report.flags.shape[0])


def _extrapolated_pressure(report: SurfaceReport, grad_p: np.ndarray, dx: float, cap: float = np.inf) -> np.ndarray:
    """``extrapolated``: the free surface is taken half a spacing outside the centre of a surface particle, along
    the outward normal n = -F/|F| (F the kernel-weighted centroid offset the detector
    computed, over the pressure stencil, whose dry walls count as air), so
    p = max(0, -(dx/2) n . grad p) with grad p from the previous step. For still water this
    is rho0 g dx/2, the pressure at the centre of a top-row cell; in free fall it is 0.
    The value is capped at ``cap`` (Pa; the solver passes rho0 |g| dx), so that a noisy gradient
    of the previous step at a breaking surface cannot feed back into the next one.
    """
    flags = report.flags
    out = np.zeros(flags.shape[0])
    if not flags.any():
        return out
    f = np.hypot(report.fx, report.fy)
    ok = flags & (f > 1e-6)
    nx = -report.fx[ok] / f[ok]
    ny = -report.fy[ok] / f[ok]
    out[ok] = np.clip(-0.5 * dx * (nx * grad_p[ok, 0] + ny * grad_p[ok, 1]), 0.0, cap)
    return out


#: ``solver.free_surface.pressure``: the Dirichlet value of surface particles,
#: ``rule(report, grad_p, dx, cap) -> (n_fluid,)`` (zero at particles that are not on the surface)
SURFACE_PRESSURES = Registry("surface pressure rule", "solver.free_surface.pressure")
SURFACE_PRESSURES.add("extrapolated", _extrapolated_pressure)
SURFACE_PRESSURES.add("zero", _zero_pressure)


def surface_pressure(report: SurfaceReport, grad_p: np.ndarray, dx: float, mode: str,
                     cap: float = np.inf) -> np.ndarray:
    """Dirichlet values for the surface particles of ``report`` by the rule registered as ``mode``."""
    return SURFACE_PRESSURES.get(mode)(report, grad_p, dx, cap)


class SurfaceRule:
    """The free-surface treatment of ``solver.free_surface``: a detector (:data:`DETECTORS`) that flags the
    surface particles and the Dirichlet value imposed on them (:data:`SURFACE_PRESSURES`), capped at
    rho0 |g| dx (docs/method.md §5, §4.4). The tension release is its own family (isph.solver.tension):
    it acts on the solved system, whatever the detector."""

    def __init__(self, section, constants):
        self.detector = make_detector(section.detector, section.beta1, section.beta2, section.a_f, section.d_c)
        self.value = SURFACE_PRESSURES.get(section.pressure)
        self.dx = constants.dx
        self.cap = constants.rho0 * constants.g * constants.dx

    def detect(self, stencil: Stencil, n_fluid: int, n0: float) -> SurfaceReport:
        return self.detector.detect(stencil, n_fluid, n0, self.dx)

    def dirichlet(self, report: SurfaceReport, grad_p: np.ndarray) -> np.ndarray:
        """(n_fluid,) the imposed pressure of the surface particles (zero elsewhere)."""
        return self.value(report, grad_p, self.dx, self.cap)


@numba.njit(cache=True, parallel=True)
def _near_flagged(offsets, indices, flags, n_rows, out):
    for i in numba.prange(n_rows):
        hit = flags[i]
        if not hit:
            for k in range(U(offsets[i]), U(offsets[i + 1])):
                j = indices[k]
                if j < n_rows and flags[U(j)]:
                    hit = True
                    break
        out[i] = hit


def near_surface(stencil: Stencil, flags: np.ndarray) -> np.ndarray:
    """Fluid particles that are on the surface or have a surface particle within their support.

    Their kernel support is truncated by the free surface, so their SPH density rho* is low
    by up to a few percent without any compression (docs/method.md §5.4: lambda = 0.99 one row down).
    """
    n = flags.shape[0]
    out = np.empty(n, dtype=np.bool_)
    nl = stencil.neighbours
    _near_flagged(nl.offsets, nl.indices, flags, n, out)
    return out
