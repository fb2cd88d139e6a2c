"""Motion laws of moving walls (isph.setup.motion): closed forms, derivatives, and the case keys."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from isph.setup.cases import load_case
from isph.setup.config import CaseError
from isph.setup.motion import GoringSolitary, MotionError, Sinusoid, TimeSeries


def _numerical_derivative(f, t, h=1e-5):
    return (f(t + h) - f(t - h)) / (2 * h)


def test_goring_stroke_and_duration_match_the_closed_form():
    law = GoringSolitary(0.05, 0.25, 9.81)
    assert law.stroke == pytest.approx(math.sqrt(16 * 0.05 * 0.25 / 3), rel=1e-12)
    assert law.stroke == pytest.approx(0.258, abs=5e-4)
    assert law.duration == pytest.approx(3.01, abs=0.01)
    # the paddle has done all but 0.1 % of its stroke by T and is at rest before t = 0
    assert law.displacement(law.duration) == pytest.approx(law.stroke, rel=2e-3)
    assert law.displacement(law.duration) <= law.stroke
    assert law.displacement(-1.0) == 0.0 and law.displacement(0.0) == 0.0
    # the fastest paddle speed is the crest's particle speed c A / (d + A) (at theta = 0)
    speeds = [law.velocity(t) for t in np.linspace(0.0, law.duration, 3001)]
    assert max(speeds) == pytest.approx(law.celerity * 0.05 / 0.30, rel=1e-5)
    steep = GoringSolitary(0.15, 0.25, 9.81)
    assert steep.stroke == pytest.approx(0.447, abs=5e-4)
    assert steep.duration == pytest.approx(1.66, abs=0.01)


def test_goring_displacement_integrates_the_paddle_ode():
    """d xi / dt = c eta(xi, t) / (d + eta(xi, t)), eta = A sech^2(k (c (t - t0) - xi))."""
    law = GoringSolitary(0.05, 0.25, 9.81)
    a, d, k, c, t0 = law.wave_height, law.depth, law.k, law.celerity, law.t0

    def rhs(t, xi):
        eta = a / np.cosh(k * (c * (t - t0) - xi[0])) ** 2
        return [c * eta / (d + eta)]

    ts = np.linspace(0.0, 4.0, 81)
    ode = solve_ivp(rhs, (0.0, 4.0), [0.0], t_eval=ts, rtol=1e-11, atol=1e-13)
    closed = np.array([law.displacement(t) for t in ts])
    assert np.max(np.abs(ode.y[0] - closed)) < 1e-8


@pytest.mark.parametrize("law", [GoringSolitary(0.05, 0.25), GoringSolitary(0.15, 0.25),
                                 Sinusoid(0.1, 2.0, ramp=1.5), Sinusoid(0.02, 0.7)],
                         ids=["goring_0.05", "goring_0.15", "sinusoid_ramped", "sinusoid"])
def test_velocity_and_acceleration_are_the_derivatives_of_the_displacement(law):
    for t in np.linspace(0.05, 3.9, 40):
        assert law.velocity(t) == pytest.approx(_numerical_derivative(law.displacement, t), abs=1e-7)
        assert law.acceleration(t) == pytest.approx(_numerical_derivative(law.velocity, t), abs=2e-5)


def test_sinusoid_ramp_starts_at_rest_and_reaches_full_amplitude():
    law = Sinusoid(0.1, 2.0, ramp=2.0)
    assert law.displacement(0.0) == 0.0 and law.velocity(0.0) == 0.0
    assert abs(law.velocity(1e-4)) < 1e-4
    assert law.displacement(2.5) == pytest.approx(0.1 * math.sin(2 * math.pi * 2.5 / 2.0))


def test_time_series_interpolates_the_samples_and_holds_outside(tmp_path):
    ts = np.linspace(0.0, 2.0, 41)
    xi = 0.1 * (1 - np.cos(np.pi * ts / 2.0)) / 2
    f = tmp_path / "paddle.csv"
    f.write_text("t,displacement\n" + "\n".join(f"{a},{b}" for a, b in zip(ts, xi)))
    law = TimeSeries.from_csv(f)
    assert law.displacement(1.0) == pytest.approx(0.05, abs=1e-6)
    assert law.velocity(1.0) == pytest.approx(0.1 * np.pi / 4, rel=1e-3)
    assert law.displacement(5.0) == pytest.approx(0.1) and law.velocity(5.0) == 0.0
    assert law.displacement(-1.0) == 0.0
    with pytest.raises(MotionError, match="increase"):
        TimeSeries((0.0, 1.0, 1.0), (0.0, 0.1, 0.2))
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,a\n")
    with pytest.raises(MotionError, match="not a CSV"):
        TimeSeries.from_csv(bad)


def test_motion_keys_are_checked_and_named():
    with pytest.raises(CaseError) as err:
        load_case("solitary_wave", ["walls.piston.motion.law=sinusoid"])
    text = str(err.value)
    assert "walls[1].motion.amplitude: the sinusoid law needs amplitude" in text
    assert "walls[1].motion.period" in text
    with pytest.raises(CaseError, match=r"walls\[1\].motion.depth: must be > 0"):
        load_case("solitary_wave", ["walls.piston.motion.depth=-1"])
    with pytest.raises(CaseError, match="exceeds 0.78"):
        load_case("solitary_wave", ["walls.piston.motion.wave_height=0.2"])


def test_a_missing_motion_file_is_a_case_error_at_check_time(tmp_path):
    from isph.runtime.moving_walls import WallMotion
    from isph.setup.initial_state import build_particles

    case = load_case("solitary_wave", ["resolution.dx=0.05", "walls.piston.motion.law=time_series",
                                       f"walls.piston.motion.file='{tmp_path / 'none.csv'}'"])
    with pytest.raises(CaseError, match="cannot read"):
        WallMotion(case, build_particles(case))
