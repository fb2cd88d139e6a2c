"""One projection step of ISPH (docs/method.md §2.5; paper eqs. 3-11).

    1. viscous term (14); u* = u_n + (g + nu lap u_n) dt; r* = r_n + u* dt                        (3)-(5)
    2. neighbours at r*; rho*; div u* (13) with boundary velocities u_b + g dt
       (by default (14) is evaluated on the r* neighbour list too, so one search serves the step;
       ``solver.viscous_positions = "current"`` searches at r_n first, as the paper orders it)
    3. free-surface flags (p = 0 there)
    4. PPE (11) with the Laplacian (15), wall rows (16); solve for p_{n+1} (isph.solver.linear_solvers),
       and release fluid next to the surface from tension (isph.solver.tension)
    5. grad p_{n+1} with the selected scheme - the only place the scheme enters
    6. u_{n+1} = u* - dt/rho0 grad p_{n+1} (collision rule on surface pairs);
       r_{n+1} = r_n + (u_n + u_{n+1}) dt / 2                                                   (6)-(8)
    7. optional particle shifting; the kinematic no-penetration guard of walls.py (fluid that
       spilled over the end of a wall onto it is reported, and the run removes it)
"""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..operators import GradientScheme, Stencil, get_scheme
from ..operators.sums import kernel_sum
from ..sph.particles import ParticleSet
from .collisions import Collisions
from .constants import Constants
from .free_surface import SurfaceReport, SurfaceRule, near_surface
from .prediction import PREDICTORS, Predictor
from .pressure import PressureSolver, SolveReport
from .shifting import Shifting
from .source import PPESource
from .tension import TensionRelease
from .walls import BOUNDARY_MODELS, BoundaryModel

#: a fluid particle with fewer neighbours than this (any kind, within the kernel support) is spray
#: for the time-step control: an isolated drop in ballistic flight (a full support holds about 21)
SPRAY_NEIGHBOURS = 4


class StageTimer:
    """Accumulates wall time per named stage."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)

    @contextmanager
    def __call__(self, stage: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - t0


def _constant(name: str) -> property:
    return property(lambda self: getattr(self.constants, name), doc=f"constants.{name}")


@dataclass
class Model:
    """Everything a step needs besides the particles: the run's constants and one plug-in object per
    method family, each built from its own case section (docs/plugins.md)."""

    constants: Constants
    scheme: GradientScheme  # solver.scheme (isph.operators)
    predictor: Predictor  # solver.viscous_positions
    boundary: BoundaryModel  # solver.walls
    surface: SurfaceRule  # solver.free_surface: detector and Dirichlet value
    source: PPESource  # solver.ppe: the right side of eq. (11)
    pressure: PressureSolver  # solver.ppe: Laplacian, assembly and linear solver
    tension: TensionRelease  # solver.free_surface.tension_*
    shifting: Shifting  # solver.shifting
    collisions: Collisions  # solver.collisions

    rho0 = _constant("rho0")
    nu = _constant("nu")
    gravity = _constant("gravity")
    dx = _constant("dx")
    h = _constant("h")
    kernel = _constant("kernel")
    n0 = _constant("n0")
    rho_ref = _constant("rho_ref")

    @classmethod
    def from_case(cls, case) -> "Model":
        sol = case.solver
        c = Constants.from_case(case)
        return cls(
            constants=c, scheme=get_scheme(sol.scheme), predictor=PREDICTORS.get(sol.viscous_positions)(),
            boundary=BOUNDARY_MODELS.get(sol.walls.pressure)(sol.walls, c),
            surface=SurfaceRule(sol.free_surface, c), source=PPESource(sol.ppe, c),
            pressure=PressureSolver.build(sol.ppe), tension=TensionRelease.build(sol.free_surface, c),
            shifting=Shifting.build(sol.shifting, c), collisions=Collisions.build(sol.collisions, c),
        )

    def ppe_source(self, div_u: np.ndarray, rho_star: np.ndarray, dt: float, truncated: np.ndarray) -> np.ndarray:
        """Right side of eq. (11) (:class:`isph.solver.source.PPESource`)."""
        return self.source(div_u, rho_star, dt, truncated)


@dataclass(frozen=True)
class StepReport:
    """Diagnostics of one step."""

    solve: SolveReport
    n_surface: int
    n_gradient_fallback: int
    n_wall_guarded: int
    max_speed: float
    ppe_solves: int = 1  # 1 + the re-solves of the tension release
    ppe_iterations: int = 0  # Krylov iterations of all the step's solves
    max_speed_body: float = 0.0  # largest speed of the fluid that is not spray (SPRAY_NEIGHBOURS)
    behind_walls: np.ndarray | None = None  # (n_fluid,) fluid that came round a wall's end onto it
    # the safety nets of the step: how often each acted
    n_released: int = 0  # fluid held at p = 0 by the tension release (isph.solver.tension)
    n_collided: int = 0  # fluid whose approach to a close neighbour was damped (isph.solver.collisions)
    shift_max: float = 0.0  # largest particle shift, in dx (isph.solver.shifting; 0 without shifting)
    shift_mean: float = 0.0  # mean particle shift, in dx


@dataclass
class _Projection:
    """What the stages of one step hand on to each other."""

    st: Stencil  # stencil at r*
    st_p: Stencil  # the pressure stencil: dry walls are air
    u_star: np.ndarray
    rho_star: np.ndarray
    div_u: np.ndarray
    surface: SurfaceReport
    dry: np.ndarray
    dirichlet: np.ndarray | None = None  # (n_unknowns,) rows with an imposed pressure, set by the assembly


def step(ps: ParticleSet, model: Model, dt: float, timer: StageTimer, tau: float | None = None) -> StepReport:
    """Advance the particles by one projection step of length dt, in place.

    ``tau``: the step the time-step control chose, when dt is shorter (the last step, cut to land
    on t_end). The prediction and the PPE are then those of a full step of tau and only the
    update advances by dt: eq. (11)'s sources remove the inherited divergence and density error
    within the step, as 1/dt and 1/dt^2, and a step of dt/10 gave wall pressures 12-100 times
    those of a full step (docs/solver-notes.md). So the pressure of a shortened step is the
    pressure of the flow at that time, like that of any other step.
    """
    dt_p = tau if tau is not None and tau > dt else dt
    u_n = ps.u[:ps.n_fluid].copy()
    pr = _predict(ps, model, dt_p, timer)
    p, grad, released, carried, solve_info = _pressure(ps, model, pr, dt_p, timer)
    with timer("operators"):
        n_collided, shift, n_guarded, behind = _update(ps, model, pr, p, grad, u_n, dt, dt_p, released, carried)
    return _report(ps, model, pr, grad, solve_info, released, n_collided, shift, n_guarded, behind)


def _predict(ps: ParticleSet, model: Model, dt_p: float, timer: StageTimer) -> _Projection:
    """Steps 1-3: u*, r*, rho*, the wet/dry walls, div u* and the free surface."""
    nf = ps.n_fluid
    volume = ps.m / model.rho0
    st, u_star, _ = model.predictor.predict(ps, model.constants, volume, dt_p, timer)
    with timer("operators"):
        rho_star = kernel_sum(st, ps.m, nf)
        dry = model.boundary.dry(st, ps, model.n0)
        u_div = model.boundary.divergence_velocity(st, ps, u_star, model.gravity, dt_p, dry)
        # dry walls count as air: no neighbours in the divergence (a surge running over a dry,
        # resting bed would otherwise read the bed as a velocity jump), nor for the detector
        # (the toe of a surge over a dry bed is a surface particle)
        st_dry = model.boundary.pressure_stencil(st, ps, dry)
        div_u = model.source.divergence(st_dry, u_div, nf)
    with timer("free_surface"):
        surface = model.surface.detect(st_dry, nf, model.n0)
    # the PPE and the pressure gradient see dry walls as air too
    return _Projection(st, st_dry, u_star, rho_star, div_u, surface, dry)


def _assemble(ps: ParticleSet, model: Model, pr: _Projection, dt_p: float):
    """Step 4's system: Dirichlet rows (surface, dry walls), eq. (11)'s source, the boundary model's wall
    rows; the carried tension release imposed. Returns (A, b, dirichlet, degenerate, truncated, wall)."""
    nf, nu_ = ps.n_fluid, ps.n_unknowns
    dirichlet = np.concatenate([pr.surface.flags, pr.dry])
    p_dirichlet = np.zeros(nu_)
    p_dirichlet[:nf] = model.surface.dirichlet(pr.surface, ps.grad_p[:nf])
    source = np.zeros(nu_)
    truncated = near_surface(pr.st, pr.surface.flags)
    source[:nf] = model.source(pr.div_u, pr.rho_star, dt_p, truncated)
    wall = model.boundary.terms(ps, model.gravity, model.rho0)
    A, b, degenerate = model.pressure.assemble(pr.st_p, ps.kind, ps.owner, dirichlet, p_dirichlet, source,
                                               ps.normal, wall, nu_, truncated)
    return A, b, dirichlet, degenerate, truncated, wall


def _pressure(ps: ParticleSet, model: Model, pr: _Projection, dt_p: float, timer: StageTimer):
    """Steps 4-5: assemble and solve the PPE with the tension release; the pressure field (dummies
    filled) and its gradient. Returns (p, gradient operator, released, carried, (report, solves, its))."""
    nf = ps.n_fluid
    with timer("ppe_assembly"):
        A, b, dirichlet, degenerate, truncated, wall = _assemble(ps, model, pr, dt_p)
        # fluid next to the surface that may be released from tension (isph.solver.tension)
        candidates = truncated & ~dirichlet[:nf]
        diag = 1.0 / (model.h * model.h)
        released = model.tension.start(A, b, candidates, ps.released, diag)
    n_fixed = int(np.count_nonzero(dirichlet | degenerate))
    n_degenerate = int(np.count_nonzero(degenerate))

    def solve(A, b, x0):
        return model.pressure.solve(A, b, x0, n_fixed + int(np.count_nonzero(released)), n_degenerate, nf)

    with timer("ppe_solve"):
        model.pressure.new_step()
        p_unk, report = solve(A, b, ps.p[:ps.n_unknowns])
        # no tension next to the surface: the passes of the tension release (isph.solver.tension)
        p_unk, released, more, more_its, last = model.tension.apply(A, b, p_unk, candidates, released, diag, solve)
    solve_info = (last or report, 1 + more, report.iterations + more_its)
    carried = model.tension.finish(released, p_unk)
    with timer("operators"):
        p = np.empty(ps.n)
        p[:ps.n_unknowns] = p_unk
        model.boundary.fill_dummy_pressure(p, ps, wall.offset)
        grad = model.scheme.prepare(pr.st_p, nf)
    pr.dirichlet = dirichlet
    return p, grad, released, carried, solve_info


def _update(ps: ParticleSet, model: Model, pr: _Projection, p, grad, u_n, dt: float, dt_p: float, released,
            carried):
    """Steps 6-7: correction, collisions, positions, shifting, the wall guard; the new state stored."""
    nf = ps.n_fluid
    grad_p = grad.gradient(p)
    if dt_p == dt:
        u_new = pr.u_star[:nf] - (dt / model.rho0) * grad_p
    else:  # a shortened step: the full step's accelerations, over dt
        u_new = u_n + (dt / dt_p) * (pr.u_star[:nf] - u_n) - (dt / model.rho0) * grad_p
    n_collided = model.collisions.apply(pr.st_p, u_new, nf, pr.dirichlet[:nf] | released)
    ps.x[:nf] += 0.5 * (u_n + u_new) * dt
    ps.u[:nf] = u_new
    shift = model.shifting.shift(pr.st, ps, pr.surface.flags, grad, dt)
    n_guarded, behind = model.boundary.keep_off(pr.st, ps)
    ps.p[:] = p
    ps.rho[:nf] = pr.rho_star
    ps.grad_p[:nf] = grad_p
    ps.free_surface[:] = False
    ps.free_surface[:nf] = pr.surface.flags
    ps.released[:] = False
    ps.released[:nf] = carried
    return n_collided, shift, n_guarded, behind


def _report(ps: ParticleSet, model: Model, pr: _Projection, grad, solve_info, released, n_collided, shift,
            n_guarded, behind) -> StepReport:
    nf = ps.n_fluid
    report, n_solves, n_iterations = solve_info
    speeds = np.sqrt((ps.u[:nf] ** 2).sum(axis=1))
    speed = float(speeds.max()) if nf else 0.0
    body = np.diff(pr.st.neighbours.offsets[:nf + 1]) > SPRAY_NEIGHBOURS  # the count includes the particle itself
    speed_body = float(speeds[body].max()) if body.any() else 0.0
    return StepReport(report, int(np.count_nonzero(pr.surface.flags)), grad.n_fallback, n_guarded, speed, n_solves,
                      n_iterations, speed_body, behind, int(np.count_nonzero(released)), n_collided, shift[0],
                      shift[1])
