"""`isph validate`: a built-in case against its reference, with pass/fail tolerances (issue 3).

* ``still_tank``: at the end, pressure within 2% of rho0 g (d - y) below the top two particle
  rows, max |u| below 1e-3 sqrt(g d), no fluid particle outside the tank.
* ``dam_break``: surge front within 5% of Martin & Moyce Table 2 for T <= 3.3 and column
  height within 5% of Table 6, at every tabulated point the run reached - for the column, before
  the bore reflected from the far wall of the closed tank comes back (their plane was open).

Each check compares the files a run wrote (probes.csv, the last snapshot, case.toml), so a run
directory can be validated again without rerunning (``isph validate --check-only``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .config import Case
from .io import read_probes, read_pvd
from .reference import martin_moyce_column, martin_moyce_front

FRONT_TOLERANCE = 0.05
COLUMN_TOLERANCE = 0.05
STILL_PRESSURE_TOLERANCE = 0.02
STILL_SPEED_FACTOR = 1e-3
VALIDATED = ("still_tank", "dam_break")


@dataclass
class Check:
    name: str
    value: float
    limit: float
    passed: bool
    detail: str = ""


def last_snapshot(run_dir: Path):
    """(time, meshio mesh) of the last frame of snapshots.pvd."""
    import meshio

    t, path = read_pvd(run_dir)[-1]
    return t, meshio.read(path)


def column_geometry(case: Case) -> tuple[float, float, float]:
    """(x0, L, H0): left edge, width and height of the (first) fluid region."""
    f = case.fluid[0]
    if f.shape == "rectangle":
        (x0, y0), (x1, y1) = f.min, f.max
    else:
        pts = np.array(f.points)
        x0, y0 = pts.min(axis=0)
        x1, y1 = pts.max(axis=0)
    return float(x0), float(x1 - x0), float(y1 - y0)


def dam_break_comparison(case: Case, run_dir: Path) -> dict:
    """Front and column height of a run against Martin & Moyce, at the tabulated points it reached."""
    header, data = read_probes(run_dir)
    _, L, H0 = column_geometry(case)
    g = float(np.linalg.norm(case.physics.gravity))
    t = data[:, 0]
    out = {"L": L, "H0": H0}
    if "front" in header:
        T_run = t * math.sqrt(2.0 * g / L)
        Z_run = data[:, header.index("front")] / L
        T_ref, Z_ref = martin_moyce_front()
        reached = T_ref <= T_run.max()
        Z_at = np.interp(T_ref[reached], T_run, Z_run)
        out["front"] = {"T": T_ref[reached].tolist(), "Z_ref": Z_ref[reached].tolist(), "Z_run": Z_at.tolist(),
                        "relative_error": ((Z_at - Z_ref[reached]) / Z_ref[reached]).tolist()}
    if "column" in header:
        tau_run = t * math.sqrt(g / L)
        H_run = data[:, header.index("column")] / H0
        ok = np.isfinite(H_run)
        tau_run, H_run = tau_run[ok], H_run[ok]
        tau_ref, H_ref = martin_moyce_column()
        # Martin & Moyce's plane was open; in a closed tank the bore reflected from the far wall comes
        # back and lifts the column again. Points after that return are not comparable.
        tau_return = reflected_bore_return(tau_run, H_run)
        reached = (tau_ref <= tau_run.max()) & (tau_ref < tau_return)
        H_at = np.interp(tau_ref[reached], tau_run, H_run)
        out["column"] = {"tau": tau_ref[reached].tolist(), "H_ref": H_ref[reached].tolist(),
                         "H_run": H_at.tolist(),
                         "relative_error": ((H_at - H_ref[reached]) / H_ref[reached]).tolist(),
                         "tau_reflected_bore": tau_return,
                         "excluded_tau": tau_ref[(tau_ref <= tau_run.max()) & ~reached].tolist()}
    return out


def reflected_bore_return(tau, height, rise: float = 0.05) -> float:
    """The first tau at which the column height (over H0) rises ``rise`` above its running minimum
    (the reflected bore reaching the column's wall); inf if it never does."""
    running_min = np.minimum.accumulate(height)
    back = np.flatnonzero(height > running_min + rise)
    return float(tau[back[0]]) if len(back) else math.inf


def check_dam_break(case: Case, run_dir: Path) -> list[Check]:
    cmp = dam_break_comparison(case, run_dir)
    checks = []
    for key, tol, label in (("front", FRONT_TOLERANCE, "surge front vs Martin & Moyce Table 2"),
                            ("column", COLUMN_TOLERANCE, "column height vs Martin & Moyce Table 6")):
        if key not in cmp or not cmp[key]["relative_error"]:
            checks.append(Check(label, math.nan, tol, False, f"no '{key}' probe data in the run"))
            continue
        err = np.abs(cmp[key]["relative_error"])
        k = int(np.argmax(err))
        at = cmp[key]["T" if key == "front" else "tau"][k]
        extra = ""
        if key == "column" and cmp[key]["excluded_tau"]:
            extra = (f"; tau >= {cmp[key]['tau_reflected_bore']:.2f} excluded (the reflected bore is back: "
                     f"{len(cmp[key]['excluded_tau'])} points)")
        checks.append(Check(label, float(err[k]), tol, bool(err.max() <= tol),
                            f"max |error| at {'T' if key == 'front' else 'tau'} = {at:.2f} over "
                            f"{len(err)} points{extra}"))
    return checks


def check_still_tank(case: Case, run_dir: Path) -> list[Check]:
    _, mesh = last_snapshot(run_dir)
    kind = mesh.point_data["kind"]
    fluid = kind == 0
    xy = mesh.points[fluid, :2]
    p = mesh.point_data["p"][fluid]
    u = mesh.point_data["u"][fluid]
    dx = case.resolution.dx
    f = case.fluid[0]
    depth = f.surface_level if f.surface_level is not None else f.max[1]
    g = float(np.linalg.norm(case.physics.gravity))
    exact = case.physics.rho0 * g * (depth - xy[:, 1])
    below = xy[:, 1] < depth - 2 * dx
    p_err = float(np.max(np.abs(p[below] - exact[below]) / exact[below]))
    speed = float(np.sqrt((u[:, :2] ** 2).sum(axis=1)).max())
    speed_limit = STILL_SPEED_FACTOR * math.sqrt(g * depth)
    walls = np.array([pt for w in case.walls for pt in w.points])
    lo, hi = walls.min(axis=0), walls.max(axis=0)
    outside = int(np.count_nonzero((xy[:, 0] <= lo[0]) | (xy[:, 0] >= hi[0]) | (xy[:, 1] <= lo[1])))
    return [
        Check("pressure vs rho0 g (d - y) below the top two rows", p_err, STILL_PRESSURE_TOLERANCE,
              p_err <= STILL_PRESSURE_TOLERANCE, "max relative error"),
        Check("max |u| at the end (m/s)", speed, speed_limit, speed <= speed_limit, "limit 1e-3 sqrt(g d)"),
        Check("fluid particles outside the tank", outside, 0, outside == 0),
    ]


CHECKS = {"still_tank": check_still_tank, "dam_break": check_dam_break}


def validate_run(case_name: str, case: Case, run_dir: Path) -> list[Check]:
    """Compare the run in ``run_dir`` with the reference of ``case_name``; writes validation.json."""
    checks = CHECKS[case_name](case, Path(run_dir))
    payload = {"case": case_name, "passed": all(c.passed for c in checks), "checks": [asdict(c) for c in checks]}
    if case_name == "dam_break":
        payload["comparison"] = dam_break_comparison(case, Path(run_dir))
    (Path(run_dir) / "validation.json").write_text(json.dumps(payload, indent=2, default=float))
    return checks


def format_checks(checks: list[Check]) -> str:
    lines = []
    for c in checks:
        mark = "PASS" if c.passed else "FAIL"
        lines.append(f"  {mark}  {c.name}: {c.value:.4g} (limit {c.limit:.4g}){'  - ' + c.detail if c.detail else ''}")
    return "\n".join(lines)
