"""Benchmarks of the building blocks, on the real code paths.

Every figure is the best wall time of several repetitions after a warm-up call
(so Numba compilation is excluded). Timings are never asserted in tests.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numba
import numpy as np

from .analysis.accuracy import unit_square_nodes
from .operators import SCHEMES, Stencil, get_scheme
from .sph.neighbours import find_neighbours

H_OVER_DX = 1.3


@dataclass(frozen=True)
class BenchRecord:
    """One benchmark figure."""

    what: str
    n: int
    seconds: float
    per_particle_us: float
    detail: str


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """Best wall time of ``repeats`` calls of ``fn``."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_neighbours(ns: Sequence[int], repeats: int = 3, seed: int = 0) -> list[BenchRecord]:
    """Cell-linked-list search of uniformly random particles in the unit square, h = 1.3 dx, radius 2h."""
    rng = np.random.default_rng(seed)
    find_neighbours(rng.random((100, 2)), 0.1)  # compile
    out = []
    for n in ns:
        x = rng.random((n, 2))
        radius = 2.0 * H_OVER_DX / math.sqrt(n)
        nl = find_neighbours(x, radius)
        t = best_time(lambda: find_neighbours(x, radius), repeats)
        out.append(BenchRecord("neighbours", n, t, t / n * 1e6, f"{nl.nnz / n:.1f} neighbours per particle"))
    return out


def bench_gradients(ns: Sequence[int], schemes: Sequence[str] = tuple(SCHEMES), repeats: int = 5) -> list[BenchRecord]:
    """prepare() and gradient() of each scheme on scrambled-Halton nodes, h = 1.3 dx."""
    small = unit_square_nodes("random", 64)
    st = Stencil.build(small, 1 / 64, H_OVER_DX / 8)
    for name in schemes:
        get_scheme(name).prepare(st).gradient(small[:, 0])  # compile
    out = []
    for n in ns:
        x = unit_square_nodes("random", n)
        dx = 1.0 / math.sqrt(n)
        st = Stencil.build(x, dx * dx, H_OVER_DX * dx)
        f = np.sin(x[:, 0]) * np.cos(x[:, 1])
        for name in schemes:
            scheme = get_scheme(name)
            op = scheme.prepare(st)
            tp = best_time(lambda: scheme.prepare(st), repeats)
            ta = best_time(lambda: op.gradient(f), repeats)
            out.append(BenchRecord(f"gradient {name} prepare", n, tp, tp / n * 1e6, f"{op.n_fallback} fallbacks"))
            out.append(BenchRecord(f"gradient {name} apply", n, ta, ta / n * 1e6, "two CSR products"))
    return out


def environment() -> str:
    """One line describing the threads the figures were measured with."""
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(f"{i['internal_api']} {i['num_threads']} threads" for i in threadpool_info())
    except Exception:  # threadpoolctl is optional
        blas = "BLAS threads unknown"
    return f"numba {numba.__version__} with {numba.get_num_threads()} threads; {blas}"


def format_records(records: Sequence[BenchRecord]) -> str:
    lines = [f"{'what':28s} {'N':>9s} {'seconds':>10s} {'us/particle':>12s}  detail"]
    for r in records:
        lines.append(f"{r.what:28s} {r.n:9d} {r.seconds:10.4f} {r.per_particle_us:12.3f}  {r.detail}")
    return "\n".join(lines)


def records_as_dicts(records: Sequence[BenchRecord]) -> list[dict]:
    return [asdict(r) for r in records]


@dataclass(frozen=True)
class SolverBenchRecord:
    """Cost of whole projection steps (stepping.step) on a case."""

    case: str
    n_particles: int
    n_fluid: int
    steps: int
    seconds_per_step: float
    particle_steps_per_second: float
    ppe_iterations_mean: float
    stage_seconds_per_step: dict


def _still_tank_for(n_target: int):
    """The built-in still tank (1.0 m x 0.5 m) with dx chosen for about n_target particles of all kinds."""
    from .setup.cases import load_case

    # fluid 2:1 and about 3 dummy layers plus a wall layer around three sides
    dx = 1.0
    for _ in range(40):
        n_fluid = (1.0 / dx) * (0.5 / dx)
        n_all = n_fluid + 4 * (1.0 / dx + 2 * 0.8 / dx)
        dx *= math.sqrt(n_all / n_target)
    return load_case("still_tank", [f"resolution.dx={dx:.6g}"])


def bench_solver_case(case, steps: int, warmup: int = 3, label: str | None = None) -> SolverBenchRecord:
    """Time ``steps`` projection steps of ``case`` from its initial state, after ``warmup`` steps
    (Numba compilation, first AMG hierarchy). Each step takes the run loop's time step
    (:func:`isph.runtime.simulation.next_dt`: the case's dt, cut by its CFL rule). Every call starts
    afresh (new particles, new solver state), so repeated calls time the same steps."""
    from .runtime.simulation import next_dt
    from .setup.initial_state import build_particles
    from .solver.stepping import Model, StageTimer, step

    ps = build_particles(case)
    model = Model.from_case(case)
    dt = case.time.dt
    warm = StageTimer()
    for _ in range(warmup):
        report = step(ps, model, dt, warm)
        dt = next_dt(case, report.max_speed, report.max_speed_body)
    timer = StageTimer()
    iterations = []
    t0 = time.perf_counter()
    for _ in range(steps):
        report = step(ps, model, dt, timer)
        iterations.append(report.ppe_iterations)
        dt = next_dt(case, report.max_speed, report.max_speed_body)
    wall = time.perf_counter() - t0
    return SolverBenchRecord(
        label or case.name, ps.n, ps.n_fluid, steps, wall / steps, ps.n * steps / wall, float(np.mean(iterations)),
        {k: v / steps for k, v in sorted(timer.seconds.items())})


def best_of_rounds(jobs: Sequence[tuple[str, object, int]], repeats: int, progress=print) -> list[SolverBenchRecord]:
    """The fastest of ``repeats`` timings of each job (label, case, steps), the jobs run in turn in every
    round (1, 2, 3, 1, 2, 3, ...) so that a slow spell of a shared machine does not fall on one job's
    repetitions alone. The steps are the same in every repetition (each starts afresh)."""
    best: dict[int, SolverBenchRecord] = {}
    for round_ in range(repeats):
        for k, (label, case, steps) in enumerate(jobs):
            r = bench_solver_case(case, steps, label=label)
            if repeats > 1:
                progress(f"  {label}: round {round_ + 1} / {repeats}, {1e6 / r.particle_steps_per_second:.2f} us a "
                         "particle-step")
            if k not in best or r.seconds_per_step < best[k].seconds_per_step:
                best[k] = r
    out = [best[k] for k in range(len(jobs))]
    progress(format_solver_records(out, header=False))
    return out


def _dam_break_for(n_target: int):
    """The paper's dam break with dx chosen for about n_target particles of all kinds (fluid 1:2,
    a wall layer and three dummy layers along 1.5 + 2 + 1.5 m of tank)."""
    from .setup.cases import load_case

    dx = 0.5 / 60
    for _ in range(40):
        n_all = 0.5 / dx * (1.0 / dx) + 4 * 5.0 / dx
        dx *= math.sqrt(n_all / n_target)
    return load_case("dam_break", [f"resolution.dx={dx!r}"])


#: the label of the scaling case's records (followed by the target size): :func:`scaling_ratio` reads them
SCALING_LABEL = "dam_break ~"


def bench_solver(targets: Sequence[str] = ("dam_break", "dam_break_scaling", "still_tank"), steps: int = 50,
                 still_sizes: Sequence[int] = (1_000, 10_000, 100_000, 1_000_000),
                 dam_sizes: Sequence[int] = (10_000, 30_000, 100_000, 300_000), repeats: int = 1, progress=print):
    """The solver benchmark, each figure the fastest of ``repeats`` (:func:`best_of_rounds`): the dam
    break at the paper's resolution (60 x 120 fluid) and at about 30,000 fluid particles (120 x 240);
    the same first ``steps`` steps of the dam break from 1e4 to 3e5 particles (the cost per
    particle-step should not grow with N: :func:`scaling_ratio`); the still tank from 1e3 to 1e6
    particles (fewer steps for the largest)."""
    from .setup.cases import load_case

    out = []
    if "dam_break" in targets:
        jobs = [(label, load_case("dam_break", [f"resolution.dx={dx!r}"]), steps)
                for dx, label in ((0.5 / 60, "dam_break 60x120"), (0.5 / 120, "dam_break 120x240"))]
        out += best_of_rounds(jobs, repeats, progress)
    if "dam_break_scaling" in targets:
        jobs = [(f"{SCALING_LABEL}{n:.0e}", _dam_break_for(n), steps) for n in dam_sizes]
        out += best_of_rounds(jobs, repeats, progress)
    if "still_tank" in targets:
        jobs = [(f"still_tank ~{n:.0e}", _still_tank_for(n), max(3, min(steps, int(steps * 1e5 / n))))
                for n in still_sizes]
        out += best_of_rounds(jobs, repeats, progress)
    return out


def scaling_ratio(records: Sequence[SolverBenchRecord]) -> float | None:
    """Largest over smallest cost per particle-step of the dam break's scaling case (None without it)."""
    costs = [1.0 / r.particle_steps_per_second for r in records if r.case.startswith(SCALING_LABEL)]
    return max(costs) / min(costs) if len(costs) > 1 else None


_STAGES = ("neighbours", "operators", "free_surface", "ppe_assembly", "ppe_solve")


def format_solver_records(records: Sequence[SolverBenchRecord], header: bool = True) -> str:
    lines = []
    if header:
        lines.append(f"{'case':20s} {'N':>8s} {'fluid':>8s} {'steps':>5s} {'s/step':>8s} {'us/p-step':>9s} "
                     f"{'PPE it':>6s}  " + " ".join(f"{s:>12s}" for s in _STAGES))
    for r in records:
        split = " ".join(f"{r.stage_seconds_per_step.get(s, 0.0) / r.seconds_per_step * 100:11.0f}%" for s in _STAGES)
        lines.append(f"{r.case:20s} {r.n_particles:8d} {r.n_fluid:8d} {r.steps:5d} {r.seconds_per_step:8.4f} "
                     f"{1e6 / r.particle_steps_per_second:9.2f} {r.ppe_iterations_mean:6.1f}  {split}")
    return "\n".join(lines)


@dataclass(frozen=True)
class RunBenchRecord:
    """A whole run through `isph run`'s loop (simulation.run_case): what users wait for."""

    label: str
    n_particles: int
    n_fluid: int
    t_end: float
    wall_seconds: float
    steps: int
    solves_per_step: float
    iterations_per_step: float
    iterations_per_solve: float
    stage_share: dict
    threads: int


#: the runs of `isph bench run`: the paper's dam break to its end, and the first 0.5 s (past the
#: impact on the right wall, t ~ 0.45 s) at about 30,000 particles
RUNS = (
    ("dam_break 60x120 to 1.7 s", "dam_break", []),
    ("dam_break 30k to 0.5 s", "dam_break", [f"resolution.dx={0.5 / 120!r}", "time.t_end=0.5"]),
)


def bench_run(runs=RUNS, out_dir: Path | None = None, progress: bool = True) -> list[RunBenchRecord]:
    """Time whole runs through the run loop (probes, snapshots and checkpoints as in `isph run`), after a
    short warm-up run that loads every compiled kernel. Wall time is the loop's (summary.json), without
    the imports and the particle set-up. The run directories are kept under ``out_dir`` (run0, run1, ...)
    when it is given."""
    import tempfile

    from .runtime.simulation import run_case
    from .setup.cases import load_case

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(out_dir) if out_dir is not None else Path(tmp)
        # the benchmark owns its run directories: a second `isph bench run --out DIR` replaces them
        run_case(load_case("dam_break", ["resolution.dx=0.05", "time.t_end=0.02"]), base / "warmup", progress=False,
                 overwrite=True)
        for k, (label, name, sets) in enumerate(runs):
            summary = run_case(load_case(name, sets), base / f"run{k}", progress=progress, overwrite=True)
            stages = summary["stage_seconds"]
            total = sum(stages.values())
            out.append(RunBenchRecord(
                label, summary["n_particles"], summary["n_fluid"], summary["t_end"], summary["wall_seconds"],
                summary["steps"], summary["ppe_solves_mean"], summary["ppe_iterations_mean"],
                summary["ppe_iterations_mean"] / max(summary["ppe_solves_mean"], 1e-12),
                {k: v / total for k, v in sorted(stages.items())}, numba.get_num_threads()))
    return out


def format_run_records(records: Sequence[RunBenchRecord]) -> str:
    lines = [f"{'run':28s} {'N':>7s} {'wall s':>8s} {'steps':>6s} {'solves/step':>11s} {'its/step':>8s} "
             f"{'its/solve':>9s}  stage split"]
    for r in records:
        split = ", ".join(f"{k} {v * 100:.0f}%" for k, v in r.stage_share.items())
        lines.append(f"{r.label:28s} {r.n_particles:7d} {r.wall_seconds:8.1f} {r.steps:6d} {r.solves_per_step:11.2f} "
                     f"{r.iterations_per_step:8.1f} {r.iterations_per_solve:9.1f}  {split}")
    return "\n".join(lines)


@dataclass
class MemorySample:
    step: int
    rss_mb: float
    peak_mb: float


def _memory_mb() -> tuple[float, float]:
    """(resident, peak resident) memory of this process in MiB (Linux /proc; else the peak twice)."""
    try:
        fields = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines() if ":" in line)
        return int(fields["VmRSS"].split()[0]) / 1024.0, int(fields["VmHWM"].split()[0]) / 1024.0
    except (OSError, KeyError, ValueError):
        import resource

        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        return peak, peak


def bench_memory(n_target: int = 100_000, steps: int = 2000, every: int = 200, out_dir: Path | None = None,
                 progress: bool = True) -> tuple[object, list[MemorySample]]:
    """Run the still tank of about ``n_target`` particles for ``steps`` steps through the real run
    loop (probes every step, a snapshot every ``every`` steps, checkpoints on their default
    schedule) and sample the resident and peak memory every ``every`` steps."""
    import tempfile

    from .runtime.simulation import run_case

    base = _still_tank_for(n_target)
    dt = base.time.dt
    from .setup.cases import load_case

    case = load_case("still_tank", [f"resolution.dx={base.resolution.dx!r}", f"time.t_end={steps * dt!r}",
                                    f"output.snapshot_interval={every * dt!r}", "output.probe_interval=0"])
    samples = [MemorySample(0, *_memory_mb())]

    def observe(state) -> None:
        if state.n % every == 0:
            samples.append(MemorySample(state.n, *_memory_mb()))

    with tempfile.TemporaryDirectory() as tmp:
        summary = run_case(case, Path(out_dir) if out_dir else Path(tmp), progress=progress, observer=observe,
                           overwrite=True)
    return summary, samples
