"""The run loop: time-step control, probes, snapshots, checkpoints, progress, summary, clean failure.

A run writes into its directory: ``case.toml`` (the fully resolved case, rerunnable as is),
``probes.csv``, ``snapshots.pvd`` with ``snapshots/*.vtu``, ``summary.json`` (written last) and,
while it runs, ``checkpoint.npz`` (module :mod:`isph.runtime.checkpoint`): on a wall-clock schedule,
every ``output.checkpoint_steps`` steps, and when the run is interrupted (Ctrl-C, SIGTERM).
``run_case(..., resume=True)`` continues from the checkpoint; the probe and snapshot series go on
without gaps or duplicates and the results are bitwise those of an uninterrupted run with the
same number of threads.

Every step is checked (:class:`StepCheck`): non-finite values, fluid far outside the domain, a
collapsed time step, a pressure solve that did not converge. A failed check stops the run with a
message naming the step, the time, the check and the particles (indices and positions); the last
good state is the final snapshot, the failed one is ``failed_state.vtu``, ``summary.json`` has
``status = "failed"``, and :class:`SimulationError` is raised - a run never goes on with a wrong
field. Fluid that leaves the tank over a wall and falls below the lowest wall is removed and
counted (``n_removed`` in the summary), never silently dropped; so is fluid that spilled over
the end of a wall onto it (``walls.keep_off_walls``).
"""

from __future__ import annotations

import math
import signal
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import RunInterrupted, RunOutputError, RunWarning, SimulationError  # noqa: F401 (re-exported)
from ..setup.config import Case, dump_case
from ..setup.initial_state import build_particles
from ..solver.pressure import PressureSolveError
from ..solver.stepping import Model, StageTimer, step
from ..sph.particles import ParticleSet
from . import checkpoint
from .checkpoint import CheckpointError, RunState
from .io import ProbeWriter, SnapshotSeries, write_json, write_vtu
from .moving_walls import WallMotion
from .probes import ProbeSet
from .progress import Progress
from .rundir import RunDirectory, data_files, describe_os_error

#: how many particles a failure message names
_NAMED = 5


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


class _Schedule:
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


def _reaches(moments, t_before: float, t_after: float) -> bool:
    """True when a step from t_before to t_after reaches one of ``moments`` (first step at or past it)."""
    eps = 1e-9 * max(1.0, t_after)
    return any(t_before < m - eps <= t_after for m in moments)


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
        return ((x < self.far_lo) | (x > self.far_hi)).any(axis=1)


#: the run stops when a particle moves farther than this many smoothing lengths in one step
MAX_COURANT = 1.0


def _check_state(ps: ParticleSet, before_x: np.ndarray, domain: _Domain, dt: float, h: float,
                 max_speed: float) -> StepCheck | None:
    """The per-step checks that look at the new state: non-finite values, fluid thrown far out of
    the domain, and a Courant number max|u| dt / h above 1 (particles jumping over their
    neighbours: the neighbour lists and the projection no longer hold)."""
    nf = ps.n_fluid
    bad = ~np.isfinite(ps.x).all(axis=1) | ~np.isfinite(ps.u).all(axis=1) | ~np.isfinite(ps.p)
    if bad.any():
        idx = np.flatnonzero(bad)
        return StepCheck("non-finite values", f"{len(idx)} particles with NaN or infinite x, u or p "
                         "(positions before the step)", idx[:_NAMED], before_x[idx[:_NAMED]])
    far = domain.far(ps.x[:nf])
    if far.any():
        idx = np.flatnonzero(far)
        return StepCheck("fluid left the domain", f"{len(idx)} fluid particles farther than {FAR_FACTOR:g} times "
                         "the tank's size from its walls", idx[:_NAMED], ps.x[idx[:_NAMED]])
    courant = max_speed * dt / h
    if courant > MAX_COURANT:
        idx, pos = _fastest(ps)
        return StepCheck("Courant number", f"max|u| dt / h = {courant:.3g} > {MAX_COURANT:g} (max |u| = "
                         f"{max_speed:.3g} m/s, dt = {dt:.3g} s: the step is too long; lower time.dt or set "
                         "time.cfl)", idx, pos)
    return None


def _fastest(ps: ParticleSet) -> tuple[np.ndarray, np.ndarray]:
    speed = np.sqrt((ps.u[:ps.n_fluid] ** 2).sum(axis=1))
    idx = np.argsort(-speed)[:_NAMED]
    return idx, ps.x[idx]


def run_case(case: Case, out_dir: Path, progress: bool = True, resume: bool = False,
             observer: Callable[[RunState], None] | None = None, overwrite: bool = False,
             callback: Callable | None = None) -> dict:
    """Run ``case`` to its end time in ``out_dir`` (from its checkpoint if ``resume``); returns the
    summary. Raises :class:`SimulationError` on a failed check (:class:`RunOutputError` when an
    output cannot be written), :class:`RunInterrupted` when stopped by a signal (after writing a
    checkpoint) and :class:`~isph.runtime.rundir.RunDirectoryError` when ``out_dir`` is in use by another
    run, holds a run and ``overwrite`` is not set, or holds files no isph run wrote
    (:mod:`isph.runtime.rundir`). ``callback(state, particles, report)`` is called after every step with the
    loop state, the particle set and the step's report (the public API's hook: read, do not modify).
    ``observer`` is called with the loop state after every step (the memory
    benchmark uses it)."""
    out_dir = Path(out_dir)
    with RunDirectory(out_dir) as rd:
        try:
            return _run_in(rd, case, out_dir, progress, resume, observer, overwrite, callback)
        except OSError as exc:
            hint = f"; free space and continue with `isph run --resume {out_dir}`" \
                if (out_dir / checkpoint.FILE_NAME).exists() else ""
            raise RunOutputError(f"{describe_os_error(exc)}; the run stopped{hint}") from None


def _run_in(rd: RunDirectory, case: Case, out_dir: Path, progress: bool, resume: bool,
            observer: Callable[[RunState], None] | None, overwrite: bool, callback: Callable | None = None) -> dict:
    case_text = dump_case(case)
    ckpt = out_dir / checkpoint.FILE_NAME
    initial = build_particles(case)
    model = Model.from_case(case)
    motion = WallMotion(case, initial)
    motion.place(initial, 0.0)
    probes = ProbeSet(case, initial)
    domain = _Domain(initial, case.h)
    timer = StageTimer()
    data = data_files(case)
    if resume and ckpt.exists():
        ps, state, solver_state = checkpoint.load(ckpt, case_text)
        rd.adopt(case.name, data)
        changed = [f for f, digest in data.items() if rd.manifest.get("data_files", {}).get(f, digest) != digest]
        if changed:
            raise CheckpointError(f"{', '.join(changed)} changed since the run started: the resumed run would mix two "
                                  f"inputs; restore the file, or start again with `isph run ... --out {out_dir} "
                                  "--overwrite`")
        model.pressure.restore(solver_state)
        try:
            writer = ProbeWriter(out_dir / "probes.csv", probes.names, keep_rows=state.probe_rows, case=case)
        except ValueError as exc:
            raise CheckpointError(str(exc)) from None
        missing = [f for _, f in state.snapshots if not (out_dir / f).is_file()]
        if missing:
            warnings.warn(RunWarning(f"{len(missing)} snapshot(s) of this run are missing ({', '.join(missing[:3])}"
                                     f"{', ...' if len(missing) > 3 else ''}); they are left out of snapshots.pvd"),
                          stacklevel=3)
            state.snapshots = [e for e in state.snapshots if e[1] not in missing]
        snapshots = SnapshotSeries(out_dir, entries=state.snapshots, recorder=rd)
    else:  # a new run; or a resumed one killed before its first checkpoint, started again from t = 0
        rd.start(case.name, data, overwrite or resume, keep=("case.toml",) if resume else ())
        rd.record("case.toml", "probes.csv", "probes.json", "snapshots.pvd")
        tmp = out_dir / "case.toml.tmp"  # atomic: a kill never leaves half a case to resume
        tmp.write_text(case_text)
        tmp.replace(out_dir / "case.toml")
        ps = initial
        speed = float(np.sqrt((ps.u[:ps.n_fluid] ** 2).sum(axis=1)).max()) if ps.n_fluid else 0.0
        state = RunState(speed=speed, speed_body=speed, probe_next=case.output.probe_interval,
                         snapshot_next=case.output.snapshot_interval)
        writer = ProbeWriter(out_dir / "probes.csv", probes.names, case=case)
        snapshots = SnapshotSeries(out_dir, recorder=rd)
        with timer("io"):
            writer.write(0.0, probes.sample(ps))
            snapshots.write(0.0, ps)
    probe_due = _Schedule(case.output.probe_interval, state.probe_next)
    snap_due = _Schedule(case.output.snapshot_interval, state.snapshot_next) \
        if case.output.snapshot_interval > 0 else None

    def save_checkpoint() -> None:
        with timer("io"):
            writer.flush()
            state.probe_next = probe_due.next
            state.snapshot_next = snap_due.next if snap_due is not None else 0.0
            state.probe_rows = writer.rows
            state.snapshots = list(snapshots.entries)
            state.wall_seconds = wall_before + (time.perf_counter() - wall0)
            rd.record(checkpoint.FILE_NAME)
            checkpoint.save(ckpt, case_text, ps, state, model.pressure.state())

    status, message, failed, failed_at, bad_state = "completed", "", None, (0, 0.0), False
    t_end = case.time.t_end
    wall_before = state.wall_seconds
    wall0 = time.perf_counter()
    last_checkpoint = wall0
    bar = Progress(t_end, state.t, enabled=progress)
    try:
        with _StopRequest() as stop:
            while state.t < t_end * (1.0 - 1e-12):
                t, n = state.t, state.n
                nominal = next_dt(case, state.speed, state.speed_body)
                dt = _land_on(t_end - t, nominal)
                if dt < case.time.dt_min and t_end - t > case.time.dt_min:
                    idx, pos = _fastest(ps)
                    failed = StepCheck("time step collapsed", f"dt = {dt:.3e} s < time.dt_min = "
                                       f"{case.time.dt_min:g} s, max |u| = {state.speed:.3g} m/s (fastest particles "
                                       "named)", idx, pos)
                    failed_at = (n, t)
                    break
                before = (ps.x.copy(), ps.u.copy(), ps.p.copy())
                motion.before_step(ps, t, dt)
                try:
                    report = step(ps, model, dt, timer, tau=nominal)
                except PressureSolveError as exc:  # raised before the step changed the fluid
                    worst = np.argsort(-np.abs(exc.residual))[:_NAMED] if exc.residual is not None \
                        else np.zeros(0, dtype=int)
                    failed = StepCheck("pressure solve", f"{exc} (largest residuals named)", worst, ps.x[worst])
                    failed_at = (n + 1, t + dt)
                    bad_state = bool(motion)  # moving walls were already placed at t + dt
                    break
                motion.after_step(ps, t + dt)
                failed = _check_state(ps, before[0], domain, dt, case.h, report.max_speed)
                if failed is not None:
                    failed_at = (n + 1, t + dt)
                    bad_state = True
                    break
                gone = domain.removed(ps.x[:ps.n_fluid])
                if report.behind_walls is not None:  # spilled over the end of a wall onto it
                    gone |= report.behind_walls
                if gone.any():
                    state.n_removed += int(np.count_nonzero(gone))
                    ps = ps.without_fluid(gone)
                state.t, state.n, state.speed = t + dt, n + 1, report.max_speed
                state.speed_body = report.max_speed_body
                state.iterations_sum += report.ppe_iterations
                state.iterations_max = max(state.iterations_max, report.ppe_iterations)
                state.solves_sum += report.ppe_solves
                state.guarded_sum += report.n_wall_guarded
                state.released_sum += report.n_released
                state.collided_sum += report.n_collided
                state.shift_mean_sum += report.shift_mean
                state.shift_max = max(state.shift_max, report.shift_max)
                state.dt_min, state.dt_max = min(state.dt_min, dt), max(state.dt_max, dt)
                with timer("io"):
                    if probe_due.due(state.t):
                        writer.write(state.t, probes.sample(ps))
                    if (snap_due is not None and snap_due.due(state.t)) or _reaches(case.output.snapshot_times, t,
                                                                                     state.t):
                        snapshots.write(state.t, ps)
                bar.update(state.t, f"dt = {dt:.2e} s, PPE {report.ppe_iterations} it"
                           + (f", {state.n_removed} removed" if state.n_removed else ""))
                if observer is not None:
                    observer(state)
                if callback is not None:
                    callback(state, ps, report)
                now = time.perf_counter()
                if stop.signal is not None or (case.output.checkpoint_steps and
                                               state.n % case.output.checkpoint_steps == 0) or \
                        (case.output.checkpoint_interval and now - last_checkpoint >= case.output.checkpoint_interval):
                    save_checkpoint()
                    last_checkpoint = now
                if stop.signal is not None:
                    status = "interrupted"
                    message = (f"interrupted by signal {signal.Signals(stop.signal).name} after step {state.n}, "
                               f"t = {state.t:.6g} s; continue with `isph run --resume {out_dir}`")
                    break
    finally:
        bar.close()
        try:
            writer.close()
        except OSError:
            pass  # the error that stopped the loop (a full disk) is the one to report
    if failed is not None:
        status = "failed"
        message = failed.message(*failed_at)
        with timer("io"):
            rd.record("failed_state.vtu")
            write_vtu(out_dir / "failed_state.vtu", ps, failed_at[1])  # the state the check failed on
            if bad_state:  # the final snapshot is the last good state
                ps.x[:], ps.u[:], ps.p[:] = before
    wall = wall_before + (time.perf_counter() - wall0)
    with timer("io"):
        if status != "interrupted" and (not snapshots.entries or snapshots.entries[-1][0] != state.t):
            snapshots.write(state.t, ps)  # the final (or last good) state
    if status == "interrupted":
        raise RunInterrupted(message)
    steps = max(state.n, 1)
    summary = {
        "status": status, "message": message, "case": case.name, "scheme": case.solver.scheme,
        "steps": state.n, "t_end": state.t, "wall_seconds": wall, "n_particles": ps.n, "n_fluid": ps.n_fluid,
        "particle_steps_per_second": (state.n * ps.n / wall) if wall > 0 else 0.0,
        "ppe_iterations_mean": state.iterations_sum / steps,
        "ppe_iterations_max": state.iterations_max,
        "ppe_solves_mean": state.solves_sum / steps,
        "wall_seconds_per_simulated_second": wall / state.t if state.t > 0 else math.nan,
        "dt_min": state.dt_min if state.n else math.nan, "dt_max": state.dt_max if state.n else math.nan,
        "stage_seconds": dict(timer.seconds), "snapshots": len(snapshots.entries),
        "n_fluid_outside_walls": int(ps.n_fluid - np.count_nonzero(probes.inside(ps))),
        "n_removed": state.n_removed,
        # how often each safety net acted (particle-steps; shifts in dx): none of them is silent
        "safety_nets": {
            "wall_guard_moves": state.guarded_sum, "tension_released": state.released_sum,
            "collisions_damped": state.collided_sum, "shift_mean_dx": state.shift_mean_sum / steps,
            "shift_max_dx": state.shift_max,
        },
    }
    rd.record("summary.json")
    write_json(out_dir / "summary.json", summary)
    if status == "failed":
        raise SimulationError(f"{message} (last good state saved in {snapshots.pvd}, the failed one in "
                              f"{out_dir / 'failed_state.vtu'})")
    ckpt.unlink(missing_ok=True)  # a finished run needs no checkpoint
    return summary
