"""Fig. 4 machinery: the sample's responses, the unit-gradient finder, the N = 2 dominance measure."""

import math

import numpy as np
import pytest

from helpers import DESIGNS, n52_moment
from tentacle_sim.design.model import Stiffness
from tentacle_sim.design.reader import load_design
from tentacle_sim.statics.design_sweep import (BEND_FIELD, TWIST_FIELD, DesignPoint, SweepPoint, dominance,
                                       pareto_front, sample_response, trade_gradients,
                                       unit_gradient)
from test_core_physics import EI0, ELASTIC_LENGTH, GJ0, closed_form_angle


def test_sample_tests_are_pure_bend_and_pure_twist_with_closed_forms():
    sample = load_design(DESIGNS / "single_segment_20mm.toml")
    for factor in (1.0, 3.0):
        bend, twist = sample_response(sample, Stiffness(factor * EI0, factor * GJ0))
        b = float(np.linalg.norm(BEND_FIELD))
        assert bend == pytest.approx(closed_form_angle(n52_moment(), b, math.pi / 2, ELASTIC_LENGTH,
                                                       factor * EI0), rel=5e-3)
        b = float(np.linalg.norm(TWIST_FIELD))
        assert twist == pytest.approx(closed_form_angle(n52_moment(), b, math.pi / 2, ELASTIC_LENGTH,
                                                        factor * GJ0), rel=5e-3)


def fake_point(value, twist_ratio, bend_ratio, helices=2):
    design = DesignPoint("modulus", helices, math.radians(85), value, 200e-6)
    return SweepPoint(design, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, bend_ratio, twist_ratio)


def test_unit_gradient_on_a_curve_with_a_known_crossing():
    # bend = x^2 along twist x: gradient 2x equals 1 at x = 0.5; parameter p = 1/x (log-spaced)
    x = np.linspace(0.1, 1.0, 400)
    points = [fake_point(1.0 / xi, xi, xi**2) for xi in x]
    p = unit_gradient(points, "fiber_modulus")
    assert p == pytest.approx(2.0, rel=1e-2)


def test_trade_gradients_are_the_segment_slopes():
    # bend = x^2 along twist x with p = 1/x: segment slope (x1^2 - x0^2)/(x1 - x0) = x0 + x1;
    # geometric midpoints of p; a segment where twist grows is NaN
    x = np.array([0.8, 0.6, 0.4, 0.5])
    points = [fake_point(p, xi, xi**2) for p, xi in zip((1.0, 2.0, 4.0, 8.0), x)]
    mids, slope = trade_gradients(points, "fiber_modulus")
    np.testing.assert_allclose(mids, [math.sqrt(2), math.sqrt(8), math.sqrt(32)])
    np.testing.assert_allclose(slope[:2], [1.4, 1.0])
    assert np.isnan(slope[2])


def test_unit_gradient_none_without_a_crossing():
    x = np.linspace(0.1, 1.0, 50)
    assert unit_gradient([fake_point(1.0 / xi, xi, 0.5 * xi) for xi in x], "fiber_modulus") is None


def test_dominance_sign():
    two = [fake_point(1.0, x, x ** 0.5) for x in np.linspace(0.1, 1, 10)]  # concave: more bend kept
    four = [fake_point(1.0, x, x, helices=4) for x in (0.3, 0.5, 0.7)]
    adv = dominance(two + four)
    expected = np.mean([x ** 0.5 - x for x in (0.3, 0.5, 0.7)])
    assert adv[4] == pytest.approx(expected, abs=2e-2)
    assert adv[4] > 0


def test_unit_gradient_ignores_segments_where_twist_grows():
    # twist ratio rises with the parameter (no trade-off): no unit-gradient point
    x = np.linspace(0.5, 1.0, 50)
    assert unit_gradient([fake_point(xi, xi, xi**2) for xi in x], "fiber_modulus") is None


def test_pareto_front():
    a, b, c = fake_point(1, 0.5, 0.9), fake_point(1, 0.6, 0.8), fake_point(1, 0.4, 0.7)
    assert pareto_front([a, b, c]) == [a, c]
