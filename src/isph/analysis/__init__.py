"""Analysis helpers: error norms and convergence-rate fits."""

from .convergence import fit_order, mean_abs_error

__all__ = ["fit_order", "mean_abs_error"]
