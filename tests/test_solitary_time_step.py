"""Time-step convergence of the solitary wave (issue 14 point 4; docs/validation.md, "Time step,
surface rule and the density-invariance weight").

A coarse wave (d/dx = 5) in a 5 m tank, crest at a gauge 3 m from the piston. Without the
density-invariance source (alpha = 0) the crest does not depend on dt: the projection is converged
in time at the paper's dt. With it, the crest loses height by a relaxation whose time constant is
tau = dt / alpha (the source removes the fraction alpha of the kernel-sum density error each step):
two runs with the same tau and different dt lose the same height, and both lose more than alpha = 0.
"""

import pytest

from isph.analysis.solitary import crest
from isph.runtime.io import read_probes
from isph.runtime.simulation import run_case
from isph.setup.cases import load_case

GAUGE_X = 3.0
A = 0.05


def _crest_at_gauge(tmp_path, alpha: float, dt: float) -> float:
    """Crest height at GAUGE_X in per cent of A."""
    case = load_case("solitary_wave_20m", [
        "resolution.dx=0.05", "time.t_end=3.8", f"time.dt={dt}", f"solver.ppe.alpha={alpha}",
        "solver.free_surface.pressure=zero", "walls.tank.points=[[-0.1, 0.0], [5.0, 0.0], [5.0, 0.6]]",
        "fluid.water.max=[5.0, 0.25]", f"probes.G5.x={GAUGE_X}", "probes.G10.x=4.0", "probes.G15.x=4.5",
        "output.snapshot_interval=0", "output.checkpoint_interval=0"])
    out = tmp_path / f"a{alpha}_dt{dt}"
    run_case(case, out, progress=False)
    names, data = read_probes(out)
    h, tc = crest(data[:, 0], data[:, names.index("G5")])
    assert tc < data[-1, 0] - 0.3, "the crest had not passed the gauge at the end of the run"
    return 100.0 * h / A


@pytest.fixture(scope="module")
def crest_of(tmp_path_factory):
    """crest_of(alpha, dt): each run once per worker process (the two tests share the alpha = 0 run)."""
    tmp, done = tmp_path_factory.mktemp("solitary_dt"), {}

    def get(alpha: float, dt: float) -> float:
        if (alpha, dt) not in done:
            done[alpha, dt] = _crest_at_gauge(tmp, alpha, dt)
        return done[alpha, dt]

    return get


def test_without_density_invariance_the_crest_is_converged_in_dt(crest_of):
    # measured 96.56 / 96.53 % of A at dt = 2e-3 / 1e-3
    assert abs(crest_of(0.0, 2e-3) - crest_of(0.0, 1e-3)) < 0.2


def test_density_invariance_loss_depends_on_dt_over_alpha_only(crest_of):
    # tau = 0.1 s in both (measured 92.48 / 92.44 %; alpha = 0.01 at dt = 2e-3, tau = 0.2 s: 91.35 %)
    paper, same_tau = crest_of(0.01, 1e-3), crest_of(0.02, 2e-3)
    assert abs(paper - same_tau) < 0.5
    # and the relaxation costs height: well below the run without it (96.53 %)
    assert crest_of(0.0, 1e-3) - paper > 2.0


def _metrics(dt: float, alpha: float, crest_g5: float) -> dict:
    return {"tank": "solitary_wave_20m", "d_over_dx": 10.0, "alpha": alpha, "surface": "zero", "dt": dt, "A": A,
            "gauges": {"G2": {"x": 2.0, "height": 0.049, "time": 3.0},
                       "G5": {"x": 5.0, "height": crest_g5 * A, "time": 5.0}}}


def test_convergence_report_checks_the_alpha_zero_runs_that_differ_only_in_dt():
    from isph.study.tools import Report
    from isph.study.wave_convergence import _time_families

    rep = Report()
    rows = _time_families([_metrics(1e-3, 0.0, 0.97), _metrics(5e-4, 0.0, 0.9705),
                           _metrics(1e-3, 0.01, 0.90), _metrics(5e-4, 0.01, 0.92)], rep)
    assert [r[2] for r in rows] == ["G5", "G5"]  # the farthest gauge both runs passed
    assert len(rep.checks) == 1 and rep.checks[0].passed  # alpha = 0 only: 0.05 points apart
    rep = Report()
    _time_families([_metrics(1e-3, 0.0, 0.97), _metrics(5e-4, 0.0, 0.975)], rep)
    assert not rep.checks[0].passed  # 0.5 points apart is not converged


def test_wave_report_labels_what_a_run_changes_against_its_case():
    from isph.study.wave_reports import variant

    assert variant(load_case("solitary_wave")) == ""  # its own defaults: p = 0, alpha = 0, no shifting
    old = load_case("solitary_wave", ["solver.ppe.alpha=0.01", "solver.free_surface.pressure=extrapolated"])
    assert variant(old) == "surface extrapolated, alpha = 0.01"
    assert variant(load_case("solitary_wave", ["solver.shifting.enabled=true"])) == "shifting"
