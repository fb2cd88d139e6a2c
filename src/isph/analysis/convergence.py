"""Error norms and fitted convergence orders."""

from __future__ import annotations

import numpy as np


def mean_abs_error(numerical: np.ndarray, exact: np.ndarray) -> float:
    """Eq. (33) of the paper (docs/method.md §8.2): E = (1/N_s) sum_i |f_num,i - f_ana,i|."""
    numerical = np.asarray(numerical, dtype=np.float64)
    if numerical.size == 0:
        return float("nan")
    return float(np.mean(np.abs(numerical - np.asarray(exact, dtype=np.float64))))


def fit_order(spacing, error) -> float:
    """Least-squares slope of log(error) against log(spacing): the observed order.

    Non-positive or non-finite errors are skipped; NaN if fewer than two remain.
    """
    spacing = np.asarray(spacing, dtype=np.float64)
    error = np.asarray(error, dtype=np.float64)
    keep = np.isfinite(error) & (error > 0.0) & (spacing > 0.0)
    if np.count_nonzero(keep) < 2:
        return float("nan")
    return float(np.polyfit(np.log(spacing[keep]), np.log(error[keep]), 1)[0])
