"""`isph validate`: a built-in case against its reference, with pass/fail tolerances (issue 3).

* ``still_tank``: at the end, pressure within 2% of rho0 g (d - y) below the top two particle
  rows, max |u| below 1e-3 sqrt(g d), no fluid particle outside the tank.
* ``dam_break``: surge front within 5% of Martin & Moyce Table 2 once their time origin is
  matched - a constant shift of T fitted to the run and stated (their column was released by a
  gate, slower than the instant release of a model; the front as measured is shown beside it) - at
  every tabulated point the run reached before its front came to the far wall; the front within
  5% of PySPH ``sisph`` on the same geometry at t = 0.1-0.4 s (a second 2-D model, before the
  impact); and the column height within 5% of Table 6, before the bore reflected from the far wall
  of the closed tank comes back (their plane was open).

Each check compares the files a run wrote (probes.csv, the last snapshot, case.toml), so a run
directory can be validated again without rerunning (``isph validate --check-only``).

Beside the default, a run with the paper's boundary rules (:data:`PAPER_RULES`: Neumann wall rows
eq. (16), p = 0 on surface particles, no shifting, alpha = 0.01; docs/method.md §14) shows what each departure buys
(``isph validate --paper-rules``; a run that became unstable is reported as failed at its time).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..runtime.io import read_probes, read_pvd
from ..setup.config import Case
from .reference import martin_moyce_column, martin_moyce_front

FRONT_TOLERANCE = 0.05
#: the range of the fitted time offset of Martin & Moyce's front, in T = t sqrt(2 g / L)
TIME_OFFSET_RANGE = (-0.5, 1.0)
#: PySPH sisph's front is compared at these times (s): after the start, before the impact (0.45 s)
PYSPH_TIMES = (0.1, 0.4)
COLUMN_TOLERANCE = 0.05
STILL_PRESSURE_TOLERANCE = 0.02
STILL_SPEED_FACTOR = 1e-3
VALIDATED = ("still_tank", "dam_break")
#: the paper's boundary rules as case overrides (docs/method.md §14: the wall rows of eq. (16), §6.2; p = 0 on
#: surface particles, §5.5; no shifting, §9.1), and its source weight alpha = 0.01 of eq. (11) (the wave cases
#: default to alpha = 0, §4.3). The other departures (collisions, tension release, the wall guard, the corrected
#: Laplacian, ...) are safety nets or operator choices and stay at their defaults.
PAPER_RULES = ("solver.walls.pressure=neumann", "solver.free_surface.pressure=zero", "solver.shifting.enabled=false",
               "solver.ppe.alpha=0.01")
PAPER_RULE_KEYS = tuple(rule.split("=", 1)[0] for rule in PAPER_RULES)
#: the sub-directory of an ``isph validate --paper-rules`` run directory that holds the paper-rules run
PAPER_RULES_DIR = "paper_rules"


@dataclass
class Check:
    name: str
    value: float
    limit: float
    passed: bool
    detail: str = ""
    informative: bool = False  # shown for what it is, not a pass/fail (e.g. the front as measured)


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
        x0 = column_geometry(case)[0]
        z_wall = (max(pt[0] for w in case.walls for pt in w.points) - x0) / L  # the far wall, in Z
        near_wall = z_wall - case.resolution.dx / L

        def compare(shift: float) -> dict:
            """The front at T - shift against the table, at the points the run reached before its front
            came to the far wall."""
            T_at = T_ref - shift
            reached = (T_at >= 0.0) & (T_at <= T_run.max())
            Z_at = np.interp(T_at, T_run, Z_run)
            keep = reached & (Z_at < near_wall)
            return {"T": T_ref[keep].tolist(), "Z_ref": Z_ref[keep].tolist(), "Z_run": Z_at[keep].tolist(),
                    "relative_error": ((Z_at[keep] - Z_ref[keep]) / Z_ref[keep]).tolist(),
                    "excluded_T_at_wall": T_ref[reached & ~keep].tolist()}

        out["front"] = compare(0.0)
        shifts = np.arange(TIME_OFFSET_RANGE[0], TIME_OFFSET_RANGE[1] + 1e-9, 0.002)
        errors = [compare(sh)["relative_error"] for sh in shifts]
        cost = [np.mean(np.square(e)) if e else np.inf for e in errors]
        best = float(shifts[int(np.argmin(cost))])
        out["front_shifted"] = compare(best) | {"time_offset_T": best}
        out["z_wall"] = z_wall
        pysph = _pysph_front_comparison(t, data[:, header.index("front")], case)
        if pysph is not None:
            out["front_pysph"] = pysph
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


def _pysph_front_comparison(t: np.ndarray, front: np.ndarray, case: Case) -> dict | None:
    """The run's front against PySPH sisph's (src/isph/data) at PYSPH_TIMES, when the case is the
    built-in dam break's geometry (column 0.5 x 1.0 m against the left wall of a 2 m tank)."""
    from .reference import pysph_sisph_front

    x0, L, H0 = column_geometry(case)
    if not (abs(L - 0.5) < 1e-9 and abs(H0 - 1.0) < 1e-9 and abs(x0) < 1e-9):
        return None
    tr, zr = pysph_sisph_front()
    keep = (tr >= PYSPH_TIMES[0] - 1e-9) & (tr <= PYSPH_TIMES[1] + 1e-9) & (tr <= t[-1])
    if not keep.any():
        return None
    run = np.interp(tr[keep], t, front)
    return {"t": tr[keep].tolist(), "front_pysph": zr[keep].tolist(), "front_run": run.tolist(),
            "relative_error": ((run - zr[keep]) / zr[keep]).tolist()}


def reflected_bore_return(tau, height, rise: float = 0.05) -> float:
    """The first tau at which the column height (over H0) rises ``rise`` above its running minimum
    (the reflected bore reaching the column's wall); inf if it never does."""
    running_min = np.minimum.accumulate(height)
    back = np.flatnonzero(height > running_min + rise)
    return float(tau[back[0]]) if len(back) else math.inf


def check_dam_break(case: Case, run_dir: Path) -> list[Check]:
    """The front with Martin & Moyce's time origin matched (a check; as measured: shown), the front
    against PySPH sisph (a check, when the geometry is the built-in one), the column (a check)."""
    cmp = dam_break_comparison(case, run_dir)
    shifted = cmp.get("front_shifted", {})
    offset = shifted.get("time_offset_T", math.nan)
    items = (("front", FRONT_TOLERANCE, "surge front vs Martin & Moyce Table 2, as measured (T from the release)",
              "T", True),
             ("front_shifted", FRONT_TOLERANCE, f"surge front vs Martin & Moyce Table 2, their time origin matched "
              f"(a fitted offset {offset:+.3f} in T: the run at T - {offset:.3f} against the table at T)", "T", False),
             ("front_pysph", FRONT_TOLERANCE, f"surge front vs PySPH sisph, same geometry, t = {PYSPH_TIMES[0]:g}-"
              f"{PYSPH_TIMES[1]:g} s (a second 2-D model)", "t", False),
             ("column", COLUMN_TOLERANCE, "column height vs Martin & Moyce Table 6", "tau", False))
    checks = []
    for key, tol, label, axis, informative in items:
        if key == "front_pysph" and key not in cmp:
            continue  # another geometry: no PySPH reference
        if key not in cmp or not cmp[key]["relative_error"]:
            checks.append(Check(label, math.nan, tol, informative, f"no '{key.split('_')[0]}' probe data in the run",
                                informative))
            continue
        err = np.abs(cmp[key]["relative_error"])
        k = int(np.argmax(err))
        at = cmp[key][axis][k]
        extra = ""
        if key == "column" and cmp[key]["excluded_tau"]:
            extra = (f"; tau >= {cmp[key]['tau_reflected_bore']:.2f} excluded (the reflected bore is back: "
                     f"{len(cmp[key]['excluded_tau'])} points)")
        if key.startswith("front") and cmp[key].get("excluded_T_at_wall"):
            extra = f"; {len(cmp[key]['excluded_T_at_wall'])} points excluded (the front is at the far wall)"
        passed = bool(err.max() <= tol)
        checks.append(Check(label, float(err[k]), tol, passed or informative,
                            f"max |error| at {axis} = {at:.2f} over {len(err)} points{extra}"
                            + (f" ({'within' if passed else 'outside'} the tolerance; shown, not a check: the real "
                               "column was released by a gate, slower than at once)" if informative else ""),
                            informative))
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
    payload = {"case": case_name, "passed": all(c.passed for c in checks if not c.informative),
               "checks": [asdict(c) for c in checks]}
    if case_name == "dam_break":
        payload["comparison"] = dam_break_comparison(case, Path(run_dir))
    (Path(run_dir) / "validation.json").write_text(json.dumps(payload, indent=2, default=float))
    return checks


def run_status(summary: dict | None) -> str | None:
    """None for a run that completed; else what became of it: 'failed at t = 0.283 s' (the last good time,
    from its summary.json), 'not finished' or 'not run'."""
    if not summary:
        return "not run"
    status = summary.get("status")
    if status == "completed":
        return None
    if status == "failed":
        return f"failed at t = {float(summary.get('t_end', math.nan)):.3f} s"
    return "not finished"


def _check_key(c: Check) -> str:
    """A check's name up to its first parenthesis (which may hold a value of the run, e.g. a fitted offset)."""
    return c.name.split(" (")[0]


def paper_rules_comparison(checks: list[Check], paper_checks: list[Check] | None, paper_summary: dict | None) -> dict:
    """The default checks and those of the paper-rules run, check by check (validation.json's ``paper_rules``);
    a paper-rules run that did not complete has its status instead of values."""
    status = run_status(paper_summary)
    by_name = {_check_key(c): c for c in paper_checks or []} if status is None else {}
    rows = []
    for c in checks:
        p = by_name.get(_check_key(c))
        rows.append({"check": c.name, "limit": c.limit, "informative": c.informative, "default": c.value,
                     "default_passed": c.passed, "paper_rules": status or (p.value if p else math.nan),
                     "paper_rules_passed": None if status or p is None else p.passed,
                     "paper_rules_detail": p.detail if p else ""})
    return {"rules": list(PAPER_RULES), "status": status or "completed", "checks": rows}


def format_paper_rules(comparison: dict) -> str:
    """The checks with the paper-rules run as a second column ('failed at t = ...' when it did not complete)."""
    def cell(value, passed, informative):
        if isinstance(value, str):
            return value
        mark = "info" if informative else ("pass" if passed else "FAIL") if passed is not None else "-"
        return f"{value:.4g} {mark}"

    rows = [(r["check"], f"{r['limit']:.4g}", cell(r["default"], r["default_passed"], r["informative"]),
             cell(r["paper_rules"], r["paper_rules_passed"], r["informative"])) for r in comparison["checks"]]
    widths = [max(len(x[i]) for x in rows + [("check", "limit", "default", "paper rules")]) for i in range(4)]
    lines = ["  " + "  ".join(h.ljust(w) for h, w in zip(("check", "limit", "default", "paper rules"), widths))]
    lines += ["  " + "  ".join(v.ljust(w) for v, w in zip(r, widths)) for r in rows]
    return "\n".join(line.rstrip() for line in lines)


def format_checks(checks: list[Check]) -> str:
    lines = []
    for c in checks:
        mark = "info" if c.informative else ("PASS" if c.passed else "FAIL")
        lines.append(f"  {mark}  {c.name}: {c.value:.4g} (limit {c.limit:.4g}){'  - ' + c.detail if c.detail else ''}")
    return "\n".join(lines)
