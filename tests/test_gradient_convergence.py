"""Fitted convergence orders of the gradient schemes (docs/method.md §8), and the paper's central claim."""

import math

import pytest

from isph.analysis.accuracy import run_accuracy, slopes

NS = (400, 1600, 6400)


@pytest.fixture(scope="module")
def sincos_records():
    records, _ = run_accuracy(ns=NS, function="sincos", repeats=1)
    return records


@pytest.fixture(scope="module")
def poly2_records():
    records, _ = run_accuracy(ns=NS, function="poly2", repeats=1)
    return records


@pytest.mark.parametrize("name", ["sfdi", "mls", "c1ki"])
def test_consistent_schemes_are_second_order_inside_uniform_nodes(sincos_records, name):
    order = slopes(sincos_records)[(name, "uniform", "inner")]
    assert order == pytest.approx(2.0, abs=0.25)


@pytest.mark.parametrize("name", ["sfdi", "mls", "c1ki"])
@pytest.mark.parametrize("region", ["inner", "boundary"])
def test_consistent_schemes_converge_at_least_first_order_on_random_nodes(sincos_records, name, region):
    for component in ("error_x", "error_y"):
        assert slopes(sincos_records, component)[(name, "random", region)] >= 0.8


def test_standard_sph_does_not_converge_on_random_nodes(sincos_records):
    assert abs(slopes(sincos_records)[("sph", "random", "inner")]) < 0.3


@pytest.mark.parametrize("name", ["sfdi", "mls", "c1ki"])
def test_quadratic_field_is_exact_inside_uniform_nodes_at_h_1_3_dx(poly2_records, name):
    # Symmetric inner stencils (2h <= 3 dx) make every consistent scheme exact for a quadratic (docs/method.md §8.4).
    for r in poly2_records:
        if (r.scheme, r.layout, r.region) == (name, "uniform", "inner"):
            assert r.error_x < 1e-12 and r.error_y < 1e-12


def test_c1ki_is_most_accurate_inside_random_nodes_at_every_n(poly2_records):
    for n in NS:
        errors = {r.scheme: r.error_x for r in poly2_records if (r.layout, r.region, r.n) == ("random", "inner", n)}
        assert min(errors, key=errors.get) == "c1ki", errors


def test_records_carry_exactly_the_published_keys(poly2_records):
    from dataclasses import asdict

    keys = set(asdict(poly2_records[0]))
    assert keys == {"scheme", "layout", "region", "n", "dx", "h_over_dx", "error_x", "error_y", "seconds"}
    assert all(r.seconds > 0 and math.isfinite(r.error_x) for r in poly2_records)
