"""Wall and dummy particle rules (docs/method.md §6).

* Dummy pressure: p_d = p_w(d) + c_d with c_d = rho0 ((g - a_w) . n) ((r_d - r_w) . n), the
  extrapolation consistent with eq. (16) along the wall normal (for the bed, p_w + rho0 g s).
* Boundary velocity in the divergence (eq. 13): u*_b = u_b^n + g dt (docs/method.md §6.4, rule 1),
  so that the velocity jump across the wall and the Neumann row do not both act as a source.
* Boundary velocity in the viscous term (eq. 14): the wall's own velocity (no slip).
* Dry wall particles get p = 0 (docs/method.md §6.6, extended to the waterline: see dry_walls)
  and are no neighbours in the pressure operators.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from ..operators.stencil import Stencil
from ..registry import Registry
from ..sph.particles import ParticleSet

#: unsigned indices in the pair loops: Numba then skips its negative-index wrap-around test
U = numba.uint64


def dummy_pressure_offset(ps: ParticleSet, gravity: np.ndarray, rho0: float) -> np.ndarray:
    """(N,) c_d = rho0 (g - a_w) . (r_d - r_w) for dummy particles, zero elsewhere (docs/method.md §6.5).

    The whole displacement from the owning wall particle, not its part along the normal: behind a
    straight wall the two are the same (a dummy lies on its wall particle's normal), but in a tank's
    corner the dummies beside the corner particle (diagonal normal) got rho0 g dx/2 too much on one
    side and too little on the other, and the corner's fluid particle drifted at 2.5e-3 m/s in still
    water (docs/solver-notes.md).
    """
    out = np.zeros(ps.n)
    d = ps.dummy
    if ps.n_dummy == 0:
        return out
    owner = ps.owner[d]
    g_eff = gravity[None, :] - ps.a_wall[owner]
    out[d] = rho0 * np.einsum("ij,ij->i", g_eff, ps.x[d] - ps.x[owner])
    return out


def fill_dummy_pressure(p: np.ndarray, ps: ParticleSet, offset: np.ndarray) -> None:
    """Set p at dummy particles from their owners, in place."""
    d = ps.dummy
    p[d] = p[ps.owner[d]] + offset[d]


def wall_neumann_rhs(ps: ParticleSet, gravity: np.ndarray, rho0: float) -> np.ndarray:
    """(n_wall,) right side of eq. (16): rho0 n . (g - a_w) at each wall particle."""
    w = ps.wall
    return rho0 * np.einsum("ij,ij->i", ps.normal[w], gravity[None, :] - ps.a_wall[w])


def wall_fluid_reference(kernel, dx: float, h: float) -> float:
    """sum_j W_ij over the fluid lattice seen by a wall particle of a straight, submerged wall.

    The wall particle sits dx/2 behind the wall line and the first fluid row dx/2 in front,
    so the fluid is the half lattice at distances >= dx along the normal.
    """
    from ..sph.geometry import fill_rectangle

    m = int(np.ceil(kernel.support * h / dx)) + 1
    pts = fill_rectangle((-(m + 0.5) * dx, 0.5 * dx), ((m + 0.5) * dx, (m + 1.5) * dx), dx)
    w, _ = kernel.evaluate(np.hypot(pts[:, 0], pts[:, 1]), h)
    return float(w.sum())


#: Smallest wet reference, as a fraction of the straight-wall one (wet_references). The free part
#: of a 90 degree corner particle's support is 0.23 of it. Under the foot of a piston standing on
#: the bed (at any offset from the bed's lattice) the bed particle below the piston's wall
#: particles has a free part from under 0.1 to 0.44 and 7-44 % of the straight wall's fluid (wet);
#: the ones further back a free part of ~0 or below (the piston's dummies and the bed overlap
#: there) and 0-3 % (dry).
WET_REFERENCE_FLOOR = 0.1


@numba.njit(cache=True, parallel=True)
def _fluid_and_boundary_sums(offsets, indices, w, n_fluid, lo_row, hi_row, fluid_out, boundary_out):
    for i in numba.prange(lo_row, hi_row):
        f = 0.0
        b = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            if indices[k] < n_fluid:
                f += w[k]
            else:
                b += w[k]
        fluid_out[i - lo_row] = f
        boundary_out[i - lo_row] = b


@functools.lru_cache(maxsize=16)
def _lattice_number_density(kernel_name: str, dx: float, h: float) -> float:
    from ..sph.kernels import get_kernel
    from .free_surface import reference_number_density

    return reference_number_density(get_kernel(kernel_name), dx, h)


def _number_density_of(stencil: Stencil, ps: ParticleSet) -> float:
    """n0 of the lattice the particles were made on: a wall particle's volume is dx^2
    (m = rho0 dx^2, V = m / rho0)."""
    dx = float(np.sqrt(stencil.volume[ps.n_fluid]))
    return _lattice_number_density(stencil.kernel.name, dx, float(stencil.h))


def wet_references(stencil: Stencil, ps: ParticleSet, reference: float,
                   n0: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(fluid, reference_i), (n_wall,) each: a wall particle's fluid kernel sum and the fluid sum
    it would see submerged.

    reference_i = n0 - sum_{j wall or dummy} W_ij, the part of its own support that boundary
    particles leave free, clipped to [WET_REFERENCE_FLOOR, 1] x ``reference``. On a
    straight wall with full dummy layers both are ``reference``. At a wall's free end (the top
    of a side wall or of a piston) the free part is larger and the straight-wall value is kept,
    so no wall end turns wet more easily than before. In a concave corner (a tank's bottom
    corners) the boundary takes about three quarters of the support, and the corner particle is
    compared with the quarter left to the fluid: with the straight-wall reference it saw 23 %
    of it and was always dry (p = 0 under 5 kPa of water; docs/solver-notes.md, issue 12).
    The floor keeps particles buried in the boundary (the bed under the foot of a moving
    piston, where its dummies and the bed fill the whole support and the free part is ~0 or
    negative) from turning wet on a sliver of fluid at the edge of their support.
    Both sums come from the same stencil in one compiled pass.
    """
    nw = ps.n_wall
    fluid = np.empty(nw)
    boundary = np.empty(nw)
    if nw == 0:
        return fluid, boundary
    if n0 is None:
        n0 = _number_density_of(stencil, ps)
    nl = stencil.neighbours
    _fluid_and_boundary_sums(nl.offsets, nl.indices, stencil.w, ps.n_fluid, ps.n_fluid, ps.n_fluid + nw,
                             fluid, boundary)
    return fluid, np.clip(n0 - boundary, WET_REFERENCE_FLOOR * reference, reference)


def dry_walls(stencil: Stencil, ps: ParticleSet, reference: float, wet_fraction: float = 0.5,
              n0: float | None = None) -> np.ndarray:
    """(n_wall,) True for wall particles out of the water.

    A wall particle is wet when it has a fluid neighbour and the fluid fills at least
    ``wet_fraction`` of the kernel support it would see submerged: ``reference`` (from
    :func:`wall_fluid_reference`, a straight submerged wall) or, where wall and dummy particles
    take more of its support than on a straight wall (concave corners), the part they leave
    free (:func:`wet_references`; ``n0`` is free_surface.reference_number_density, derived
    from the particle volume when not given). This extends the dry rule of docs/method.md §6.6 (no fluid
    neighbour) to the particles just above the waterline, whose Neumann rows have only fluid
    below them and would otherwise float to pressures above the surface pressure.
    """
    fluid, ref = wet_references(stencil, ps, reference, n0)
    return (fluid <= 0.0) | (fluid < wet_fraction * ref)


@numba.njit(cache=True, parallel=True)
def _mask_pairs(offsets, indices, w, dwdr, excluded, n_rows, w_out, dwdr_out):
    for i in numba.prange(n_rows):
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            if excluded[U(indices[k])]:
                w_out[k] = 0.0
                dwdr_out[k] = 0.0
            else:
                w_out[k] = w[k]
                dwdr_out[k] = dwdr[k]


def pressure_stencil(stencil: Stencil, ps: ParticleSet, dry: np.ndarray) -> Stencil:
    """The stencil for the PPE and the pressure gradient: dry wall particles and their dummies
    are no neighbours there (their pressure is not that of water). Other sums keep them."""
    excluded = np.zeros(ps.n, dtype=np.bool_)
    excluded[ps.wall] = dry
    d = ps.dummy
    excluded[d] = excluded[ps.owner[d]]
    if not excluded.any():
        return stencil
    nl = stencil.neighbours
    w = np.empty_like(stencil.w)
    dwdr = np.empty_like(stencil.dwdr)
    _mask_pairs(nl.offsets, nl.indices, stencil.w, stencil.dwdr, excluded, nl.n, w, dwdr)
    return Stencil(nl, w, dwdr, stencil.volume, stencil.h, stencil.kernel)


@numba.njit(cache=True, parallel=True)
def _keep_off_walls(offsets, indices, kind, owner, x, u, normal, n_fluid, line_offset, clearance, deepest, moved,
                    behind):
    for i in numba.prange(n_fluid):
        best = 1e300
        w = -1
        best_dummy = 1e300
        d = -1
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            kj = kind[U(j)]
            if kj == 0:
                continue
            d2 = (x[i, 0] - x[U(j), 0]) ** 2 + (x[i, 1] - x[U(j), 1]) ** 2
            if kj == 1 and d2 < best:
                best = d2
                w = j
            elif kj == 2 and d2 < best_dummy:
                best_dummy = d2
                d = j
        moved[i] = False
        behind[i] = False
        among_dummies = w < 0 and d >= 0  # no wall particle near: measured from the nearest dummy's wall
        if among_dummies:
            w = owner[U(d)]
        if w < 0:
            continue
        nx = normal[w, 0]
        ny = normal[w, 1]
        s = (x[i, 0] - x[w, 0]) * nx + (x[i, 1] - x[w, 1]) * ny - line_offset
        behind[i] = s <= deepest
        if deepest < s < clearance and not among_dummies:
            x[i, 0] += (clearance - s) * nx
            x[i, 1] += (clearance - s) * ny
            un = (u[i, 0] - u[w, 0]) * nx + (u[i, 1] - u[w, 1]) * ny
            if un < 0.0:
                u[i, 0] -= un * nx
                u[i, 1] -= un * ny
            moved[i] = True


def keep_off_walls(stencil: Stencil, ps: ParticleSet, dx: float, clearance: float) -> tuple[int, np.ndarray]:
    """Kinematic no-penetration: a fluid particle closer than ``clearance`` (m) to the wall line
    (dx/2 in front of its nearest wall particle, along that particle's normal) is put back at
    that distance and loses its velocity into the wall. Returns how many were moved, and which
    fluid particles are behind a wall (see below).

    The pressure Neumann condition keeps particles off walls in smooth flow; where the
    flow is singular (the toe of a collapsing column, splashes landing on a wall) a linear
    gradient fit cannot, and without this guard particles drift through the wall layer.

    Only particles less than one smoothing length h behind their clearance are put back: a step
    moves no particle farther than h (the run's Courant check), so one deeper behind the wall line
    came round the wall's end - spray that spilled over the top of a tank wall onto it. Those are
    returned as ``behind`` (the run removes and counts them: they have left the tank). Putting
    them back teleported them through the wall, and two of them, side by side, onto the same
    point (0.002 dx apart): when they turned interior the PPE gave them 617 kPa and the dam break
    stopped at t = 1.39 s; left where they were, they fell inside the wall's particle layers and
    the PPE did not converge at t = 1.49 s (issue 12). Fluid among the dummy layers with no wall
    particle within its support is measured from the nearest dummy's wall particle (and so found
    behind it): in the dam break a clump that had climbed the right wall above y = 3 m fell back down
    its outer side, 5 dx behind the wall line, among the dummies alone; their pressures drove it
    to 21 m/s, and for 40 ms it held the CFL step at 1e-4 s, a tenth of the run's steps.
    """
    moved = np.empty(ps.n_fluid, dtype=np.bool_)
    behind = np.empty(ps.n_fluid, dtype=np.bool_)
    nl = stencil.neighbours
    _keep_off_walls(nl.offsets, nl.indices, ps.kind, ps.owner, ps.x, ps.u, ps.normal, ps.n_fluid, 0.5 * dx,
                    float(clearance), float(clearance) - stencil.h, moved, behind)
    return int(np.count_nonzero(moved)), behind



@numba.njit(cache=True, parallel=True)
def _fluid_average(offsets, indices, w, u, n_fluid, lo_row, hi_row, out):
    for i in numba.prange(lo_row, hi_row):
        sx = 0.0
        sy = 0.0
        sw = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if j < n_fluid:
                sx += w[k] * u[U(j), 0]
                sy += w[k] * u[U(j), 1]
                sw += w[k]
        if sw > 0.0:
            out[i - lo_row, 0] = sx / sw
            out[i - lo_row, 1] = sy / sw
        else:
            out[i - lo_row, 0] = u[i, 0]
            out[i - lo_row, 1] = u[i, 1]


def _wall_velocity(stencil: Stencil, ps: ParticleSet, u_star: np.ndarray, gravity: np.ndarray, dt: float,
                   dry: np.ndarray | None = None) -> np.ndarray:
    """``wall``: fluid u*, and u_b + g dt at wall and dummy particles (docs/method.md §6.4, rule 1)."""
    out = u_star.copy()
    out[ps.n_fluid:] += gravity[None, :] * dt
    return out


def _free_slip_velocity(stencil: Stencil, ps: ParticleSet, u_star: np.ndarray, gravity: np.ndarray, dt: float,
                        dry: np.ndarray | None = None) -> np.ndarray:
    """``free_slip``: normal component (u_b + g dt) . n as in rule 1, tangential component the kernel
    average of the adjacent fluid's u*, so that fluid sliding over the wall lattice sees no tangential
    velocity jump; dry walls keep their own velocity."""
    out = _wall_velocity(stencil, ps, u_star, gravity, dt)
    nf, nw = ps.n_fluid, ps.n_wall
    if nw == 0:
        return out
    nl = stencil.neighbours
    avg = np.empty((nw, 2))
    _fluid_average(nl.offsets, nl.indices, stencil.w, u_star, nf, nf, nf + nw, avg)
    wall = ps.wall
    n = ps.normal[wall]
    un = np.einsum("ij,ij->i", out[wall], n)
    slip = avg - np.einsum("ij,ij->i", avg, n)[:, None] * n + un[:, None] * n
    if dry is not None:  # dry walls keep their own velocity
        slip[dry] = out[wall][dry]
    out[wall] = slip
    d = ps.dummy
    out[d] = out[ps.owner[d]]
    return out


#: ``solver.walls.divergence_velocity``: the wall and dummy velocities in the divergence (eq. 13),
#: each ``rule(stencil, ps, u_star, gravity, dt, dry) -> (N, 2)``
WALL_VELOCITIES = Registry("wall divergence velocity", "solver.walls.divergence_velocity")
WALL_VELOCITIES.add("free_slip", _free_slip_velocity)
WALL_VELOCITIES.add("wall", _wall_velocity)


def divergence_velocity(stencil: Stencil, ps: ParticleSet, u_star: np.ndarray, gravity: np.ndarray, dt: float,
                        mode: str, dry: np.ndarray | None = None) -> np.ndarray:
    """Velocities for the divergence (eq. 13) by the rule registered as ``mode`` (:data:`WALL_VELOCITIES`)."""
    return WALL_VELOCITIES.get(mode)(stencil, ps, u_star, gravity, dt, dry)


# ------------------------------------------------------------------------------------------ boundary models


@dataclass(frozen=True)
class WallTerms:
    """What a boundary model gives the PPE assembly (isph.solver.pressure): the wall rows' right sides,
    c_d of the dummies, and the rule of the compiled wall rows."""

    wall_rhs: np.ndarray  # (n_unknowns,) right side of eq. (16) at wall rows (zero where unused)
    offset: np.ndarray  # (N,) c_d = p_d - p_w(d) at dummies
    wall_force: np.ndarray  # (n_unknowns, 2) rho0 (g - a_w) at wall rows (zero where unused)
    extrapolated: bool  # which compiled wall row: Adami's average (True) or eq. (16) (False)


class BoundaryModel:
    """Interface of ``solver.walls.pressure``: the wall rows of the PPE and the dummy pressure, the wet/dry
    rule, the wall velocity in the divergence and the kinematic guard (docs/method.md §6; docs/plugins.md).

    Built from the ``solver.walls`` section and the run's constants; subclasses choose the wall rows
    (:meth:`terms`) and may replace any other rule.
    """

    name = ""
    #: the compiled wall row (isph.solver.pressure): True = Adami's extrapolation, False = eq. (16)
    extrapolated_rows = True

    def __init__(self, section, constants):
        self.wet_fraction = section.wet_fraction
        self.clearance = section.clearance  # dx
        self.dx = constants.dx
        self.velocity = WALL_VELOCITIES.get(section.divergence_velocity)
        #: sum_j W_ij over the fluid seen by a particle of a straight submerged wall (wall_fluid_reference)
        self.wall_fluid_reference = wall_fluid_reference(constants.kernel, constants.dx, constants.h)

    def dry(self, stencil: Stencil, ps: ParticleSet, n0: float) -> np.ndarray:
        """(n_wall,) wall particles out of the water (:func:`dry_walls`)."""
        return dry_walls(stencil, ps, self.wall_fluid_reference, self.wet_fraction, n0)

    def divergence_velocity(self, stencil, ps, u_star, gravity, dt, dry) -> np.ndarray:
        return self.velocity(stencil, ps, u_star, gravity, dt, dry)

    def pressure_stencil(self, stencil: Stencil, ps: ParticleSet, dry: np.ndarray) -> Stencil:
        return pressure_stencil(stencil, ps, dry)

    def terms(self, ps: ParticleSet, gravity: np.ndarray, rho0: float) -> WallTerms:
        raise NotImplementedError

    def fill_dummy_pressure(self, p: np.ndarray, ps: ParticleSet, offset: np.ndarray) -> None:
        fill_dummy_pressure(p, ps, offset)

    def keep_off(self, stencil: Stencil, ps: ParticleSet) -> tuple[int, np.ndarray]:
        """The kinematic no-penetration guard (:func:`keep_off_walls`) at ``clearance`` dx."""
        return keep_off_walls(stencil, ps, self.dx, self.clearance * self.dx)


class ExtrapolatedWalls(BoundaryModel):
    """Wall rows p_w = the kernel average of the adjacent fluid pressure plus rho0 (g - a_w) . r
    (Adami et al. 2012; docs/method.md §6.2)."""

    extrapolated_rows = True

    def terms(self, ps, gravity, rho0):
        nf, nu_ = ps.n_fluid, ps.n_unknowns
        wall_force = np.zeros((nu_, 2))
        wall_force[nf:] = rho0 * (gravity[None, :] - ps.a_wall[ps.wall])
        return WallTerms(np.zeros(nu_), dummy_pressure_offset(ps, gravity, rho0), wall_force, True)


class NeumannWalls(BoundaryModel):
    """Wall rows eq. (16), the SFDI normal derivative dp/dn = rho0 n . (g - a_w) (docs/method.md §6.2)."""

    extrapolated_rows = False

    def terms(self, ps, gravity, rho0):
        nf, nu_ = ps.n_fluid, ps.n_unknowns
        wall_rhs = np.zeros(nu_)
        wall_rhs[nf:] = wall_neumann_rhs(ps, gravity, rho0)
        return WallTerms(wall_rhs, dummy_pressure_offset(ps, gravity, rho0), np.zeros((nu_, 2)), False)


#: ``solver.walls.pressure``: the boundary models
BOUNDARY_MODELS = Registry("boundary model", "solver.walls.pressure")
BOUNDARY_MODELS.add("neumann", NeumannWalls)
BOUNDARY_MODELS.add("extrapolated", ExtrapolatedWalls)
