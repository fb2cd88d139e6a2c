"""The ``isph`` command line.

Every user mistake ends in one line on stderr naming the problem and exit code 2;
tracebacks are reserved for bugs.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Sequence

from ._version import __version__
from .errors import RunInterrupted, RunOutputError
from .runtime.rundir import RunDirectoryError

EXIT_USAGE = 2

#: one line per command, for `isph --help`
_HELP = {
    'accuracy': "gradient-accuracy study of the paper's section 4 (all schemes, uniform and random nodes)",
    'bench': 'time the building blocks (neighbour search, gradient schemes) and the solver',
    'cases': 'list the built-in cases',
    'check': 'validate a case (built-in name or TOML file) without running it',
    'run': 'run a case, or resume an interrupted run',
    'plot': 'figures of run directories (probe series, pressure snapshots, Martin & Moyce)',
    'validate': 'run a built-in case and compare it with its reference',
    'studies': 'list the built-in studies',
    'study': 'run a study: a grid of runs (case x scheme x resolution) in parallel, then its report',
    'schema': 'print the case format as JSON Schema (for editors that validate case files)',
}


class UserError(Exception):
    """A mistake in the user's input; reported as one line, never a traceback."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _bounded_float(lo: float, hi: float):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (math.isfinite(value) and lo <= value <= hi):
            raise argparse.ArgumentTypeError(f"must be between {lo} and {hi}, got {text}")
        return value

    return parse


def _int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"must be at least {lo}, got {value}")
        return value

    return parse


def _choice(*choices: str):
    def parse(text: str) -> str:
        if text not in choices:
            raise argparse.ArgumentTypeError(f"invalid choice {text!r} (choose from {', '.join(choices)})")
        return text

    return parse


def _square_count(text: str) -> int:
    value = _int_at_least(16)(text)
    if math.isqrt(value) ** 2 != value:
        raise argparse.ArgumentTypeError(f"{value} is not a perfect square (uniform nodes need N = m^2)")
    return value


def _scheduler_address(text: str) -> str:
    """A Dask scheduler address: PROTOCOL://HOST:PORT (tcp, tls, ws, wss, inproc, ucx)."""
    import re

    if not re.fullmatch(r"(tcp|tls|ws|wss|ucx)://[^\s/:]+(:\d{1,5})?/?|inproc://\S+", text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a scheduler address; expected e.g. tcp://10.0.0.5:8786")
    return text


def _output_dir(text: str) -> Path:
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a directory")
    return path


# ---------------------------------------------------------------------------- accuracy


def _add_accuracy(sub) -> None:
    from .analysis.accuracy import DEFAULT_H_OVER_DX, DEFAULT_N, DEFAULT_SEED, FIELDS
    from .operators import SCHEMES
    from .sph.kernels import KERNELS

    p = sub.add_parser(
        "accuracy",
        help=_HELP["accuracy"],
        description=(
            "Differentiate a test function on N nodes in the unit square with every gradient scheme, "
            "on uniform (cell-centred lattice) and quasi-random (scrambled Halton) nodes, and report "
            "the mean absolute error of eq. (33) in the inner area and in the band within 2 dx of the "
            "edge. Writes accuracy.csv, accuracy.json and accuracy.png to --out."
        ),
    )
    p.add_argument("--out", type=_output_dir, required=True, help="directory for the outputs (created if missing)")
    p.add_argument("--function", choices=sorted(FIELDS), default="poly2",
                   help="test field: poly2 = x^2 + y^2 + x y (the paper's second-order polynomial, default); "
                        "sincos = sin(pi x) cos(pi y), a smooth non-polynomial field")
    p.add_argument("--n", type=_square_count, nargs="+", default=list(DEFAULT_N), metavar="N",
                   help=f"node counts, perfect squares (default: {' '.join(map(str, DEFAULT_N))})")
    p.add_argument("--h-over-dx", type=_bounded_float(0.6, 4.0), default=DEFAULT_H_OVER_DX,
                   help=f"smoothing length over node spacing, 0.6-4 (default {DEFAULT_H_OVER_DX})")
    p.add_argument("--schemes", nargs="+", choices=list(SCHEMES), default=list(SCHEMES), metavar="SCHEME",
                   help=f"gradient schemes to compare: {', '.join(SCHEMES)} (default: all)")
    p.add_argument("--kernel", choices=sorted(KERNELS), default="cubic_spline",
                   help="smoothing kernel (default cubic_spline)")
    p.add_argument("--seed", type=_int_at_least(0), default=DEFAULT_SEED,
                   help=f"seed of the scrambled Halton sequence (default {DEFAULT_SEED})")
    p.add_argument("--repeats", type=_int_at_least(1), default=3,
                   help="timing repeats per scheme and N; the best is reported (default 3)")
    p.set_defaults(func=_cmd_accuracy)


def _cmd_accuracy(args) -> int:
    from .analysis.accuracy import FIELDS, format_table, run_accuracy, write_outputs
    from .study.plots import plot_accuracy

    field = FIELDS[args.function]
    ns = sorted(set(args.n))
    print(f"isph accuracy: f = {field.formula}, h/dx = {args.h_over_dx}, kernel {args.kernel}, "
          f"N = {', '.join(map(str, ns))}")
    t0 = time.perf_counter()
    records, fallbacks = run_accuracy(
        schemes=args.schemes, ns=ns, function=args.function, h_over_dx=args.h_over_dx,
        seed=args.seed, kernel=args.kernel, repeats=args.repeats, log=print,
    )
    print()
    print(format_table(records))
    used = {k: v for k, v in fallbacks.items() if v}
    if used:
        print("\nrank-deficient stencils that used a fallback row (SFDI, else standard SPH) "
              "(scheme, layout, N: count):")
        for (s, layout, n), count in sorted(used.items()):
            print(f"  {s}, {layout}, {n}: {count}")
    else:
        print("\nno stencil needed a fallback row")
    paths = write_outputs(records, args.out)
    png = plot_accuracy(records, args.out / "accuracy.png",
                        title=f"f = {field.formula}, h/dx = {args.h_over_dx}")
    print(f"\nwrote {paths['csv']}, {paths['json']} and {png} ({time.perf_counter() - t0:.1f} s)")
    return 0


# ---------------------------------------------------------------------------- bench


def _add_bench(sub) -> None:
    p = sub.add_parser(
        "bench",
        help=_HELP["bench"],
        description=(
            "Best-of-repeats wall times of the real code paths after a warm-up call: the neighbour "
            "search on uniformly random particles in the unit square (h = 1.3 dx), and prepare/apply "
            "of every gradient scheme on scrambled-Halton nodes. `solver` times whole projection steps "
            "(particle-steps per second, time per stage, PPE iterations) on the dam break at 60 x 120 and "
            "120 x 240 fluid particles, on the same first steps of the dam break at 1e4, 3e4, 1e5 and 3e5 "
            "particles (and the ratio of the largest to the smallest cost per particle-step), and on the still "
            "tank from 1e3 to 1e6 particles; the repetitions run in rounds (several minutes). `memory` runs the "
            "still tank of --n particles (default 1e5) for --steps steps (default 2000) through the real run "
            "loop and reports the resident and peak memory every 200 steps. `run` times whole runs through "
            "the run loop: the paper's dam break (60 x 120) to 1.7 s and its first 0.5 s at about 30,000 "
            "particles (wall time, steps, PPE solves and iterations per step, stage split; several minutes). "
            "Prints a table; "
            "--out also writes bench.json."
        ),
    )
    p.add_argument("targets", nargs="*", type=_choice("neighbours", "gradients", "solver", "memory", "run"),
                   metavar="TARGET", help="what to time: neighbours, gradients, solver, memory, run (default: "
                                          "neighbours and gradients)")
    p.add_argument("--steps", type=_int_at_least(1), default=None,
                   help="solver: projection steps timed per case (fewer for the largest still tanks; default 50); "
                        "memory: steps run (default 2000)")
    p.add_argument("--n", type=_int_at_least(16), nargs="+", default=None, metavar="N",
                   help="particle counts (default: 1e4 1e5 1e6 for neighbours, 1e4 1e5 4e5 for gradients, "
                        "1e3 1e4 1e5 1e6 for the solver's still tank)")
    p.add_argument("--repeats", type=_int_at_least(1), default=3, help="repetitions; the best is kept (default 3)")
    p.add_argument("--out", type=_output_dir, default=None, help="directory for bench.json (optional)")
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args) -> int:
    import json
    from dataclasses import asdict

    from .bench import (
        bench_gradients,
        bench_neighbours,
        bench_solver,
        environment,
        format_records,
        format_solver_records,
        records_as_dicts,
        scaling_ratio,
    )

    targets = args.targets or ["neighbours", "gradients"]
    print(f"isph bench: {environment()}")
    records = []
    if "neighbours" in targets:
        records += bench_neighbours(args.n or [10_000, 100_000, 1_000_000], repeats=args.repeats)
    if "gradients" in targets:
        records += bench_gradients(args.n or [10_000, 100_000, 400_000], repeats=args.repeats)
    if records:
        print(format_records(records))
    solver = []
    if "solver" in targets:
        print(format_solver_records([]))
        sizes = args.n or [1_000, 10_000, 100_000, 1_000_000]
        solver = bench_solver(steps=args.steps or 50, still_sizes=sizes, repeats=args.repeats, progress=print)
        ratio = scaling_ratio(solver)
        if ratio is not None:
            print(f"scaling: the dam break's first {args.steps or 50} steps from 1e4 to 3e5 particles, largest / "
                  f"smallest cost per particle-step {ratio:.2f} (best of {args.repeats})")
    runs = []
    if "run" in targets:
        from .bench import bench_run, format_run_records

        runs = bench_run(out_dir=args.out / "runs" if args.out is not None else None,
                         progress=not getattr(args, "quiet", False))
        print(format_run_records(runs))
    memory = []
    if "memory" in targets:
        from .bench import bench_memory

        n = (args.n or [100_000])[0]
        summary, memory = bench_memory(n, steps=args.steps or 2000)
        ref = next((m for m in memory if m.step == 200), memory[0])
        print(f"memory: still tank, {summary['n_particles']} particles, {summary['steps']} steps, "
              f"{summary['wall_seconds']:.0f} s")
        print(f"{'step':>6} {'resident MiB':>13} {'peak MiB':>9} {'peak / peak at step 200':>24}")
        for m in memory:
            print(f"{m.step:6d} {m.rss_mb:13.1f} {m.peak_mb:9.1f} {m.peak_mb / ref.peak_mb:24.3f}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / "bench.json"
        path.write_text(json.dumps({"environment": environment(), "records": records_as_dicts(records),
                                    "solver": [asdict(r) for r in solver], "scaling_ratio": scaling_ratio(solver),
                                    "runs": [asdict(r) for r in runs],
                                    "memory": [asdict(m) for m in memory]}, indent=1))
        print(f"wrote {path}")
    return 0


# ---------------------------------------------------------------------------- cases and check


def _add_cases(sub) -> None:
    p = sub.add_parser("cases", help=_HELP["cases"], description="List the built-in cases, one line each.")
    p.set_defaults(func=_cmd_cases)
    p = sub.add_parser(
        "check",
        help=_HELP["check"],
        description=("Load the case, apply --set overrides, build its particles and report their numbers, or "
                     "every problem found, one line each (exit code 2). Nothing is run or written."),
    )
    p.add_argument("case", metavar="CASE_OR_FILE", help="a built-in case name (see `isph cases`) or a TOML file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key, e.g. --set time.t_end=0.5 --set solver.scheme=mls (repeatable)")
    p.set_defaults(func=_cmd_check)


def _add_run(sub) -> None:
    from .operators import SCHEMES

    p = sub.add_parser(
        "run", help=_HELP["run"],
        description=("Run a built-in case or a case file. Writes DIR/case.toml (the resolved case), "
                     "DIR/probes.csv, DIR/snapshots.pvd with DIR/snapshots/*.vtu, and DIR/summary.json; while "
                     "running, DIR/checkpoint.npz (every output.checkpoint_interval wall seconds, every "
                     "output.checkpoint_steps steps, and on Ctrl-C / SIGTERM). `isph run --resume DIR` continues "
                     "an interrupted or killed run from its last checkpoint, with the same results as an "
                     "uninterrupted run."),
    )
    p.add_argument("case", metavar="CASE_OR_FILE", nargs="?", default=None,
                   help="a built-in case name (see `isph cases`) or a TOML file (not with --resume)")
    p.add_argument("--out", type=_output_dir, default=None, help="run directory (created if missing)")
    p.add_argument("--resume", type=_output_dir, default=None, metavar="DIR",
                   help="continue the run in DIR (its case.toml and checkpoint.npz) instead of starting one")
    p.add_argument("--scheme", choices=list(SCHEMES), default=None,
                   help="pressure-gradient scheme (overrides the case)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of the case, e.g. --set time.t_end=0.5 (repeatable)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the finished, failed or interrupted run in --out DIR (deletes only the files that "
                        "run wrote, as listed in DIR/isph-run.json)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)


def _resume_case(run_dir: Path):
    """The case of an existing run directory, or None if that run has already completed; a
    UserError for a failed run (resuming would repeat the failure)."""
    import json

    from .setup.config import load_case_file

    if not (run_dir / "case.toml").is_file():
        raise UserError(f"{run_dir} holds no run to resume (no case.toml)")
    summary = run_dir / "summary.json"
    if not (run_dir / "checkpoint.npz").exists():
        try:
            info = json.loads(summary.read_text()) if summary.is_file() else {}
        except (OSError, ValueError):
            info = {}
        status = info.get("status") if isinstance(info, dict) else None
        if status == "completed":
            return None
        if status == "failed":
            raise UserError(f"the run in {run_dir} failed ({info.get('message') or 'see summary.json'}); resuming "
                            f"would only repeat it: change the case and start again with --overwrite")
        print(f"isph run: {run_dir} holds no checkpoint yet (the run stopped before its first one): starting it "
              "again from t = 0", file=sys.stderr)
    return load_case_file(run_dir / "case.toml")


def _show_warnings() -> None:
    """Run warnings (isph.runtime.simulation.RunWarning) as one line on stderr, without the source line."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"isph: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


def _cmd_run(args) -> int:
    from .runtime.checkpoint import CheckpointError
    from .runtime.rundir import RunDirectoryError
    from .runtime.simulation import SimulationError, run_case
    from .setup.cases import load_case
    from .setup.config import CaseError

    if args.resume is not None:
        if args.case or args.out or args.overrides or args.scheme or args.overwrite:
            raise UserError("--resume DIR takes the case from DIR/case.toml: give no case, --out, --set, --scheme "
                            "or --overwrite")
        out = args.resume
    else:
        if args.case is None or args.out is None:
            raise UserError("give a case and --out DIR (or --resume DIR)")
        out = args.out
    overrides = list(args.overrides) + ([f"solver.scheme={args.scheme}"] if args.scheme else [])
    try:
        if args.resume is not None:
            case = _resume_case(out)
            if case is None:
                print(f"isph run: the run in {out} has already completed; nothing to resume")
                return 0
        else:
            case = load_case(args.case, overrides)
        _show_warnings()
        summary = run_case(case, out, progress=not args.quiet, resume=args.resume is not None,
                           overwrite=args.overwrite)
    except CaseError as exc:
        for problem in exc.problems:
            print(f"isph run: {problem}", file=sys.stderr)
        return EXIT_USAGE
    except (CheckpointError, RunDirectoryError) as exc:
        raise UserError(str(exc)) from None
    except SimulationError as exc:
        print(f"isph run: the run stopped: {exc}", file=sys.stderr)
        return 1
    removed = summary.get("n_removed", 0)
    print(f"isph run: {summary['steps']} steps to t = {summary['t_end']:.4g} s in {summary['wall_seconds']:.1f} s "
          f"({summary['particle_steps_per_second']:.3g} particle-steps/s, PPE {summary['ppe_iterations_mean']:.1f} "
          f"iterations on average"
          + (f"; {removed} fluid particles removed after leaving the tank" if removed else "")
          + f"); results in {out}")
    nets = summary.get("safety_nets")
    if nets:
        print(f"isph run: safety nets (particle-steps): wall guard {nets['wall_guard_moves']}, tension release "
              f"{nets['tension_released']}, collisions {nets['collisions_damped']}; shift mean "
              f"{nets['shift_mean_dx']:.2g} dx, max {nets['shift_max_dx']:.2g} dx")
    return 0


def _add_plot(sub) -> None:
    p = sub.add_parser("plot", help=_HELP["plot"],
                       description="Plot the probe time series, up to six pressure-coloured snapshots and, for a "
                                   "dam break, the Martin & Moyce comparison of each run into RUN_DIR/plots. With "
                                   "--compare, also one Martin & Moyce figure with every run on it.")
    p.add_argument("run_dirs", type=Path, nargs="+", metavar="RUN_DIR", help="directories written by `isph run`")
    p.add_argument("--compare", type=Path, default=None, metavar="PNG",
                   help="write the surge front and column height of all the runs over Martin & Moyce to PNG")
    p.set_defaults(func=_cmd_plot)


def _cmd_plot(args) -> int:
    from .runtime.io import read_probes
    from .setup.config import load_case_file
    from .study.plots import plot_martin_moyce, plot_run

    for run_dir in args.run_dirs:
        if not (run_dir / "probes.csv").exists() or not (run_dir / "snapshots.pvd").exists():
            raise UserError(f"{run_dir} is not a run directory (no probes.csv and snapshots.pvd)")
    from .runtime.rundir import record_plots

    _show_warnings()
    for run_dir in args.run_dirs:
        paths = plot_run(run_dir)
        record_plots(run_dir, paths)
        for path in paths:
            print(f"wrote {path}")
    if args.compare is not None:
        runs = []
        for run_dir in args.run_dirs:
            case = load_case_file(run_dir / "case.toml")
            header, data = read_probes(run_dir)
            runs.append((f"{run_dir.name} ({case.solver.scheme})", case, header, data))
        print(f"wrote {plot_martin_moyce(runs, args.compare)}")
    return 0


def _add_validate(sub) -> None:
    from .analysis.validation import PAPER_RULES, PAPER_RULES_DIR, VALIDATED
    from .operators import SCHEMES

    p = sub.add_parser(
        "validate", help=_HELP["validate"],
        description=("Run still_tank or dam_break into DIR (as `isph run` does), compare it with its reference "
                     "(hydrostatics and rest; Martin & Moyce 1952), print every check, write DIR/validation.json "
                     "and the plots, and exit 1 if a tolerance is missed."),
    )
    p.add_argument("case", choices=list(VALIDATED), metavar="CASE", help=f"one of {', '.join(VALIDATED)}")
    p.add_argument("--out", type=_output_dir, required=True, help="run directory (created if missing)")
    p.add_argument("--scheme", choices=list(SCHEMES), default=None, help="pressure-gradient scheme")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of the case (repeatable)")
    p.add_argument("--check-only", action="store_true",
                   help="do not run: compare the run already in DIR (written by `isph run` or `isph validate`)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a run already in DIR (deletes only the files that run wrote)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--paper-rules", action="store_true",
                   help=f"also run the case with the paper's boundary rules ({', '.join(PAPER_RULES)}: Neumann wall "
                        f"rows, p = 0 on the surface, no shifting, alpha = 0.01) into DIR/{PAPER_RULES_DIR} and print "
                        "its checks as a second column beside the default's ('failed at t = ...' where that run became "
                        "unstable); the exit status is the default run's. With --check-only, the run already in "
                        f"DIR/{PAPER_RULES_DIR}")
    p.set_defaults(func=_cmd_validate)


def _cmd_validate(args) -> int:
    from .analysis.validation import VALIDATED, format_checks, validate_run
    from .runtime.rundir import RunDirectoryError, record_output, record_plots
    from .runtime.simulation import SimulationError, run_case
    from .setup.cases import load_case
    from .setup.config import CaseError, load_case_file
    from .study.plots import plot_run

    overrides = list(args.overrides) + ([f"solver.scheme={args.scheme}"] if args.scheme else [])
    status = 0
    try:
        if args.check_only:
            if args.overrides or args.scheme or args.overwrite:
                raise UserError("--check-only compares the run in DIR as it is: give no --set, --scheme or --overwrite")
            if not (args.out / "case.toml").exists():
                raise UserError(f"{args.out} holds no run (no case.toml); run without --check-only first")
            case = load_case_file(args.out / "case.toml")
            if case.name != args.case:
                raise UserError(f"{args.out} holds a run of {case.name!r}, not {args.case!r}: validate it as "
                                f"`isph validate {case.name} --check-only --out {args.out}`"
                                if case.name in VALIDATED else
                                f"{args.out} holds a run of {case.name!r}, which has no reference; `isph validate` "
                                f"checks {', '.join(VALIDATED)}")
        else:
            case = load_case(args.case, overrides)
            try:
                _show_warnings()
                run_case(case, args.out, progress=not args.quiet, overwrite=args.overwrite)
            except SimulationError as exc:
                print(f"isph validate: the run stopped: {exc}; comparing what it reached", file=sys.stderr)
                status = 1
    except CaseError as exc:
        for problem in exc.problems:
            print(f"isph validate: {problem}", file=sys.stderr)
        return EXIT_USAGE
    except RunDirectoryError as exc:
        raise UserError(str(exc)) from None
    record_output(args.out, "validation.json")
    checks = validate_run(args.case, case, args.out)
    record_plots(args.out, plot_run(args.out))
    passed = all(c.passed for c in checks if not c.informative)
    print(f"isph validate {args.case} ({case.solver.scheme}): {'passed' if passed else 'FAILED'}")
    print(format_checks(checks))
    if args.paper_rules:
        _validate_paper_rules(args, overrides, checks)
    print(f"details in {args.out / 'validation.json'}, figures in {args.out / 'plots'}")
    return status or (0 if passed else 1)


def _validate_paper_rules(args, overrides: list[str], checks) -> None:
    """`isph validate --paper-rules`: the same case with the paper's boundary rules in DIR/paper_rules, its
    checks beside the default's (printed and in DIR/validation.json); a run that failed shows when."""
    import json

    from .analysis.validation import (
        PAPER_RULES,
        PAPER_RULES_DIR,
        format_paper_rules,
        paper_rules_comparison,
        run_status,
        validate_run,
    )
    from .runtime.rundir import record_output
    from .runtime.simulation import SimulationError, run_case
    from .setup.cases import load_case
    from .setup.config import load_case_file

    paper_dir = args.out / PAPER_RULES_DIR
    if args.check_only:
        if not (paper_dir / "case.toml").exists():
            raise UserError(f"{paper_dir} holds no run (no case.toml); run with --paper-rules without --check-only "
                            "first")
        paper_case = load_case_file(paper_dir / "case.toml")
    else:
        paper_case = load_case(args.case, overrides + list(PAPER_RULES))
        try:
            run_case(paper_case, paper_dir, progress=not args.quiet, overwrite=args.overwrite)
        except SimulationError as exc:
            print(f"isph validate: the paper-rules run stopped: {exc}", file=sys.stderr)
        except RunDirectoryError as exc:
            raise UserError(str(exc)) from None
    summary_path = paper_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
    paper_checks = None
    if run_status(summary) is None:
        record_output(paper_dir, "validation.json")
        paper_checks = validate_run(args.case, paper_case, paper_dir)
    comparison = paper_rules_comparison(checks, paper_checks, summary)
    report = args.out / "validation.json"
    payload = json.loads(report.read_text())
    payload["paper_rules"] = comparison
    report.write_text(json.dumps(payload, indent=2, default=float))
    print(f"beside the default, the paper's boundary rules ({', '.join(PAPER_RULES)}; {paper_dir}): "
          + ("completed" if comparison["status"] == "completed" else comparison["status"]))
    print(format_paper_rules(comparison))


def _print_listing(entries: dict[str, str]) -> int:
    """One line per name, the descriptions aligned after the longest name."""
    width = max(map(len, entries), default=0)
    for name, description in entries.items():
        print(f"{name:{width}s}  {description}")
    return 0


def _cmd_cases(args) -> int:
    from .setup.cases import builtin_cases

    return _print_listing(builtin_cases())


def _cmd_check(args) -> int:
    from .runtime.moving_walls import WallMotion
    from .setup.cases import load_case
    from .setup.config import CaseError
    from .setup.initial_state import build_particles

    try:
        case = load_case(args.case, args.overrides)
        ps = build_particles(case)
        moving = WallMotion(case, ps)
    except CaseError as exc:
        problems = list(exc.problems)
        if exc.case is not None:  # only unknown keys: check the rest of the case too, to report all at once
            try:
                WallMotion(exc.case, build_particles(exc.case))
            except CaseError as more:
                problems += [p for p in more.problems if p not in problems]
        for problem in problems:
            print(f"isph check: {problem}", file=sys.stderr)
        return EXIT_USAGE
    print(f"{case.name}: ok - {ps.n_fluid} fluid, {ps.n_wall} wall and {ps.n_dummy} dummy particles, "
          f"dx = {case.resolution.dx:g} m, h = {case.h:g} m, scheme {case.solver.scheme}, "
          f"t_end = {case.time.t_end:g} s, {len(case.probes)} probes"
          + (f", moving walls: {', '.join(f'{w.name} ({w.law.__class__.__name__})' for w in moving.walls)}"
             if moving else ""))
    return 0


# ---------------------------------------------------------------------------- studies


def _add_study(sub) -> None:
    p = sub.add_parser("studies", help=_HELP["studies"],
                       description="List the built-in studies, one line each (docs/studies.md).")
    p.set_defaults(func=_cmd_studies)
    p = sub.add_parser(
        "study", help=_HELP["study"],
        description=("Run every run of a built-in study (see `isph studies`) or a study file into DIR/runs/<run>, "
                     "in parallel through dask.distributed (a local cluster with one worker per core, or "
                     "--scheduler), skipping runs that finished before (an interrupted study picks up where it "
                     "stopped). Then collect DIR/runs.csv and DIR/series.csv and write the study's tables, "
                     "figures and DIR/report.md. Exit status 1 if a run failed or a check of the report missed its "
                     "tolerance."),
    )
    p.add_argument("study", metavar="STUDY_OR_FILE", help="a built-in study name or a study TOML file")
    p.add_argument("--out", type=_output_dir, required=True, help="study directory (created if missing)")
    p.add_argument("--scheduler", type=_scheduler_address, default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler (e.g. tcp://10.0.0.5:8786); isph must be installed "
                        "on its workers and DIR must be visible to them")
    p.add_argument("--workers", type=_int_at_least(1), default=None,
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--threads-per-run", type=_int_at_least(1), default=None,
                   help="Numba threads of each run (default: cores / workers locally, 1 on --scheduler)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case key in every run, e.g. --set time.t_end=0.5 (repeatable)")
    p.add_argument("--report-only", action="store_true", help="run nothing: write the report of the runs in DIR")
    p.add_argument("--dry-run", action="store_true", help="list the runs and whether each is finished; run nothing")
    p.add_argument("--export", choices=["nc"], default=None,
                   help="also write the collected series as DIR/series.nc (netCDF for xarray: value(run, probe, "
                        "sample), t(run, sample), units per probe; docs/outputs.md)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_study)


def _cmd_studies(args) -> int:
    from .study.runner import builtin_studies

    return _print_listing(builtin_studies())


def _cmd_study(args) -> int:
    from .runtime.rundir import RunDirectoryError
    from .study.reports import write_report
    from .study.runner import StudyError, is_finished, load_study, resolve_cases, run_study

    try:
        study = load_study(args.study)
        cases = resolve_cases(study, args.overrides)
    except StudyError as exc:
        for problem in exc.problems:
            print(f"isph study: {problem}", file=sys.stderr)
        return EXIT_USAGE
    if args.dry_run:
        for run in study.runs:
            done = is_finished(args.out / "runs" / run.run_id, cases[run.run_id])
            print(f"{run.run_id:40s} {'finished' if done else 'to run'}")
        return 0
    if args.report_only:
        if not (args.out / "runs").is_dir():
            raise UserError(f"{args.out} holds no study runs (no runs/ folder)")
        report = write_report(study, cases, args.out)
        failed = []
    else:
        try:
            result = run_study(study, args.out, scheduler=args.scheduler, workers=args.workers,
                               threads_per_run=args.threads_per_run, extra_overrides=args.overrides,
                               progress=not args.quiet)
        except RunDirectoryError as exc:
            raise UserError(str(exc)) from None
        except OSError as exc:  # e.g. no scheduler at that address
            raise UserError(f"could not run the study: {exc}") from None
        report, failed = result.report, result.failed
        print(f"isph study {study.name}: {len(result.ran)} runs done now, {len(result.skipped)} finished before"
              + (f", {len(failed)} failed: {', '.join(failed)}" if failed else ""))
    for check in report.checks:
        print(f"  {'pass' if check.passed else 'FAIL'}  {check.name}: {check.value:.3g} (limit {check.limit:g}); "
              f"{check.detail}")
    print(f"report in {args.out / 'report.md'}; figures: {', '.join(str(p) for p in report.figures)}")
    if args.export:
        from .study.export import ExportError, export_study

        try:
            print(f"series exported to {export_study(args.out, args.export)}")
        except ExportError as exc:
            raise UserError(str(exc)) from None
    return 1 if failed or not all(c.passed for c in report.checks) else 0


# ---------------------------------------------------------------------------- schema


def _add_schema(sub) -> None:
    p = sub.add_parser(
        "schema", help=_HELP["schema"],
        description=("Print the case format as JSON Schema (draft 2020-12), generated from the case schema: types, "
                     "units, ranges, choices, required and unknown keys (docs/outputs.md). Cross-key and geometry "
                     "checks stay with `isph check`."),
    )
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="write it to FILE instead of stdout")
    p.set_defaults(func=_cmd_schema)


def _cmd_schema(args) -> int:
    from .setup.schema import schema_json

    text = schema_json()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        args.out.write_text(text)
    except OSError as exc:
        raise UserError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    print(f"JSON Schema of the case format written to {args.out}")
    return 0


# ---------------------------------------------------------------------------- entry point


#: the commands, in the order `isph --help` lists them, with the function that adds their parsers
_COMMANDS = (("accuracy", "_add_accuracy"), ("bench", "_add_bench"), ("cases", "_add_cases"),
             ("check", "_add_cases"), ("run", "_add_run"), ("plot", "_add_plot"), ("validate", "_add_validate"),
             ("studies", "_add_study"), ("study", "_add_study"), ("schema", "_add_schema"))


def _requested(argv: Sequence[str]) -> str | None:
    """The command named on the command line (the first word that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser. Only the requested command's parser is built in full (its choices come from the
    registries, whose imports - Numba, scipy - take a second); the others are listed with their help
    line, so `isph --help` and `isph --version` import nothing numerical. With ``argv`` None, every
    command is built in full (for documentation and tests)."""
    parser = _Parser(prog="isph", description="Incompressible SPH for violent free-surface flows (C1_KI ISPH).")
    parser.add_argument("--version", action="version", version=f"isph {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    wanted = None if argv is None else _requested(argv)
    full = {adder for name, adder in _COMMANDS if argv is None or name == wanted}
    done = set()
    for name, adder in _COMMANDS:
        if adder in full:
            if adder not in done:
                globals()[adder](sub)
                done.add(adder)
        else:
            sub.add_parser(name, help=_HELP[name])
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    command = "isph"
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        command = f"isph {args.command}"
        return args.func(args)
    except UserError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:  # Ctrl-C outside a run's own handler (e.g. while the modules load)
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the exit that follows must not be interrupted again
        print(f"{command}: interrupted", file=sys.stderr)
        return 130
    except RunInterrupted as exc:
        print(f"{command}: {exc}", file=sys.stderr)
        return 130
    except RunOutputError as exc:
        print(f"{command}: {exc}", file=sys.stderr)
        return 1
    except RunDirectoryError as exc:  # any command that writes a run (bench, study workers, ...)
        print(f"{command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into `head` and the like: stop quietly, as SIGPIPE would
        sys.stderr.close()
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
