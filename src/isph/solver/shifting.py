"""Particle shifting (Lind et al. 2012, J. Comput. Phys. 231:1499; docs/method.md §9.1).

Fluid particles are moved down the gradient of the particle concentration,

    dr_i = -D_i grad C_i,   D_i = A h |u_i| dt,
    grad C_i = sum_j V_j (1 + R (W_ij / W(dx))^n) grad_i W_ij     (R = 0.2, n = 4),

which keeps the distribution near-uniform where a Lagrangian ISPH flow stretches it
(the toe of a dam break). At the free surface only the tangential part is kept,
dr <- (I - n n) dr with n = -grad C / |grad C|, so the surface does not diffuse. The
shift is capped at ``max_shift`` dx. With ``correct_velocity`` the velocities are corrected to
first order, u_i <- u_i + dr_i . grad u_i (Lind et al.); the solver leaves this off by default:
with every particle shifted (speed scale "max"), the velocity gradient at a breaking front is
noisy enough that the correction injects energy (docs/solver-notes.md). The paper does not shift.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..operators.base import GradientOperator
from ..operators.stencil import Stencil
from ..registry import Registry

#: unsigned indices in the pair loops: Numba then skips its negative-index wrap-around test
U = numba.uint64


@numba.njit(cache=True, parallel=True)
def _concentration_gradient(offsets, indices, xij, yij, rij, w, dwdr, volume, w_dx, n_rows, out):
    for i in numba.prange(n_rows):
        gx = 0.0
        gy = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            r = rij[k]
            if r == 0.0:
                continue
            q = w[k] / w_dx
            f = volume[U(indices[k])] * (1.0 + 0.2 * q * q * q * q) * dwdr[k] / r
            gx += f * xij[k]
            gy += f * yij[k]
        out[i, 0] = gx
        out[i, 1] = gy


@numba.njit(cache=True)
def _displacements(grad_c, speed, surface, scale, cap, dr, length):
    """dr_i = scale U_i grad C_i (scale = -A h dt), its normal part removed at the surface
    (n = -grad C / |grad C|), capped at ``cap``; ``length`` = |dr| before the cap. One pass with the
    operations of the former NumPy expressions, in their order (the same bits)."""
    for i in range(speed.shape[0]):
        f = scale * speed[i]
        dx = f * grad_c[i, 0]
        dy = f * grad_c[i, 1]
        if surface[i]:
            gx = grad_c[i, 0]
            gy = grad_c[i, 1]
            norm = math.hypot(gx, gy)
            nx = -gx / max(norm, 1e-300) if norm > 0 else 0.0
            ny = -gy / max(norm, 1e-300) if norm > 0 else 0.0
            dot = dx * nx + dy * ny
            dx = dx - dot * nx
            dy = dy - dot * ny
        n = math.hypot(dx, dy)
        length[i] = n
        if n > cap:
            dx *= cap / n
            dy *= cap / n
        dr[i, 0] = dx
        dr[i, 1] = dy


def _local_speed(speed: np.ndarray) -> np.ndarray:
    """``local``: |u_i| (Lind et al. 2012)."""
    return speed


def _max_speed(speed: np.ndarray) -> np.ndarray:
    """``max``: one diffusion coefficient, from the largest speed (Xu et al. 2009)."""
    return np.full(speed.shape[0], speed.max()) if speed.shape[0] else speed


#: ``solver.shifting.speed``: the velocity scale U in D = A h U dt, ``rule(|u| (n_fluid,)) -> (n_fluid,)``
SHIFTING_SPEEDS = Registry("shifting speed", "solver.shifting.speed")
SHIFTING_SPEEDS.add("local", _local_speed)
SHIFTING_SPEEDS.add("max", _max_speed)


def shift_particles(stencil: Stencil, x: np.ndarray, u: np.ndarray, surface: np.ndarray, grad_op: GradientOperator,
                    dt: float, dx: float, coefficient: float = 2.0, max_shift: float = 0.2,
                    speed_scale: str = "local", correct_velocity: bool = True) -> tuple[float, float]:
    """Shift the fluid particles (the first len(surface) rows of x and u) in place.

    ``surface`` flags the particles that shift only tangentially. Returns the largest and the
    mean shift in units of dx.
    """
    nf = surface.shape[0]
    nl = stencil.neighbours
    w_dx = stencil.kernel.w_scalar(dx, stencil.h)
    grad_c = np.empty((nf, 2))
    _concentration_gradient(nl.offsets, nl.indices, nl.xij, nl.yij, nl.rij, stencil.w, stencil.dwdr,
                            stencil.volume, w_dx, nf, grad_c)
    speed = SHIFTING_SPEEDS.get(speed_scale)(np.sqrt((u[:nf] ** 2).sum(axis=1)))
    cap = max_shift * dx
    dr = np.empty((nf, 2))
    length = np.empty(nf)
    _displacements(grad_c, np.ascontiguousarray(speed, dtype=np.float64), np.ascontiguousarray(surface, dtype=np.bool_),
                   -(coefficient * stencil.h * dt), cap, dr, length)
    if correct_velocity:  # first-order correction of the velocity to the new position
        gux = grad_op.gradient(u[:, 0])
        guy = grad_op.gradient(u[:, 1])
        u[:nf, 0] += dr[:, 0] * gux[:, 0] + dr[:, 1] * gux[:, 1]
        u[:nf, 1] += dr[:, 0] * guy[:, 0] + dr[:, 1] * guy[:, 1]
    x[:nf] += dr
    if not nf:
        return 0.0, 0.0
    return float(min(length.max(), cap) / dx), float(np.minimum(length, cap).mean() / dx)


class Shifting:
    """Interface of the shifting family (``solver.shifting``): ``shift(stencil, ps, surface, grad, dt)``
    moves the fluid in place and returns the largest and mean shift in dx. ``enabled = false`` selects
    the no-op ``off``; ``true`` selects ``lind``."""

    name = ""

    def __init__(self, section, constants):
        pass

    @staticmethod
    def build(section, constants) -> "Shifting":
        return SHIFTING.get(SHIFTING_SWITCH[section.enabled])(section, constants)

    def shift(self, stencil: Stencil, ps, surface: np.ndarray, grad: GradientOperator,
              dt: float) -> tuple[float, float]:
        return 0.0, 0.0


class LindShifting(Shifting):
    """Lind et al. (2012) with the speed scale of ``solver.shifting.speed`` (docs/method.md §9.1)."""

    def __init__(self, section, constants):
        self.coefficient, self.max_shift = section.coefficient, section.max_shift
        self.speed = section.speed
        self.velocity_correction = section.velocity_correction
        self.dx = constants.dx
        SHIFTING_SPEEDS.get(self.speed)  # an unknown speed fails here, not in the first step

    def shift(self, stencil, ps, surface, grad, dt):
        return shift_particles(stencil, ps.x, ps.u, surface, grad, dt, self.dx, self.coefficient, self.max_shift,
                               self.speed, self.velocity_correction)


#: the shifting family: ``off`` is the no-op (``solver.shifting.enabled = false``)
SHIFTING = Registry("shifting model", "solver.shifting.enabled")
SHIFTING.add("lind", LindShifting)
SHIFTING.add("off", Shifting)
#: ``solver.shifting.enabled`` -> the SHIFTING name it selects
SHIFTING_SWITCH = {True: "lind", False: "off"}
