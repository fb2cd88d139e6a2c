"""Layer 6, analysis: signals and error norms, convergence fits, reference data, the gradient-accuracy
study (:mod:`.accuracy`) and the validation against measurements (:mod:`.validation`).

May import: the layers below (:mod:`isph.sph`, :mod:`isph.operators`, :mod:`isph.setup`,
:mod:`isph.runtime` for reading run files) - never :mod:`isph.study`, nor matplotlib.
"""

from .convergence import fit_order, mean_abs_error

__all__ = ["fit_order", "mean_abs_error"]
