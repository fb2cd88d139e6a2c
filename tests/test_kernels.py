"""Kernel properties: normalisation, support, continuity (docs/method.md §3.1)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from isph.sph.kernels import KERNELS, get_kernel

KERNEL_NAMES = sorted(KERNELS)


@pytest.mark.parametrize("name", KERNEL_NAMES)
@pytest.mark.parametrize("h", [0.013, 1.0, 2.5])
def test_kernel_integrates_to_one_over_the_plane(name, h):
    k = get_kernel(name)
    integral, _ = quad(lambda r: k.w_scalar(r, h) * 2.0 * math.pi * r, 0.0, k.radius(h), points=[h], epsabs=1e-13)
    assert integral == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("name", KERNEL_NAMES)
def test_kernel_vanishes_from_support_radius_on(name):
    k = get_kernel(name)
    h = 0.7
    r = np.array([2.0 * h, 2.0 * h * (1 + 1e-12), 3.0 * h, 100.0])
    w, dwdr = k.evaluate(r, h)
    assert np.all(w == 0.0) and np.all(dwdr == 0.0)
    assert k.w_scalar(2.0 * h * (1 - 1e-6), h) > 0.0
    assert k.radius(h) == pytest.approx(2.0 * h)


@pytest.mark.parametrize("name", KERNEL_NAMES)
@pytest.mark.parametrize("q", [1.0, 2.0])
def test_kernel_and_derivative_are_continuous_at_the_joints(name, q):
    k = get_kernel(name)
    h = 1.0
    eps = 1e-9
    for f in (k.w_scalar, k.dwdr_scalar):
        assert f(q - eps, h) == pytest.approx(f(q + eps, h), abs=1e-7)


@pytest.mark.parametrize("name", KERNEL_NAMES)
def test_kernel_derivative_matches_finite_difference(name):
    k = get_kernel(name)
    h = 0.9
    r = np.linspace(0.01, 1.99, 57) * h
    eps = 1e-6
    w_plus, _ = k.evaluate(r + eps, h)
    w_minus, _ = k.evaluate(r - eps, h)
    _, dwdr = k.evaluate(r, h)
    np.testing.assert_allclose(dwdr, (w_plus - w_minus) / (2 * eps), rtol=1e-5, atol=1e-8)


def test_cubic_spline_has_the_monaghan_normalisation_at_the_origin():
    h = 0.5
    assert get_kernel("cubic_spline").w_scalar(0.0, h) == pytest.approx(10.0 / (7.0 * math.pi * h * h))


def test_unknown_kernel_is_rejected_with_the_choices_named():
    with pytest.raises(ValueError, match="cubic_spline"):
        get_kernel("gaussian")
