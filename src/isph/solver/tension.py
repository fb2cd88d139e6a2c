"""No tension next to the free surface: an active set for the unilateral condition p >= 0.

Fluid within a kernel support of the free surface (``truncated``) that the pressure solve puts
under negative pressure is *released*: its row becomes p = 0 (docs/solver-notes.md: the thin
sheet at a surge's toe otherwise holds -2 to -5 kPa and pulls its rows together). The rules
(``solver.free_surface.tension_release``):

* ``resolve``: every step starts with no particle released; after each solve the new
  negatives are released and the system solved again, up to ``tension_passes`` times (the
  rule of the first releases: about two solves per step after a wall impact).
* ``carry``: the set released in the previous step is imposed in the step's first
  solve - it changes little from step to step - less the particles whose unconstrained row now
  asks for a positive pressure (one Jacobi update of that row with the solved pressures of its
  neighbours; the complementarity test of a primal-dual active-set method); particles that
  newly go negative are released and re-solved as in ``resolve``.
* ``lagged`` (default): ``carry`` with the active set updated once a step: the new negatives of
  the step's one solve are set to p = 0 in its pressure field and released from the next step's
  solve, whatever their size. One solve a step; the dam break's front, column and wall pressures,
  the Zhou sensors' plateaus and the solitary crests stay within the round-off chaos of ``carry``
  (docs/performance.md, "One solve a step": but for the column's last point, moved by a late
  splash; with the paper's rules, unstable without shifting under both, ``lagged`` degrades sooner).

With ``resolve`` and ``carry`` a re-solve is made only when a new negative pressure is below
``-tolerance`` (``solver.free_surface.tension_tolerance`` times rho0 |g| dx, the hydrostatic
pressure step of one particle row, the resolution of the pressure field itself); smaller tensions
are set to p = 0 in the step's pressure field without a re-solve (and, with ``carry``, released in
the next step's first solve). After a wall impact most steps found one or two new negatives
of a few pascals: re-solving for them doubled the PPE's cost (docs/performance.md).

Only the rows of the released particles change between passes (no re-assembly).
"""

from __future__ import annotations

import math

import numpy as np

from ..registry import Registry
from .pressure import fix_rows, unconstrained_pressure


class TensionRelease:
    """The active set of one step (``start``, ``apply``, ``finish``); the rules of
    ``solver.free_surface.tension_release`` are its subclasses (:data:`TENSION_RELEASES`)."""

    name = ""

    def __init__(self, passes: int = 2, tolerance: float = 0.0):
        self.passes = passes
        self.tolerance = tolerance  # Pa

    @classmethod
    def build(cls, section, constants) -> "TensionRelease":
        """The rule of a ``solver.free_surface`` section (tolerance in rho0 |g| dx)."""
        rule = TENSION_RELEASES.get(section.tension_release)
        return rule(section.tension_passes, section.tension_tolerance * constants.rho0 * constants.g * constants.dx)

    def apply(self, A, b, p, candidates, released, diag, solve):
        """The passes after the first solve: release the new negatives and solve again while one is
        below -tolerance (``solve(A, b, x0) -> (p, report)``); smaller ones are set to 0 in p.
        Returns (p, released, solves, iterations, last report)."""
        solves = iterations = 0
        report = None
        n = candidates.shape[0]
        for _ in range(self.passes):
            negative = self.new_negatives(p, candidates, released)
            if not negative.any():
                break
            released |= negative
            if p[:n][negative].min() >= -self.tolerance:
                p = p.copy()
                p[:n][negative] = 0.0
                break
            self.release(A, b, np.flatnonzero(negative), diag)
            p, report = solve(A, b, p)
            solves += 1
            iterations += report.iterations
        return p, released, solves, iterations, report

    def start(self, A, b, candidates: np.ndarray, carried: np.ndarray, diag: float) -> np.ndarray:
        """Rows held at p = 0 before the first solve; returns the released mask (n_fluid,).
        ``candidates``: fluid rows that may be released (near the surface, not already Dirichlet)."""
        return np.zeros(candidates.shape[0], dtype=np.bool_)

    def new_negatives(self, p: np.ndarray, candidates: np.ndarray, released: np.ndarray) -> np.ndarray:
        """Rows to release after a solve: candidates not released yet with p < 0."""
        n = candidates.shape[0]
        return candidates & ~released & (p[:n] < 0.0)

    def release(self, A, b, rows: np.ndarray, diag: float) -> None:
        fix_rows(A, b, rows, 0.0, diag)

    def finish(self, released: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The set to carry to the next step (none)."""
        return np.zeros_like(released)


class ResolveRelease(TensionRelease):
    """``resolve``: every step starts with no particle released."""


class CarryRelease(TensionRelease):
    """``carry``: the previous step's released set is imposed in the first solve, less the particles
    whose own row then asks for p > 0 (:meth:`finish`)."""

    def start(self, A, b, candidates, carried, diag):
        """Impose p = 0 on the carried set before the first solve."""
        released = np.zeros(candidates.shape[0], dtype=np.bool_)
        self._kept_rows = np.zeros(0, dtype=np.int64)
        if self.passes == 0:
            return released
        released = carried[:candidates.shape[0]] & candidates
        rows = np.flatnonzero(released)
        self._kept_rows = rows
        self._kept_A = A[rows]
        self._kept_b = b[rows].copy()
        fix_rows(A, b, rows, 0.0, diag)
        return released

    def finish(self, released, p):
        """This step's released particles less the carried ones whose own row, with the solved
        neighbour pressures, asks for p > 0."""
        if self.passes == 0:
            return np.zeros_like(released)
        out = released.copy()
        rows = self._kept_rows
        if len(rows):
            wanted = unconstrained_pressure(self._kept_A, self._kept_b, rows, p)
            out[rows[wanted > 0.0]] = False
        return out


class LaggedRelease(CarryRelease):
    """``lagged``: :class:`CarryRelease` with no re-solve - every new negative, whatever its size, is
    below the tolerance: set to 0 and released from the next step (``tension_tolerance`` does not
    apply; ``tension_passes = 0`` still allows tension)."""

    def __init__(self, passes: int = 2, tolerance: float = 0.0):
        super().__init__(passes, math.inf)


#: ``solver.free_surface.tension_release``: classes built with (passes, tolerance in Pa)
TENSION_RELEASES = Registry("tension release rule", "solver.free_surface.tension_release")
TENSION_RELEASES.add("lagged", LaggedRelease)
TENSION_RELEASES.add("carry", CarryRelease)
TENSION_RELEASES.add("resolve", ResolveRelease)
