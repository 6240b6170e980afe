"""Expectations: bounds on a recorded metric, at a time, over an interval, or over the whole run.

A scenario's ``[[expect]]`` tables become `Expectation`s; after a run, `evaluate` checks one
against the recorded series of its metric and returns an `ExpectationResult` saying what happened.

Metric names (`metric_names`): for each magnet M (``magnet_1`` nearest the clamp, ...)
``M.bend_deg``, ``M.twist_deg``, ``M.abs_twist_deg`` [deg]; ``tip.x``, ``tip.y``, ``tip.z`` [m,
world frame]; ``field.magnitude`` [T]; ``contact.force`` [N]; ``path.error`` [m] (tip to the
desired path polyline); ``ftl.error`` [m] (follow-the-leader error: the largest distance between
the body point at arc length sigma from the introducer exit and the path point at arc length sigma
from the path's start, over the exposed body); ``stable`` (1 stable, 0 not).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

__all__ = [
    "MAGNET_METRICS",
    "GLOBAL_METRICS",
    "LUMEN_METRICS",
    "metric_names",
    "Expectation",
    "ExpectationResult",
    "evaluate",
    "evaluate_all",
]

MAGNET_METRICS = ("bend_deg", "twist_deg", "abs_twist_deg")
"""Per-magnet metric suffixes [deg]."""

GLOBAL_METRICS = ("tip.x", "tip.y", "tip.z", "field.magnitude", "contact.force", "path.error", "ftl.error",
                  "stable")
"""Metrics that do not depend on the magnets."""

LUMEN_METRICS = ("lumen.clearance", "lumen.contact_force", "lumen.in_contact", "target.error")
"""Metrics of a run inside a lumen: the smallest clearance of the exposed body [m] (local radius
minus distance to the centreline minus body radius; negative is in the wall), the total normal force
on the wall [N], 1 when any body point is within `tentacle_sim.chain.lumen_wall.IN_CONTACT_DISTANCE`
of the wall or touches it, and the tip's distance to the target [m]: the desired path's point at the
longest exposed length (where a deployment along the path ends), or the path's end."""


def metric_names(magnet_names: Iterable[str], *, lumen: bool = False) -> tuple[str, ...]:
    """Every metric a replay records, in order.

    Args:
        magnet_names: Names of the design's magnets, clamp outwards.
        lumen: Whether the run is inside a lumen: then `LUMEN_METRICS` follow.

    Returns:
        ``("magnet_1.bend_deg", "magnet_1.twist_deg", "magnet_1.abs_twist_deg", ...,
        "tip.x", "tip.y", "tip.z", "field.magnitude", "contact.force", "path.error", "ftl.error",
        "stable")``.
    """
    names = [f"{m}.{suffix}" for m in magnet_names for suffix in MAGNET_METRICS]
    return tuple(names) + GLOBAL_METRICS + (LUMEN_METRICS if lumen else ())


def _fmt(x: float) -> str:
    return f"{x:.6g}"


@dataclass(frozen=True)
class Expectation:
    """Bounds on one metric.

    At most one of `at` and `interval` is given; with neither the bounds apply to the whole run.
    At least one bound is given; all given bounds must hold.

    Attributes:
        metric: A name from `metric_names`.
        at: A time [s]: the recorded series is linearly interpolated there.
        interval: (start, end) [s], start <= end: every recorded sample inside, and the series
            interpolated at both ends.
        min: Lower bound on the value (metric's unit), or None.
        max: Upper bound on the value, or None.
        abs_max: Upper bound on |value|, >= 0, or None.
        description: Free text for reports.
    """

    metric: str
    at: float | None = None
    interval: tuple[float, float] | None = None
    min: float | None = None
    max: float | None = None
    abs_max: float | None = None
    description: str = ""

    def __post_init__(self):
        if self.at is not None and self.interval is not None:
            raise ValueError("give at most one of at and interval")
        if self.min is None and self.max is None and self.abs_max is None:
            raise ValueError("give at least one of min, max, abs_max")
        if self.interval is not None:
            a, b = (float(v) for v in self.interval)
            if not a <= b:
                raise ValueError(f"interval start must be <= end, got {self.interval}")
            object.__setattr__(self, "interval", (a, b))

    @property
    def when(self) -> str:
        """``"at t=3 s"``, ``"over [2, 4] s"`` or ``"over the whole run"``."""
        if self.at is not None:
            return f"at t={_fmt(self.at)} s"
        if self.interval is not None:
            return f"over [{_fmt(self.interval[0])}, {_fmt(self.interval[1])}] s"
        return "over the whole run"

    @property
    def bounds(self) -> str:
        """``"min 0, max 10"`` style text."""
        parts = []
        for name in ("min", "max", "abs_max"):
            value = getattr(self, name)
            if value is not None:
                parts.append(f"{name} {_fmt(value)}")
        return ", ".join(parts)

    def describe(self) -> str:
        """One line: metric, when, bounds."""
        return f"{self.metric} {self.when}: {self.bounds}"

    def margins(self, values) -> np.ndarray:
        """Signed distance of each value to the nearest bound (>= 0 inside, < 0 violated, NaN -> -inf).

        Args:
            values: Metric values, shape (n,).

        Returns:
            Margins, shape (n,), in the metric's unit.
        """
        v = np.asarray(values, dtype=float).reshape(-1)
        m = np.full(v.shape, np.inf)
        if self.min is not None:
            m = np.minimum(m, v - self.min)
        if self.max is not None:
            m = np.minimum(m, self.max - v)
        if self.abs_max is not None:
            m = np.minimum(m, self.abs_max - np.abs(v))
        return np.where(np.isnan(m), -np.inf, m)


@dataclass(frozen=True)
class ExpectationResult:
    """What checking one expectation found.

    Attributes:
        expectation: The expectation checked.
        passed: Whether every checked value satisfied every bound.
        value: The worst value: the one with the smallest margin to a bound (NaN if none checked).
        time: Time of `value` [s] (NaN if none checked).
        margin: Distance of `value` to the nearest bound, negative when violated (metric's unit).
        message: One line for people.
    """

    expectation: Expectation
    passed: bool
    value: float
    time: float
    margin: float
    message: str


def _window(expectation: Expectation, times: np.ndarray, values: np.ndarray):
    """The (times, values) an expectation checks, or a reason why there are none."""
    t0, t1 = times[0], times[-1]
    if expectation.at is not None:
        at = expectation.at
        if not t0 <= at <= t1:
            return None, f"t={_fmt(at)} s is outside the recorded [{_fmt(t0)}, {_fmt(t1)}] s"
        return (np.array([at]), np.array([np.interp(at, times, values)])), ""
    if expectation.interval is not None:
        a, b = expectation.interval
        if b < t0 or a > t1:
            return None, f"[{_fmt(a)}, {_fmt(b)}] s does not overlap the recorded [{_fmt(t0)}, {_fmt(t1)}] s"
        a, b = max(a, t0), min(b, t1)
        inside = (times > a) & (times < b)
        ts = np.concatenate([[a], times[inside], [b]])
        vs = np.concatenate([[np.interp(a, times, values)], values[inside], [np.interp(b, times, values)]])
        return (ts, vs), ""
    return (times, values), ""


def evaluate(expectation: Expectation, times, values) -> ExpectationResult:
    """Check one expectation against the recorded series of its metric.

    ``at`` interpolates the series linearly; ``interval`` checks every sample inside it and the
    interpolated values at its ends (clipped to the recorded span); neither checks every sample.
    A NaN value fails. A time outside the recording fails (the message says so).

    Args:
        expectation: The expectation.
        times: Recorded times [s], shape (n,), non-decreasing, n >= 1.
        values: The metric at those times, shape (n,).

    Returns:
        The result, with the worst value and its time.

    Raises:
        ValueError: the shapes differ or the series is empty.
    """
    times = np.asarray(times, dtype=float).reshape(-1)
    values = np.asarray(values, dtype=float).reshape(-1)
    if len(times) == 0 or len(times) != len(values):
        raise ValueError(f"need n >= 1 times and n values, got {len(times)} and {len(values)}")
    head = f"{expectation.metric} {expectation.when}"
    window, reason = _window(expectation, times, values)
    if window is None:
        return ExpectationResult(expectation, False, math.nan, math.nan, -math.inf,
                                 f"FAIL {head}: not recorded ({reason})")
    ts, vs = window
    margins = expectation.margins(vs)
    k = int(np.argmin(margins))
    passed = bool(margins[k] >= 0)
    value, time, margin = float(vs[k]), float(ts[k]), float(margins[k])
    where = "" if expectation.at is not None else f" at t={_fmt(time)} s"
    message = (f"{'pass' if passed else 'FAIL'} {head}: {'value' if expectation.at is not None else 'worst'} "
               f"{_fmt(value)}{where} ({expectation.bounds})")
    return ExpectationResult(expectation, passed, value, time, margin, message)


def evaluate_all(expectations: Iterable[Expectation], times,
                 metrics: Mapping[str, np.ndarray]) -> tuple[ExpectationResult, ...]:
    """Check every expectation against a recording.

    Args:
        expectations: The expectations.
        times: Recorded times [s], shape (n,).
        metrics: Metric name -> recorded values, shape (n,) each.

    Returns:
        One result per expectation, in order.

    Raises:
        KeyError: an expectation names a metric that `metrics` lacks.
    """
    return tuple(evaluate(e, times, metrics[e.metric]) for e in expectations)
