"""Prescribed motion laws of moving walls: displacement, velocity and acceleration as pure
functions of time (docs/method.md §6.7, §11).

A moving wall translates rigidly along a unit ``direction`` by the law's displacement
xi(t). Every law is at rest before its time origin and has continuous displacement; its
velocity and acceleration are the exact derivatives of its displacement. Laws:

* :class:`GoringSolitary` - Goring's (1978) piston motion that makes a Boussinesq solitary
  wave of height A in depth d (docs/method.md §11.1).
* :class:`Sinusoid` - xi = a sin(2 pi t / T) with an optional smooth ramp-up.
* :class:`TimeSeries` - displacement samples read from a CSV file, interpolated by a cubic
  spline (velocity and acceleration are the spline's derivatives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline


class MotionError(ValueError):
    """A motion law that cannot be built (bad parameters or an unreadable file)."""


@dataclass(frozen=True)
class GoringSolitary:
    """Goring (1978) solitary-wave paddle: d xi/dt = c eta(xi, t) / (d + eta(xi, t)) with
    eta = A sech^2[k (c (t - t0) - xi)], integrated in closed form (docs/method.md §11.1):

        xi(t) = (A / (k d)) [tanh theta(t) - tanh theta0],  theta0 = -k c t0,
        theta - k c (t - t0) + (A/d)(tanh theta - tanh theta0) = 0   (solved by Newton),

    k = sqrt(3 A / (4 d^3)), c = sqrt(g (d + A)), stroke S = 2 A / (k d), duration
    T = 2 (3.8 + A/d) / (k c), t0 = T / 2. After T the closed form goes on (the paddle creeps
    the last 0.1 % of its stroke; no jump in position or velocity)."""

    wave_height: float
    depth: float
    g: float = 9.81

    def __post_init__(self):
        if not (self.wave_height > 0 and self.depth > 0 and self.g > 0):
            raise MotionError(f"goring_solitary: wave_height ({self.wave_height}), depth ({self.depth}) and |g| "
                              f"({self.g}) must be positive")

    @property
    def k(self) -> float:
        return math.sqrt(3.0 * self.wave_height / (4.0 * self.depth ** 3))

    @property
    def celerity(self) -> float:
        return math.sqrt(self.g * (self.depth + self.wave_height))

    @property
    def stroke(self) -> float:
        return 2.0 * self.wave_height / (self.k * self.depth)

    @property
    def duration(self) -> float:
        return 2.0 * (3.8 + self.wave_height / self.depth) / (self.k * self.celerity)

    @property
    def t0(self) -> float:
        """Time at which the wave crest leaves the paddle (the centre of the motion)."""
        return 0.5 * self.duration

    @property
    def theta0(self) -> float:
        return -self.k * self.celerity * self.t0

    def theta(self, t: float) -> float:
        """Phase theta(t) of the paddle, by Newton's method (F' = 1 + (A/d) sech^2 theta >= 1)."""
        t = max(float(t), 0.0)
        a_d = self.wave_height / self.depth
        kc = self.k * self.celerity
        tanh0 = math.tanh(self.theta0)
        th = kc * (t - self.t0)
        for _ in range(100):
            f = th - kc * (t - self.t0) + a_d * (math.tanh(th) - tanh0)
            fp = 1.0 + a_d / math.cosh(th) ** 2
            step = f / fp
            th -= step
            if abs(step) < 1e-15 * max(1.0, abs(th)):
                break
        return th

    def displacement(self, t: float) -> float:
        if t <= 0.0:
            return 0.0
        return self.wave_height / (self.k * self.depth) * (math.tanh(self.theta(t)) - math.tanh(self.theta0))

    def velocity(self, t: float) -> float:
        if t < 0.0:
            return 0.0
        s2 = 1.0 / math.cosh(self.theta(t)) ** 2
        return self.celerity * self.wave_height * s2 / (self.depth + self.wave_height * s2)

    def acceleration(self, t: float) -> float:
        if t < 0.0:
            return 0.0
        th = self.theta(t)
        s2 = 1.0 / math.cosh(th) ** 2
        a, d, c = self.wave_height, self.depth, self.celerity
        return -2.0 * self.k * c * c * d * d * a * s2 * math.tanh(th) / (d + a * s2) ** 3

    def surface(self, x, t) -> np.ndarray:
        """The target wave eta(x, t) = A sech^2[k (x - c (t - t0) - xi(t0))] (m)."""
        crest = self.celerity * (t - self.t0) + self.displacement(self.t0)
        return self.wave_height / np.cosh(self.k * (np.asarray(x, dtype=float) - crest)) ** 2


@dataclass(frozen=True)
class Sinusoid:
    """xi = r(t) a sin(2 pi t / T), with r = (1 - cos(pi t / ramp)) / 2 for t < ramp, else 1."""

    amplitude: float
    period: float
    ramp: float = 0.0

    def __post_init__(self):
        if not self.period > 0 or self.ramp < 0:
            raise MotionError(f"sinusoid: period ({self.period}) must be positive and ramp ({self.ramp}) >= 0")

    def _ramp(self, t: float) -> tuple[float, float, float]:
        if self.ramp <= 0.0 or t >= self.ramp:
            return 1.0, 0.0, 0.0
        w = math.pi / self.ramp
        return 0.5 * (1.0 - math.cos(w * t)), 0.5 * w * math.sin(w * t), 0.5 * w * w * math.cos(w * t)

    def displacement(self, t: float) -> float:
        if t <= 0.0:
            return 0.0
        r, _, _ = self._ramp(t)
        return r * self.amplitude * math.sin(2.0 * math.pi * t / self.period)

    def velocity(self, t: float) -> float:
        if t <= 0.0:
            return 0.0
        r, dr, _ = self._ramp(t)
        w = 2.0 * math.pi / self.period
        return self.amplitude * (dr * math.sin(w * t) + r * w * math.cos(w * t))

    def acceleration(self, t: float) -> float:
        if t <= 0.0:
            return 0.0
        r, dr, ddr = self._ramp(t)
        w = 2.0 * math.pi / self.period
        s, c = math.sin(w * t), math.cos(w * t)
        return self.amplitude * (ddr * s + 2.0 * dr * w * c - r * w * w * s)


@dataclass(frozen=True)
class TimeSeries:
    """Displacement samples (t_i, xi_i) interpolated by a cubic spline with zero end slopes
    (the wall starts and stops at rest); held at the first / last value outside the samples."""

    t: tuple
    xi: tuple
    _spline: CubicSpline = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        t, xi = np.asarray(self.t, dtype=float), np.asarray(self.xi, dtype=float)
        if t.ndim != 1 or len(t) < 2 or len(t) != len(xi):
            raise MotionError("time_series: needs at least two (t, displacement) samples")
        if not (np.isfinite(t).all() and np.isfinite(xi).all()):
            raise MotionError("time_series: the samples must be finite numbers")
        if not (np.diff(t) > 0).all():
            raise MotionError("time_series: the times must increase strictly")
        object.__setattr__(self, "_spline", CubicSpline(t, xi, bc_type="clamped"))

    @classmethod
    def from_csv(cls, path: Path) -> "TimeSeries":
        """Read a CSV file with a header line and columns t (s), displacement (m)."""
        path = Path(path)
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except OSError:
            raise MotionError(f"time_series: cannot read {path}") from None
        except ValueError as exc:
            raise MotionError(f"time_series: {path} is not a CSV of numbers after one header line ({exc})") from None
        if data.shape[1] < 2:
            raise MotionError(f"time_series: {path} needs two columns, t and displacement")
        return cls(tuple(data[:, 0]), tuple(data[:, 1]))

    def _eval(self, t: float, nu: int) -> float:
        t0, t1 = self.t[0], self.t[-1]
        if t <= t0:
            return float(self.xi[0]) if nu == 0 else 0.0
        if t >= t1:
            return float(self.xi[-1]) if nu == 0 else 0.0
        return float(self._spline(t, nu))

    def displacement(self, t: float) -> float:
        return self._eval(t, 0)

    def velocity(self, t: float) -> float:
        return self._eval(t, 1)

    def acceleration(self, t: float) -> float:
        return self._eval(t, 2)


def motion_law(spec, g: float = 9.81):
    """The law a case's ``[walls.motion]`` table describes, or None for a fixed wall."""
    if spec is None or spec.law == "none":
        return None
    if spec.law == "goring_solitary":
        return GoringSolitary(spec.wave_height, spec.depth, g)
    if spec.law == "sinusoid":
        return Sinusoid(spec.amplitude, spec.period, spec.ramp)
    if spec.law == "time_series":
        return TimeSeries.from_csv(Path(spec.file))
    raise MotionError(f"unknown motion law {spec.law!r}")
