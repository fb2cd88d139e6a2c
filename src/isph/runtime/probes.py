"""Probes: pressure sensors, wave gauges, surge front, column height, run-up (docs/method.md §12).

Each probe turns the particle set into one number in SI units; ``NaN`` means the probe
saw no water (a dry gauge). A pressure sensor is a face of length ``size`` along the wall
segment its centre lies on: the wall particles of that segment only (not a neighbouring
wall's at a corner), each carried from dx/2 behind the wall line to the line itself with
the Neumann condition (16), p_line = p_w + (dx/2) rho0 n . g (0 on a dry wall particle,
p_w = 0), give the wall-line pressure at their feet; it is interpolated linearly along the
line (extrapolated from the last two past the end ones) and averaged over the face. With
``still_water_level`` it reports the dynamic pressure p - rho0 |g| (level - y_s) (docs/method.md
§12.1). A sensor on a moving wall moves with it (its pressure is carried to the line with g only,
not the wall's acceleration). A wave gauge (``reading = "connected"``) reads the top of the
water column standing on the bed under it: from the bed line up through the fluid within
the window, to the first vertical gap of more than ``GAUGE_GAP`` dx (spray and airborne drops
above it do not count); ``"highest"`` is the highest particle in the window. A surge front's
default origin is the initial fluid's trailing edge (its smallest x - dx/2 running toward +x).
A run-up probe gives the highest fluid particle (plus dx/2) within ``window`` of the last
segment of a wall (the end wall of a tank polyline). Fluid outside the walls' bounding box
(spilled over a wall) is ignored by the surge-front, gauge and column probes;
``summary.json`` counts it as ``n_fluid_outside_walls``.
"""

from __future__ import annotations

import math

import numpy as np

from ..setup.config import Case, Probe
from ..sph.geometry import nearest_segment, segment_normals
from ..sph.particles import ParticleSet

#: a gap above which the fluid in a gauge window is no longer the column standing on the bed (dx)
GAUGE_GAP = 2.0


class ProbeSet:
    """The case's probes, evaluated together at a given state."""

    def __init__(self, case: Case, ps: ParticleSet):
        self.dx = case.resolution.dx
        self.probes = list(case.probes)
        self.names = [p.name for p in self.probes]
        fluid_x = ps.x[:ps.n_fluid, 0]
        self._origin = {}
        for p in self.probes:
            if p.kind == "surge_front" and p.x is None:
                self._origin[p.name] = float(fluid_x.min() - 0.5 * self.dx) if p.direction > 0 else \
                    float(fluid_x.max() + 0.5 * self.dx)
        wall_x = ps.x[ps.wall]
        # the walls' bounding box: fluid outside it has left the domain (a jet over a wall) and is
        # no longer part of a surge front or a gauge reading
        self.lo = wall_x.min(axis=0) if len(wall_x) else np.full(2, -np.inf)
        self.hi = wall_x.max(axis=0) if len(wall_x) else np.full(2, np.inf)
        # wall particles sit dx/2 behind the wall line: carry their pressure to the line with eq. (16)
        g = np.asarray(case.physics.gravity)
        self._to_line = 0.5 * self.dx * case.physics.rho0 * (ps.normal[ps.wall] @ g)
        rho_g = case.physics.rho0 * float(np.hypot(*g))
        self._hydrostatic = {p.name: rho_g * max(p.still_water_level - p.position[1], 0.0)
                             for p in self.probes if p.kind == "pressure" and p.still_water_level is not None}
        walls = {w.name: np.array(w.points, dtype=float) for w in case.walls}
        self._runup_wall = {p.name: walls[p.wall][-2:] for p in self.probes if p.kind == "runup"}  # last segment
        lines = [np.array(w.points, dtype=float) for w in case.walls]  # end angles applied (config)
        # (indices among the wall particles, weights): fluid particles may be removed during a run
        self._sensor = {p.name: sensor_weights(p, case, lines, ps) for p in self.probes if p.kind == "pressure"}
        self._bed = {p.name: bed_level(lines, [w.fluid_side for w in case.walls], p.x)
                     for p in self.probes if p.kind in ("wave_gauge", "column_height")}

    def sample(self, ps: ParticleSet) -> list[float]:
        fluid = ps.x[:ps.n_fluid][self.inside(ps)]
        return [self._value(p, ps, fluid) for p in self.probes]

    def inside(self, ps: ParticleSet) -> np.ndarray:
        """Fluid particles within the walls' bounding box."""
        x = ps.x[:ps.n_fluid]
        return (x[:, 0] >= self.lo[0]) & (x[:, 0] <= self.hi[0]) & (x[:, 1] >= self.lo[1])

    def _value(self, p: Probe, ps: ParticleSet, fluid: np.ndarray) -> float:
        if p.kind == "pressure":
            members, weights = self._sensor[p.name]
            if not len(members):
                return math.nan
            pw = ps.p[members + ps.n_fluid]
            line = np.where(pw == 0.0, 0.0, pw + self._to_line[members])  # a dry wall particle: no water on it
            return float(line @ weights) - self._hydrostatic.get(p.name, 0.0)
        if p.kind in ("wave_gauge", "column_height"):
            window = p.window or self.dx
            near = np.abs(fluid[:, 0] - p.x) < window
            if not near.any():
                return math.nan
            if p.reading == "highest":
                return float(fluid[near, 1].max() + 0.5 * self.dx - p.datum)
            top = connected_top(fluid[near, 1], self._bed[p.name], GAUGE_GAP * self.dx)
            return top + 0.5 * self.dx - p.datum
        if p.kind == "surge_front":
            origin = self._origin.get(p.name, p.x)
            reach = (fluid[:, 0] - origin) * p.direction
            return float(reach.max() + 0.5 * self.dx) if len(reach) else math.nan
        if p.kind == "runup":
            near = distance_to_polyline(fluid, self._runup_wall[p.name]) <= (p.window or 2.0 * self.dx)
            if p.x is not None:
                near &= fluid[:, 0] >= p.x
            if not near.any():
                return math.nan
            return float(fluid[near, 1].max() + 0.5 * self.dx - p.datum)
        raise AssertionError(p.kind)


def sensor_weights(p: Probe, case: Case, lines: list[np.ndarray], ps: ParticleSet) -> tuple[np.ndarray, np.ndarray]:
    """(indices among the wall particles, weights) with sum(w_k p_line,k) the mean over the sensor face of
    the wall-line pressure interpolated linearly between the wall particles of the face's segment."""
    dx = case.resolution.dx
    names = [w.name for w in case.walls]
    pick = [names.index(p.wall)] if p.wall is not None else list(range(len(lines)))
    k, seg, _, centre = nearest_segment([lines[i] for i in pick], p.position)
    empty = (np.zeros(0, dtype=np.int64), np.zeros(0))
    if k < 0:
        return empty
    iw = pick[k]
    a, b = lines[iw][seg], lines[iw][seg + 1]
    length = float(np.hypot(*(b - a)))
    tangent = (b - a) / length
    normal = segment_normals(lines[iw][seg:seg + 2], case.walls[iw].fluid_side)[0]
    rel = ps.x[ps.wall] - a
    along, behind = rel @ tangent, -(rel @ normal)
    # the segment's own wall particles: its polyline, its normal (not a corner's mean normal), dx/2
    # behind its line and between its ends
    own = np.flatnonzero((ps.wall_id[ps.wall] == iw) & (ps.normal[ps.wall] @ normal > 1.0 - 1e-6)
                         & (np.abs(behind - 0.5 * dx) < 0.25 * dx)
                         & (along > -0.25 * dx) & (along < length + 0.25 * dx))
    if len(own) == 0:
        return empty
    own = own[np.argsort(along[own], kind="stable")]
    s = along[own]
    half = 0.5 * (p.size if p.size is not None else 2.0 * dx)
    lo, hi = centre - half, centre + half
    if len(own) == 1:
        return own, np.ones(1)
    points = np.concatenate([[lo], s[(s > lo) & (s < hi)], [hi]])
    weights = np.zeros(len(own))
    for left, right in zip(points[:-1], points[1:]):  # trapezoids: exact for the piecewise-linear profile
        weights += 0.5 * (right - left) * (_interpolation_row(s, left) + _interpolation_row(s, right))
    used = weights != 0.0
    return own[used], weights[used] / (hi - lo)


def _interpolation_row(s: np.ndarray, e: float) -> np.ndarray:
    """Weights of linear interpolation at ``e`` between sorted abscissae ``s`` (extrapolated past the ends)."""
    j = int(np.clip(np.searchsorted(s, e) - 1, 0, len(s) - 2))
    lam = (e - s[j]) / (s[j + 1] - s[j])
    row = np.zeros(len(s))
    row[j], row[j + 1] = 1.0 - lam, lam
    return row


def bed_level(lines: list[np.ndarray], sides: list[str], x: float | None) -> float | None:
    """Height of the bed under a gauge at ``x``: the highest point at x of a wall segment whose fluid side
    faces up; None where no such segment spans x."""
    best = None
    if x is None:
        return None
    for points, side in zip(lines, sides):
        normals = segment_normals(points, side)
        for (xa, ya), (xb, yb), n in zip(points[:-1], points[1:], normals):
            if n[1] <= 1e-9 or not min(xa, xb) - 1e-12 <= x <= max(xa, xb) + 1e-12:
                continue
            y = ya + (yb - ya) * ((x - xa) / (xb - xa) if xb != xa else 0.0)
            best = y if best is None else max(best, y)
    return best


def connected_top(y: np.ndarray, bed: float | None, gap: float) -> float:
    """The highest of the heights ``y`` reached from ``bed`` (else from the lowest) in steps of at most
    ``gap``; NaN when the lowest is more than ``gap`` above the bed."""
    y = np.sort(y)
    start = y[0] if bed is None else bed
    steps = np.diff(np.concatenate([[start], y]))
    cut = np.flatnonzero(steps > gap)
    if len(cut) == 0:
        return float(y[-1])
    return float(y[cut[0] - 1]) if cut[0] > 0 else math.nan


def distance_to_polyline(x: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) distance of points to the nearest segment of a polyline."""
    best = np.full(len(x), np.inf)
    for a, b in zip(points[:-1], points[1:]):
        ab = b - a
        t = np.clip(((x - a) @ ab) / float(ab @ ab), 0.0, 1.0)
        best = np.minimum(best, np.hypot(*(x - (a + t[:, None] * ab)).T))
    return best
