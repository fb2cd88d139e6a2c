"""Turn a checked :class:`~isph.setup.config.Case` into the initial particle set.

Also performs the geometric checks that need generated particles: fluid outside the
walls or overlapping them, probes outside the domain (a pressure sensor off its wall line is
refused with the case, isph.setup.config). Problems are raised together as a
:class:`~isph.setup.config.CaseError`, before any time step.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..sph.geometry import (
    assign_owners,
    fill_ellipse,
    fill_polygon,
    fill_rectangle,
    remove_close,
    segment_normals,
    signed_distance_to_walls,
    wall_particles,
)
from ..sph.particles import ParticleSet
from .config import Case, CaseError

#: the most particles a case may create (about 4 kB of memory each in a run, docs/robustness.md: some 20 GB)
MAX_PARTICLES = 5_000_000


def estimated_particles(case: Case) -> float:
    """Fluid (area / dx^2) and wall plus dummy particles (length / dx x layers), before making any.
    In float64 with overflow to infinity: extreme sizes give inf, not an exception."""
    dx = np.float64(case.resolution.dx)
    n = np.float64(0.0)
    with np.errstate(all="ignore"):
        for fl in case.fluid:
            if fl.shape == "rectangle" and fl.min is not None and fl.max is not None:
                area = abs((np.float64(fl.max[0]) - fl.min[0]) * (np.float64(fl.max[1]) - fl.min[1]))
            elif fl.shape in ("circle", "ellipse"):
                a, b = region_semi_axes(fl)
                area = np.pi * np.float64(a) * np.float64(b)
            elif fl.points is not None and len(fl.points) >= 3:
                pts = np.array(fl.points, dtype=np.float64)
                x, y = pts[:, 0], pts[:, 1]
                area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
            else:
                continue
            n += area / dx / dx
        layers = dummy_layer_count(case) + 1
        for wall in case.walls:
            pts = np.array(wall.points, dtype=np.float64)
            n += np.hypot(*np.diff(pts, axis=0).T).sum() / dx * layers
    return float(n)


def region_semi_axes(fl) -> tuple[float, float]:
    """Semi-axes (a, b) of a circle (radius, radius) or an ellipse region."""
    return (fl.radius, fl.radius) if fl.shape == "circle" else tuple(fl.semi_axes)


def dummy_layer_count(case: Case) -> int:
    """Layers behind the wall particles so that the kernel support of the first fluid row is full."""
    if case.resolution.dummy_layers:
        return case.resolution.dummy_layers
    return max(1, math.ceil(2.0 * case.resolution.h_over_dx - 0.5))


def _fluid_particles(case: Case, errors: list[str]):
    dx = case.resolution.dx
    rho_g = case.physics.rho0 * math.hypot(*case.physics.gravity)
    xs, us, ps, hydro, clip = [], [], [], [], []
    for i, fl in enumerate(case.fluid):
        if fl.shape == "rectangle":
            x = fill_rectangle(fl.min, fl.max, dx)
            corner = np.array(fl.min)
            top = fl.max[1]
        elif fl.shape in ("circle", "ellipse"):
            axes = np.array(region_semi_axes(fl))
            x = fill_ellipse(fl.centre, axes, dx)
            corner = np.array(fl.centre) - axes
            top = fl.centre[1] + axes[1]
        else:
            pts = np.array(fl.points)
            x = fill_polygon(pts, dx)
            corner = pts.min(axis=0)
            top = pts[:, 1].max()
        if len(x) == 0:
            errors.append(f"fluid[{i}] ({fl.name}): no particle fits in the region at dx = {dx} m")
            continue
        if fl.velocity_origin is not None:
            corner = np.array(fl.velocity_origin)  # where `velocity` holds (else the bounding-box corner)
        grad = np.array(fl.velocity_gradient)
        u = np.array(fl.velocity)[None, :] + (x - corner) @ grad.T
        level = top if fl.surface_level is None else fl.surface_level
        p = rho_g * np.maximum(level - x[:, 1], 0.0) if fl.hydrostatic else np.zeros(len(x))
        xs.append(x)
        us.append(u)
        ps.append(p)
        hydro.append(np.full(len(x), fl.hydrostatic))
        clip.append(np.full(len(x), fl.clip_to_walls))
    if not xs:
        return np.empty((0, 2)), np.empty((0, 2)), np.empty(0), np.empty(0, dtype=bool), np.empty(0, dtype=bool)
    return (np.concatenate(xs), np.concatenate(us), np.concatenate(ps), np.concatenate(hydro),
            np.concatenate(clip))


def build_particles(case: Case) -> ParticleSet:
    """Fluid regions on the lattice, walls with normals and dummy layers; checked for overlaps."""
    errors: list[str] = []
    dx = case.resolution.dx
    estimate = estimated_particles(case)
    if not estimate <= MAX_PARTICLES:
        raise CaseError([f"resolution.dx: {dx:g} m would make about {estimate:.3g} particles, more than the "
                         f"{MAX_PARTICLES:.0e} a run may have; choose a larger dx"])
    fluid_x, fluid_u, fluid_p, hydro, clip = _fluid_particles(case, errors)
    if len(fluid_x):
        close = cKDTree(fluid_x).query_pairs(0.5 * dx)
        if close:
            errors.append(f"fluid: regions overlap ({len(close)} particle pairs closer than dx/2)")
    layers = dummy_layer_count(case)
    # walls that move together form a group: particles are de-duplicated and dummies find their
    # owner within a group only (a piston's dummies must not belong to the bed it slides over)
    groups: dict[int, list] = {}
    polylines = []
    for i, wall in enumerate(case.walls):
        pts = np.array(wall.points)
        try:
            moving = wall.motion.law != "none"
            wx, wn, dxs, _ = wall_particles(pts, wall.fluid_side, dx, layers, centred=moving)
        except ValueError as exc:
            errors.append(f"walls[{i}] ({wall.name}).points: {exc}")
            continue
        polylines.append((pts, segment_normals(pts, wall.fluid_side)))
        group = i if moving else -1
        groups.setdefault(group, []).append((wx, wn, np.full(len(wx), i), dxs))
    if errors:
        raise CaseError(errors)
    wall_x, wall_n, wall_id, dummy_x, owner = [], [], [], [], []
    n_before = 0
    fixed = np.empty((0, 2))
    for group in sorted(groups):  # the fixed walls (-1) first
        members = groups[group]
        gx = np.concatenate([m[0] for m in members])
        gn = np.concatenate([m[1] for m in members])
        gid = np.concatenate([m[2] for m in members])
        gd = np.concatenate([m[3] for m in members])
        # a moving wall is sampled at cell centres (geometry.wall_particles), so it does not sit
        # on a fixed wall's lattice; exact coincidences are still removed
        keep = remove_close(fixed, gx, 0.5 * dx)
        gx, gn, gid = gx[keep], gn[keep], gid[keep]
        gd = gd[remove_close(np.concatenate([gx, fixed]), gd, 0.5 * dx)]
        if group < 0:
            fixed = np.concatenate([gx, gd])
        wall_x.append(gx)
        wall_n.append(gn)
        wall_id.append(gid)
        dummy_x.append(gd)
        owner.append(assign_owners(gd, gx) + n_before)
        n_before += len(gx)
    if wall_x:
        wall_x, wall_n, wall_id = np.concatenate(wall_x), np.concatenate(wall_n), np.concatenate(wall_id)
        dummy_x, owner = np.concatenate(dummy_x), np.concatenate(owner)
    else:
        wall_x, wall_n, wall_id, dummy_x = (np.empty((0, 2)), np.empty((0, 2)), np.empty(0, int), np.empty((0, 2)))
        owner = np.zeros(0, dtype=np.int64)
    if len(fluid_x) and polylines:
        side = signed_distance_to_walls(fluid_x, polylines)
        boundary = np.concatenate([wall_x, dummy_x])
        # only distances below dx/2 matter (overlap): the bound makes the search local - unbounded, a
        # particle deep inside the fluid searched half the tank (21 s for `isph check` at 5e5 particles)
        d, _ = cKDTree(boundary).query(fluid_x, k=1, distance_upper_bound=dx)
        if clip.any():  # regions that fill up to the walls
            drop = clip & ((side <= 0.0) | (d < 0.5 * dx - 1e-9 * dx))
            fluid_x, fluid_u, fluid_p, hydro, side, d = (a[~drop] for a in (fluid_x, fluid_u, fluid_p, hydro, side, d))
        outside = int(np.count_nonzero(side <= 0.0))
        if outside:
            errors.append(f"fluid: {outside} fluid particles lie outside the walls (on the non-fluid side)")
        overlap = int(np.count_nonzero(d < 0.5 * dx - 1e-9 * dx))
        if overlap:
            errors.append(f"fluid: {overlap} fluid particles overlap the walls (closer than dx/2 to a wall particle)")
    _check_probes(case, fluid_x, wall_x, errors)
    if errors:
        raise CaseError(errors)
    mass = case.physics.rho0 * dx * dx
    ps = ParticleSet.assemble(fluid_x, fluid_u, fluid_p, wall_x, wall_n, wall_id, dummy_x, owner,
                              mass, case.physics.rho0)
    # boundary pressures start from the nearest fluid particle, extended hydrostatically; a
    # dry wall (no fluid within a kernel support of the wall line) starts at p = 0
    if ps.n_fluid and ps.n > ps.n_fluid:
        dist, near = cKDTree(fluid_x).query(ps.x[ps.boundary], k=1)
        g = np.asarray(case.physics.gravity)
        extension = case.physics.rho0 * ((ps.x[ps.boundary] - fluid_x[near]) @ g)
        wet = dist < 4.0 * case.h + dx  # the deepest dummy layer is about 2 h + dx behind the wall line
        ps.p[ps.boundary] = np.where(wet, np.maximum(fluid_p[near] + extension, 0.0), 0.0)
    # the hydrostatic start has grad p = rho0 g (used by the surface-pressure extrapolation)
    ps.grad_p[:ps.n_fluid][hydro] = case.physics.rho0 * np.asarray(case.physics.gravity)
    return ps


def domain_bounds(fluid_x: np.ndarray, wall_x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([fluid_x, wall_x]) if len(wall_x) else fluid_x
    return pts.min(axis=0), pts.max(axis=0)


def _check_probes(case: Case, fluid_x, wall_x, errors: list[str]) -> None:
    if len(fluid_x) == 0:
        return
    lo, hi = domain_bounds(fluid_x, wall_x)
    dx = case.resolution.dx
    for i, pr in enumerate(case.probes):
        key = f"probes[{i}] ({pr.name})"
        if pr.kind == "pressure":
            x, y = pr.position
            # on a wall line, within dx/2, and the face on one segment: checked with the case (config)
            if not (lo[0] - dx <= x <= hi[0] + dx and lo[1] - dx <= y <= hi[1] + dx):
                errors.append(f"{key}.position: {pr.position} is outside the domain ({lo[0]:.4g}, {lo[1]:.4g})-"
                              f"({hi[0]:.4g}, {hi[1]:.4g})")
        elif pr.kind in ("wave_gauge", "column_height") or (pr.kind == "surge_front" and pr.x is not None):
            if not (lo[0] - dx <= pr.x <= hi[0] + dx):
                errors.append(f"{key}.x: {pr.x} m is outside the domain [{lo[0]:.4g}, {hi[0]:.4g}] m")
