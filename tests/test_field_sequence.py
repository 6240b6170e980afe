"""Closed-form checks of keyframe interpolation, the rotating field, sums and field errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tentacle_sim.magnetics.sequences import (
    KeyframeField,
    RotatingField,
    SumField,
    sample_field,
)
from tentacle_sim.magnetics.sources import ConstantField, FieldError, PerturbedField

TIMES = np.array([0.0, 1.0, 3.0, 4.0])
VALUES = np.array([
    [0.0, 0.0, 0.0],
    [0.02, 0.0, -0.01],
    [0.02, 0.01, 0.0],
    [-0.01, 0.0, 0.005],
])


@pytest.mark.parametrize("interpolation", ["step", "linear", "cubic"])
def test_every_interpolation_passes_the_keyframes_and_holds_outside(interpolation):
    f = KeyframeField(TIMES, VALUES, interpolation)
    np.testing.assert_allclose(f.field_many(TIMES), VALUES, atol=1e-15)
    np.testing.assert_allclose(f.field(-5.0), VALUES[0])
    np.testing.assert_allclose(f.field(100.0), VALUES[-1])
    np.testing.assert_array_equal(f.gradient(0.3), np.zeros((3, 3)))


def test_linear_midpoints_are_the_means():
    f = KeyframeField(TIMES, VALUES, "linear")
    mids = (TIMES[:-1] + TIMES[1:]) / 2
    np.testing.assert_allclose(f.field_many(mids), (VALUES[:-1] + VALUES[1:]) / 2, atol=1e-15)
    # A quarter of the way through the 2 s segment [1, 3].
    np.testing.assert_allclose(f.field(1.5), 0.75 * VALUES[1] + 0.25 * VALUES[2], atol=1e-15)


def test_step_holds_the_previous_keyframe():
    f = KeyframeField(TIMES, VALUES, "step")
    for k in range(len(TIMES) - 1):
        for t in (TIMES[k], TIMES[k] + 1e-9, 0.5 * (TIMES[k] + TIMES[k + 1]), TIMES[k + 1] - 1e-9):
            np.testing.assert_array_equal(f.field(t), VALUES[k])
        np.testing.assert_array_equal(f.field(TIMES[k + 1]), VALUES[k + 1])


def test_cubic_is_c1_at_interior_keyframes():
    f = KeyframeField(TIMES, VALUES, "cubic")
    h = 1e-6
    for tk in TIMES[1:-1]:
        left = (f.field(tk) - f.field(tk - h)) / h
        right = (f.field(tk + h) - f.field(tk)) / h
        # One-sided quotients differ by O(h * |B''|) on a C1 curve, O(1) at a kink.
        np.testing.assert_allclose(left, right, atol=1e-6)


def test_cubic_matches_scipy_pchip_and_does_not_overshoot():
    from scipy import interpolate

    f = KeyframeField(TIMES, VALUES, "cubic")
    ts = np.linspace(TIMES[0], TIMES[-1], 2001)
    reference = interpolate.PchipInterpolator(TIMES, VALUES)(ts)
    np.testing.assert_allclose(f.field_many(ts), reference, atol=1e-15)
    # Between keyframes each component stays within its two neighbouring keyframe values.
    b = f.field_many(ts)
    k = np.clip(np.searchsorted(TIMES, ts, side="right") - 1, 0, len(TIMES) - 2)
    low = np.minimum(VALUES[k], VALUES[k + 1]) - 1e-15
    high = np.maximum(VALUES[k], VALUES[k + 1]) + 1e-15
    assert np.all((b >= low) & (b <= high))
    # x is equal (0.02) at t = 1 and t = 3: flat in between.
    np.testing.assert_allclose(f.field_many(np.linspace(1, 3, 11))[:, 0], 0.02, atol=1e-15)


def test_cubic_with_two_keyframes_is_linear():
    f = KeyframeField([0.0, 2.0], [[0.0, 0.0, 0.0], [0.02, -0.02, 0.01]], "cubic")
    np.testing.assert_allclose(f.field(0.5), [0.005, -0.005, 0.0025], atol=1e-15)


def test_single_keyframe_is_constant():
    for interpolation in ("step", "linear", "cubic"):
        f = KeyframeField([1.0], [[0.0, 0.01, 0.0]], interpolation)
        np.testing.assert_array_equal(f.field_many([0.0, 1.0, 7.0]), [[0.0, 0.01, 0.0]] * 3)


@pytest.mark.parametrize("times, values, interpolation", [
    ([0.0, 1.0, 1.0], np.zeros((3, 3)), "linear"),
    ([0.0, 2.0, 1.0], np.zeros((3, 3)), "linear"),
    ([0.0, 1.0], np.zeros((3, 3)), "linear"),
    ([0.0, np.nan], np.zeros((2, 3)), "linear"),
    ([0.0, 1.0], [[0, 0, 0], [np.inf, 0, 0]], "linear"),
    ([0.0, 1.0], np.zeros((2, 3)), "spline"),
    ([], np.zeros((0, 3)), "linear"),
])
def test_keyframe_field_rejects_bad_input(times, values, interpolation):
    with pytest.raises(ValueError):
        KeyframeField(times, values, interpolation)


def test_keyframe_arrays_are_read_only():
    f = KeyframeField(TIMES, VALUES)
    with pytest.raises(ValueError):
        f.values[0, 0] = 1.0


def _signed_angle(a, b, axis):
    return math.atan2(np.dot(np.cross(a, b), axis), np.dot(a, b))


def test_rotating_field_turns_by_rate_times_time_at_constant_magnitude():
    rate = math.radians(90.0)
    f = RotatingField([0, 0, 2.0], rate, 0.02, [3.0, 0, 0])
    b0 = f.field(0.0)
    np.testing.assert_allclose(b0, [0.02, 0.0, 0.0])
    for t in (0.1, 0.5, 1.0, 1.7):
        b = f.field(t)
        assert math.isclose(np.linalg.norm(b), 0.02, rel_tol=1e-14)
        assert math.isclose(_signed_angle(b0, b, [0, 0, 1]), rate * t, rel_tol=1e-12)
    # After a quarter turn (1 s at 90 deg/s) +x has become +y (right-handed about +z).
    np.testing.assert_allclose(f.field(1.0), [0.0, 0.02, 0.0], atol=1e-17)
    np.testing.assert_array_equal(f.gradient(1.0), np.zeros((3, 3)))


def test_rotating_field_holds_before_start_and_after_stop():
    rate = math.radians(30.0)
    f = RotatingField([1, 0, 0], rate, 0.01, [0, 1, 0], start=1.0, stop=2.0)
    np.testing.assert_allclose(f.field(0.0), [0, 0.01, 0])
    np.testing.assert_allclose(f.field(1.0), [0, 0.01, 0])
    expected_stop = 0.01 * np.array([0.0, math.cos(rate), math.sin(rate)])
    np.testing.assert_allclose(f.field(2.0), expected_stop, atol=1e-17)
    np.testing.assert_allclose(f.field(50.0), expected_stop, atol=1e-17)
    np.testing.assert_allclose(f.angle([0.5, 1.5, 3.0]), [0.0, 0.5 * rate, rate])


def test_rotating_field_off_axis_sweeps_a_cone():
    # initial at 45 deg to the axis: the axial component stays, the rest turns.
    f = RotatingField([0, 0, 1], math.pi, 0.02, [1, 0, 1])
    b = f.field_many(np.linspace(0, 2, 9))
    np.testing.assert_allclose(np.linalg.norm(b, axis=1), 0.02, rtol=1e-14)
    np.testing.assert_allclose(b[:, 2], 0.02 / math.sqrt(2), rtol=1e-14)
    np.testing.assert_allclose(f.field(1.0), [-0.02 / math.sqrt(2), 0, 0.02 / math.sqrt(2)], atol=1e-17)


@pytest.mark.parametrize("kwargs", [
    dict(axis=[0, 0, 0]),
    dict(initial=[0, 0, 0]),
    dict(magnitude=-1.0),
    dict(rate=math.nan),
    dict(start=2.0, stop=1.0),
])
def test_rotating_field_rejects_bad_input(kwargs):
    args = dict(axis=[0, 0, 1], rate=1.0, magnitude=0.01, initial=[1, 0, 0]) | kwargs
    with pytest.raises(ValueError):
        RotatingField(**args)


def test_sum_field_adds_fields_and_gradients():
    kf = KeyframeField(TIMES, VALUES, "linear")
    rot = RotatingField([0, 0, 1], 1.0, 0.01, [1, 0, 0])
    const = ConstantField([0.0, 0.0, 0.003])
    total = SumField((kf, rot, const))
    ts = np.array([0.0, 0.5, 2.2, 9.0])
    expected = kf.field_many(ts) + rot.field_many(ts) + np.array([0.0, 0.0, 0.003])
    np.testing.assert_allclose(total.field_many(ts), expected, atol=1e-17)
    np.testing.assert_allclose(total.field(2.2), expected[2], atol=1e-17)
    np.testing.assert_array_equal(total.gradient(1.0), np.zeros((3, 3)))


def test_sample_field_uses_field_for_plain_sources():
    np.testing.assert_array_equal(sample_field(ConstantField([1.0, 2.0, 3.0]), [0.0, 1.0]),
                                  [[1.0, 2.0, 3.0]] * 2)


@pytest.mark.parametrize("relative", [0.02, 0.1, 0.5])
def test_field_error_tilts_by_atan_relative(relative):
    nominal = KeyframeField([0.0, 1.0], [[0, 0, 0], [0.02, 0, 0]], "linear")
    applied = PerturbedField(nominal, FieldError(relative=relative, seed=3))
    for t in (0.3, 1.0, 2.0):
        b, e = nominal.field(t), applied.field(t)
        tilt = math.atan2(np.linalg.norm(np.cross(b, e)), np.dot(b, e))
        assert math.isclose(tilt, math.atan(relative), rel_tol=1e-12)
        # The error is orthogonal to B, so the component along B is unchanged.
        assert math.isclose(np.dot(e - b, b), 0.0, abs_tol=1e-18)


def test_field_error_is_reproducible_by_seed():
    nominal = RotatingField([0, 0, 1], 2.0, 0.02, [1, 0, 0])
    ts = np.linspace(0, 3, 31)

    def applied(seed):
        source = PerturbedField(nominal, FieldError(relative=0.02, seed=seed, noise=0.01, noise_interval=0.1))
        return np.array([source.field(t) for t in ts])

    np.testing.assert_array_equal(applied(5), applied(5))
    assert not np.allclose(applied(5), applied(6))
