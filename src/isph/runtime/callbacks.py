"""Callbacks of a :class:`~isph.runtime.simulation.Simulation`: everything a run does besides the step.

The protocol. A callback is any object with some of these methods (a plain function ``f(sim, report)``
is taken as ``after_step``); :class:`Callback` is a base class whose methods do nothing:

``on_start(sim)``
    once, before the first step (``sim.t`` is 0, or the checkpoint's time on a resumed run).
``after_step(sim, report)``
    after every step, in the order the callbacks were added: ``sim.particles`` is the particle set
    (fluid first: ``x, u, p, rho, m, kind, ...``), ``sim.t``, ``sim.n``, ``sim.dt`` the time, the
    step count and the step just taken, ``report`` the solver's
    :class:`~isph.solver.stepping.StepReport` (PPE iterations, largest speed, safety-net counts).
    Read them; do not change them.
``on_checkpoint(sim)``
    before a checkpoint is written: put into ``sim.state`` (the checkpointed
    :class:`~isph.runtime.checkpoint.RunState`) what a resumed run needs, and flush your files.
``on_end(sim)``
    once, when the run ends however it ends; ``sim.status`` says how: ``"completed"``, ``"failed"`` (a
    check stopped it: ``sim.particles`` is the last good state), ``"interrupted"`` (a signal; a
    checkpoint was written), ``"stopped"`` (closed before its end time; a checkpoint was written) or
    ``"error"`` (an exception, e.g. from a callback).

A user callback that raises stops the run with :class:`CallbackError` (the original exception
chained): its files are closed, its lock released, and its run directory keeps the last checkpoint,
so that ``isph run --resume DIR`` goes on from there (from t = 0 when there was none yet). A
user callback's own state is not checkpointed: on a resumed run ``on_start`` sees the checkpoint's time.

The built-in callbacks, in the order a Simulation runs them (user callbacks come after
:class:`ProgressDisplay`, before :class:`CheckpointOutput`, so a checkpoint is written only after
every callback has accepted the step): :class:`StepChecks` (the stability and domain checks),
:class:`RemoveEscapedFluid`, :class:`RunStatistics` (PPE and safety-net counts for the summary),
:class:`ProbeOutput`, :class:`SnapshotOutput`, :class:`ProgressDisplay`, :class:`CheckpointOutput`.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import RunWarning
from ..sph.particles import ParticleSet
from .checkpoint import CheckpointError
from .io import ProbeWriter, SnapshotSeries
from .progress import Progress

#: how many particles a failure message names
NAMED = 5
#: the run stops when a particle moves farther than this many smoothing lengths in one step
MAX_COURANT = 1.0


class CallbackError(RuntimeError):
    """A user callback raised: the run stopped (the callback's exception is chained as the cause)."""


class Callback:
    """A callback that does nothing: subclass it and override the hooks you need (see the module)."""

    def on_start(self, sim) -> None:
        pass

    def after_step(self, sim, report) -> None:
        pass

    def on_checkpoint(self, sim) -> None:
        pass

    def on_end(self, sim) -> None:
        pass


class FunctionCallback(Callback):
    """A plain function ``f(sim, report)`` called after every step."""

    def __init__(self, function):
        self.function = function
        self.__name__ = getattr(function, "__name__", repr(function))

    def after_step(self, sim, report) -> None:
        self.function(sim, report)


@dataclass
class StepCheck:
    """A failed check of one step: what failed and at which particles."""

    check: str
    detail: str
    particles: np.ndarray
    positions: np.ndarray

    def message(self, n: int, t: float) -> str:
        where = ", ".join(f"{int(i)} at ({x:.4g}, {y:.4g})" for i, (x, y) in zip(self.particles, self.positions))
        return f"step {n}, t = {t:.6g} s: {self.check}: {self.detail}" + (f"; particles {where}" if where else "")


class StepFailed(Exception):
    """Raised by a check callback: the step is rejected and the run ends as failed."""

    def __init__(self, check: StepCheck):
        super().__init__(check.check)
        self.check = check


def fastest(ps: ParticleSet) -> tuple[np.ndarray, np.ndarray]:
    """Indices and positions of the fastest fluid particles (NAMED of them)."""
    speed = np.sqrt((ps.u[:ps.n_fluid] ** 2).sum(axis=1))
    idx = np.argsort(-speed)[:NAMED]
    return idx, ps.x[idx]


def check_state(ps: ParticleSet, before_x: np.ndarray, domain, dt: float, h: float,
                max_speed: float) -> StepCheck | None:
    """The per-step checks that look at the new state: non-finite values, fluid thrown far out of
    the domain, and a Courant number max|u| dt / h above 1 (particles jumping over their
    neighbours: the neighbour lists and the projection no longer hold; docs/method.md §10.2)."""
    nf = ps.n_fluid
    # the sums are finite when every value is (a sum that overflows only sends it to the full check)
    if not (math.isfinite(ps.x.sum()) and math.isfinite(ps.u.sum()) and math.isfinite(ps.p.sum())):
        bad = ~np.isfinite(ps.x).all(axis=1) | ~np.isfinite(ps.u).all(axis=1) | ~np.isfinite(ps.p)
        if bad.any():
            idx = np.flatnonzero(bad)
            return StepCheck("non-finite values", f"{len(idx)} particles with NaN or infinite x, u or p "
                             "(positions before the step)", idx[:NAMED], before_x[idx[:NAMED]])
    far = domain.far(ps.x[:nf])
    if far.any():
        idx = np.flatnonzero(far)
        return StepCheck("fluid left the domain", f"{len(idx)} fluid particles farther than {domain.factor:g} "
                         "times the tank's size from its walls", idx[:NAMED], ps.x[idx[:NAMED]])
    courant = max_speed * dt / h
    if courant > MAX_COURANT:
        idx, pos = fastest(ps)
        return StepCheck("Courant number", f"max|u| dt / h = {courant:.3g} > {MAX_COURANT:g} (max |u| = "
                         f"{max_speed:.3g} m/s, dt = {dt:.3g} s: the step is too long; lower time.dt or set "
                         "time.cfl)", idx, pos)
    return None


class StepChecks(Callback):
    """Non-finite values, fluid thrown far out of the domain, a Courant number above 1: a failed
    check rejects the step (:class:`StepFailed`) and the run ends with the last good state."""

    def after_step(self, sim, report) -> None:
        failed = check_state(sim.particles, sim.before[0], sim.domain, sim.dt, sim.case.h, report.max_speed)
        if failed is not None:
            raise StepFailed(failed)


class RemoveEscapedFluid(Callback):
    """Fluid that fell below the lowest wall (left the tank over a wall) or spilled over the end of a
    wall onto it (``walls.keep_off_walls``) is removed and counted in ``sim.state.n_removed``."""

    def after_step(self, sim, report) -> None:
        ps = sim.particles
        gone = sim.domain.removed(ps.x[:ps.n_fluid])
        if report.behind_walls is not None:  # spilled over the end of a wall onto it
            gone |= report.behind_walls
        if gone.any():
            sim.state.n_removed += int(np.count_nonzero(gone))
            sim.particles = ps.without_fluid(gone)


class RunStatistics(Callback):
    """The summary's statistics as running sums and extremes: PPE iterations and solves, the step's
    range, and how often each safety net acted (wall guard, tension release, collisions, shifting)."""

    def after_step(self, sim, report) -> None:
        s, dt = sim.state, sim.dt
        s.iterations_sum += report.ppe_iterations
        s.iterations_max = max(s.iterations_max, report.ppe_iterations)
        s.solves_sum += report.ppe_solves
        s.guarded_sum += report.n_wall_guarded
        s.released_sum += report.n_released
        s.collided_sum += report.n_collided
        s.shift_mean_sum += report.shift_mean
        s.shift_max = max(s.shift_max, report.shift_max)
        s.dt_min, s.dt_max = min(s.dt_min, dt), max(s.dt_max, dt)


class Schedule:
    """Fires every ``interval`` of simulated time (every call when interval is 0)."""

    def __init__(self, interval: float, next_time: float | None = None):
        self.interval = interval
        self.next = interval if next_time is None else next_time

    def due(self, t: float) -> bool:
        if self.interval <= 0.0:
            return True
        if t >= self.next - 1e-9 * self.interval:
            while self.next <= t + 1e-9 * self.interval:
                self.next += self.interval
            return True
        return False


def reaches(moments, t_before: float, t_after: float) -> bool:
    """True when a step from t_before to t_after reaches one of ``moments`` (first step at or past it)."""
    eps = 1e-9 * max(1.0, t_after)
    return any(t_before < m - eps <= t_after for m in moments)


class ProbeOutput(Callback):
    """The case's probes every ``output.probe_interval``: into ``probes.csv`` in a run directory
    (continued without gaps on a resumed run), else kept in :attr:`rows` as ``[t, value, ...]``."""

    def __init__(self):
        self.writer = None
        self.rows: list[list[float]] = []

    def on_start(self, sim) -> None:
        s = sim.state
        self.due = Schedule(sim.case.output.probe_interval, s.probe_next)
        if sim.run_dir is not None:
            path = sim.run_dir / "probes.csv"
            try:
                self.writer = ProbeWriter(path, sim.probes.names, keep_rows=s.probe_rows if sim.resumed else None,
                                          case=sim.case)
            except ValueError as exc:
                raise CheckpointError(str(exc)) from None
        if not sim.resumed:
            self._write(sim)

    def _write(self, sim) -> None:
        with sim.timer("io"):
            values = sim.probes.sample(sim.particles)
            if self.writer is not None:
                self.writer.write(sim.t, values)
            else:
                self.rows.append([sim.t, *values])

    def after_step(self, sim, report) -> None:
        if self.due.due(sim.t):
            self._write(sim)

    def on_checkpoint(self, sim) -> None:
        self.writer.flush()
        sim.state.probe_next = self.due.next
        sim.state.probe_rows = self.writer.rows

    def on_end(self, sim) -> None:
        if self.writer is not None:
            try:
                self.writer.close()
            except OSError:
                pass  # the error that stopped the run (a full disk) is the one to report


class SnapshotOutput(Callback):
    """Snapshots (``snapshots/*.vtu``, ``snapshots.pvd``) every ``output.snapshot_interval`` and at
    ``output.snapshot_times``, and of the final (or last good) state; a run directory only."""

    def on_start(self, sim) -> None:
        s, out = sim.state, sim.case.output
        self.due = Schedule(out.snapshot_interval, s.snapshot_next) if out.snapshot_interval > 0 else None
        if not sim.resumed:
            self.series = SnapshotSeries(sim.run_dir, recorder=sim.directory)
            with sim.timer("io"):
                self.series.write(0.0, sim.particles)
            return
        missing = [f for _, f in s.snapshots if not (sim.run_dir / f).is_file()]
        if missing:
            warnings.warn(RunWarning(f"{len(missing)} snapshot(s) of this run are missing ({', '.join(missing[:3])}"
                                     f"{', ...' if len(missing) > 3 else ''}); they are left out of snapshots.pvd"),
                          stacklevel=5)
            s.snapshots = [e for e in s.snapshots if e[1] not in missing]
        self.series = SnapshotSeries(sim.run_dir, entries=s.snapshots, recorder=sim.directory)

    def after_step(self, sim, report) -> None:
        if (self.due is not None and self.due.due(sim.t)) or reaches(sim.case.output.snapshot_times, sim.t_prev,
                                                                      sim.t):
            with sim.timer("io"):
                self.series.write(sim.t, sim.particles)

    def on_checkpoint(self, sim) -> None:
        sim.state.snapshot_next = self.due.next if self.due is not None else 0.0
        sim.state.snapshots = list(self.series.entries)

    def on_end(self, sim) -> None:
        entries = self.series.entries
        if sim.status in ("completed", "failed") and (not entries or entries[-1][0] != sim.t):
            with sim.timer("io"):
                self.series.write(sim.t, sim.particles)  # the final (or last good) state
        sim.state.snapshots = list(entries)


class ProgressDisplay(Callback):
    """A live bar on a terminal, a line every few percent in a log (:mod:`isph.runtime.progress`)."""

    def __init__(self, stream=None):
        self.stream = stream

    def on_start(self, sim) -> None:
        self.bar = Progress(sim.case.time.t_end, sim.t, stream=self.stream)

    def after_step(self, sim, report) -> None:
        removed = sim.state.n_removed
        self.bar.update(sim.t, f"dt = {sim.dt:.2e} s, PPE {report.ppe_iterations} it"
                        + (f", {removed} removed" if removed else ""))

    def on_end(self, sim) -> None:
        self.bar.close()


class CheckpointOutput(Callback):
    """A checkpoint every ``output.checkpoint_steps`` steps, every ``output.checkpoint_interval``
    wall seconds, and when a signal asks the run to stop (a run directory only)."""

    def on_start(self, sim) -> None:
        self.last = time.perf_counter()

    def after_step(self, sim, report) -> None:
        out = sim.case.output
        now = time.perf_counter()
        if sim.stop_signal is not None or (out.checkpoint_steps and sim.n % out.checkpoint_steps == 0) or \
                (out.checkpoint_interval and now - self.last >= out.checkpoint_interval):
            sim.save_checkpoint()
            self.last = now


class StateObserver(Callback):
    """``observer(state)`` after every step, with the loop's :class:`~isph.runtime.checkpoint.RunState`."""

    def __init__(self, observer):
        self.observer = observer
        self.__name__ = getattr(observer, "__name__", repr(observer))

    def after_step(self, sim, report) -> None:
        self.observer(sim.state)


class StateParticlesReport(Callback):
    """``callback(state, particles, report)`` after every step (the first form of the API's hook)."""

    def __init__(self, callback):
        self.callback = callback
        self.__name__ = getattr(callback, "__name__", repr(callback))

    def after_step(self, sim, report) -> None:
        self.callback(sim.state, sim.particles, report)


def as_callback(obj) -> Callback:
    """``obj`` as a callback: an object with any of the hooks as it is, a plain function as ``after_step``."""
    if any(callable(getattr(obj, hook, None)) for hook in ("on_start", "after_step", "on_checkpoint", "on_end")):
        return obj
    if callable(obj):
        return FunctionCallback(obj)
    raise TypeError(f"{obj!r} is not a callback: give a function f(sim, report) or an object with on_start, "
                    "after_step, on_checkpoint or on_end")


def name_of(callback) -> str:
    """A callback's name for messages."""
    return getattr(callback, "__name__", None) or type(callback).__name__
