"""No safety net acts silently: summary.json and the final line count how often each fired
(issue 14, point 6)."""

import json

from isph.runtime.simulation import run_case
from isph.setup.cases import load_case


def test_the_summary_counts_every_safety_net_of_a_dam_break(tmp_path):
    case = load_case("dam_break", ["resolution.dx=0.05", "time.t_end=0.6", "solver.shifting.enabled=true"])
    nets = run_case(case, tmp_path, progress=False)["safety_nets"]
    assert set(nets) == {"wall_guard_moves", "tension_released", "collisions_damped", "shift_mean_dx",
                         "shift_max_dx"}
    # the surge hits the far wall at 0.45 s: particles near the surface are released from tension
    assert nets["tension_released"] > 0
    # the collision rule acts in the impact's jet (tens of thousands of particle-steps at 60 x 120)
    assert nets["collisions_damped"] > 0
    # shifting is on: it moved particles, never more than its cap (0.2 dx by default)
    assert 0.0 < nets["shift_mean_dx"] <= nets["shift_max_dx"] <= 0.2 + 1e-12
    assert json.loads((tmp_path / "summary.json").read_text())["safety_nets"] == nets


def test_without_shifting_the_shift_is_zero_and_the_final_line_names_the_nets(tmp_path, isph_cli):
    proc = isph_cli("run", "still_tank", "--out", str(tmp_path), "--set", "resolution.dx=0.05", "--set",
                    "time.t_end=0.02", "--set", "solver.shifting.enabled=false", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "safety nets (particle-steps): wall guard 0, tension release" in proc.stdout
    assert "shift mean 0 dx, max 0 dx" in proc.stdout
