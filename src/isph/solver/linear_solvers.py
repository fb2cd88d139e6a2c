"""Linear solvers of the PPE behind one interface, keyed by ``solver.ppe.backend``.

A solver takes the assembled system A p = b and a warm start and returns the pressure and
what it did (:class:`LinearSolveStats`). It may keep state between time steps (an AMG
hierarchy); ``state()`` / ``restore()`` let a checkpoint rebuild that state exactly, so a
resumed run stays bitwise identical.

* ``compiled`` (default): BiCGStab preconditioned by one AMG V-cycle, the whole iteration in
  one Numba call (:mod:`isph.solver.amg`); the hierarchy (``solver.ppe.amg``) is built by pyamg and
  kept while it stays good; the warm start is first relaxed where its residual is largest
  (``solver.ppe.local_sweeps``); the V-cycle smooths, and the hierarchy is built from, the matrix with
  its weak couplings lumped onto the diagonal (``solver.ppe.smoothing_lump``, :func:`amg.lumped`).
* ``scipy``: scipy's BiCGStab or GMRES (``solver.ppe.solver``) with pyamg's own V-cycle as
  preconditioner (or none), the reference implementation.
* ``direct``: SuperLU (small cases only).

Hierarchy reuse (both AMG back-ends): a hierarchy is rebuilt before the next solve when it is
``reuse_steps`` steps old, when the iterations its solves needed beyond ``n_fresh`` (the count of
its first solve) add up to ``REBUILD_COST`` (what a rebuild costs, in iterations), or when one solve
needed more than ``1.5 n_fresh + 2``; and at once when a solve with a kept hierarchy failed (that
solve is then repeated with a fresh one). The rule counts iterations, not seconds, so that a run
gives the same bits every time (and after a resume).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..registry import Registry
from . import amg

#: a Ruge-Stuben set-up with its LU costs about 8-10 BiCGStab iterations of the same matrix (23 ms
#: against 2.4 ms at 7.8k unknowns, 0.2 s against 25 ms at 87k; docs/solver-notes.md)
REBUILD_COST = 8


@dataclass(frozen=True)
class LinearSolveStats:
    iterations: int
    residual: float  # relative residual ||b - A x|| / ||b||
    setup_seconds: float
    solve_seconds: float
    rebuilt: bool  # a fresh AMG hierarchy was built for this solve


class _KeptHierarchy:
    """An AMG hierarchy kept across steps, with the bookkeeping of the reuse rule."""

    def __init__(self, method: str, reuse_steps: int, build: Callable):
        self.method = method
        self.reuse_steps = reuse_steps
        self._build = build
        self.hierarchy = None
        self.source = None  # the matrix it was built from (for checkpoints)
        self.age = 0
        self.fresh_iterations: int | None = None
        self.excess = 0  # iterations beyond fresh_iterations, summed over its solves
        self.stale = False  # set when its solves got slow: rebuild before the next one

    def new_step(self) -> None:
        if self.hierarchy is not None:
            self.age += 1

    def get(self, A: sp.csr_matrix, fresh: bool):
        """(hierarchy, built now?) for a solve of A."""
        h = self.hierarchy
        if fresh or h is None or self.stale or self.size != A.shape[0] or self.age >= self.reuse_steps:
            A = A.copy()
            A.sum_duplicates()  # the AMG set-up needs a canonical matrix
            self.hierarchy, self.source, self.age, self.fresh_iterations = self._build(A), A, 0, None
            self.excess, self.stale = 0, False
            return self.hierarchy, True
        return h, False

    @property
    def size(self) -> int:
        return -1 if self.source is None else self.source.shape[0]

    def record(self, iterations: int, fresh: bool) -> None:
        if fresh or self.fresh_iterations is None:
            self.fresh_iterations = iterations
            return
        self.excess += max(0, iterations - self.fresh_iterations)
        if iterations > 1.5 * self.fresh_iterations + 2 or self.excess >= REBUILD_COST:
            self.stale = True

    def drop(self) -> None:
        self.hierarchy = self.source = None

    def state(self) -> dict | None:
        if self.hierarchy is None:
            return None
        return {"matrix": self.source, "age": int(self.age), "iterations": self.fresh_iterations,
                "excess": int(self.excess), "stale": bool(self.stale)}

    def restore(self, state: dict | None) -> None:
        if state is None or state.get("matrix") is None:
            self.drop()
            return
        A = state["matrix"]
        self.hierarchy, self.source = self._build(A), A
        self.age, self.fresh_iterations = int(state["age"]), state["iterations"]
        self.excess = int(state.get("excess", 0))
        self.stale = bool(state.get("stale", False))


class LinearSolver:
    """Interface: ``solve(A, b, x0) -> (x, LinearSolveStats)``; ``new_step``, ``state``, ``restore``."""

    name = ""

    def __init__(self, rtol: float, max_iterations: int, **_):
        self.rtol = rtol
        self.max_iterations = max_iterations

    def new_step(self) -> None:
        pass

    def state(self) -> dict | None:
        return None

    def restore(self, state: dict | None) -> None:
        pass

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray,
              wall_rows_from: int | None = None) -> tuple[np.ndarray, LinearSolveStats]:
        """Solve A x = b from x0. ``wall_rows_from``: the first row of the wall particles (they follow the
        fluid's), which the compiled V-cycle sweeps once more at its end; the other solvers ignore it."""
        raise NotImplementedError


class _AMGSolver(LinearSolver):
    """Shared reuse logic: solve with the kept hierarchy, retry once with a fresh one."""

    def __init__(self, rtol, max_iterations, amg_method="ruge_stuben", reuse_steps=10, **kw):
        super().__init__(rtol, max_iterations)
        self.kept = _KeptHierarchy(amg_method, reuse_steps, self._build)

    def new_step(self) -> None:
        self.kept.new_step()

    def state(self):
        return self.kept.state()

    def restore(self, state):
        self.kept.restore(state)

    def solve(self, A, b, x0, wall_rows_from=None):
        bnorm = float(np.linalg.norm(b))
        for attempt in (False, True):
            t0 = time.perf_counter()
            h, fresh = self.kept.get(A, fresh=attempt)
            t1 = time.perf_counter()
            x, its, res = self._iterate(A, b, x0, h, bnorm, wall_rows_from)
            t2 = time.perf_counter()
            ok = np.isfinite(res) and res <= 10.0 * self.rtol
            if ok or fresh:
                self.kept.record(its, fresh)
                return x, LinearSolveStats(its, res, t1 - t0, t2 - t1, fresh)
            self.kept.drop()  # a kept hierarchy failed: solve again with a fresh one
        raise AssertionError("unreachable")

    def _build(self, A):
        raise NotImplementedError

    def _iterate(self, A, b, x0, h, bnorm, wall_rows_from):
        raise NotImplementedError


class CompiledAMGSolver(_AMGSolver):
    """BiCGStab + V-cycle compiled in one Numba call (:mod:`isph.solver.amg`)."""

    name = "compiled"
    #: the Krylov methods it runs (compiled with the V-cycle)
    krylov_methods = ("bicgstab",)

    def __init__(self, rtol, max_iterations, amg_method="ruge_stuben", reuse_steps=10, sweeps=1,
                 wall_sweep="beside_walls", local_sweeps=0, lump=0.0, **kw):
        super().__init__(rtol, max_iterations, amg_method, reuse_steps)
        self.sweeps = sweeps
        self.beside_walls = amg.WALL_SWEEPS.get(wall_sweep)
        self.local_sweeps = local_sweeps
        self.lump = lump

    def _build(self, A):
        return amg.Hierarchy.from_matrix(amg.lumped(A, self.lump), self.kept.method)

    def _iterate(self, A, b, x0, h, bnorm, wall_rows_from):
        return amg.bicgstab_amg(A, b, x0, h, self.rtol, self.max_iterations, self.sweeps, wall_rows_from,
                                self.beside_walls, self.local_sweeps, self.lump)


class ScipyAMGSolver(_AMGSolver):
    """scipy's BiCGStab or GMRES with pyamg's V-cycle (the fine level of a kept hierarchy is its
    own, old matrix: pyamg's cycle has no way to swap it)."""

    name = "scipy"

    def __init__(self, rtol, max_iterations, amg_method="ruge_stuben", reuse_steps=10, krylov="bicgstab", **kw):
        super().__init__(rtol, max_iterations, amg_method, reuse_steps)
        self.krylov = KRYLOV_METHODS.get(krylov)

    def _build(self, A):
        return amg.build_pyamg(A, self.kept.method)

    def _iterate(self, A, b, x0, h, bnorm, wall_rows_from):
        return self.krylov.run(A, b, x0, h.aspreconditioner(cycle="V"), self.rtol, self.max_iterations, bnorm)


class ScipyPlainSolver(LinearSolver):
    """scipy's Krylov method without a preconditioner (``preconditioner = "none"``)."""

    name = "scipy_plain"

    def __init__(self, rtol, max_iterations, krylov="bicgstab", **kw):
        super().__init__(rtol, max_iterations)
        self.krylov = KRYLOV_METHODS.get(krylov)

    def solve(self, A, b, x0, wall_rows_from=None):
        t0 = time.perf_counter()
        x, its, res = self.krylov.run(A, b, x0, None, self.rtol, self.max_iterations, float(np.linalg.norm(b)))
        return x, LinearSolveStats(its, res, 0.0, time.perf_counter() - t0, False)


class DirectSolver(LinearSolver):
    """SuperLU (small cases only)."""

    name = "direct"

    def solve(self, A, b, x0, wall_rows_from=None):
        t0 = time.perf_counter()
        x = spla.spsolve(A.tocsc(), b)
        t1 = time.perf_counter()
        res = float(np.linalg.norm(b - A @ x)) / max(float(np.linalg.norm(b)), 1e-300)
        return x, LinearSolveStats(1, res, t1 - t0, 0.0, False)


class ScipyKrylov:
    """scipy's Krylov method ``function`` (``bicgstab``, ``gmres``) with an iteration count."""

    def __init__(self, function: Callable, **options):
        self.function = function
        self.options = options

    def run(self, A, b, x0, M, rtol, maxiter, bnorm):
        """(x, iterations, relative residual) of a solve preconditioned by M (or None)."""
        iterations = [0]

        def count(_):
            iterations[0] += 1

        x, _info = self.function(A, b, x0=x0, rtol=rtol, atol=0.0, maxiter=maxiter, M=M, callback=count,
                                 **self.options)
        res = float(np.linalg.norm(b - A @ x)) / bnorm
        return x, iterations[0], res


@dataclass(frozen=True)
class LinearSettings:
    """The ``solver.ppe`` keys of the linear solve (docs/cases.md). Its defaults are the plain method, with the
    relaxed start (``local_sweeps``) and the lumped cycle (``smoothing_lump``) off; a case's defaults, with both
    on, are in :mod:`isph.setup.config`."""

    solver: str = "bicgstab"
    preconditioner: str = "amg"
    backend: str = "compiled"
    amg: str = "ruge_stuben"
    rtol: float = 1e-8
    max_iterations: int = 200
    amg_reuse: int = 10
    smoothing_sweeps: int = 1
    wall_sweep: str = "beside_walls"
    local_sweeps: int = 0
    smoothing_lump: float = 0.0


def _compiled(s: LinearSettings) -> LinearSolver:
    if s.solver not in CompiledAMGSolver.krylov_methods:
        raise ValueError("solver.ppe.backend = 'compiled' runs BiCGStab; use backend = 'scipy' for gmres")
    return CompiledAMGSolver(s.rtol, s.max_iterations, s.amg, s.amg_reuse, s.smoothing_sweeps, s.wall_sweep,
                             s.local_sweeps, s.smoothing_lump)


def _scipy(s: LinearSettings) -> LinearSolver:
    return ScipyAMGSolver(s.rtol, s.max_iterations, s.amg, s.amg_reuse, krylov=s.solver)


#: ``solver.ppe.backend``: the AMG-preconditioned Krylov solvers, ``build(LinearSettings) -> LinearSolver``
BACKENDS = Registry("PPE backend", "solver.ppe.backend")
BACKENDS.add("compiled", _compiled)
BACKENDS.add("scipy", _scipy)

#: ``solver.ppe.preconditioner``: ``build(LinearSettings) -> LinearSolver`` (``amg``: by the backend)
PRECONDITIONERS = Registry("PPE preconditioner", "solver.ppe.preconditioner")
PRECONDITIONERS.add("amg", lambda s: BACKENDS.get(s.backend)(s))
PRECONDITIONERS.add("none", lambda s: ScipyPlainSolver(s.rtol, s.max_iterations, krylov=s.solver))

#: the Krylov methods the solvers run (``solver.ppe.solver`` less ``direct``)
KRYLOV_METHODS = Registry("Krylov method", "solver.ppe.solver")
KRYLOV_METHODS.add("bicgstab", ScipyKrylov(spla.bicgstab))
KRYLOV_METHODS.add("gmres", ScipyKrylov(spla.gmres, callback_type="pr_norm"))

#: ``solver.ppe.solver``: ``build(LinearSettings) -> LinearSolver``; a Krylov method goes through the
#: preconditioner (and its backend), ``direct`` is SuperLU
LINEAR_SOLVERS = Registry("PPE linear solver", "solver.ppe.solver")
LINEAR_SOLVERS.add("bicgstab", lambda s: PRECONDITIONERS.get(s.preconditioner)(s))
LINEAR_SOLVERS.add("gmres", lambda s: PRECONDITIONERS.get(s.preconditioner)(s))
LINEAR_SOLVERS.add("direct", lambda s: DirectSolver(s.rtol, s.max_iterations))


def linear_solver(section) -> LinearSolver:
    """The linear solver a case's ``solver.ppe`` section (or a :class:`LinearSettings`) asks for."""
    s = section if isinstance(section, LinearSettings) else LinearSettings(
        section.solver, section.preconditioner, section.backend, section.amg, section.rtol, section.max_iterations,
        section.amg_reuse, section.smoothing_sweeps, section.wall_sweep, section.local_sweeps,
        section.smoothing_lump)
    return LINEAR_SOLVERS.get(s.solver)(s)


def make_linear_solver(backend: str, krylov: str, preconditioner: str, amg_method: str, rtol: float,
                       max_iterations: int, reuse_steps: int, sweeps: int = 1) -> LinearSolver:
    """The linear solver of these ``solver.ppe`` settings (:func:`linear_solver`)."""
    return linear_solver(LinearSettings(krylov, preconditioner, backend, amg_method, rtol, max_iterations,
                                        reuse_steps, sweeps))
