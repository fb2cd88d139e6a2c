"""isph against PySPH `sisph` on the same dam break over the same simulated interval, in one series
of alternating runs, printing the ratio of each pair and their median.

Both codes run single-threaded by default (``--threads``), one after the other, each in its own
process: PySPH through ``dam_break_isph_geometry.py`` in its own virtual environment (see that
file; times ``solver.solve()`` only, i.e. without case generation and compilation), isph through
``isph run dam_break`` (times the run loop, ``wall_seconds`` of summary.json, i.e. without imports
and particle set-up; a warm-up run first fills Numba's cache). Geometry: the paper's dam break,
0.5 m x 1.0 m column in a 2.0 m tank, 60 x 120 fluid particles (dx = 1/120 m) unless ``--dx``.

    python benchmarks/pysph/compare_isph.py --t-end 0.5 --pairs 3 \\
        --pysph-python /work/pysph-venv/bin/python --isph .venv/bin/isph

Prints one line per run and a closing line ``ratio (PySPH / isph) ...``. PySPH's sisph uses its
example's fixed step 0.25 h / (2 sqrt(2 g H)) with H = 1 m (``--timestep``; without it the example
falls back to 1e-3 s); isph its own CFL step.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _env(threads: int) -> dict:
    env = dict(os.environ)
    env.update(NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads), OMP_WAIT_POLICY="PASSIVE",
               OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return env


def run_pysph(python: str, dx: float, t_end: float, threads: int, out: Path) -> dict:
    h = 1.3 * dx
    dt = 0.25 * h / (2.0 * math.sqrt(2.0 * 9.81 * 1.0))
    cmd = [python, str(HERE / "dam_break_isph_geometry.py"), "--scheme", "sisph", "--dx", repr(dx),
           "--timestep", repr(dt), "--tf", repr(t_end), "--disable-output", "-q", "-d", str(out)]
    if threads > 1:
        cmd.append("--openmp")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(threads), cwd=HERE)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"PySPH failed:\n{proc.stderr[-2000:]}")
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT "))
    res = json.loads(line[len("RESULT "):])
    return {"code": "pysph sisph", "loop_s": res["solve_s"], "process_s": wall, "steps": res["steps"],
            "n": res["n_total"], "front": res["front_x_connected"]}


def run_isph(isph: str, dx: float, t_end: float, threads: int, out: Path) -> dict:
    cmd = [isph, "run", "dam_break", "--out", str(out), "--quiet", "--set", f"resolution.dx={dx!r}",
           "--set", f"time.t_end={t_end!r}"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(threads))
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"isph failed:\n{proc.stderr[-2000:]}")
    summary = json.loads((out / "summary.json").read_text())
    front = None
    rows = (out / "probes.csv").read_text().splitlines()
    if len(rows) > 1:
        head = rows[0].split(",")
        front = float(rows[-1].split(",")[head.index("front")]) if "front" in head else None
    return {"code": "isph", "loop_s": summary["wall_seconds"], "process_s": wall, "steps": summary["steps"],
            "n": summary["n_particles"], "front": front, "solves": summary["ppe_solves_mean"],
            "iterations": summary["ppe_iterations_mean"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--t-end", type=float, default=0.5, help="simulated end time (s), default 0.5")
    ap.add_argument("--dx", type=float, default=1.0 / 120, help="particle spacing (m), default 1/120 (60 x 120)")
    ap.add_argument("--pairs", type=int, default=3, help="alternating pairs of runs, default 3")
    ap.add_argument("--threads", type=int, default=1, help="threads for each code, default 1")
    ap.add_argument("--pysph-python", default="/work/pysph-venv/bin/python", help="python of PySPH's venv")
    ap.add_argument("--isph", default=str(Path(sys.executable).with_name("isph")), help="the isph command")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here (default: a temporary folder)")
    args = ap.parse_args(argv)
    if not Path(args.pysph_python).exists():
        print(f"compare_isph: no PySPH python at {args.pysph_python} (see dam_break_isph_geometry.py)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        base = args.out or Path(tmp)
        run_isph(args.isph, 0.05, 0.02, args.threads, base / "warmup")  # fills Numba's cache
        ratios, loops = [], {"pysph sisph": [], "isph": []}
        for k in range(args.pairs):
            pair = {}
            for code in ("pysph", "isph") if k % 2 == 0 else ("isph", "pysph"):
                out = base / f"{code}_{k}"
                res = (run_pysph(args.pysph_python, args.dx, args.t_end, args.threads, out) if code == "pysph"
                       else run_isph(args.isph, args.dx, args.t_end, args.threads, out))
                pair[code] = res
                loops[res["code"]].append(res["loop_s"])
                extra = (f", {res['solves']:.2f} solves and {res['iterations']:.1f} PPE iterations per step"
                         if "solves" in res else "")
                print(f"pair {k + 1} {res['code']:12s} loop {res['loop_s']:8.1f} s  process {res['process_s']:8.1f} s  "
                      f"{res['steps']:6d} steps  {res['n']:6d} particles  front {res['front']:.3f} m{extra}",
                      flush=True)
            ratios.append(pair["pysph"]["loop_s"] / pair["isph"]["loop_s"])
            print(f"pair {k + 1} ratio (PySPH / isph, loop time) {ratios[-1]:.2f}", flush=True)
    print(f"ratio (PySPH / isph) over {args.pairs} alternating pairs, dam break dx = {args.dx:.5g} m to t = "
          f"{args.t_end:g} s, {args.threads} thread(s): median {statistics.median(ratios):.2f} (pairs: "
          + ", ".join(f"{r:.2f}" for r in ratios)
          + f"); median loop s: PySPH {statistics.median(loops['pysph sisph']):.1f}, "
          f"isph {statistics.median(loops['isph']):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
