"""The case schema: frozen dataclasses, loaded from TOML (or a dict), checked before any work starts.

Every key has a type, a unit and a range, declared once here; docs/cases.md is the
reference for users. Unknown keys and impossible values are reported together, one
line per problem naming its key (``CaseError``). A case file is data: nothing in it is
executed.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import tomli_w

from ..solver.plugins import FAMILIES


class CaseError(ValueError):
    """One or more problems in a case; ``problems`` holds one line each."""

    def __init__(self, problems: Sequence[str], case: "Case | None" = None):
        self.problems = list(problems)
        #: the case as far as it could be built (unknown keys left out), for checks of its geometry
        self.case = case
        super().__init__("\n".join(self.problems))


def _f(default, kind: str, unit: str = "", doc: str = "", lo=None, hi=None, lo_open=False, choices=None):
    """A schema field: type ``kind``, unit, meaning and allowed range."""
    meta = dict(kind=kind, unit=unit, doc=doc, lo=lo, hi=hi, lo_open=lo_open, choices=choices)
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


REQUIRED = object()

# ------------------------------------------------------------------------------------------ sections


@dataclass(frozen=True)
class Physics:
    rho0: float = _f(1000.0, "float", "kg/m^3", "reference density of the fluid", lo=0.0, lo_open=True, hi=1.0e5)
    nu: float = _f(1.0e-6, "float", "m^2/s", "kinematic viscosity (laminar, eq. 14)", lo=0.0, hi=10.0)
    gravity: tuple = _f((0.0, -9.81), "vec2", "m/s^2", "gravitational acceleration vector")


@dataclass(frozen=True)
class Resolution:
    dx: float = _f(REQUIRED, "float", "m", "initial particle spacing", lo=0.0, lo_open=True)
    h_over_dx: float = _f(1.3, "float", "-", "smoothing length over spacing", lo=0.8, hi=3.0)
    kernel: str = _f("cubic_spline", "str", "", "smoothing kernel", choices=FAMILIES["resolution.kernel"])
    dummy_layers: int = _f(0, "int", "-", "dummy layers behind each wall; 0 = enough for the kernel support",
                           lo=0, hi=10)


@dataclass(frozen=True)
class Time:
    t_end: float = _f(REQUIRED, "float", "s", "simulated end time", lo=0.0, lo_open=True)
    dt: float = _f(REQUIRED, "float", "s", "time step (fixed if cfl = 0, else the largest allowed)",
                   lo=0.0, lo_open=True)
    cfl: float = _f(0.0, "float", "-", "Courant number C in dt <= C h / max|u|, max|u| over the fluid that is not "
                    "spray (at least 4 neighbours); 0 = fixed dt", lo=0.0, hi=1.0)
    spray_cfl: float = _f(0.5, "float", "-", "Courant number allowed to every fluid particle, spray included: dt <= "
                          "spray_cfl h / max|u| over all fluid (with cfl > 0; spray_cfl = cfl gives max|u| over all "
                          "fluid in the rule above)", lo=0.0, hi=1.0, lo_open=True)
    dt_min: float = _f(1.0e-8, "float", "s", "the run stops if the time step collapses below this",
                       lo=0.0, lo_open=True)


@dataclass(frozen=True)
class Output:
    snapshot_interval: float = _f(0.0, "float", "s", "simulated time between VTK snapshots; 0 = first and last only",
                                  lo=0.0)
    snapshot_times: tuple = _f((), "floats", "s", "extra simulated times with a snapshot (at the first step that "
                               "reaches each)")
    probe_interval: float = _f(0.0, "float", "s", "simulated time between probe samples; 0 = every step", lo=0.0)
    checkpoint_interval: float = _f(300.0, "float", "s (wall clock)", "wall-clock time between checkpoints "
                                    "(DIR/checkpoint.npz, for `isph run --resume`); 0 = none on a schedule",
                                    lo=0.0)
    checkpoint_steps: int = _f(0, "int", "steps", "also write a checkpoint every this many steps; 0 = off",
                               lo=0)


@dataclass(frozen=True)
class PPE:
    alpha: float = _f(0.01, "float", "-", "blending coefficient of the density-invariance source (eq. 11)",
                      lo=0.0, hi=1.0)
    blend: str = _f("convex", "str", "", "convex: (1-alpha) DF + alpha DI; additive: DF + alpha DI",
                    choices=FAMILIES["solver.ppe.blend"])
    rtol: float = _f(1.0e-8, "float", "-", "relative residual at which the pressure solve stops",
                     lo=0.0, hi=1e-2, lo_open=True)
    max_iterations: int = _f(200, "int", "-", "iteration limit of the Krylov solver", lo=1)
    solver: str = _f("bicgstab", "str", "", "Krylov method (or 'direct' for SuperLU, small cases only; gmres needs "
                     "backend = scipy)", choices=FAMILIES["solver.ppe.solver"])
    preconditioner: str = _f("amg", "str", "", "amg = one algebraic-multigrid V-cycle (method: `amg`); none",
                             choices=FAMILIES["solver.ppe.preconditioner"])
    backend: str = _f("compiled", "str", "", "compiled = BiCGStab and V-cycle in one Numba call on a pyamg "
                      "hierarchy; scipy = scipy's Krylov loop with pyamg's own V-cycle (the reference)",
                      choices=FAMILIES["solver.ppe.backend"])
    amg: str = _f("ruge_stuben", "str", "", "AMG hierarchy built by pyamg: ruge_stuben = classical AMG; "
                  "smoothed_aggregation", choices=FAMILIES["solver.ppe.amg"])
    smoothing_sweeps: int = _f(1, "int", "", "Gauss-Seidel sweeps before and after the coarse correction on each "
                               "level (compiled backend; 1 = forward before, backward after; 2 = symmetric, as "
                               "pyamg)", lo=1, hi=4)
    wall_sweep: str = _f("beside_walls", "str", "", "the sweep that ends each V-cycle (compiled backend): "
                         "beside_walls = Gauss-Seidel over the wall particles and the fluid coupled to them (fewer "
                         "iterations where a thin surge runs along a wall); walls = over the wall particles alone "
                         "(cheaper in a long shallow flume, where the fluid beside the bed is a large share)",
                         choices=FAMILIES["solver.ppe.wall_sweep"])
    local_sweeps: int = _f(2, "int", "", "symmetric Gauss-Seidel sweeps of the warm start over the rows of its "
                           "largest residuals and two rings of their neighbours before the first V-cycle (compiled "
                           "backend; the rows that hold 99.9% of its squared residual, none where they are more "
                           "than 30% of all rows); 0 = none", lo=0, hi=20)
    smoothing_lump: float = _f(0.2, "float", "-", "the V-cycle smooths (and the AMG hierarchy is built from) the "
                               "PPE matrix with each row's off-diagonal entries below this share of its largest "
                               "moved onto the diagonal, the row sums kept (compiled backend; the Krylov loop "
                               "keeps the exact matrix, so the solution is the same to the tolerance); 0 = the "
                               "full matrix", lo=0.0, hi=1.0)
    amg_reuse: int = _f(50, "int", "steps", "keep the AMG hierarchy for up to this many steps (rebuilt sooner once "
                        "its solves needed 8 iterations more than its first one, summed, or one needed more than "
                        "1.5 times its first count + 2); 0 = rebuild every step", lo=0, hi=1000)
    density_invariance: str = _f("interior", "str", "", "where the density-invariance source acts: interior = "
                                 "not where the free surface truncates the kernel support; everywhere",
                                 choices=FAMILIES["solver.ppe.density_invariance"])
    divergence: str = _f("sph", "str", "", "divergence of u* in the PPE source: sph = eq. (13); consistent = "
                         "eq. (13) with the kernel-gradient correction, exact for linear velocity fields (also on "
                         "strained lattices)", choices=FAMILIES["solver.ppe.divergence"])
    laplacian: str = _f("corrected", "str", "", "corrected = eq. (15) made exact for linear fields where the "
                        "support is truncated; corrected_near_surface = only next to the free surface; "
                        "shao_lo = eq. (15) as published", choices=FAMILIES["solver.ppe.laplacian"])


@dataclass(frozen=True)
class FreeSurface:
    detector: str = _f("mpam", "str", "", "mpam = number density plus auxiliary functions (docs/method.md §5.3); "
                                          "density = number density only",
                                          choices=FAMILIES["solver.free_surface.detector"])
    beta1: float = _f(0.85, "float", "-", "number-density ratio below which a particle is on the surface",
                      lo=0.0, hi=1.0)
    beta2: float = _f(0.97, "float", "-", "ratio above which it is interior (between: auxiliary functions)",
                      lo=0.0, hi=1.5)
    a_f: float = _f(0.15, "float", "-", "centroid-offset threshold |F| of the uncertain band", lo=0.0)
    d_c: float = _f(1.5, "float", "-", "position-divergence threshold of the uncertain band", lo=0.0)
    tension_passes: int = _f(2, "int", "", "active-set passes that release fluid next to the surface from "
                             "negative pressure (p = 0 there; carry and resolve solve again, up to this many times); "
                             "0 = tension allowed", lo=0, hi=10)
    tension_release: str = _f("lagged", "str", "", "lagged = the previous step's released set is imposed in the "
                              "solve, less particles whose row now asks for p > 0, and new negatives are set to 0 and "
                              "released from the next step (one solve per step); carry = the same, new negatives "
                              "re-solved within the step; resolve = every step starts with none released (about one "
                              "more solve per step after a wall impact)",
                              choices=FAMILIES["solver.free_surface.tension_release"])
    tension_tolerance: float = _f(1.0, "float", "rho0 |g| dx", "carry and resolve: re-solve for new negatives only "
                                  "when one is below -tension_tolerance rho0 |g| dx; smaller tensions are set to 0 "
                                  "without a re-solve", lo=0.0)
    pressure: str = _f("extrapolated", "str", "", "Dirichlet value on surface particles: zero (the paper) or "
                       "extrapolated to the surface half a spacing outside them",
                       choices=FAMILIES["solver.free_surface.pressure"])


@dataclass(frozen=True)
class WallRules:
    pressure: str = _f("extrapolated", "str", "", "wall pressure rows: neumann = eq. (16) by an SFDI normal "
                       "derivative (docs/method.md §6.2); extrapolated = kernel average of the adjacent fluid "
                       "pressure plus the hydrostatic and wall-acceleration term (Adami et al. 2012), solved in "
                       "the same system",
                       choices=FAMILIES["solver.walls.pressure"])
    wet_fraction: float = _f(0.5, "float", "-", "a wall particle is wet (has a wall row) when the fluid fills this "
                             "fraction of the support it has on a submerged wall; else p = 0 and it is no "
                             "neighbour in the pressure operators", lo=0.0, hi=1.0)
    divergence_velocity: str = _f("free_slip", "str", "", "wall and dummy velocity in the divergence (eq. 13): "
                                  "free_slip = fluid's tangential velocity and (u_w + g dt) normal; wall = "
                                  "u_w + g dt (docs/method.md §6.4)",
                                  choices=FAMILIES["solver.walls.divergence_velocity"])
    clearance: float = _f(0.25, "float", "dx", "closest a fluid particle may come to a wall line before it is "
                          "put back (kinematic no-penetration)", lo=-10.0, hi=1.0)


@dataclass(frozen=True)
class Shifting:
    enabled: bool = _f(True, "bool", "", "particle shifting of Lind et al. (2012); the paper does not shift")
    coefficient: float = _f(2.0, "float", "-", "A in D = A h U dt (U as chosen by `speed`)", lo=0.0, hi=100.0)
    max_shift: float = _f(0.2, "float", "dx", "largest shift per step", lo=0.0, hi=1.0)
    speed: str = _f("max", "str", "", "velocity in D: local = |u_i| (Lind et al. 2012); max = the largest fluid "
                    "speed (Xu et al. 2009), which also shifts slow regions such as stagnation corners",
                    choices=FAMILIES["solver.shifting.speed"])
    velocity_correction: bool = _f(False, "bool", "", "also correct the velocity to the shifted position, "
                                   "u += dr . grad u (Lind et al. 2012)")


@dataclass(frozen=True)
class Collisions:
    enabled: bool = _f(True, "bool", "", "collision rule for close approaching fluid pairs (Lee et al. 2011)")
    interior_distance: float = _f(0.5, "float", "dx", "pairs of two interior particles (neither on the surface nor "
                                  "released from tension) are damped only when closer than this", lo=0.0, hi=1.5)
    distance: float = _f(0.8, "float", "dx", "pairs closer than this lose their approaching normal velocity",
                         lo=0.0, hi=1.5, lo_open=True)
    restitution: float = _f(0.2, "float", "-", "restitution coefficient e of the collision rule", lo=0.0, hi=1.0)


@dataclass(frozen=True)
class Solver:
    scheme: str = _f("c1ki", "str", "", "pressure-gradient scheme", choices=FAMILIES["solver.scheme"])
    viscous_positions: str = _f("intermediate", "str", "", "where the viscous term (eq. 14) is evaluated: "
                                "current = at r_n (the paper's order, a second neighbour search per step); "
                                "intermediate = on the neighbour list at r*",
                                choices=FAMILIES["solver.viscous_positions"])
    ppe: PPE = field(default_factory=PPE, metadata=dict(kind="section"))
    free_surface: FreeSurface = field(default_factory=FreeSurface, metadata=dict(kind="section"))
    walls: WallRules = field(default_factory=WallRules, metadata=dict(kind="section"))
    shifting: Shifting = field(default_factory=Shifting, metadata=dict(kind="section"))
    collisions: Collisions = field(default_factory=Collisions, metadata=dict(kind="section"))


MOTION_LAWS = ("none", "goring_solitary", "sinusoid", "time_series")


@dataclass(frozen=True)
class Motion:
    law: str = _f("none", "str", "", "prescribed rigid translation of the wall (module isph.setup.motion): none = "
                  "fixed; goring_solitary = Goring (1978) solitary-wave piston (needs wave_height, depth); sinusoid = "
                  "amplitude sin(2 pi t / period) (needs amplitude, period); time_series = displacement samples "
                  "from a CSV file (needs file)", choices=MOTION_LAWS)
    direction: tuple = _f((1.0, 0.0), "vec2", "-", "direction of the translation (normalised)")
    start: float = _f(0.0, "float", "s", "time at which the motion law's clock starts (at rest before)", lo=0.0)
    wave_height: float = _f(None, "float?", "m", "goring_solitary: target wave height A", lo=0.0, lo_open=True)
    depth: float = _f(None, "float?", "m", "goring_solitary: still-water depth d", lo=0.0, lo_open=True)
    amplitude: float = _f(None, "float?", "m", "sinusoid: displacement amplitude")
    period: float = _f(None, "float?", "s", "sinusoid: period", lo=0.0, lo_open=True)
    ramp: float = _f(0.0, "float", "s", "sinusoid: duration of the smooth (1 - cos) ramp-up", lo=0.0)
    file: str = _f(None, "str?", "", "time_series: CSV file with a header line and columns t (s), displacement "
                   "(m); a relative path is relative to the case file")


@dataclass(frozen=True)
class Wall:
    name: str = _f(REQUIRED, "str", "", "name of the wall")
    points: tuple = _f(REQUIRED, "points", "m", "polyline vertices [[x, y], ...], at least two")
    fluid_side: str = _f("left", "str", "", "side of the polyline, walking from its first vertex, where the "
                                            "fluid is", choices=("left", "right"))
    end_angle: float = _f(None, "float?", "deg", "turn the last segment about its first vertex so that it makes "
                          "this angle, on the fluid side, with the segment before it (90 = perpendicular; a "
                          "sloping end wall: 120 leans away from the fluid); the segment keeps its length",
                          lo=10.0, hi=170.0)
    motion: Motion = field(default_factory=Motion, metadata=dict(kind="section"))


FLUID_SHAPES = ("rectangle", "polygon", "circle", "ellipse")


@dataclass(frozen=True)
class Fluid:
    name: str = _f(REQUIRED, "str", "", "name of the region")
    shape: str = _f("rectangle", "str", "", "rectangle (min, max), polygon (points), circle (centre, radius) or "
                    "ellipse (centre, semi_axes)", choices=FLUID_SHAPES)
    min: tuple = _f(None, "vec2?", "m", "lower-left corner of a rectangle")
    max: tuple = _f(None, "vec2?", "m", "upper-right corner of a rectangle")
    points: tuple = _f(None, "points?", "m", "polygon vertices [[x, y], ...]")
    centre: tuple = _f(None, "vec2?", "m", "centre of a circle or ellipse (its lattice is symmetric about it: "
                       "particles at centre + (k + 1/2) dx)")
    radius: float = _f(None, "float?", "m", "radius of a circle", lo=0.0, lo_open=True)
    semi_axes: tuple = _f(None, "vec2?", "m", "semi-axes [a, b] of an ellipse along x and y")
    velocity: tuple = _f((0.0, 0.0), "vec2", "m/s", "initial velocity at `velocity_origin`")
    velocity_origin: tuple = _f(None, "vec2?", "m", "point at which the initial velocity is `velocity` (it matters "
                                "with a velocity_gradient; default: the lower-left corner of the region's bounding "
                                "box: a rectangle's min, a polygon's smallest x and smallest y, which may lie outside "
                                "it; a circle's or ellipse's centre minus its semi-axes)")
    velocity_gradient: tuple = _f(((0.0, 0.0), (0.0, 0.0)), "mat2", "1/s",
                                  "[[du/dx, du/dy], [dv/dx, dv/dy]]: initial velocity varies linearly")
    hydrostatic: bool = _f(True, "bool", "", "start from the hydrostatic pressure rho0 |g| (surface - y)")
    clip_to_walls: bool = _f(False, "bool", "", "leave out the region's particles on the solid side of a wall "
                             "or closer than dx/2 to a wall particle (else they are an error)")
    surface_level: float = _f(None, "float?", "m", "free-surface height for the hydrostatic pressure "
                                                   "(default: top of the region)")


PROBE_KINDS = ("pressure", "wave_gauge", "surge_front", "column_height", "runup")
GAUGE_READINGS = ("connected", "highest")


@dataclass(frozen=True)
class Probe:
    name: str = _f(REQUIRED, "str", "", "column name in probes.csv: printable, without comma, double quote or "
                   "leading and trailing spaces, not `t`")
    kind: str = _f(REQUIRED, "str", "", "pressure (Pa), wave_gauge (m), surge_front (m), column_height (m), "
                   "runup (m: highest water on a wall)", choices=PROBE_KINDS)
    position: tuple = _f(None, "vec2?", "m", "pressure: sensor centre on a wall line, within dx/2 of it (or give "
                         "`wall` and `height`)")
    height: float = _f(None, "float?", "m", "pressure: sensor centre on the last segment of wall `wall`, this "
                       "high above that segment's first vertex")
    size: float = _f(None, "float?", "m", "pressure: length of the sensor face along its wall segment (default "
                     "2 dx; shorter than dx is allowed); the reading is the mean over the face of the wall-line "
                     "pressure, interpolated linearly between the wall particles of that segment", lo=0.0,
                     lo_open=True)
    x: float = _f(None, "float?", "m", "wave_gauge / column_height: gauge abscissa; surge_front: origin (default: "
                  "the initial fluid's trailing edge, its smallest x - dx/2 for direction +1, its largest x + dx/2 "
                  "for -1: the back wall of a dam break)")
    window: float = _f(None, "float?", "m", "wave_gauge / column_height: half-width of the gauge window "
                                            "(default dx)", lo=0.0, lo_open=True)
    reading: str = _f("connected", "str", "", "wave_gauge / column_height: connected = the top of the water column "
                      "standing on the bed under the gauge (walked up from the bed through the fluid particles "
                      "within `window` until a vertical gap of more than 2 dx: spray and drops above a gap do not "
                      "count; NaN when the bed is dry); highest = the highest fluid particle within `window`",
                      choices=GAUGE_READINGS)
    datum: float = _f(0.0, "float", "m", "wave_gauge / column_height / runup: level subtracted from the height")
    still_water_level: float = _f(None, "float?", "m", "pressure: report the dynamic pressure, total minus the "
                                  "hydrostatic rho0 |g| max(level - y, 0) at the sensor centre")
    wall: str = _f(None, "str?", "", "runup: the highest fluid particle within `window` (default 2 dx) of the "
                   "last segment of this wall (and at x >= `x` when given); pressure: the wall the sensor is on "
                   "(needed with `height`; else the wall line nearest to `position`)")
    direction: float = _f(1.0, "float", "-", "surge_front: +1 runs toward +x, -1 toward -x",
                          choices=(1.0, -1.0))


@dataclass(frozen=True)
class Case:
    name: str = _f(REQUIRED, "str", "", "case name")
    description: str = _f("", "str", "", "one line shown by `isph cases`")
    physics: Physics = field(default_factory=Physics, metadata=dict(kind="section"))
    resolution: Resolution = field(default=None, metadata=dict(kind="section"))  # type: ignore[assignment]
    time: Time = field(default=None, metadata=dict(kind="section"))  # type: ignore[assignment]
    output: Output = field(default_factory=Output, metadata=dict(kind="section"))
    solver: Solver = field(default_factory=Solver, metadata=dict(kind="section"))
    walls: tuple = field(default=(), metadata=dict(kind="list", item=Wall))
    fluid: tuple = field(default=(), metadata=dict(kind="list", item=Fluid))
    probes: tuple = field(default=(), metadata=dict(kind="list", item=Probe))

    @property
    def h(self) -> float:
        return self.resolution.h_over_dx * self.resolution.dx


# ------------------------------------------------------------------------------------------ parsing


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v) -> bool:
    """A number that is finite as a float (an integer of 400 digits is not)."""
    try:
        return _is_number(v) and math.isfinite(v)
    except OverflowError:
        return False


def _shown(value) -> str:
    """``value`` as a message shows it: repr, shortened."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:40]}... ({len(text)} characters)"


def _convert(value, kind: str, key: str, errors: list[str]):
    """Check and convert one value; append a message to ``errors`` on failure."""
    base = kind.rstrip("?")
    if kind.endswith("?") and value is None:
        return None
    if base == "float":
        if not _finite(value):
            errors.append(f"{key}: expected a finite number, got {_shown(value)}")
            return None
        return float(value)
    if base == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            errors.append(f"{key}: expected an integer, got {_shown(value)}")
            return None
        if abs(value) > 2 ** 62:
            errors.append(f"{key}: {_shown(value)} is too large an integer")
            return None
        return value
    if base == "bool":
        if not isinstance(value, bool):
            errors.append(f"{key}: expected true or false, got {value!r}")
            return None
        return value
    if base == "str":
        if not isinstance(value, str):
            errors.append(f"{key}: expected a string, got {value!r}")
            return None
        return value
    if base == "vec2":
        if not (isinstance(value, (list, tuple)) and len(value) == 2 and all(_finite(v) for v in value)):
            errors.append(f"{key}: expected two numbers [x, y], got {_shown(value)}")
            return None
        return (float(value[0]), float(value[1]))
    if base == "floats":
        if not (isinstance(value, (list, tuple)) and all(_finite(v) for v in value)):
            errors.append(f"{key}: expected a list of finite numbers, got {_shown(value)}")
            return None
        return tuple(float(v) for v in value)
    if base == "mat2":
        rows = [_convert(r, "vec2", key, errors) for r in value] if isinstance(value, (list, tuple)) \
            and len(value) == 2 else None
        if rows is None:
            errors.append(f"{key}: expected [[a, b], [c, d]], got {value!r}")
            return None
        return tuple(rows) if all(r is not None for r in rows) else None
    if base == "points":
        if not (isinstance(value, (list, tuple)) and len(value) >= 2):
            errors.append(f"{key}: expected a list of at least two [x, y] points, got {value!r}")
            return None
        pts = []
        for i, v in enumerate(value):
            pts.append(_convert(v, "vec2", f"{key}[{i}]", errors))
        return tuple(pts) if all(p is not None for p in pts) else None
    raise AssertionError(kind)


def _check_range(value, meta, key: str, errors: list[str]) -> None:
    if value is None:
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        errors.append(f"{key}: {value!r} is not one of {', '.join(map(str, choices))}")
        return
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        errors.append(f"{key}: must be {'>' if meta.get('lo_open') else '>='} {lo}, got {value}")
    if hi is not None and value > hi:
        errors.append(f"{key}: must be <= {hi}, got {value}")


def _build(cls, data: Any, prefix: str, errors: list[str]):
    """Construct dataclass ``cls`` from a TOML table, collecting every problem."""
    if not isinstance(data, dict):
        errors.append(f"{prefix or 'case'}: expected a table, got {data!r}")
        return None
    names = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            errors.append(f"{prefix}{key}: unknown key; expected one of {', '.join(names)}")
    kwargs = {}
    for name, f in names.items():
        key = prefix + name
        kind = f.metadata.get("kind")
        if kind == "section":
            sub = f.type if isinstance(f.type, type) else _SECTION_TYPES[name]
            kwargs[name] = _build(sub, data.get(name, {}), key + ".", errors)
        elif kind == "list":
            items = data.get(name, [])
            if not isinstance(items, list):
                errors.append(f"{key}: expected a list of tables ([[{name}]]), got {items!r}")
                continue
            kwargs[name] = tuple(
                _build(f.metadata["item"], item, f"{key}[{i}].", errors) for i, item in enumerate(items)
            )
        else:
            if name in data:
                value = _convert(data[name], kind, key, errors)
                _check_range(value, f.metadata, key, errors)
            elif f.default is REQUIRED:
                errors.append(f"{key}: required key is missing")
                value = None
            else:
                value = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError:  # pragma: no cover - only reached with errors already recorded
        return None


_SECTION_TYPES = {"physics": Physics, "resolution": Resolution, "time": Time, "output": Output,
                  "solver": Solver, "ppe": PPE, "free_surface": FreeSurface, "walls": WallRules,
                  "shifting": Shifting, "collisions": Collisions, "motion": Motion}


def _validate(case: Case, errors: list[str]) -> None:
    """Cross-key checks that need more than one value."""
    res = case.resolution
    if case.time and case.time.dt is not None and case.time.t_end is not None and case.time.dt > case.time.t_end:
        errors.append(f"time.dt: {case.time.dt} s is longer than time.t_end = {case.time.t_end} s")
    if case.time and case.time.dt is not None and case.time.dt_min is not None and case.time.dt_min > case.time.dt:
        errors.append(f"time.dt_min: {case.time.dt_min} s exceeds time.dt = {case.time.dt} s (the run would stop "
                      "at its first step)")
    fs = case.solver.free_surface
    if fs and fs.beta1 is not None and fs.beta2 is not None and fs.beta1 > fs.beta2:
        errors.append(f"solver.free_surface.beta1: {fs.beta1} must not exceed beta2 = {fs.beta2}")
    ppe = case.solver.ppe
    if ppe and ppe.backend == "compiled" and ppe.solver == "gmres" and ppe.preconditioner == "amg":
        errors.append("solver.ppe.solver: the compiled backend runs bicgstab; set solver.ppe.backend = \"scipy\" "
                      "for gmres")
    if not case.fluid:
        errors.append("fluid: a case needs at least one [[fluid]] region")
    for label, items in (("walls", case.walls), ("fluid", case.fluid), ("probes", case.probes)):
        names = [it.name for it in items if it is not None]
        for dup in sorted({n for n in names if names.count(n) > 1}):
            errors.append(f"{label}: the name {dup!r} is used more than once")
    for i, wall in enumerate(case.walls):
        if wall is None or wall.points is None:
            continue
        for k in range(len(wall.points) - 1):
            (x0, y0), (x1, y1) = wall.points[k], wall.points[k + 1]
            if math.hypot(x1 - x0, y1 - y0) < 1e-9:
                errors.append(f"walls[{i}].points: points {k} and {k + 1} coincide ({wall.points[k]}, closer than "
                              "1e-9 m): a wall segment needs a length")
        if wall.end_angle is not None and len(wall.points) < 3:
            errors.append(f"walls[{i}].end_angle: needs a polyline of at least two segments (the angle is "
                          "measured against the segment before the last)")
        _validate_motion(wall.motion, f"walls[{i}].motion", errors)
    for i, fl in enumerate(case.fluid):
        if fl is None:
            continue
        key = f"fluid[{i}]"
        if fl.shape == "rectangle":
            if fl.min is None or fl.max is None:
                errors.append(f"{key}: a rectangle needs both min and max")
            elif not (fl.min[0] < fl.max[0] and fl.min[1] < fl.max[1]):
                errors.append(f"{key}.max: {fl.max} must lie above and to the right of min {fl.min}")
            elif res and res.dx and (fl.max[0] - fl.min[0] < res.dx or fl.max[1] - fl.min[1] < res.dx):
                errors.append(f"{key}: the region is thinner than one particle spacing dx = {res.dx} m")
        elif fl.shape in ("circle", "ellipse"):
            _validate_round_region(fl, key, res.dx if res else None, errors)
        elif fl.points is None or len(fl.points) < 3:
            errors.append(f"{key}.points: a polygon needs at least three points")
        else:
            crossing = _self_intersection(fl.points)
            if crossing is not None:
                errors.append(f"{key}.points: the polygon crosses itself (edges {crossing[0]} and {crossing[1]}); "
                              "give its vertices in order around the region")
    for i, pr in enumerate(case.probes):
        if pr is None:
            continue
        key = f"probes[{i}]"
        wall_names = [w.name for w in case.walls if w is not None]
        _validate_probe_name(pr.name, key, errors)
        if pr.kind == "pressure" and res and res.dx:
            _validate_sensor(pr, key, case.walls, res.dx, errors)
        if pr.kind == "pressure" and pr.position is None and (pr.wall is None or pr.height is None):
            errors.append(f"{key}.position: a pressure probe needs a position [x, y] on a wall, or `wall` and "
                          "`height`")
        if pr.wall is not None and pr.wall not in wall_names:
            errors.append(f"{key}.wall: no wall is named {pr.wall!r} (walls: {', '.join(wall_names)})")
        if pr.kind == "runup" and pr.wall is None:
            errors.append(f"{key}.wall: a runup probe needs the name of one of the walls")
        if pr.kind in ("wave_gauge", "column_height") and pr.x is None:
            errors.append(f"{key}.x: a {pr.kind} probe needs the abscissa x of the gauge")


def _validate_round_region(fl: "Fluid", key: str, dx: float | None, errors: list[str]) -> None:
    """A circle needs centre and radius, an ellipse centre and two positive semi-axes, each at least dx/2."""
    axes = None
    if fl.centre is None:
        errors.append(f"{key}.centre: the {fl.shape} needs its centre [x, y]")
    if fl.shape == "circle":
        if fl.radius is None:
            errors.append(f"{key}.radius: a circle needs its radius")
        else:
            axes = (fl.radius, fl.radius)
    elif fl.semi_axes is None:
        errors.append(f"{key}.semi_axes: an ellipse needs its semi-axes [a, b]")
    elif min(fl.semi_axes) <= 0.0:
        errors.append(f"{key}.semi_axes: {list(fl.semi_axes)} must both be > 0")
    else:
        axes = fl.semi_axes
    if axes is not None and dx and 2.0 * min(axes) < dx:
        errors.append(f"{key}: the region is thinner than one particle spacing dx = {dx:g} m")


def _validate_probe_name(name: str | None, key: str, errors: list[str]) -> None:
    """A probe name is a probes.csv column: printable, no comma or double quote, no leading or trailing
    space, not empty and not the time column ``t`` (issue 15, defect 2)."""
    if name is None:
        return
    why = None
    if not name.strip():
        why = "it is empty"
    elif name != name.strip():
        why = "it starts or ends with a space"
    elif "," in name or '"' in name:
        why = "it holds a comma or a double quote"
    elif not name.isprintable():
        why = "it holds a line break or another control character"
    elif name == "t":
        why = "t is the time column"
    if why:
        errors.append(f"{key}.name: the probe name {name!r} cannot be a probes.csv column: {why}")


def _validate_sensor(pr: "Probe", key: str, walls: tuple, dx: float, errors: list[str]) -> None:
    """A pressure sensor's face lies on one wall segment: its centre within dx/2 of a wall line and
    the face (size along the segment) within the segment's ends. A face shorter than dx is allowed:
    the wall-line pressure is interpolated between the segment's wall particles, so its mean over
    a short face is defined (the 8.4 mm sensors of the converged Zhou references at dx = 10 mm)."""
    who = f"probe {pr.name!r}"
    lines = {}
    for w in walls:
        if w is None or w.points is None or len(w.points) < 2:
            continue
        pts = w.points
        if w.end_angle is not None and len(pts) >= 3:
            try:
                pts = turned_end(pts, w.fluid_side, w.end_angle)
            except (ZeroDivisionError, ValueError):  # coincident points: reported with the wall
                pass
        lines[w.name] = pts
    if pr.wall is not None and pr.wall not in lines:
        return  # reported as an unknown wall
    position = pr.position
    if position is None and pr.wall is not None and pr.height is not None:
        position = wall_point_at_height(lines[pr.wall], pr.height)
    if position is None or not all(math.isfinite(v) for v in position) or not lines:
        return
    from ..sph.geometry import nearest_segment

    names = [pr.wall] if pr.wall is not None else list(lines)
    iw, seg, dist, along = nearest_segment([lines[n] for n in names], position)
    if iw < 0:
        return
    where = f"({position[0]:g}, {position[1]:g})"
    if dist > 0.5 * dx * (1.0 + 1e-9):
        errors.append(f"{key}.position: {who} at {where} is {dist:.4g} m from the nearest wall line (wall "
                      f"{names[iw]!r}); a pressure sensor must lie on a wall line, within dx/2 = {0.5 * dx:g} m")
        return
    (x0, y0), (x1, y1) = lines[names[iw]][seg], lines[names[iw]][seg + 1]
    length = math.hypot(x1 - x0, y1 - y0)
    half = 0.5 * (pr.size if pr.size is not None else 2.0 * dx)
    tol = 1e-6 * dx
    if along - half < -tol or along + half > length + tol:
        errors.append(f"{key}.size: the face of {who} ({2 * half:g} m centred {along:.4g} m along segment {seg} of "
                      f"wall {names[iw]!r}, {length:.4g} m long) runs past the end of the segment; move it or make "
                      "it smaller")


def _self_intersection(points) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges of a closed polygon that cross or touch, else None."""
    n = len(points)

    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0 if abs(v) < 1e-15 else (1 if v > 0 else -1)

    def on_segment(a, b, c):  # c on segment ab, given collinear
        return min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= c[1] <= max(a[1], b[1])

    for i in range(n):
        a, b = points[i], points[(i + 1) % n]
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or (i + 1) % n == j:
                continue  # adjacent edges share a vertex
            c, d = points[j], points[(j + 1) % n]
            o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
            if (o1 != o2 and o3 != o4) or (o1 == 0 and on_segment(a, b, c)) or (o2 == 0 and on_segment(a, b, d)) \
                    or (o3 == 0 and on_segment(c, d, a)) or (o4 == 0 and on_segment(c, d, b)):
                return i, j
    return None


#: A / d above which a solitary wave breaks (McCowan 1894)
BREAKING_RATIO = 0.78

_MOTION_NEEDS = {"goring_solitary": ("wave_height", "depth"), "sinusoid": ("amplitude", "period"),
                 "time_series": ("file",)}


def _validate_motion(m: "Motion | None", key: str, errors: list[str]) -> None:
    if m is None or m.law is None:
        return
    for name in _MOTION_NEEDS.get(m.law, ()):
        if getattr(m, name) is None:
            errors.append(f"{key}.{name}: the {m.law} law needs {name}")
    if m.direction is not None and math.hypot(*m.direction) < 1e-12:
        errors.append(f"{key}.direction: {m.direction} has no length")
    if m.law == "goring_solitary" and m.wave_height and m.depth and m.wave_height / m.depth > BREAKING_RATIO:
        errors.append(f"{key}.wave_height: A / d = {m.wave_height / m.depth:.3g} exceeds {BREAKING_RATIO}, where a "
                      "solitary wave breaks")


def case_from_dict(data: dict, source: str = "case") -> Case:
    """Build and check a :class:`Case`; raise :class:`CaseError` listing every problem."""
    errors: list[str] = []
    case = _build(Case, data, "", errors)
    # the cross-checks run when every value is valid - a key typo (an unknown key) does not hide them;
    # a wrong value would only repeat itself in them (t_end = -1: "dt is longer than t_end")
    only_unknown = all("unknown key" in e for e in errors)
    if case is not None and only_unknown:
        _validate(case, errors)
    if errors:
        only_unknown = all("unknown key" in e for e in errors)
        raise CaseError([f"{source}: {e}" for e in errors], case if only_unknown else None)
    return _resolve_geometry(case)


def turned_end(points: tuple, fluid_side: str, angle_deg: float) -> tuple:
    """The polyline with its last segment turned about its first vertex to make ``angle_deg``
    (on the fluid side) with the segment before it, keeping its length (Wall.end_angle)."""
    (xa, ya), (xb, yb), (xc, yc) = points[-3], points[-2], points[-1]
    length = math.hypot(xc - xb, yc - yb)
    ux, uy = (xb - xa), (yb - ya)
    norm = math.hypot(ux, uy)
    ux, uy = ux / norm, uy / norm
    turn = math.radians(180.0 - angle_deg) * (1.0 if fluid_side == "left" else -1.0)
    dx_, dy_ = ux * math.cos(turn) - uy * math.sin(turn), ux * math.sin(turn) + uy * math.cos(turn)
    if math.hypot((xc - xb) / length - dx_, (yc - yb) / length - dy_) < 1e-12:
        return tuple(points)  # already at that angle: unchanged (a dumped case reloads exactly)
    end = (xb + length * dx_, yb + length * dy_)
    return tuple(points[:-1]) + (end,)


def wall_point_at_height(points: tuple, height: float) -> tuple:
    """The point of a polyline's last segment ``height`` above its first vertex (Probe.height)."""
    (xb, yb), (xc, yc) = points[-2], points[-1]
    t = height / (yc - yb) if yc != yb else math.nan
    return (xb + t * (xc - xb), yb + t * (yc - yb))


def _resolve_geometry(case: Case) -> Case:
    """Apply end angles to the walls and place the sensors given by wall and height (idempotent:
    a dumped case loads to the same geometry)."""
    walls = tuple(w if w.end_angle is None else dataclasses.replace(
        w, points=turned_end(w.points, w.fluid_side, w.end_angle)) for w in case.walls)
    by_name = {w.name: w for w in walls}
    probes, errors = [], []
    for i, pr in enumerate(case.probes):
        if pr.kind == "pressure" and pr.wall is not None and pr.height is not None:
            pos = wall_point_at_height(by_name[pr.wall].points, pr.height)
            if not all(math.isfinite(v) for v in pos):
                errors.append(f"probes[{i}].height: the last segment of wall {pr.wall!r} is horizontal")
                continue
            pr = dataclasses.replace(pr, position=pos)
        probes.append(pr)
    if errors:
        raise CaseError(errors)
    return dataclasses.replace(case, walls=walls, probes=tuple(probes))


#: the largest case file read (a case is a few kB; this refuses /dev/zero and mistakes)
MAX_CASE_BYTES = 1 << 20


def load_case_file(path: Path, overrides: Sequence[str] = ()) -> Case:
    """Read a TOML case file, apply ``key=value`` overrides, and check it."""
    path = Path(path)
    try:
        if path.is_dir():
            raise CaseError([f"{path}: is a directory, not a case file"])
        if path.exists() and not path.is_file():
            raise CaseError([f"{path}: not a regular file (a device or a pipe); give a TOML case file"])
        if path.exists() and path.stat().st_size > MAX_CASE_BYTES:
            raise CaseError([f"{path}: {path.stat().st_size} bytes is too large for a case file (at most "
                             f"{MAX_CASE_BYTES} bytes; data belongs in a separate file such as a time_series CSV)"])
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CaseError([f"{path}: no such case file"]) from None
    except PermissionError:
        raise CaseError([f"{path}: permission denied"]) from None
    except IsADirectoryError:
        raise CaseError([f"{path}: is a directory, not a case file"]) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CaseError([f"{path}: not valid TOML ({exc})"]) from None
    apply_overrides(data, overrides)
    return _with_absolute_files(case_from_dict(data, str(path)), path.parent)


def _with_absolute_files(case: Case, base: Path) -> Case:
    """Motion files relative to the case file's folder made absolute (the run directory's
    case.toml is then rerunnable from anywhere)."""
    walls = []
    for w in case.walls:
        f = w.motion.file
        if f is not None and not Path(f).is_absolute():
            w = dataclasses.replace(w, motion=dataclasses.replace(w.motion, file=str((base / f).resolve())))
        walls.append(w)
    return dataclasses.replace(case, walls=tuple(walls))


def _parse_value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word, e.g. solver.scheme=mls


def apply_overrides(data: dict, overrides: Sequence[str]) -> None:
    """Apply ``dotted.key=value`` overrides in place. List items are addressed by name,
    e.g. ``probes.P1.size=0.05`` or ``walls.tank.points=[[0,1],[0,0]]``."""
    errors = []
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            errors.append(f"--set {item!r}: expected key=value")
            continue
        parts = key.strip().split(".")
        node: Any = data
        ok = True
        for depth, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                match = [it for it in node if isinstance(it, dict) and it.get("name") == part]
                if not match:
                    errors.append(f"--set {key}: no item named {part!r} in {'.'.join(parts[:depth])}")
                    ok = False
                    break
                node = match[0]
            else:
                if not isinstance(node, dict):
                    errors.append(f"--set {key}: {'.'.join(parts[:depth])} is not a table")
                    ok = False
                    break
                node = node.setdefault(part, {})
        if ok:
            if not isinstance(node, dict):
                errors.append(f"--set {key}: {'.'.join(parts[:-1])} is not a table")
                continue
            node[parts[-1]] = _parse_value(text.strip())
    if errors:
        raise CaseError(errors)


def case_to_dict(case) -> dict:
    """The case as plain TOML-ready data, defaults filled in (None values omitted)."""
    if dataclasses.is_dataclass(case):
        out = {}
        for f in dataclasses.fields(case):
            v = case_to_dict(getattr(case, f.name))
            if v is not None:
                out[f.name] = v
        return out
    if isinstance(case, tuple):
        return [case_to_dict(v) for v in case]
    return case


def dump_case(case: Case) -> str:
    """The fully resolved case as TOML text; loading it gives the same case."""
    return tomli_w.dumps(case_to_dict(case))


def _allowed(meta) -> str:
    """The allowed values of a key, as the documentation shows them."""
    if meta.get("choices"):
        return " \\| ".join(f"`{c}`" for c in meta["choices"])
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and hi is not None:
        return f"{lo:g} {'<' if meta.get('lo_open') else '<='} v <= {hi:g}"
    if lo is not None:
        return f"{'>' if meta.get('lo_open') else '>='} {lo:g}"
    if hi is not None:
        return f"<= {hi:g}"
    return "any" if meta.get("kind", "").rstrip("?") in ("float", "int", "vec2", "points", "mat2", "floats") else "-"


def schema_rows(cls=Case, prefix: str = ""):
    """(key, kind, unit, default, meaning, allowed values) for every key, for the documentation."""
    for f in dataclasses.fields(cls):
        kind = f.metadata.get("kind")
        key = prefix + f.name
        if kind == "section":
            yield from schema_rows(_SECTION_TYPES.get(f.name, f.type), key + ".")
        elif kind == "list":
            yield from schema_rows(f.metadata["item"], f"[[{key}]] ")
        else:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            default = "required" if default is REQUIRED else default
            yield key, kind, f.metadata.get("unit", ""), default, f.metadata.get("doc", ""), _allowed(f.metadata)


_KIND_NAMES = {"str": "string", "float": "number", "int": "integer", "bool": "true/false", "vec2": "[x, y]",
               "points": "[[x, y], ...]", "floats": "[a, b, ...]", "mat2": "[[a, b], [c, d]]"}


def schema_markdown() -> str:
    """The key table of docs/cases.md, generated from the schema (``python -m isph.setup.config``)."""
    lines = ["| key | type | unit | allowed | default | meaning |", "|---|---|---|---|---|---|"]
    for key, kind, unit, default, doc, allowed in schema_rows():
        optional = kind.endswith("?")
        name = _KIND_NAMES.get(kind.rstrip("?"), kind) + (" (optional)" if optional else "")
        if default == "required":
            shown = "required"
        elif default is None:
            shown = "-"
        else:
            shown = f"`{_as_toml_text(default)}`"
        lines.append(f"| `{key}` | {name} | {unit} | {allowed} | {shown} | {doc.replace('|', chr(92) + '|')} |")
    return "\n".join(lines) + "\n"


def _as_toml_text(value) -> str:
    if value == "":
        return '""'
    if isinstance(value, tuple):
        return "[" + ", ".join(_as_toml_text(v) for v in value) + "]"
    return str(value)


if __name__ == "__main__":
    print(schema_markdown(), end="")
