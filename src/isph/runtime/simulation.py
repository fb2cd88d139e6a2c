"""The run: a :class:`Simulation` object that steps a case, and callbacks that do the rest.

    sim = Simulation(case, "runs/dam")          # or Simulation(case): no files, probes kept in memory
    sim.add_callback(my_callback)               # f(sim, report), or an object with on_start/after_step/on_end
    summary = sim.run()                         # or: while not sim.done: sim.step()

:meth:`Simulation.step` advances one step and is all a run is: the time-step rule (docs/method.md
§10.2) landing on ``time.t_end``, the moving walls (:mod:`isph.runtime.moving_walls`), the
projection step (:func:`isph.solver.stepping.step`), then every callback's ``after_step(sim,
report)`` (:mod:`isph.runtime.callbacks`: the protocol, and the built-in checks, removal of escaped
fluid, statistics, probes, snapshots, progress and checkpoints). The step that reaches the end time
ends the run (final snapshot, ``summary.json``), so a loop of ``sim.step()`` writes exactly what
:meth:`Simulation.run` and `isph run` write. :func:`run_case` is ``Simulation(...).run()``.

A run writes into its directory: ``case.toml`` (the fully resolved case, rerunnable as is),
``probes.csv``, ``snapshots.pvd`` with ``snapshots/*.vtu``, ``summary.json`` (written last) and,
while it runs, ``checkpoint.npz`` (module :mod:`isph.runtime.checkpoint`): on a wall-clock schedule,
every ``output.checkpoint_steps`` steps, when the run is interrupted (Ctrl-C, SIGTERM) and when a
Simulation is closed before its end time. ``Simulation(..., resume=True)`` continues from the
checkpoint; the probe and snapshot series go on without gaps or duplicates and the results are
bitwise those of an uninterrupted run with the same number of threads. The directory's lock,
manifest and refusals are those of :mod:`isph.runtime.rundir`.

Every step is checked (:class:`~isph.runtime.callbacks.StepChecks`; the time step and the pressure
solve here): non-finite values, fluid far outside the domain, a collapsed time step, a pressure solve
that did not converge. A failed check stops the run with a message naming the step, the time, the
check and the particles (indices and positions); the last good state is the final snapshot, the
failed one is ``failed_state.vtu``, ``summary.json`` has ``status = "failed"``, and
:class:`SimulationError` is raised - a run never goes on with a wrong field. Fluid that leaves the
tank over a wall and falls below the lowest wall is removed and counted (``n_removed`` in the
summary), never silently dropped; so is fluid that spilled over the end of a wall onto it
(``walls.keep_off_walls``).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, NoReturn, Sequence

import numpy as np

from ..errors import RunInterrupted, RunOutputError, RunWarning, SimulationError  # noqa: F401 (re-exported)
from ..setup.config import Case, dump_case
from ..setup.initial_state import build_particles
from ..solver.pressure import PressureSolveError
from ..solver.stepping import Model, StageTimer, StepReport, step
from ..sph.particles import ParticleSet
from . import checkpoint
from .callbacks import (
    NAMED,
    CallbackError,
    CheckpointOutput,
    ProbeOutput,
    ProgressDisplay,
    RemoveEscapedFluid,
    RunStatistics,
    SnapshotOutput,
    StateObserver,
    StateParticlesReport,
    StepCheck,
    StepChecks,
    StepFailed,
    as_callback,
    fastest,
    name_of,
)
from .checkpoint import CheckpointError, RunState
from .io import write_json, write_vtu
from .moving_walls import WallMotion
from .probes import ProbeSet
from .rundir import RunDirectory, data_files, describe_os_error

__all__ = ["Simulation", "run_case", "next_dt", "CallbackError", "SimulationError", "RunInterrupted"]


def next_dt(case: Case, max_speed: float, body_speed: float | None = None) -> float:
    """The fixed step, or the CFL-limited one (docs/method.md §10.2): min(dt, cfl h / U_body, spray_cfl h / U),
    U the largest fluid speed and U_body that of the fluid that is not spray (stepping.SPRAY_NEIGHBOURS).

    Isolated drops thrown off a wall impact fly up to twice as fast as the water body, and no
    pressure acts on them: holding them to the body's Courant number halved the step after the
    dam break's impact for nothing (docs/performance.md). They still may not cross more than
    spray_cfl h in a step."""
    dt = case.time.dt
    if case.time.cfl > 0.0 and max_speed > 0.0:
        body = max_speed if body_speed is None else body_speed
        if body > 0.0:
            dt = min(dt, case.time.cfl * case.h / body)
        dt = min(dt, case.time.spray_cfl * case.h / max_speed)
    return dt


def _land_on(remaining: float, dt: float) -> float:
    """The step that reaches the end time without a sliver: within two steps of the end the
    remainder is split evenly. (A shortened step keeps the chosen dt as the time scale of its
    PPE error terms, Model.ppe_source, so its pressure is that of a full step.)"""
    if remaining <= dt:
        return remaining
    if remaining < 2.0 * dt:
        return 0.5 * remaining
    return dt


class _StopRequest:
    """SIGINT / SIGTERM ask the loop to stop after the current step (a second SIGINT stops at once).
    Handlers are installed only in the main thread (a run on a dask worker has none)."""

    def __enter__(self):
        self.signal = None
        self._old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signal = signum

    def __exit__(self, *exc):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        return False


#: fluid farther than this many times the walls' bounding-box size from the box has been thrown
#: there by a blow-up (spray from a run-up jet rises a few metres above a tank wall: legitimate)
FAR_FACTOR = 10.0


class _Domain:
    """Where fluid may be: the walls' bounding box. Fluid more than 2 h below its bottom has left
    the tank over a wall (removed); fluid farther than FAR_FACTOR times the box's size from it can
    only have been thrown there by a blow-up."""

    factor = FAR_FACTOR

    def __init__(self, ps: ParticleSet, h: float):
        wall = ps.x[ps.wall]
        if len(wall):
            self.lo, self.hi = wall.min(axis=0), wall.max(axis=0)
        else:
            self.lo, self.hi = np.full(2, -np.inf), np.full(2, np.inf)
        size = float(np.max(self.hi - self.lo)) if len(wall) else np.inf
        self.floor = self.lo[1] - 2.0 * h
        self.far_lo, self.far_hi = self.lo - FAR_FACTOR * size, self.hi + FAR_FACTOR * size

    def removed(self, x: np.ndarray) -> np.ndarray:
        return x[:, 1] < self.floor

    def far(self, x: np.ndarray) -> np.ndarray:
        if len(x) and (x.min(axis=0) >= self.far_lo).all() and (x.max(axis=0) <= self.far_hi).all():
            return np.zeros(len(x), dtype=bool)  # the common case, without the (n, 2) temporaries
        return ((x < self.far_lo) | (x > self.far_hi)).any(axis=1)


def _fresh_state(case: Case, ps: ParticleSet) -> RunState:
    speed = float(np.sqrt((ps.u[:ps.n_fluid] ** 2).sum(axis=1)).max()) if ps.n_fluid else 0.0
    return RunState(speed=speed, speed_body=speed, probe_next=case.output.probe_interval,
                    snapshot_next=case.output.snapshot_interval)


class Simulation:
    """One run of ``case``: the particle set, the solver model, the moving walls, the time and step
    count (:attr:`state`), the time-step control and the callbacks (module docstring).

    ``run_dir`` (optional) is the run directory: taken (locked) at construction, as `isph run` takes
    it (``overwrite`` replaces a finished or interrupted run there, ``resume`` continues from its
    checkpoint); without one nothing is written, the probe series is kept in :attr:`probe_rows`.
    ``progress`` shows a progress bar; ``callbacks`` are added with :meth:`add_callback`.
    Use it as a context manager (``with Simulation(...) as sim:``) when you step it yourself: leaving
    the block before the end time writes a checkpoint, an exception keeps the last one.
    """

    def __init__(self, case: Case | str | Path, run_dir: str | Path | None = None, *, progress: bool = False,
                 resume: bool = False, overwrite: bool = False, callbacks: Sequence = ()):
        if isinstance(case, (str, Path)):
            from ..setup.cases import load_case

            case = load_case(str(case))
        user = [as_callback(cb) for cb in callbacks]  # checked before the directory is taken
        self.case = case
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.directory = RunDirectory(self.run_dir) if self.run_dir is not None else None
        self.status: str | None = None  # set when the run ends: completed, failed, interrupted, stopped, error
        self.message, self.summary, self.resumed = "", None, False
        self.dt, self.t_prev, self.before = 0.0, 0.0, None
        self._started, self._ended, self._released, self._stop, self._begun = False, False, False, None, []
        self._checkpoint_t = None
        try:
            self._build(resume, overwrite)
        except BaseException as exc:
            self._release()
            if isinstance(exc, OSError) and self.run_dir is not None:
                raise self._output_error(exc) from None
            raise
        self._probe_output = ProbeOutput()
        head = [StepChecks(), RemoveEscapedFluid(), RunStatistics(), self._probe_output]
        head += [SnapshotOutput()] if self.run_dir is not None else []
        head += [ProgressDisplay()] if progress else []
        tail = [CheckpointOutput()] if self.run_dir is not None else []
        self.callbacks: list = head + tail
        self._tail, self._user = len(tail), set()
        for cb in user:
            self.add_callback(cb)

    def _build(self, resume: bool, overwrite: bool) -> None:
        case = self.case
        initial = build_particles(case)
        self.model = Model.from_case(case)
        self.motion = WallMotion(case, initial)
        self.motion.place(initial, 0.0)
        self.probes = ProbeSet(case, initial)
        self.domain = _Domain(initial, case.h)
        self.timer = StageTimer()
        self.particles, self.state = initial, _fresh_state(case, initial)
        if self.run_dir is not None:
            self._case_text = dump_case(case)
            self._open(resume, overwrite)

    def _open(self, resume: bool, overwrite: bool) -> None:
        """Take the run directory: continue its checkpoint, or start a new run there (rundir.RunDirectory)."""
        case, rd, out_dir = self.case, self.directory, self.run_dir
        ckpt, data = out_dir / checkpoint.FILE_NAME, data_files(case)
        if resume and ckpt.exists():
            ps, state, solver_state = checkpoint.load(ckpt, self._case_text)
            rd.adopt(case.name, data)
            changed = [f for f, digest in data.items() if rd.manifest.get("data_files", {}).get(f, digest) != digest]
            if changed:
                raise CheckpointError(f"{', '.join(changed)} changed since the run started: the resumed run would mix "
                                      f"two inputs; restore the file, or start again with `isph run ... --out "
                                      f"{out_dir} --overwrite`")
            self.model.pressure.restore(solver_state)
            self.particles, self.state, self.resumed, self._checkpoint_t = ps, state, True, state.t
            return
        # a new run; or a resumed one killed before its first checkpoint, started again from t = 0
        rd.start(case.name, data, overwrite or resume, keep=("case.toml",) if resume else ())
        rd.record("case.toml", "probes.csv", "probes.json", "snapshots.pvd")
        tmp = out_dir / "case.toml.tmp"  # atomic: a kill never leaves half a case to resume
        tmp.write_text(self._case_text)
        tmp.replace(out_dir / "case.toml")

    # -- the callbacks

    def add_callback(self, callback):
        """Add a callback (a function ``f(sim, report)`` or an object with the hooks of
        :mod:`isph.runtime.callbacks`); it runs after the built-in outputs and before the checkpoint.
        Returns it."""
        if self._started:
            raise RuntimeError("add callbacks before the first step")
        cb = as_callback(callback)
        self.callbacks.insert(len(self.callbacks) - self._tail, cb)
        self._user.add(id(cb))
        return callback

    def _call(self, hook: str, *args) -> None:
        for cb in list(self.callbacks):
            if hook == "on_start":
                self._begun.append(cb)  # on_end goes to the callbacks the run started with
            fn = getattr(cb, hook, None)
            if fn is None:
                continue
            if id(cb) not in self._user:
                fn(self, *args)
                continue
            try:
                fn(self, *args)
            except Exception as exc:
                raise CallbackError(self._callback_message(cb, hook, exc)) from exc

    def _callback_message(self, cb, hook: str, exc: Exception) -> str:
        msg = f"callback {name_of(cb)} raised {type(exc).__name__}: {exc} ({hook}, step {self.n}, t = {self.t:.6g} s)"
        if self.run_dir is None:
            return msg + "; the run stopped"
        if self._checkpoint_t is not None:
            return msg + (f"; the run stopped, its last checkpoint (t = {self._checkpoint_t:.6g} s) is kept: continue "
                          f"with `isph run --resume {self.run_dir}`")
        return msg + (f"; the run stopped before its first checkpoint: `isph run --resume {self.run_dir}` starts it "
                      "again")

    # -- the time

    @property
    def t(self) -> float:
        return self.state.t

    @property
    def n(self) -> int:
        return self.state.n

    @property
    def t_end(self) -> float:
        return self.case.time.t_end

    @property
    def done(self) -> bool:
        """True once the run has ended (:attr:`status` says how)."""
        return self.status is not None

    @property
    def stop_signal(self) -> int | None:
        """The signal (SIGINT, SIGTERM) that asked the run to stop, if any."""
        return self._stop.signal if self._stop is not None else None

    @property
    def probe_rows(self) -> list[list[float]]:
        """``[t, probe values...]`` of every probe sample of a run without a directory (probes.csv has them else)."""
        return self._probe_output.rows

    def _at_end(self) -> bool:
        return self.state.t >= self.t_end * (1.0 - 1e-12)

    # -- running

    def start(self) -> None:
        """Call every callback's ``on_start`` (the first :meth:`step` does it when you have not)."""
        if self._started:
            return
        with self._guard():
            self._started = True
            self._wall_before = self.state.wall_seconds
            self._call("on_start")
            self._wall0 = time.perf_counter()
            if self._at_end():
                self._end("completed")

    def run(self) -> dict:
        """Step to the end time; returns the summary (summary.json)."""
        with self._guard():
            self.start()
            while self.status is None:
                self.step()
        return self.summary

    def step(self) -> StepReport | None:
        """Advance one step (moving walls, time-step rule, callbacks) and return its report; the step that
        reaches the end time ends the run. Raises :class:`SimulationError` when a check fails (the run then
        ends as failed) and :class:`RunInterrupted` after a signal (a checkpoint written)."""
        if self.status is not None:
            raise RuntimeError(f"the run has ended ({self.status}, t = {self.t:.6g} s)")
        with self._guard():
            self.start()
            if self.status is not None:
                return None
            report = self._advance()
            if self.stop_signal is not None:
                self._interrupt()
            if self._at_end():
                self._end("completed")
        return report

    def time_step(self) -> tuple[float, float]:
        """(dt, nominal) of the next step: the CFL rule's step (:func:`next_dt`) and the one taken, cut to
        land on the end time without a sliver (:func:`_land_on`)."""
        nominal = next_dt(self.case, self.state.speed, self.state.speed_body)
        return _land_on(self.t_end - self.state.t, nominal), nominal

    def _advance(self) -> StepReport:
        """The time-step rule, the moving walls, the projection step and the callbacks of one step."""
        case, ps, s = self.case, self.particles, self.state
        t, n = s.t, s.n
        dt, nominal = self.time_step()
        if dt < case.time.dt_min and case.time.t_end - t > case.time.dt_min:
            idx, pos = fastest(ps)
            self._fail(StepCheck("time step collapsed", f"dt = {dt:.3e} s < time.dt_min = {case.time.dt_min:g} s, "
                                 f"max |u| = {s.speed:.3g} m/s (fastest particles named)", idx, pos), (n, t))
        self.before = (ps.x.copy(), ps.u.copy(), ps.p.copy())
        self.motion.before_step(ps, t, dt)
        try:
            report = step(ps, self.model, dt, self.timer, tau=nominal)
        except PressureSolveError as exc:  # raised before the step changed the fluid
            worst = np.argsort(-np.abs(exc.residual))[:NAMED] if exc.residual is not None else np.zeros(0, dtype=int)
            self._fail(StepCheck("pressure solve", f"{exc} (largest residuals named)", worst, ps.x[worst]),
                       (n + 1, t + dt), restore=bool(self.motion))  # moving walls were already placed at t + dt
        self.motion.after_step(ps, t + dt)
        self.t_prev, self.dt, kept = t, dt, (s.speed, s.speed_body)
        s.t, s.n, s.speed, s.speed_body = t + dt, n + 1, report.max_speed, report.max_speed_body
        try:
            self._call("after_step", report)
        except StepFailed as failed:  # a check rejected the step: back to its start
            s.t, s.n, (s.speed, s.speed_body) = t, n, kept
            self._fail(failed.check, (n + 1, t + dt), restore=True)
        return report

    def _fail(self, check: StepCheck, at: tuple[int, float], restore: bool = False) -> NoReturn:
        """End the run as failed: the failed state in failed_state.vtu, the last good one as the final snapshot."""
        self.status, self.message = "failed", check.message(*at)
        if self.run_dir is not None:
            with self.timer("io"):
                self.directory.record("failed_state.vtu")
                write_vtu(self.run_dir / "failed_state.vtu", self.particles, at[1])  # the state the check failed on
        if restore and self.before is not None and len(self.before[0]) == self.particles.n:
            ps = self.particles
            ps.x[:], ps.u[:], ps.p[:] = self.before
        self._end()
        where = f" (last good state saved in {self.run_dir / 'snapshots.pvd'}, the failed one in " \
                f"{self.run_dir / 'failed_state.vtu'})" if self.run_dir is not None else ""
        raise SimulationError(self.message + where)

    def _interrupt(self) -> NoReturn:
        if self._checkpoint_t != self.t:  # the signal came after this step's checkpoint callback
            self.save_checkpoint()
        self.status = "interrupted"
        self.message = (f"interrupted by signal {signal.Signals(self.stop_signal).name} after step {self.n}, "
                        f"t = {self.t:.6g} s; continue with `isph run --resume {self.run_dir}`")
        self._end()
        raise RunInterrupted(self.message)

    def save_checkpoint(self) -> None:
        """Write ``checkpoint.npz`` now (every callback's ``on_checkpoint`` first): the run can resume from here."""
        if self.run_dir is None:
            raise RuntimeError("a Simulation without a run directory writes no checkpoint")
        with self.timer("io"):
            self._call("on_checkpoint")
            self.state.wall_seconds = self._wall_before + (time.perf_counter() - self._wall0)
            self.directory.record(checkpoint.FILE_NAME)
            checkpoint.save(self.run_dir / checkpoint.FILE_NAME, self._case_text, self.particles, self.state,
                            self.model.pressure.state())
        self._checkpoint_t = self.state.t

    # -- the end

    def _end(self, status: str | None = None) -> None:
        """Every callback's ``on_end``, then (completed or failed) the summary; the directory is released."""
        if status is not None:
            self.status = status
        wall = self._wall_before + (time.perf_counter() - self._wall0) if self._started else 0.0
        self._end_callbacks()
        if self.status in ("completed", "failed"):
            self.summary = self._summary(wall)
            if self.run_dir is not None:
                self.directory.record("summary.json")
                write_json(self.run_dir / "summary.json", self.summary)
        if self.status == "completed" and self.run_dir is not None:
            (self.run_dir / checkpoint.FILE_NAME).unlink(missing_ok=True)  # a finished run needs no checkpoint
        self._release()

    def _end_callbacks(self, quiet: bool = False) -> None:
        if self._ended:
            return
        self._ended = True
        for cb in self._begun:
            fn = getattr(cb, "on_end", None)
            if fn is None:
                continue
            try:
                fn(self)
            except Exception as exc:
                if not quiet:
                    if id(cb) in self._user:
                        raise CallbackError(self._callback_message(cb, "on_end", exc)) from exc
                    raise

    def _summary(self, wall: float) -> dict:
        s, ps, case = self.state, self.particles, self.case
        steps = max(s.n, 1)
        return {
            "status": self.status, "message": self.message, "case": case.name, "scheme": case.solver.scheme,
            "steps": s.n, "t_end": s.t, "wall_seconds": wall, "n_particles": ps.n, "n_fluid": ps.n_fluid,
            "particle_steps_per_second": (s.n * ps.n / wall) if wall > 0 else 0.0,
            "ppe_iterations_mean": s.iterations_sum / steps, "ppe_iterations_max": s.iterations_max,
            "ppe_solves_mean": s.solves_sum / steps,
            "wall_seconds_per_simulated_second": wall / s.t if s.t > 0 else math.nan,
            "dt_min": s.dt_min if s.n else math.nan, "dt_max": s.dt_max if s.n else math.nan,
            "stage_seconds": dict(self.timer.seconds), "snapshots": len(s.snapshots),
            "n_fluid_outside_walls": int(ps.n_fluid - np.count_nonzero(self.probes.inside(ps))),
            "n_removed": s.n_removed,
            # how often each safety net acted (particle-steps; shifts in dx): none of them is silent
            "safety_nets": {
                "wall_guard_moves": s.guarded_sum, "tension_released": s.released_sum,
                "collisions_damped": s.collided_sum, "shift_mean_dx": s.shift_mean_sum / steps,
                "shift_max_dx": s.shift_max,
            },
        }

    def close(self) -> None:
        """End the run where it stands: before its end time, with a checkpoint to resume from (status
        ``"stopped"``); releases the run directory. Nothing to do once the run has ended."""
        if self.status is not None or not self._started:
            self.status = self.status or "stopped"  # never started: nothing written but case.toml
            self._release()
            return
        with self._guard():
            if self.run_dir is not None:
                self.save_checkpoint()
            self._end("stopped")

    def _abort(self) -> None:
        """An exception stops the run: files closed, the directory released, the last checkpoint kept."""
        if self.status is None:
            self.status = "error"
        self._end_callbacks(quiet=True)
        self._release()

    def _release(self) -> None:
        if self.directory is not None and not self._released:
            self._released = True
            self.directory.close()

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abort()

    @contextmanager
    def _guard(self):
        """Any exception ends the run (:meth:`_abort`); an OS error of an output becomes a RunOutputError."""
        try:
            with self._signals():
                yield
        except BaseException as exc:
            self._abort()
            if isinstance(exc, OSError) and self.run_dir is not None:
                raise self._output_error(exc) from None
            raise

    @contextmanager
    def _signals(self):
        """SIGINT / SIGTERM stop a run with a directory after the current step, with a checkpoint."""
        if self.run_dir is None or self._stop is not None:
            yield
            return
        with _StopRequest() as stop:
            self._stop = stop
            try:
                yield
            finally:
                self._stop = None

    def _output_error(self, exc: OSError) -> RunOutputError:
        hint = f"; free space and continue with `isph run --resume {self.run_dir}`" \
            if (self.run_dir / checkpoint.FILE_NAME).exists() else ""
        return RunOutputError(f"{describe_os_error(exc)}; the run stopped{hint}")


def run_case(case: Case, out_dir: Path, progress: bool = True, resume: bool = False,
             observer: Callable[[RunState], None] | None = None, overwrite: bool = False,
             callback: Callable | None = None, callbacks: Sequence = ()) -> dict:
    """Run ``case`` to its end time in ``out_dir`` (from its checkpoint if ``resume``); returns the
    summary: ``Simulation(case, out_dir, ...).run()``. Raises :class:`SimulationError` on a failed
    check (:class:`RunOutputError` when an output cannot be written), :class:`RunInterrupted` when
    stopped by a signal (after writing a checkpoint), :class:`CallbackError` when a callback raised,
    and :class:`~isph.runtime.rundir.RunDirectoryError` when ``out_dir`` is in use by another run,
    holds a run and ``overwrite`` is not set, or holds files no isph run wrote
    (:mod:`isph.runtime.rundir`). ``observer(state)`` is called after every step with the loop state
    (the memory benchmark uses it), ``callback(state, particles, report)`` with the loop state, the
    particle set and the step's report; ``callbacks`` are Simulation callbacks (module docstring)."""
    sim = Simulation(case, out_dir, progress=progress, resume=resume, overwrite=overwrite)
    if observer is not None:
        sim.add_callback(StateObserver(observer))
    if callback is not None:
        sim.add_callback(StateParticlesReport(callback))
    for cb in callbacks:
        sim.add_callback(cb)
    return sim.run()
