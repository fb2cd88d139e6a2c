"""Interchangeable pressure-gradient schemes, selected by name.

``get_scheme("c1ki").prepare(stencil).gradient(p)`` is the whole interface.

Layer 2, the discrete operators: may import :mod:`isph.sph` and the leaf :mod:`isph.registry` only.
"""

from __future__ import annotations

from ..registry import Registry, UnknownChoiceError
from .base import GradientOperator, GradientScheme
from .c1ki import C1KIGradient
from .mls import MLSGradient
from .sfdi import SFDIGradient
from .sph import SPHGradient
from .stencil import Stencil

#: Registry of gradient schemes (``solver.scheme``); the key is the name users type.
SCHEMES = Registry("gradient scheme", "solver.scheme")
for _cls in (SPHGradient, SFDIGradient, MLSGradient, C1KIGradient):
    SCHEMES.add(_cls.name, _cls)
del _cls

DEFAULT_SCHEME = "c1ki"


class UnknownSchemeError(UnknownChoiceError):
    """Raised for a scheme name not in :data:`SCHEMES`."""


def get_scheme(name: str) -> GradientScheme:
    """Instantiate the scheme registered as ``name``."""
    try:
        cls = SCHEMES[name]
    except KeyError:
        raise UnknownSchemeError(
            f"unknown gradient scheme {name!r}; choose one of {', '.join(SCHEMES)}"
        ) from None
    return cls()


__all__ = [
    "SCHEMES", "DEFAULT_SCHEME", "GradientOperator", "GradientScheme", "Stencil",
    "UnknownSchemeError", "get_scheme", "C1KIGradient", "MLSGradient", "SFDIGradient", "SPHGradient",
]
