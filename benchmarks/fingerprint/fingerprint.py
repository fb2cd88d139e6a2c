"""Fingerprint of the built-in cases: run short variants of each and keep every array of the final frame
and probes.csv, to show a refactoring changed no result (issue 13: bitwise or within 1e-12 of before).

    python benchmarks/fingerprint/fingerprint.py record DIR_BEFORE        # on the old code
    python benchmarks/fingerprint/fingerprint.py record DIR_AFTER         # on the new code
    python benchmarks/fingerprint/fingerprint.py compare DIR_BEFORE DIR_AFTER

``record DIR [variant ...]`` runs `isph run` (the one on PATH beside this Python) for each variant
(about 70 s for all 11 on 2 cores). ``compare`` prints the largest absolute difference per variant and
whether probes.csv is identical; it exits 1 if any differs. A variant whose run fails (the paper's rules
become unstable in the dam break) keeps its last good frame, which is compared all the same.
"""

import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np

VARIANTS = {
    "dam_break": ["time.t_end=0.4"],
    "dam_break_series_hl1": ["time.t_end=0.3"],
    "dam_break_series_hl2": ["time.t_end=0.2"],
    "solitary_impact": ["time.t_end=0.05", "resolution.dx=0.02"],
    "solitary_wave": ["time.t_end=0.05", "resolution.dx=0.02"],
    "still_tank": ["time.t_end=0.05"],
    "zhou_dam_break": ["time.t_end=0.35", "resolution.dx=0.02"],
    "dam_break/paper": ["time.t_end=0.3", "solver.walls.pressure=neumann", "solver.free_surface.pressure=zero",
                        "solver.shifting.enabled=false"],
    "dam_break/options": ["time.t_end=0.3", "solver.ppe.laplacian=shao_lo", "solver.shifting.speed=local",
                          "solver.shifting.velocity_correction=true", "solver.collisions.enabled=false",
                          "solver.ppe.density_invariance=everywhere", "solver.ppe.divergence=consistent",
                          "solver.walls.divergence_velocity=wall", "solver.ppe.blend=additive",
                          "solver.free_surface.tension_release=resolve", "solver.viscous_positions=current",
                          "solver.free_surface.detector=density", "solver.scheme=mls"],
    "dam_break/scipy": ["time.t_end=0.2", "solver.ppe.backend=scipy", "solver.ppe.amg=smoothed_aggregation",
                        "solver.scheme=sfdi", "solver.ppe.solver=gmres"],
    "dam_break/sph": ["time.t_end=0.2", "solver.scheme=sph", "solver.ppe.laplacian=corrected_near_surface",
                      "solver.ppe.amg_reuse=0", "solver.ppe.smoothing_sweeps=2"],
}


def record(root: Path, only: list[str]) -> None:
    isph = str(Path(sys.executable).with_name("isph"))
    for name in only or list(VARIANTS):
        out = root / name.replace("/", "-")
        cmd = [isph, "run", name.split("/")[0], "--out", str(out), "--overwrite", "--quiet"]
        for s in VARIANTS[name]:
            cmd += ["--set", s]
        r = subprocess.run(cmd, capture_output=True, text=True)
        print(f"{name:24s} exit {r.returncode}")
        mesh = meshio.read(sorted((out / "snapshots").glob("*.vtu"))[-1])
        np.savez(root / f"{out.name}.npz", points=mesh.points, **mesh.point_data)
        (root / f"{out.name}.probes.csv").write_bytes((out / "probes.csv").read_bytes())


def compare(a: Path, b: Path) -> bool:
    same = True
    for f in sorted(a.glob("*.npz")):
        A, B = np.load(f), np.load(b / f.name)
        worst = 0.0
        for k in A.files:
            if A[k].shape != B[k].shape:
                worst = np.inf
            elif A[k].size:
                worst = max(worst, float(np.max(np.abs(A[k].astype(float) - B[k].astype(float)))))
        probes = (a / f"{f.stem}.probes.csv").read_bytes() == (b / f"{f.stem}.probes.csv").read_bytes()
        same &= worst <= 1e-12 and probes
        print(f"{f.stem:24s} max|diff| {worst:.3e}  probes identical: {probes}")
    return same


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "record":
        record(Path(sys.argv[2]), sys.argv[3:])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(0 if compare(Path(sys.argv[2]), Path(sys.argv[3])) else 1)
    else:
        sys.exit(__doc__)
