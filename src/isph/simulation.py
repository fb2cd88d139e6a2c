"""The run loop: time-step control, probes, snapshots, progress, summary, and clean failure.

A run writes into its directory: ``case.toml`` (the fully resolved case, rerunnable as is),
``probes.csv``, ``snapshots.pvd`` with ``snapshots/*.vtu``, and ``summary.json``. A run that
cannot continue (a pressure solve that does not converge, non-finite values, a collapsed
time step) stops with a message naming the step and time, saves the last good state as a
final snapshot, records ``status = "failed"`` in the summary, and raises
:class:`SimulationError` - it never goes on with a wrong field.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .config import Case, dump_case
from .initial_state import build_particles
from .io import ProbeWriter, SnapshotSeries, write_json
from .pressure import PressureSolveError
from .probes import ProbeSet
from .stepping import Model, StageTimer, step


class SimulationError(RuntimeError):
    """The run stopped before its end time; the message says where and why."""


def next_dt(case: Case, max_speed: float) -> float:
    """The fixed step, or the CFL-limited one: min(dt, cfl h / max|u|) (METHOD.md 8.2)."""
    dt = case.time.dt
    if case.time.cfl > 0.0 and max_speed > 0.0:
        dt = min(dt, case.time.cfl * case.h / max_speed)
    return dt


def _land_on(remaining: float, dt: float) -> float:
    """The step that reaches the end time without a sliver: the PPE sources scale as 1/dt and
    1/dt^2, so a last step of a small fraction of dt gives a pressure field far off the others.
    Within two steps of the end the remainder is split evenly."""
    if remaining <= dt:
        return remaining
    if remaining < 2.0 * dt:
        return 0.5 * remaining
    return dt


class _Schedule:
    """Fires every ``interval`` of simulated time (every call when interval is 0)."""

    def __init__(self, interval: float):
        self.interval = interval
        self.next = interval

    def due(self, t: float) -> bool:
        if self.interval <= 0.0:
            return True
        if t >= self.next - 1e-9 * self.interval:
            while self.next <= t + 1e-9 * self.interval:
                self.next += self.interval
            return True
        return False


def run_case(case: Case, out_dir: Path, progress: bool = True) -> dict:
    """Run ``case`` to its end time, writing into ``out_dir``; returns the summary."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "case.toml").write_text(dump_case(case))
    ps = build_particles(case)
    model = Model.from_case(case)
    probes = ProbeSet(case, ps)
    writer = ProbeWriter(out_dir / "probes.csv", probes.names)
    snapshots = SnapshotSeries(out_dir)
    timer = StageTimer()
    probe_due = _Schedule(case.output.probe_interval)
    snap_due = _Schedule(case.output.snapshot_interval) if case.output.snapshot_interval > 0 else None

    t, n = 0.0, 0
    with timer("io"):
        writer.write(t, probes.sample(ps))
        snapshots.write(t, ps)
    iterations: list[int] = []  # Krylov iterations per step, all its solves together
    solves: list[int] = []
    dts: list[float] = []
    speed = float(np.sqrt((ps.u[:ps.n_fluid] ** 2).sum(axis=1)).max()) if ps.n_fluid else 0.0
    status, message = "completed", ""
    t_end = case.time.t_end
    wall0 = time.perf_counter()
    bar = tqdm(total=t_end, disable=not progress, unit="s", dynamic_ncols=True,
               bar_format="{l_bar}{bar}| t = {n:.4f}/{total:.4g} s [{elapsed}<{remaining}{postfix}]")
    try:
        while t < t_end * (1.0 - 1e-12):
            dt = _land_on(t_end - t, next_dt(case, speed))
            if dt < case.time.dt_min and t_end - t > case.time.dt_min:
                raise SimulationError(f"time step collapsed to {dt:.3e} s (time.dt_min = {case.time.dt_min:g} s) "
                                      f"at step {n + 1}, t = {t:.6g} s, max |u| = {speed:.3g} m/s")
            report = step(ps, model, dt, timer)
            t += dt
            n += 1
            speed = report.max_speed
            if not (np.isfinite(ps.x).all() and np.isfinite(ps.u).all() and np.isfinite(ps.p).all()):
                bad = np.flatnonzero(~np.isfinite(ps.p) | ~np.isfinite(ps.x).all(axis=1))[:5]
                raise SimulationError(f"non-finite values at step {n}, t = {t:.6g} s, particles {bad.tolist()}")
            iterations.append(report.ppe_iterations)
            solves.append(report.ppe_solves)
            dts.append(dt)
            with timer("io"):
                if probe_due.due(t):
                    writer.write(t, probes.sample(ps))
                if snap_due is not None and snap_due.due(t):
                    snapshots.write(t, ps)
            bar.update(dt)
            bar.set_postfix_str(f"dt = {dt:.2e} s, PPE {report.ppe_iterations} it", refresh=False)
    except (PressureSolveError, SimulationError) as exc:
        status = "failed"
        message = str(exc) if isinstance(exc, SimulationError) else f"step {n + 1}, t = {t:.6g} s: {exc}"
    finally:
        bar.close()
        writer.close()
    wall = time.perf_counter() - wall0
    with timer("io"):
        if not snapshots.entries or snapshots.entries[-1][0] != t:
            snapshots.write(t, ps)  # the final (or last good) state
    summary = {
        "status": status, "message": message, "case": case.name, "scheme": case.solver.scheme,
        "steps": n, "t_end": t, "wall_seconds": wall, "n_particles": ps.n, "n_fluid": ps.n_fluid,
        "particle_steps_per_second": (n * ps.n / wall) if wall > 0 else 0.0,
        "ppe_iterations_mean": float(np.mean(iterations)) if iterations else 0.0,
        "ppe_iterations_max": int(max(iterations)) if iterations else 0,
        "ppe_solves_mean": float(np.mean(solves)) if solves else 0.0,
        "wall_seconds_per_simulated_second": wall / t if t > 0 else math.nan,
        "dt_min": min(dts) if dts else math.nan, "dt_max": max(dts) if dts else math.nan,
        "stage_seconds": dict(timer.seconds), "snapshots": len(snapshots.entries),
        "n_fluid_outside_walls": int(ps.n_fluid - np.count_nonzero(probes.inside(ps))),
    }
    write_json(out_dir / "summary.json", summary)
    if status == "failed":
        raise SimulationError(f"{message} (last good state saved in {snapshots.pvd})")
    return summary
