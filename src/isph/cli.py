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

from . import __version__

EXIT_USAGE = 2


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


def _output_dir(text: str) -> Path:
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a directory")
    return path


# ---------------------------------------------------------------------------- accuracy


def _add_accuracy(sub) -> None:
    from .accuracy import DEFAULT_H_OVER_DX, DEFAULT_N, DEFAULT_SEED, FIELDS
    from .kernels import KERNELS
    from .operators import SCHEMES

    p = sub.add_parser(
        "accuracy",
        help="gradient-accuracy study of the paper's section 4 (all schemes, uniform and random nodes)",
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
    from .accuracy import FIELDS, format_table, run_accuracy, write_outputs
    from .plots import plot_accuracy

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
        print("\nrank-deficient stencils that used a fallback row (SFDI, else standard SPH) (scheme, layout, N: count):")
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
        help="time the building blocks (neighbour search, gradient schemes)",
        description=(
            "Best-of-repeats wall times of the real code paths after a warm-up call: the neighbour "
            "search on uniformly random particles in the unit square (h = 1.3 dx), and prepare/apply "
            "of every gradient scheme on scrambled-Halton nodes. Prints a table; --out also writes bench.json."
        ),
    )
    p.add_argument("targets", nargs="*", type=_choice("neighbours", "gradients"), metavar="TARGET",
                   help="what to time: neighbours, gradients (default: both)")
    p.add_argument("--n", type=_int_at_least(16), nargs="+", default=None, metavar="N",
                   help="particle counts (default: 1e4 1e5 1e6 for neighbours, 1e4 1e5 4e5 for gradients)")
    p.add_argument("--repeats", type=_int_at_least(1), default=3, help="repetitions; the best is kept (default 3)")
    p.add_argument("--out", type=_output_dir, default=None, help="directory for bench.json (optional)")
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args) -> int:
    import json

    from .bench import bench_gradients, bench_neighbours, environment, format_records, records_as_dicts

    targets = args.targets or ["neighbours", "gradients"]
    print(f"isph bench: {environment()}")
    records = []
    if "neighbours" in targets:
        records += bench_neighbours(args.n or [10_000, 100_000, 1_000_000], repeats=args.repeats)
    if "gradients" in targets:
        records += bench_gradients(args.n or [10_000, 100_000, 400_000], repeats=args.repeats)
    print(format_records(records))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / "bench.json"
        path.write_text(json.dumps({"environment": environment(), "records": records_as_dicts(records)}, indent=1))
        print(f"wrote {path}")
    return 0


# ---------------------------------------------------------------------------- cases and check


def _add_cases(sub) -> None:
    p = sub.add_parser("cases", help="list the built-in cases", description="List the built-in cases, one line each.")
    p.set_defaults(func=_cmd_cases)
    p = sub.add_parser(
        "check",
        help="validate a case (built-in name or TOML file) without running it",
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
        "run", help="run a case",
        description=("Run a built-in case or a case file. Writes DIR/case.toml (the resolved case), "
                     "DIR/probes.csv, DIR/snapshots.pvd with DIR/snapshots/*.vtu, and DIR/summary.json."),
    )
    p.add_argument("case", metavar="CASE_OR_FILE", help="a built-in case name (see `isph cases`) or a TOML file")
    p.add_argument("--out", type=_output_dir, required=True, help="run directory (created if missing)")
    p.add_argument("--scheme", choices=list(SCHEMES), default=None, help="pressure-gradient scheme (overrides the case)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of the case, e.g. --set time.t_end=0.5 (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)


def _cmd_run(args) -> int:
    from .cases import load_case
    from .config import CaseError
    from .simulation import SimulationError, run_case

    overrides = list(args.overrides) + ([f"solver.scheme={args.scheme}"] if args.scheme else [])
    try:
        case = load_case(args.case, overrides)
        summary = run_case(case, args.out, progress=not args.quiet)
    except CaseError as exc:
        for problem in exc.problems:
            print(f"isph run: {problem}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationError as exc:
        print(f"isph run: the run stopped: {exc}", file=sys.stderr)
        return 1
    print(f"isph run: {summary['steps']} steps to t = {summary['t_end']:.4g} s in {summary['wall_seconds']:.1f} s "
          f"({summary['particle_steps_per_second']:.3g} particle-steps/s, PPE {summary['ppe_iterations_mean']:.1f} "
          f"iterations on average); results in {args.out}")
    return 0


def _add_plot(sub) -> None:
    p = sub.add_parser("plot", help="figures of a run directory (probe series, pressure snapshots)",
                       description="Plot the probe time series and up to six pressure-coloured snapshots of a "
                                   "run into RUN_DIR/plots.")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a directory written by `isph run`")
    p.set_defaults(func=_cmd_plot)


def _cmd_plot(args) -> int:
    from .plots import plot_run

    if not (args.run_dir / "probes.csv").exists() or not (args.run_dir / "snapshots.pvd").exists():
        raise UserError(f"{args.run_dir} is not a run directory (no probes.csv and snapshots.pvd)")
    for path in plot_run(args.run_dir):
        print(f"wrote {path}")
    return 0


def _cmd_cases(args) -> int:
    from .cases import builtin_cases

    for name, description in builtin_cases().items():
        print(f"{name:16s} {description}")
    return 0


def _cmd_check(args) -> int:
    from .cases import load_case
    from .config import CaseError
    from .initial_state import build_particles

    try:
        case = load_case(args.case, args.overrides)
        ps = build_particles(case)
    except CaseError as exc:
        for problem in exc.problems:
            print(f"isph check: {problem}", file=sys.stderr)
        return EXIT_USAGE
    print(f"{case.name}: ok - {ps.n_fluid} fluid, {ps.n_wall} wall and {ps.n_dummy} dummy particles, "
          f"dx = {case.resolution.dx:g} m, h = {case.h:g} m, scheme {case.solver.scheme}, "
          f"t_end = {case.time.t_end:g} s, {len(case.probes)} probes")
    return 0


# ---------------------------------------------------------------------------- entry point


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="isph", description="Incompressible SPH for violent free-surface flows (C1_KI ISPH).")
    parser.add_argument("--version", action="version", version=f"isph {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    _add_accuracy(sub)
    _add_bench(sub)
    _add_cases(sub)
    _add_run(sub)
    _add_plot(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UserError as exc:
        print(f"isph {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"isph {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
