"""Expectation evaluation against hand-made series."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tentacle_sim.scenario.expectations import Expectation, evaluate, evaluate_all, metric_names

TIMES = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
RAMP = np.array([0.0, 10.0, 20.0, 30.0, 40.0])  # 10 per second
BUMP = np.array([0.0, 5.0, -12.0, 3.0, 1.0])


def test_metric_names():
    assert metric_names(["magnet_1", "magnet_2"]) == (
        "magnet_1.bend_deg", "magnet_1.twist_deg", "magnet_1.abs_twist_deg",
        "magnet_2.bend_deg", "magnet_2.twist_deg", "magnet_2.abs_twist_deg",
        "tip.x", "tip.y", "tip.z", "field.magnitude", "contact.force", "path.error", "ftl.error", "stable",
    )
    assert metric_names([]) == ("tip.x", "tip.y", "tip.z", "field.magnitude", "contact.force",
                                "path.error", "ftl.error", "stable")


def test_at_interpolates_linearly():
    r = evaluate(Expectation("m", at=2.5, max=26.0), TIMES, RAMP)
    assert r.passed and r.value == pytest.approx(25.0) and r.time == 2.5
    assert r.margin == pytest.approx(1.0)
    r = evaluate(Expectation("m", at=2.5, max=24.0), TIMES, RAMP)
    assert not r.passed and r.value == pytest.approx(25.0) and r.margin == pytest.approx(-1.0)
    assert r.message.startswith("FAIL m at t=2.5 s")


def test_at_a_sample_uses_that_sample():
    r = evaluate(Expectation("m", at=2.0, min=-12.0, max=-12.0), TIMES, BUMP)
    assert r.passed and r.value == -12.0


def test_whole_run_reports_the_worst_sample():
    r = evaluate(Expectation("m", abs_max=10.0), TIMES, BUMP)
    assert not r.passed and r.value == -12.0 and r.time == 2.0 and r.margin == pytest.approx(-2.0)
    r = evaluate(Expectation("m", min=-13.0, max=7.0), TIMES, BUMP)
    assert r.passed and r.value == -12.0 and r.margin == pytest.approx(1.0)  # nearest a bound
    r = evaluate(Expectation("m", max=4.0), TIMES, BUMP)
    assert not r.passed and r.value == 5.0 and r.time == 1.0


def test_interval_checks_samples_inside_and_interpolated_ends():
    # [0.5, 1.5] holds the sample at 1 s (5.0) and the interpolated ends 2.5 and -3.5.
    r = evaluate(Expectation("m", interval=(0.5, 1.5), max=4.0), TIMES, BUMP)
    assert not r.passed and r.value == 5.0 and r.time == 1.0
    r = evaluate(Expectation("m", interval=(0.5, 1.5), min=-3.0), TIMES, BUMP)
    assert not r.passed and r.value == pytest.approx(-3.5) and r.time == 1.5
    # An interval between two samples: only the interpolated ends count.
    r = evaluate(Expectation("m", interval=(3.25, 3.75), min=1.5, max=2.5), TIMES, BUMP)
    assert r.passed and r.value == pytest.approx(2.5) and r.time == 3.25
    # The bump at 2 s lies outside [3, 4].
    assert evaluate(Expectation("m", interval=(3.0, 4.0), abs_max=3.0), TIMES, BUMP).passed


def test_interval_is_clipped_to_the_recording():
    r = evaluate(Expectation("m", interval=(3.0, 10.0), max=40.0), TIMES, RAMP)
    assert r.passed and r.value == 40.0 and r.time == 4.0


def test_times_outside_the_recording_fail_with_a_reason():
    r = evaluate(Expectation("m", at=5.0, max=1e9), TIMES, RAMP)
    assert not r.passed and math.isnan(r.value) and "not recorded" in r.message
    r = evaluate(Expectation("m", interval=(5.0, 6.0), max=1e9), TIMES, RAMP)
    assert not r.passed and "does not overlap" in r.message


def test_nan_fails():
    values = BUMP.copy()
    values[3] = np.nan
    r = evaluate(Expectation("m", abs_max=100.0), TIMES, values)
    assert not r.passed and math.isnan(r.value) and r.time == 3.0


def test_single_sample_series():
    assert evaluate(Expectation("stable", at=0.0, min=1.0), [0.0], [1.0]).passed
    assert not evaluate(Expectation("stable", min=1.0), [0.0], [0.0]).passed


def test_evaluate_all_uses_each_metric():
    exps = (Expectation("a", max=50.0), Expectation("b", at=2.0, abs_max=1.0))
    results = evaluate_all(exps, TIMES, {"a": RAMP, "b": BUMP})
    assert [r.passed for r in results] == [True, False]
    with pytest.raises(KeyError):
        evaluate_all(exps, TIMES, {"a": RAMP})


def test_describe():
    assert Expectation("magnet_2.twist_deg", at=3.0, max=10.0).describe() == "magnet_2.twist_deg at t=3 s: max 10"
    assert (Expectation("x", interval=(2, 4), min=0.0, abs_max=5.0).describe()
            == "x over [2, 4] s: min 0, abs_max 5")
    assert Expectation("x", max=1.0).describe() == "x over the whole run: max 1"


@pytest.mark.parametrize("kwargs", [
    dict(),
    dict(at=1.0, interval=(0.0, 2.0), max=1.0),
    dict(interval=(2.0, 1.0), max=1.0),
])
def test_expectation_rejects_bad_input(kwargs):
    with pytest.raises(ValueError):
        Expectation("m", **kwargs)


def test_evaluate_rejects_mismatched_series():
    with pytest.raises(ValueError):
        evaluate(Expectation("m", max=1.0), [0.0, 1.0], [0.0])
    with pytest.raises(ValueError):
        evaluate(Expectation("m", max=1.0), [], [])
