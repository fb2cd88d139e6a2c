"""A parameter sweep without dask: the dam break's front at t = 0.3 s at three resolutions and two schemes.

    python examples/sweep.py [OUT_DIR] [--quick]

For large sweeps in parallel, write a study file and use `isph study` (docs/studies.md).
"""

import sys
from pathlib import Path

import isph

quick = "--quick" in sys.argv
base = Path(next((a for a in sys.argv[1:] if not a.startswith("--")), "runs/example_sweep"))
spacings = [0.05, 0.025] if quick else [0.025, 0.0125, 0.00833]
t_end = 0.1 if quick else 0.3

print(f"{'scheme':6s} {'dx (m)':>8s} {'front (m)':>10s} {'steps':>6s} {'wall s':>7s}")
for scheme in ("c1ki", "sph"):
    for dx in spacings:
        case = isph.load_case("dam_break", [f"resolution.dx={dx}", f"time.t_end={t_end}", f"solver.scheme={scheme}"])
        result = isph.run(case, base / f"{scheme}-dx{dx}", overwrite=True)
        front = float(result.probes["front"].iloc[-1])
        print(f"{scheme:6s} {dx:8.4g} {front:10.4f} {result.summary['steps']:6d} {result.summary['wall_seconds']:7.1f}")
