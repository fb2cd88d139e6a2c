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
from dataclasses import dataclass, field

import numpy as np

from ..operators import GradientScheme, Stencil, get_scheme
from ..operators.sums import consistent_divergence, divergence, kernel_sum, viscous_acceleration
from ..sph.kernels import Kernel, get_kernel
from ..sph.particles import ParticleSet
from .collisions import collide
from .free_surface import make_detector, near_surface, reference_number_density, surface_pressure
from .pressure import PressureSolver, SolveReport
from .shifting import shift_particles
from .tension import TensionRelease
from .walls import (
    divergence_velocity,
    dry_walls,
    dummy_pressure_offset,
    fill_dummy_pressure,
    keep_off_walls,
    pressure_stencil,
    wall_fluid_reference,
    wall_neumann_rhs,
)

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


@dataclass
class Model:
    """Everything a step needs besides the particles: constants and the chosen strategies."""

    rho0: float
    nu: float
    gravity: np.ndarray
    dx: float
    h: float
    kernel: Kernel
    scheme: GradientScheme
    detector: object
    pressure: PressureSolver
    alpha: float
    blend: str
    surface_pressure: str = "extrapolated"
    density_invariance: str = "interior"
    wet_fraction: float = 0.5
    wall_clearance: float = 0.25
    divergence_velocity: str = "free_slip"
    wall_pressure: str = "extrapolated"
    shifting: bool = True
    shifting_coefficient: float = 2.0
    max_shift: float = 0.2
    shifting_speed: str = "max"
    shifting_velocity_correction: bool = False
    collisions: bool = True
    tension_passes: int = 2
    tension_release: str = "carry"
    divergence: str = "sph"
    tension_tolerance: float = 1.0  # rho0 |g| dx
    viscous_positions: str = "intermediate"
    collision_distance: float = 0.8
    collision_interior_distance: float = 0.5
    restitution: float = 0.2
    n0: float = field(init=False)
    rho_ref: float = field(init=False)
    wall_fluid_reference: float = field(init=False)
    tension: TensionRelease = field(init=False)

    def __post_init__(self):
        self.gravity = np.asarray(self.gravity, dtype=np.float64)
        self.n0 = reference_number_density(self.kernel, self.dx, self.h)
        self.rho_ref = self.rho0 * self.dx * self.dx * self.n0
        self.wall_fluid_reference = wall_fluid_reference(self.kernel, self.dx, self.h)
        self.tension = TensionRelease(self.tension_release, self.tension_passes, self.tension_tolerance * self.rho0
                                      * float(np.linalg.norm(self.gravity)) * self.dx)

    @classmethod
    def from_case(cls, case) -> "Model":
        res, sol = case.resolution, case.solver
        fs, ppe = sol.free_surface, sol.ppe
        return cls(
            rho0=case.physics.rho0, nu=case.physics.nu, gravity=np.array(case.physics.gravity),
            dx=res.dx, h=res.dx * res.h_over_dx, kernel=get_kernel(res.kernel), scheme=get_scheme(sol.scheme),
            detector=make_detector(fs.detector, fs.beta1, fs.beta2, fs.a_f, fs.d_c),
            pressure=PressureSolver(ppe.rtol, ppe.max_iterations, ppe.solver, ppe.preconditioner, ppe.laplacian,
                                    ppe.amg_reuse, sol.walls.pressure, ppe.backend, ppe.amg, ppe.smoothing_sweeps),
            alpha=ppe.alpha, blend=ppe.blend, surface_pressure=fs.pressure,
            density_invariance=ppe.density_invariance, wet_fraction=sol.walls.wet_fraction,
            wall_clearance=sol.walls.clearance, wall_pressure=sol.walls.pressure,
            divergence_velocity=sol.walls.divergence_velocity,
            shifting=sol.shifting.enabled,
            shifting_coefficient=sol.shifting.coefficient, max_shift=sol.shifting.max_shift,
            shifting_speed=sol.shifting.speed, shifting_velocity_correction=sol.shifting.velocity_correction,
            collisions=sol.collisions.enabled,
            collision_distance=sol.collisions.distance, tension_passes=fs.tension_passes,
            collision_interior_distance=sol.collisions.interior_distance,
            tension_release=fs.tension_release, tension_tolerance=fs.tension_tolerance, divergence=ppe.divergence,
            restitution=sol.collisions.restitution, viscous_positions=sol.viscous_positions,
        )

    def ppe_source(self, div_u: np.ndarray, rho_star: np.ndarray, dt: float, truncated: np.ndarray) -> np.ndarray:
        """Right side of eq. (11): blended divergence-free and density-invariance sources.

        With ``density_invariance="interior"`` the density-invariance term is left out where
        the kernel support is ``truncated`` by the free surface (see free_surface.near_surface).
        """
        df = self.rho0 * div_u / dt
        di = self.rho0 * (1.0 - rho_star / self.rho_ref) / (dt * dt)
        if self.density_invariance == "interior":
            di = np.where(truncated, 0.0, di)
        w_df = 1.0 - self.alpha if self.blend == "convex" else 1.0
        return w_df * df + self.alpha * di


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
    nf, nu_ = ps.n_fluid, ps.n_unknowns
    volume = ps.m / model.rho0
    u_n = ps.u[:nf].copy()
    u_star = ps.u.copy()
    x_star = ps.x.copy()
    if model.viscous_positions == "current":  # eq. (14) at r_n, as the paper orders the step
        with timer("neighbours"):
            st_n = Stencil.build(ps.x, volume, model.h, model.kernel)
        with timer("operators"):
            visc = viscous_acceleration(st_n, ps.u, model.nu, nf)
            u_star[:nf] = u_n + (model.gravity[None, :] + visc) * dt_p
            x_star[:nf] += u_star[:nf] * dt_p
        with timer("neighbours"):
            st = Stencil.build(x_star, volume, model.h, model.kernel)
    else:  # eq. (14) on the neighbour list at r* = r_n + (u_n + g dt) dt: one search per step
        x_star[:nf] += (u_n + model.gravity[None, :] * dt_p) * dt_p
        with timer("neighbours"):
            st = Stencil.build(x_star, volume, model.h, model.kernel)
        with timer("operators"):
            visc = viscous_acceleration(st, ps.u, model.nu, nf)
            u_star[:nf] = u_n + (model.gravity[None, :] + visc) * dt_p
            x_star[:nf] += visc * dt_p * dt_p
    with timer("operators"):
        rho_star = kernel_sum(st, ps.m, nf)
        dry = dry_walls(st, ps, model.wall_fluid_reference, model.wet_fraction, model.n0)
        u_div = divergence_velocity(st, ps, u_star, model.gravity, dt_p, model.divergence_velocity, dry)
        # dry walls count as air: no neighbours in the divergence (a surge running over a dry,
        # resting bed would otherwise read the bed as a velocity jump), nor for the detector
        # (the toe of a surge over a dry bed is a surface particle)
        st_dry = pressure_stencil(st, ps, dry)
        div_u = consistent_divergence(st_dry, u_div, nf)[0] if model.divergence == "consistent" else \
            divergence(st_dry, u_div, nf)
    with timer("free_surface"):
        surface = model.detector.detect(st_dry, nf, model.n0, model.dx)
    st_p = st_dry  # the PPE and the pressure gradient see dry walls as air too
    with timer("ppe_assembly"):
        dirichlet = np.concatenate([surface.flags, dry])
        p_dirichlet = np.zeros(nu_)
        p_dirichlet[:nf] = surface_pressure(surface, ps.grad_p[:nf], model.dx, model.surface_pressure,
                                              model.rho0 * float(np.linalg.norm(model.gravity)) * model.dx)
        source = np.zeros(nu_)
        truncated = near_surface(st, surface.flags)
        source[:nf] = model.ppe_source(div_u, rho_star, dt_p, truncated)
        wall_rhs = np.zeros(nu_)
        wall_rhs[nf:] = wall_neumann_rhs(ps, model.gravity, model.rho0)
        offset = dummy_pressure_offset(ps, model.gravity, model.rho0)
        wall_force = np.zeros((nu_, 2))
        wall_force[nf:] = model.rho0 * (model.gravity[None, :] - ps.a_wall[ps.wall])
        A, b, degenerate = model.pressure.assemble(st_p, ps.kind, ps.owner, dirichlet, p_dirichlet, source,
                                                   ps.normal, wall_rhs, offset, nu_, truncated, wall_force)
        # fluid next to the surface that may be released from tension (isph.solver.tension)
        candidates = truncated & ~dirichlet[:nf]
        diag = 1.0 / (model.h * model.h)
        released = model.tension.start(A, b, candidates, ps.released, diag)
    n_fixed = int(np.count_nonzero(dirichlet | degenerate))
    n_degenerate = int(np.count_nonzero(degenerate))

    def solve(A, b, x0):
        return model.pressure.solve(A, b, x0, n_fixed + int(np.count_nonzero(released)), n_degenerate)

    with timer("ppe_solve"):
        model.pressure.new_step()
        p_unk, report = solve(A, b, ps.p[:nu_])
        # no tension next to the surface: the passes of the tension release (isph.solver.tension)
        p_unk, released, more, more_its, last = model.tension.apply(A, b, p_unk, candidates, released, diag, solve)
    n_solves, n_iterations = 1 + more, report.iterations + more_its
    report = last or report
    carried = model.tension.finish(released, p_unk)
    with timer("operators"):
        p = np.empty(ps.n)
        p[:nu_] = p_unk
        fill_dummy_pressure(p, ps, offset)
        grad = model.scheme.prepare(st_p, nf)
        grad_p = grad.gradient(p)
        if dt_p == dt:
            u_new = u_star[:nf] - (dt / model.rho0) * grad_p
        else:  # a shortened step: the full step's accelerations, over dt
            u_new = u_n + (dt / dt_p) * (u_star[:nf] - u_n) - (dt / model.rho0) * grad_p
        n_collided = 0
        if model.collisions:
            n_collided = collide(st_p, u_new, nf, model.dx, model.collision_distance, model.restitution,
                                 dirichlet[:nf] | released, model.collision_interior_distance)
        ps.x[:nf] += 0.5 * (u_n + u_new) * dt
        ps.u[:nf] = u_new
        shift_max = shift_mean = 0.0
        if model.shifting:
            shift_max, shift_mean = shift_particles(st, ps.x, ps.u, surface.flags, grad, dt, model.dx,
                                                    model.shifting_coefficient, model.max_shift,
                                                    model.shifting_speed, model.shifting_velocity_correction)
        n_guarded, behind = keep_off_walls(st, ps, model.dx, model.wall_clearance * model.dx)
        ps.p[:] = p
        ps.rho[:nf] = rho_star
        ps.grad_p[:nf] = grad_p
        ps.free_surface[:] = False
        ps.free_surface[:nf] = surface.flags
        ps.released[:] = False
        ps.released[:nf] = carried
    speeds = np.sqrt((ps.u[:nf] ** 2).sum(axis=1))
    speed = float(speeds.max()) if nf else 0.0
    body = np.diff(st.neighbours.offsets[:nf + 1]) > SPRAY_NEIGHBOURS  # the count includes the particle itself
    speed_body = float(speeds[body].max()) if body.any() else 0.0
    return StepReport(report, int(np.count_nonzero(surface.flags)), grad.n_fallback, n_guarded, speed, n_solves,
                      n_iterations, speed_body, behind, int(np.count_nonzero(released)), n_collided, shift_max,
                      shift_mean)
