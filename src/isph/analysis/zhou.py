"""The Zhou et al. (1999) dam break against its converged 2-D references (docs/validation.md).

A 2-D model converges to a 2-D solution, not to the tank: at the experiment's sensor every
converged 2-D code reads about 40% below the measured plateau. So the model is validated first
against converged 2-D solutions at four 8.4 mm sensors P1-P4 on the downstream wall (centres 6,
30, 60 and 160 mm up; :data:`isph.analysis.reference.ZHOU_2D_SENSORS`): De Courcy et al. (2024) and
TrixiParticles.jl's H/dx = 400 runs. Per sensor, in t* = t sqrt(g/H) and p* = p / (rho g H):

* the means of p* over 3 <= t* <= 5 and 4 <= t* <= 6 (time averages of the series);
* the rise: the first t* at which the smoothed p* reaches half the reference's 3-5 mean;
* the relative L2 difference over 2.5 <= t* <= 5.5 (both series on a uniform grid of 0.01).

Both the simulated series and the reference are smoothed over 0.1 in t* (:data:`SMOOTHING`)
before the rise and the error are taken (an 8.4 mm sensor and a digitised curve do not resolve
single-step spikes, and a weakly compressible reference carries acoustic noise: compared raw,
the TrixiParticles WCSPH curve differs from its own smoothed copy by 11% at P1). The window
means are taken on the raw series.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .signals import first_crossing, relative_l2_uniform, smooth, window_mean

SMOOTHING = 0.1
MEAN_WINDOWS = ((3.0, 5.0), (4.0, 6.0))
ERROR_WINDOW = (2.5, 5.5)
SENSORS = ("P1", "P2", "P3", "P4")


@dataclass(frozen=True)
class SensorMetrics:
    """One series at one sensor: the window means, the rise and the error against a reference."""

    sensor: str
    mean_35: float
    mean_46: float
    rise: float
    error: float  # relative L2 against the reference (NaN for the reference itself)


def reference_metrics(t: np.ndarray, p: np.ndarray, sensor: str) -> SensorMetrics:
    """The reference's own numbers (its rise at half its own 3-5 mean)."""
    tg, pg = smooth(t, p, SMOOTHING)
    m35 = window_mean(t, p, MEAN_WINDOWS[0])
    return SensorMetrics(sensor, m35, window_mean(t, p, MEAN_WINDOWS[1]), first_crossing(tg, pg, 0.5 * m35),
                         math.nan)


def sensor_metrics(t: np.ndarray, p: np.ndarray, ref_t: np.ndarray, ref_p: np.ndarray, sensor: str) -> SensorMetrics:
    """A simulated series (t*, p*) at ``sensor`` against the reference series there."""
    tg, pg = smooth(t, p, SMOOTHING)
    rt, rp = smooth(ref_t, ref_p, SMOOTHING)  # the same filter on both: a WCSPH reference's pressure noise
    level = 0.5 * window_mean(ref_t, ref_p, MEAN_WINDOWS[0])  # is not an error of the model
    return SensorMetrics(sensor, window_mean(t, p, MEAN_WINDOWS[0]), window_mean(t, p, MEAN_WINDOWS[1]),
                         first_crossing(tg, pg, level), relative_l2_uniform(tg, pg, rt, rp, ERROR_WINDOW))


def combined_error(metrics: list[SensorMetrics]) -> float:
    """The root mean square of the sensors' relative L2 errors (one number per run for the
    error-against-N figure); NaN if any sensor has none."""
    errors = np.array([m.error for m in metrics], dtype=float)
    return float(np.sqrt(np.mean(errors ** 2))) if len(errors) and np.all(np.isfinite(errors)) else math.nan
