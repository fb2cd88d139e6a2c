"""The prediction of a step, eqs. (3)-(5) with the viscous term (14), keyed by ``solver.viscous_positions``
(docs/method.md §2.5; docs/plugins.md).

A predictor returns the stencil at r* (the step's one neighbour list for the PPE and the
operators after it; rows for the fluid and wall particles, the unknowns: dummy particles are
neighbours only and their rows are empty), u* and r*:

* ``intermediate`` (default): eq. (14) on the neighbour list at r* = r_n + (u_n + g dt) dt, one search per
  step; r* then gets the viscous part of the displacement;
* ``current``: eq. (14) at r_n, as the paper orders the step (a second neighbour search).
"""

from __future__ import annotations

import numpy as np

from ..operators import Stencil
from ..operators.sums import viscous_acceleration
from ..registry import Registry


class Predictor:
    """Interface: ``predict(ps, c, volume, dt, timer) -> (stencil at r*, u*, r*)``."""

    name = ""

    def predict(self, ps, c, volume: np.ndarray, dt: float, timer) -> tuple[Stencil, np.ndarray, np.ndarray]:
        raise NotImplementedError


class IntermediatePositions(Predictor):
    """Eq. (14) on the neighbour list at r* = r_n + (u_n + g dt) dt."""

    def predict(self, ps, c, volume, dt, timer):
        nf = ps.n_fluid
        u_n = ps.u[:nf]
        u_star = ps.u.copy()
        x_star = ps.x.copy()
        x_star[:nf] += (u_n + c.gravity[None, :] * dt) * dt
        with timer("neighbours"):
            st = Stencil.build(x_star, volume, c.h, c.kernel, ps.n_unknowns)
        with timer("operators"):
            visc = viscous_acceleration(st, ps.u, c.nu, nf)
            u_star[:nf] = u_n + (c.gravity[None, :] + visc) * dt
            x_star[:nf] += visc * dt * dt
        return st, u_star, x_star


class CurrentPositions(Predictor):
    """Eq. (14) at r_n, then the neighbour list at r* = r_n + u* dt."""

    def predict(self, ps, c, volume, dt, timer):
        nf = ps.n_fluid
        u_n = ps.u[:nf]
        u_star = ps.u.copy()
        x_star = ps.x.copy()
        with timer("neighbours"):
            st_n = Stencil.build(ps.x, volume, c.h, c.kernel, ps.n_unknowns)
        with timer("operators"):
            visc = viscous_acceleration(st_n, ps.u, c.nu, nf)
            u_star[:nf] = u_n + (c.gravity[None, :] + visc) * dt
            x_star[:nf] += u_star[:nf] * dt
        with timer("neighbours"):
            st = Stencil.build(x_star, volume, c.h, c.kernel, ps.n_unknowns)
        return st, u_star, x_star


#: ``solver.viscous_positions``
PREDICTORS = Registry("viscous-term position", "solver.viscous_positions")
PREDICTORS.add("intermediate", IntermediatePositions)
PREDICTORS.add("current", CurrentPositions)
