"""Particle generators: fluid regions on a lattice, wall polylines with normals and dummy layers.

Conventions (docs/cases.md):

* A fluid region is filled cell-centred: particles at (k + 1/2) dx from its lower-left
  corner (an ellipse: from its centre, symmetric), each standing for a dx x dx cell, so the
  region's area is the fluid's area.
* A wall polyline is the physical boundary. Its wall particles sit half a spacing
  behind it (on the side away from the fluid) and its dummy layers k = 1..K at
  (k + 1/2) dx behind it, so that a fluid lattice touching the wall continues without a
  gap into the boundary. Offsets are mitred at vertices, which fills right-angled
  corners exactly as a lattice. Normals point into the fluid.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.path import Path as _MplPath
from scipy.spatial import cKDTree


def fill_rectangle(lower: tuple[float, float], upper: tuple[float, float], dx: float) -> np.ndarray:
    """Cell-centred lattice filling the rectangle [lower, upper] (round(size/dx) cells a side)."""
    nx = max(int(round((upper[0] - lower[0]) / dx)), 0)
    ny = max(int(round((upper[1] - lower[1]) / dx)), 0)
    gx = lower[0] + (np.arange(nx) + 0.5) * dx
    gy = lower[1] + (np.arange(ny) + 0.5) * dx
    X, Y = np.meshgrid(gx, gy, indexing="xy")
    return np.column_stack([X.ravel(), Y.ravel()])


def fill_polygon(points: np.ndarray, dx: float) -> np.ndarray:
    """Cell-centred lattice points (anchored at the polygon's lower-left bounding corner) inside a polygon."""
    points = np.asarray(points, dtype=np.float64)
    lo = points.min(axis=0)
    hi = points.max(axis=0)
    candidates = fill_rectangle((lo[0], lo[1]), (hi[0] + dx, hi[1] + dx), dx)
    inside = _MplPath(points).contains_points(candidates, radius=-1e-9 * dx)
    return candidates[inside]


def fill_ellipse(centre: tuple[float, float], semi_axes: tuple[float, float], dx: float) -> np.ndarray:
    """Cell-centred lattice points inside the ellipse ((x - xc)/a)^2 + ((y - yc)/b)^2 < 1, the lattice
    symmetric about the centre (particles at centre + (k + 1/2) dx): about pi a b / dx^2 of them."""
    (xc, yc), (a, b) = centre, semi_axes
    kx, ky = int(math.ceil(a / dx)), int(math.ceil(b / dx))
    gx = xc + (np.arange(-kx, kx) + 0.5) * dx
    gy = yc + (np.arange(-ky, ky) + 0.5) * dx
    X, Y = np.meshgrid(gx, gy, indexing="xy")
    x = np.column_stack([X.ravel(), Y.ravel()])
    return x[((x[:, 0] - xc) / a) ** 2 + ((x[:, 1] - yc) / b) ** 2 < 1.0]


def nearest_segment(polylines: list[np.ndarray], point) -> tuple[int, int, float, float]:
    """(polyline, segment, distance, arc length along the segment of the foot point) of the polyline
    segment nearest to ``point`` (the first of equally near ones; (-1, -1, inf, nan) if none)."""
    best = (-1, -1, math.inf, math.nan)
    q = np.asarray(point, dtype=np.float64)
    with np.errstate(all="ignore"):  # extreme coordinates give inf / nan distances, never the nearest
        for i, points in enumerate(polylines):
            points = np.asarray(points, dtype=np.float64)
            for s in range(len(points) - 1):
                a, ab = points[s], points[s + 1] - points[s]
                length = float(np.hypot(*ab))
                if not 0.0 < length < math.inf:
                    continue
                along = float(np.clip((q - a) @ ab / length, 0.0, length))
                d = float(np.hypot(*(q - a - along * ab / length)))
                if d < best[2] - 1e-12 * max(length, 1.0):
                    best = (i, s, d, along)
    return best


def segment_normals(points: np.ndarray, fluid_side: str) -> np.ndarray:
    """Unit normals of each segment, pointing to the fluid side ('left' or 'right' of the walk)."""
    d = np.diff(points, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    if np.any(length <= 0.0):
        raise ValueError("wall polyline has a zero-length segment")
    left = np.column_stack([-d[:, 1], d[:, 0]]) / length[:, None]
    return left if fluid_side == "left" else -left


def offset_polyline(points: np.ndarray, normals: np.ndarray, distance: float) -> np.ndarray:
    """The polyline moved ``distance`` against its normals, with mitred joins."""
    out = np.empty_like(points)
    out[0] = points[0] - distance * normals[0]
    out[-1] = points[-1] - distance * normals[-1]
    for k in range(1, len(points) - 1):
        na, nb = normals[k - 1], normals[k]
        miter = (na + nb) / (1.0 + float(na @ nb))
        out[k] = points[k] - distance * miter
    return out


def sample_polyline(points: np.ndarray, normals: np.ndarray, dx: float,
                    centred: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Points about dx apart along a polyline, starting at each vertex, with their normals.

    Segments whose length is a whole number of spacings (to 1%) are split evenly so
    that lattice-aligned walls stay on the lattice; others use spacing dx from the start
    vertex. Vertex points get the normalised mean of the adjacent segment normals.
    With ``centred`` each segment is split into round(length / dx) equal cells and sampled at
    their centres, like the fluid lattice (used for moving walls, see wall_particles).
    """
    xs, ns = [], []
    nseg = len(points) - 1
    for s in range(nseg):
        a, b = points[s], points[s + 1]
        length = float(np.hypot(*(b - a)))
        t = (b - a) / length
        n_int = int(round(length / dx))
        last = s == nseg - 1
        if centred:
            n_cells = max(n_int, 1)
            offsets = (np.arange(n_cells) + 0.5) * (length / n_cells)
        elif n_int > 0 and abs(n_int * dx - length) < 0.01 * dx:
            step = length / n_int
            offsets = np.arange(n_int + 1 if last else n_int) * step  # the end vertex starts the next segment
        elif s == 0 and not last:
            # open start, corner at the end: keep the lattice anchored at the corner
            m = int(math.floor(length / dx + 1e-9))
            offsets = length - np.arange(m, 0, -1) * dx
            offsets = offsets[offsets >= -1e-9 * dx]
        elif last:
            offsets = np.arange(int(math.floor(length / dx + 1e-9)) + 1) * dx
        else:  # leave at least half a spacing before the next vertex
            offsets = np.arange(int(math.ceil(length / dx - 0.5 - 1e-9))) * dx
        for off in offsets:
            xs.append(a + off * t)
            if off == 0.0 and s > 0:
                v = normals[s - 1] + normals[s]
                ns.append(v / np.hypot(*v))
            else:
                ns.append(normals[s])
    return np.array(xs), np.array(ns)


def wall_particles(points, fluid_side: str, dx: float, dummy_layers: int, centred: bool = False):
    """Wall particles (half a spacing behind the line) and dummy layers behind them.

    ``centred`` samples at cell centres along the line (sample_polyline): a piston standing on
    the bed line then has its rows at the fluid's heights dx/2, 3 dx/2, ..., a full spacing
    above the bed's wall row. Sampled from the vertex, its lowest row would lie on the bed
    line, half a spacing from the bed's particles, and the doubled density there raises the
    density-invariance source: +45 % impulsive piston pressure at the bed (measured,
    tests/test_moving_walls.py).

    Returns (wall_x, wall_normal, dummy_x, dummy_owner) where dummy_owner indexes wall_x.
    """
    points = np.asarray(points, dtype=np.float64)
    normals = segment_normals(points, fluid_side)
    wx, wn = sample_polyline(offset_polyline(points, normals, 0.5 * dx), normals, dx, centred)
    dummies = []
    for k in range(1, dummy_layers + 1):
        dk, _ = sample_polyline(offset_polyline(points, normals, (0.5 + k) * dx), normals, dx, centred)
        dummies.append(dk)
    dummy_x = np.concatenate(dummies) if dummies else np.empty((0, 2))
    return wx, wn, dummy_x, np.zeros(len(dummy_x), dtype=np.int64)


def remove_close(keep: np.ndarray, candidates: np.ndarray, min_distance: float) -> np.ndarray:
    """Mask of ``candidates`` farther than ``min_distance`` from every ``keep`` point and from each other.

    Among candidates closer than min_distance to each other, the first is kept.
    """
    ok = np.ones(len(candidates), dtype=bool)
    if len(candidates) == 0:
        return ok
    if len(keep):
        d, _ = cKDTree(keep).query(candidates, k=1)
        ok &= d >= min_distance
    for i, j in sorted(cKDTree(candidates).query_pairs(min_distance)):
        if ok[i] and ok[j]:
            ok[j] = False
    return ok


def assign_owners(dummy_x: np.ndarray, wall_x: np.ndarray) -> np.ndarray:
    """Index of the nearest wall particle of each dummy particle (docs/method.md §6.5)."""
    if len(dummy_x) == 0:
        return np.zeros(0, dtype=np.int64)
    _, idx = cKDTree(wall_x).query(dummy_x, k=1)
    return idx.astype(np.int64)


def signed_distance_to_walls(x: np.ndarray, walls: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Signed distance of points to the nearest wall segment: positive on the fluid side.

    ``walls`` holds (points, segment_normals) per polyline.
    """
    best = np.full(len(x), np.inf)
    signed = np.zeros(len(x))
    for points, normals in walls:
        for s in range(len(points) - 1):
            a, b = points[s], points[s + 1]
            ab = b - a
            t = np.clip(((x - a) @ ab) / float(ab @ ab), 0.0, 1.0)
            closest = a + t[:, None] * ab
            d = np.hypot(*(x - closest).T)
            side = (x - closest) @ normals[s]
            closer = d < best - 1e-12
            best = np.where(closer, d, best)
            signed = np.where(closer, np.where(side >= 0.0, d, -d), signed)
    return signed
