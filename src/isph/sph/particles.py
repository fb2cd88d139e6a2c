"""The particle set: a structure of arrays, fluid first, then wall, then dummy particles.

Field names are fixed across the package: ``x`` (N, 2) positions (m), ``u`` (N, 2)
velocities (m/s), ``p`` (N,) pressure (Pa), ``rho`` (N,) density (kg/m^3), ``m`` (N,)
mass per unit width (kg/m), ``kind`` (N,) :class:`Kind`. Wall particles carry a unit
normal ``normal`` pointing into the fluid, the wall's acceleration ``a_wall`` and the
index ``wall_id`` of the polyline they belong to. Each dummy particle records
``owner``, the wall particle whose pressure it extrapolates (docs/method.md §6.5). ``grad_p``
holds the last pressure gradient of each fluid particle, ``free_surface`` its last flag and
``released`` whether the tension release held it at p = 0 in the last step (isph.solver.tension).
``id`` is a particle's stable number, given once when the set is built (0 .. n-1 in storage
order) and kept through removals and checkpoints: it identifies a particle across snapshots.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np


class Kind(IntEnum):
    """Particle kinds, in storage order."""

    FLUID = 0
    WALL = 1
    DUMMY = 2


@dataclass
class ParticleSet:
    """All particles of a simulation. Arrays are contiguous float64 (int for indices)."""

    x: np.ndarray
    u: np.ndarray
    p: np.ndarray
    rho: np.ndarray
    m: np.ndarray
    kind: np.ndarray
    normal: np.ndarray
    a_wall: np.ndarray
    wall_id: np.ndarray
    owner: np.ndarray
    n_fluid: int
    n_wall: int
    free_surface: np.ndarray = field(default=None)  # type: ignore[assignment]
    grad_p: np.ndarray = field(default=None)  # type: ignore[assignment]
    released: np.ndarray = field(default=None)  # type: ignore[assignment]
    id: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        if self.free_surface is None:
            self.free_surface = np.zeros(self.n, dtype=np.bool_)
        if self.grad_p is None:
            self.grad_p = np.zeros((self.n, 2))
        if self.released is None:
            self.released = np.zeros(self.n, dtype=np.bool_)
        if self.id is None:
            self.id = np.arange(self.n, dtype=np.int64)

    @property
    def n(self) -> int:
        return self.x.shape[0]

    @property
    def n_dummy(self) -> int:
        return self.n - self.n_fluid - self.n_wall

    @property
    def n_unknowns(self) -> int:
        """Fluid and wall particles: the pressure unknowns of the PPE."""
        return self.n_fluid + self.n_wall

    @property
    def fluid(self) -> slice:
        return slice(0, self.n_fluid)

    @property
    def wall(self) -> slice:
        return slice(self.n_fluid, self.n_fluid + self.n_wall)

    @property
    def dummy(self) -> slice:
        return slice(self.n_fluid + self.n_wall, self.n)

    @property
    def boundary(self) -> slice:
        """Wall and dummy particles."""
        return slice(self.n_fluid, self.n)

    @classmethod
    def assemble(
        cls,
        fluid_x: np.ndarray,
        fluid_u: np.ndarray,
        fluid_p: np.ndarray,
        wall_x: np.ndarray,
        wall_normal: np.ndarray,
        wall_id: np.ndarray,
        dummy_x: np.ndarray,
        dummy_owner: np.ndarray,
        mass: float,
        rho0: float,
    ) -> "ParticleSet":
        """Concatenate fluid, wall and dummy particles. ``dummy_owner`` indexes ``wall_x``."""
        nf, nw, nd = len(fluid_x), len(wall_x), len(dummy_x)
        n = nf + nw + nd
        x = np.concatenate([fluid_x, wall_x, dummy_x]).reshape(n, 2).astype(np.float64)
        u = np.zeros((n, 2))
        u[:nf] = fluid_u
        p = np.zeros(n)
        p[:nf] = fluid_p
        kind = np.concatenate([np.full(nf, Kind.FLUID), np.full(nw, Kind.WALL),
                               np.full(nd, Kind.DUMMY)]).astype(np.int8)
        normal = np.zeros((n, 2))
        normal[nf:nf + nw] = wall_normal
        wid = np.full(n, -1, dtype=np.int64)
        wid[nf:nf + nw] = wall_id
        owner = np.full(n, -1, dtype=np.int64)
        owner[nf + nw:] = np.asarray(dummy_owner, dtype=np.int64) + nf
        wid[nf + nw:] = wid[owner[nf + nw:]] if nd else wid[nf + nw:]
        normal[nf + nw:] = normal[owner[nf + nw:]] if nd else normal[nf + nw:]
        return cls(
            x=x, u=u, p=p, rho=np.full(n, float(rho0)), m=np.full(n, float(mass)), kind=kind,
            normal=normal, a_wall=np.zeros((n, 2)), wall_id=wid, owner=owner, n_fluid=nf, n_wall=nw,
        )

    def without_fluid(self, drop: np.ndarray) -> "ParticleSet":
        """A copy without the fluid particles where ``drop`` (n_fluid,) is true; the boundary
        particles keep their order (their indices shift down, owners follow); every particle keeps its id."""
        k = int(np.count_nonzero(drop))
        keep = np.concatenate([~np.asarray(drop, dtype=bool), np.ones(self.n - self.n_fluid, dtype=bool)])
        owner = self.owner[keep].copy()
        owner[owner >= 0] -= k
        return ParticleSet(
            x=self.x[keep], u=self.u[keep], p=self.p[keep], rho=self.rho[keep], m=self.m[keep],
            kind=self.kind[keep], normal=self.normal[keep], a_wall=self.a_wall[keep], wall_id=self.wall_id[keep],
            owner=owner, n_fluid=self.n_fluid - k, n_wall=self.n_wall, free_surface=self.free_surface[keep],
            grad_p=self.grad_p[keep], released=self.released[keep], id=self.id[keep],
        )
