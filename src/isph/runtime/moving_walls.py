"""Moving walls: rigid translation of a wall's particles (wall and dummy) by a prescribed
motion law (docs/method.md §6.7; laws in :mod:`isph.setup.motion`).

Within the projection step of t_n -> t_{n+1} (docs/method.md §2.5, item 1) a moving wall

* stands at its position at t_{n+1} for the neighbour search, the PPE and the gradient;
* keeps its velocity u_b^n = xi'(t_n) e during the step: the no-slip velocity of the viscous
  term (14) and the u_b^n + g dt of the divergence (13) (docs/method.md §6.4, rule 1);
* carries a_w = (u_b^{n+1} - u_b^n) / dt in the Neumann condition (16) and the dummy
  extrapolation (5.5). This discrete acceleration (not xi'' at one instant) makes rule 1
  exact: (rho/dt) n . (u*_b - u_b^{n+1}) = rho n . (g - a_w), so the divergence source and
  the wall row agree for any dt. It differs from xi''(t_n + dt/2) by O(dt^2);
* ends the step with u_b^{n+1} = xi'(t_{n+1}) e.

Positions are set from the initial ones, x0 + xi(t) e, never accumulated: a resumed run
puts the wall where an uninterrupted one has it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..setup.config import Case, CaseError
from ..setup.motion import MotionError, motion_law
from ..sph.particles import ParticleSet


@dataclass(frozen=True)
class _MovingWall:
    name: str
    law: object
    direction: np.ndarray
    start: float
    members: np.ndarray  # boundary-relative indices (index - n_fluid) of its wall and dummy particles
    x0: np.ndarray       # their positions at rest

    def displacement(self, t: float) -> float:
        return self.law.displacement(t - self.start)

    def velocity(self, t: float) -> float:
        return self.law.velocity(t - self.start)


class WallMotion:
    """The moving walls of a case; :meth:`before_step` / :meth:`after_step` bracket each step."""

    def __init__(self, case: Case, initial: ParticleSet):
        g = math.hypot(*case.physics.gravity)
        self.walls: list[_MovingWall] = []
        errors = []
        b = initial.boundary
        wid = initial.wall_id[b]
        for i, w in enumerate(case.walls):
            try:
                law = motion_law(w.motion, g)
            except MotionError as exc:
                errors.append(f"walls[{i}] ({w.name}).motion: {exc}")
                continue
            if law is None:
                continue
            e = np.asarray(w.motion.direction, dtype=float)
            members = np.flatnonzero(wid == i)
            self.walls.append(_MovingWall(w.name, law, e / np.linalg.norm(e), w.motion.start, members,
                                          initial.x[b][members].copy()))
        if errors:
            raise CaseError(errors)

    def __bool__(self) -> bool:
        return bool(self.walls)

    def place(self, ps: ParticleSet, t: float) -> None:
        """Put every moving wall at its position and velocity of time t (a = 0)."""
        nf = ps.n_fluid
        for w in self.walls:
            idx = w.members + nf
            ps.x[idx] = w.x0 + w.displacement(t) * w.direction
            ps.u[idx] = w.velocity(t) * w.direction
            ps.a_wall[idx] = 0.0

    def before_step(self, ps: ParticleSet, t: float, dt: float) -> None:
        """Walls to their t + dt positions, velocity u_b(t), acceleration (u_b(t+dt) - u_b(t)) / dt."""
        nf = ps.n_fluid
        for w in self.walls:
            idx = w.members + nf
            v0, v1 = w.velocity(t), w.velocity(t + dt)
            ps.x[idx] = w.x0 + w.displacement(t + dt) * w.direction
            ps.u[idx] = v0 * w.direction
            ps.a_wall[idx] = (v1 - v0) / dt * w.direction

    def after_step(self, ps: ParticleSet, t_new: float) -> None:
        """Walls take their velocity of the new time (positions already there)."""
        nf = ps.n_fluid
        for w in self.walls:
            ps.u[w.members + nf] = w.velocity(t_new) * w.direction
