"""A run whose last step is cut short to land on t_end has the pressure of a full step there.

Eq. (11)'s sources scale as 1/dt and 1/dt^2: solved with the shortened dt, a last step of dt/10
in the violent phase of the paper's dam break gave wall pressures 12-100 times those of a full
step (issue 12, fault 1); on this coarse, fixed-dt dam break 4-10% too high.
"""

import csv

import meshio
import numpy as np
import pytest

from isph.runtime.simulation import run_case
from isph.setup.cases import load_case

DT = 1e-3


def _dam_break(t_end):
    return load_case("dam_break", ["resolution.dx=0.025", f"time.t_end={t_end!r}", f"time.dt={DT!r}",
                                   "time.cfl=0.0", "output.snapshot_interval=0.0", "output.probe_interval=0.0"])


def _last_row(out):
    rows = list(csv.DictReader((out / "probes.csv").open()))
    return {k: float(v) for k, v in rows[-1].items()}


def _final_pressure(out):
    frames = sorted((out / "snapshots").glob("*.vtu"))
    mesh = meshio.read(frames[-1])
    fluid = mesh.point_data["kind"] == 0
    return mesh.point_data["p"][fluid]


N_STEPS = 600  # after the impact on the right wall: both wall sensors read several kPa


@pytest.fixture(scope="module")
def past(tmp_path_factory):
    """The run whose last (full) step covers the instants the shortened runs end at."""
    out = tmp_path_factory.mktemp("past")
    run_case(_dam_break((N_STEPS + 1) * DT), out, progress=False)
    return out


@pytest.mark.parametrize("fraction", [0.3, 0.01])
def test_a_shortened_last_step_gives_the_pressure_of_a_full_step(tmp_path, past, fraction):
    short = tmp_path / "short"
    run_case(_dam_break((N_STEPS + fraction) * DT), short, progress=False)
    a, b = _last_row(short), _last_row(past)
    assert a["t"] == pytest.approx((N_STEPS + fraction) * DT) and b["t"] == pytest.approx((N_STEPS + 1) * DT)
    # within one step the wall pressures change by about 0.5% here; before the fix the shortened
    # step read 4-10% high (9714 and 10127 Pa at P2 against 9228 Pa)
    for sensor in ("P1", "P2"):
        assert a[sensor] == pytest.approx(b[sensor], rel=0.02), sensor
    p_short, p_past = _final_pressure(short), _final_pressure(past)
    assert np.mean(p_short < -1.0) <= np.mean(p_past < -1.0) + 0.005
    assert np.max(p_short) == pytest.approx(np.max(p_past), rel=0.02)
