"""Signals of a run: smoothing, threshold crossings, windowed means and relative errors.

The definitions every report uses (docs/validation.md): a pressure series is smoothed by a centred
moving average before its rise, peak and error are taken; a window mean is the time average of the
piecewise-linear series over the window; a relative L2 error compares two series in a window.
Imports nothing of isph: every layer may use it.
"""

from __future__ import annotations

import math

import numpy as np


def smooth(t: np.ndarray, v: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """The centred moving average of ``width`` (same unit as t) of the piecewise-linear series,
    (1/w) * integral of v over [t - w/2, t + w/2] (shrunk at the ends), on a uniform grid of
    width/10. NaN samples (a dry sensor) count as zero."""
    t = np.asarray(t, dtype=float)
    v = np.nan_to_num(np.asarray(v, dtype=float), nan=0.0)
    if len(t) < 2 or width <= 0:
        return t, v
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    grid = np.arange(t[0], t[-1] + 0.05 * width, 0.1 * width)
    grid = grid[grid <= t[-1]]
    lo = np.maximum(grid - 0.5 * width, t[0])
    hi = np.minimum(grid + 0.5 * width, t[-1])
    return grid, (np.interp(hi, t, cumulative) - np.interp(lo, t, cumulative)) / (hi - lo)


def first_crossing(t: np.ndarray, v: np.ndarray, level: float) -> float:
    """The first time ``v`` reaches ``level`` (linear interpolation); NaN if it never does."""
    above = np.flatnonzero(v >= level)
    if not len(above):
        return math.nan
    i = above[0]
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - v[i - 1]) * (t[i] - t[i - 1]) / (v[i] - v[i - 1]))


def relative_l2(t_sim, v_sim, t_ref, v_ref, window) -> float:
    """sqrt(sum (v_sim - v_ref)^2 / sum v_ref^2) at the reference points inside ``window`` and
    inside the simulated time range."""
    t_ref, v_ref = np.asarray(t_ref), np.asarray(v_ref)
    keep = (t_ref >= window[0]) & (t_ref <= window[1]) & (t_ref <= t_sim[-1])
    if not keep.any():
        return math.nan
    diff = np.interp(t_ref[keep], t_sim, v_sim) - v_ref[keep]
    return float(np.sqrt((diff ** 2).sum() / (v_ref[keep] ** 2).sum()))


def window_mean(t: np.ndarray, v: np.ndarray, window: tuple[float, float]) -> float:
    """Time average of the piecewise-linear series (t, v) over ``window`` (NaN samples count as 0);
    NaN if the series does not cover the window."""
    t = np.asarray(t, dtype=float)
    v = np.nan_to_num(np.asarray(v, dtype=float), nan=0.0)
    lo, hi = window
    if len(t) < 2 or t[0] > lo + 1e-9 or t[-1] < hi - 1e-9:
        return math.nan
    grid = np.linspace(lo, hi, max(int(round((hi - lo) / 1e-3)) + 1, 2))
    vg = np.interp(grid, t, v)
    return float(0.5 * ((vg[1:] + vg[:-1]) * np.diff(grid)).sum() / (hi - lo))


def relative_l2_uniform(t_sim, v_sim, t_ref, v_ref, window, step: float = 0.01) -> float:
    """sqrt(integral (v_sim - v_ref)^2 / integral v_ref^2) over ``window``, both series interpolated on
    a uniform grid of ``step`` (a digitised reference with unevenly spaced points then weighs every
    instant alike); NaN if either series does not cover the window."""
    t_sim, t_ref = np.asarray(t_sim, dtype=float), np.asarray(t_ref, dtype=float)
    lo, hi = window
    if len(t_sim) < 2 or t_sim[-1] < hi - 1e-9 or t_ref[0] > lo + 1e-9 or t_ref[-1] < hi - 1e-9:
        return math.nan
    grid = np.arange(lo, hi + 0.5 * step, step)
    a = np.interp(grid, t_sim, np.nan_to_num(np.asarray(v_sim, dtype=float)))
    b = np.interp(grid, t_ref, np.asarray(v_ref, dtype=float))
    return float(np.sqrt(((a - b) ** 2).sum() / (b ** 2).sum()))
