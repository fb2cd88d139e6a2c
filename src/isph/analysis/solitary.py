"""Solitary-wave measures (paper sections 5.2-5.3; docs/method.md §13.4-13.5; docs/validation.md).

* crest at a gauge: the maximum of the gauge series after a centred moving average of
  ``CREST_SMOOTHING`` s (a gauge reads the top particle, which jitters by a fraction of dx);
* celerity: the least-squares slope of gauge position against crest arrival time;
* surface profile of a snapshot: per column of width dx, the highest fluid particle within about
  dx either side (as a wave gauge) + dx/2 - d;
* profile error at time t: the mean |eta_num - eta_ana| / A over the crest window
  |x - x_crest| <= 3 / k, with the analytical crest at c (t - t0) + xi(t0) (``E``) and, as a
  second number, with the analytical profile moved onto the simulated crest (``E_shape``);
  the difference of the two crest positions is the phase lag.
"""

from __future__ import annotations

import math

import numpy as np

from ..setup.motion import GoringSolitary

#: width (s) of the moving average applied to a gauge series before its crest is read
CREST_SMOOTHING = 0.1
#: half-width of the profile-error window, in units of 1/k (sech^2(3) = 1 % of the crest)
WINDOW_K = 3.0


def moving_average(t: np.ndarray, v: np.ndarray, width: float) -> np.ndarray:
    """Centred moving average of ``width`` (s) of a series sampled at times t (NaN counts as 0)."""
    from .signals import smooth

    tg, vg = smooth(t, v, width)
    return np.interp(t, tg, vg)


def crest(t: np.ndarray, eta: np.ndarray, after: float = -math.inf, before: float = math.inf) -> tuple[float, float]:
    """(height, time) of the largest smoothed elevation with after < t < before."""
    s = moving_average(t, eta, CREST_SMOOTHING)
    keep = (t > after) & (t < before)
    if not keep.any():
        return math.nan, math.nan
    i = np.flatnonzero(keep)[int(np.argmax(s[keep]))]
    return float(s[i]), float(t[i])


def celerity(x_gauges, t_crests) -> float:
    """Least-squares slope dx/dt of crest arrival (m/s)."""
    x, t = np.asarray(x_gauges, float), np.asarray(t_crests, float)
    ok = np.isfinite(t)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(t[ok], x[ok], 1)[0])


def surface_profile(fluid_x: np.ndarray, dx: float, depth: float, x_min: float, x_max: float):
    """(column centres, elevation) of the free surface: per column of width dx the highest fluid
    particle of it and its two neighbours (the window of a wave gauge, about dx either side),
    + dx/2 - depth; NaN where all three are empty. A single column can miss the top row where
    the surface particles are not evenly spaced, and then reads a spacing low."""
    edges = np.arange(x_min, x_max + 0.5 * dx, dx)
    col = np.digitize(fluid_x[:, 0], edges) - 1
    ok = (col >= 0) & (col < len(edges) - 1)
    top = np.full(len(edges) - 1, -np.inf)
    np.maximum.at(top, col[ok], fluid_x[ok, 1])
    padded = np.concatenate([[-np.inf], top, [-np.inf]])
    top = np.maximum(np.maximum(padded[:-2], padded[1:-1]), padded[2:])
    eta = np.where(np.isfinite(top), top + 0.5 * dx - depth, np.nan)
    return 0.5 * (edges[1:] + edges[:-1]), eta


def profile_error(x: np.ndarray, eta: np.ndarray, law: GoringSolitary, t: float) -> dict:
    """Profile error at time t against the Boussinesq wave of the paddle's law (module docstring)."""
    a, k = law.wave_height, law.k
    crest_ana = law.celerity * (t - law.t0) + law.displacement(law.t0)
    ok = np.isfinite(eta)
    near = ok & (np.abs(x - crest_ana) <= 2 * WINDOW_K / k)
    # the simulated crest: the peak of the profile smoothed over 2 columns either side
    smooth = np.convolve(np.nan_to_num(eta), np.ones(5) / 5, mode="same")
    i = np.flatnonzero(near)[int(np.argmax(smooth[near]))] if near.any() else None
    crest_num = float(x[i]) if i is not None else math.nan
    out = {"t": t, "crest_ana": crest_ana, "crest_num": crest_num, "phase_lag": crest_ana - crest_num,
           "height_num": float(smooth[i]) if i is not None else math.nan}
    for key, centre in (("E", crest_ana), ("E_shape", crest_num)):
        win = ok & (np.abs(x - centre) <= WINDOW_K / k)
        ana = a / np.cosh(k * (x[win] - centre)) ** 2
        out[key] = float(np.mean(np.abs(eta[win] - ana)) / a) if win.any() else math.nan
    return out
