"""Post-processing snapshots: read a finished run's frames and follow the particles by their ids.

    python examples/read_snapshots.py RUN_DIR

Every frame (.vtu, also readable by ParaView) carries each particle's id, kind (0 fluid, 1 wall, 2 dummy),
velocity u, pressure p, density rho, the wall normal and wall id, and the time (FieldData TimeValue).
"""

import sys

import numpy as np

import isph

result = isph.open_run(sys.argv[1] if len(sys.argv) > 1 else "runs/example_dam_break")
frames = result.snapshots()
t0, first = result.snapshot(0)
t1, last = result.snapshot(-1)
fluid0 = first.point_data["kind"] == 0
fluid1 = last.point_data["kind"] == 0
ids0, ids1 = first.point_data["id"][fluid0], last.point_data["id"][fluid1]
common, i0, i1 = np.intersect1d(ids0, ids1, return_indices=True)
travel = np.linalg.norm(last.points[fluid1][i1, :2] - first.points[fluid0][i0, :2], axis=1)
p = last.point_data["p"][fluid1]
print(f"{len(frames)} frames from t = {t0:g} to {t1:g} s; {len(common)} fluid particles in both")
print(f"mean travel {travel.mean():.3f} m, the farthest {travel.max():.3f} m (particle {common[np.argmax(travel)]})")
print(f"pressure at t = {t1:g} s: max {p.max():.0f} Pa, mean {p.mean():.0f} Pa")
