"""The generic Levenberg-Marquardt loop (`least_squares.levenberg_marquardt`) on small problems with
known answers, its rejection of infeasible trials and its stopping rules."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle_sim.planning.least_squares import (
    SHORTEST_STEP,
    SOLVED_OBJECTIVE,
    Linearization,
    damped_normal_equations,
    levenberg_marquardt,
)


def _unconstrained_step(x: np.ndarray, at: Linearization, lam: float) -> np.ndarray:
    return damped_normal_equations(at.jac, at.r, lam)[2]


def _plus(x: np.ndarray, d: np.ndarray) -> np.ndarray:
    return x + d


def _counted(linearize, calls: list):
    def counted(x, current=None):
        calls.append(np.array(x, float))
        return linearize(x, current)
    return counted


def _linear(a: np.ndarray, b: np.ndarray):
    """r = A x - b."""
    return lambda x, current=None: Linearization(a @ x - b, a.copy())


def _rosenbrock(x: np.ndarray, current=None) -> Linearization:
    """r = (10 (x1 - x0^2), 1 - x0): |r|^2 is Rosenbrock's function, minimum 0 at (1, 1)."""
    return Linearization(np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]]),
                         np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]]))


def test_linear_least_squares_reaches_the_lstsq_solution():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(12, 4)), rng.normal(size=12)
    linearize = _linear(a, b)
    x0 = np.zeros(4)
    x, at = levenberg_marquardt(x0, linearize(x0), linearize, _unconstrained_step, _plus, iterations=50,
                                gain_tolerance=1e-12)
    best = np.linalg.lstsq(a, b, rcond=None)[0]
    np.testing.assert_allclose(x, best, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(at.r, a @ x - b)  # the returned linearization is the returned point's


def test_rosenbrock_residual_reaches_its_minimum():
    x0 = np.array([-1.2, 1.0])
    x, at = levenberg_marquardt(x0, _rosenbrock(x0), _rosenbrock, _unconstrained_step, _plus, iterations=500,
                                gain_tolerance=0.0)
    np.testing.assert_allclose(x, [1.0, 1.0], atol=1e-8)
    assert float(at.r @ at.r) < 1e-16


def test_an_infeasible_trial_is_rejected_and_the_result_stays_feasible():
    """r = x - 2 from x = 0 with x <= 1 feasible: the first (near Gauss-Newton) step to about 2 is
    infeasible and rejected; the damping grows until a step lands inside, and no accepted point is
    ever outside, although each outside one had the smaller residual."""
    accepted = []

    def linearize(x, current=None):
        return Linearization(x - 2.0, np.eye(1), ok=bool(x[0] <= 1.0))

    def record(i, rms):
        accepted.append(rms)

    calls = []
    x0 = np.zeros(1)
    x, at = levenberg_marquardt(x0, linearize(x0), _counted(linearize, calls), _unconstrained_step, _plus,
                                iterations=60, gain_tolerance=1e-12, on_iteration=record)
    assert calls[0][0] == pytest.approx(2.0, abs=0.01)  # the first trial: infeasible, rejected
    assert 0.0 < x[0] <= 1.0
    assert at.ok
    assert all(rms >= 1.0 for rms in accepted)  # |x - 2| >= 1 at every feasible point


def test_iterations_limit_the_evaluations():
    calls = []
    x0 = np.array([-1.2, 1.0])
    x, _ = levenberg_marquardt(x0, _rosenbrock(x0), _counted(_rosenbrock, calls), _unconstrained_step, _plus,
                               iterations=0, gain_tolerance=0.0)
    assert x is x0 and calls == []
    x, _ = levenberg_marquardt(x0, _rosenbrock(x0), _counted(_rosenbrock, calls), _unconstrained_step, _plus,
                               iterations=3, gain_tolerance=0.0)
    assert len(calls) == 3


@pytest.mark.parametrize("stop", [True, False])
def test_a_solved_start_takes_no_step_only_when_asked(stop):
    steps = []

    def step(x, at, lam):
        steps.append(lam)
        return _unconstrained_step(x, at, lam)

    x0 = np.array([1.0, 1.0])  # r = 0
    start = _rosenbrock(x0)
    assert float(start.r @ start.r) < SOLVED_OBJECTIVE
    x, _ = levenberg_marquardt(x0, start, _rosenbrock, step, _plus, iterations=10, gain_tolerance=0.0,
                               stop_when_solved=stop, stop_at_zero_jacobian=False)
    assert x is x0
    assert len(steps) == (0 if stop else 1)  # else the zero step (< SHORTEST_STEP) stops it


@pytest.mark.parametrize("stop", [True, False])
def test_a_zero_jacobian_takes_no_step_only_when_asked(stop):
    steps, calls = [], []

    def step(x, at, lam):
        steps.append(lam)
        return np.full_like(x, 0.5 * SHORTEST_STEP)

    def flat(x, current=None):
        return Linearization(np.array([1.0, -2.0]), np.zeros((2, 2)))

    x0 = np.zeros(2)
    x, _ = levenberg_marquardt(x0, flat(x0), _counted(flat, calls), step, _plus, iterations=10, gain_tolerance=0.0,
                               stop_when_solved=True, stop_at_zero_jacobian=stop)
    assert x is x0 and calls == []
    assert len(steps) == (0 if stop else 1)


def test_a_small_relative_gain_stops_after_the_accepted_step():
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(6, 3)), rng.normal(size=6)
    calls, seen = [], []
    linearize = _linear(a, b)
    x0 = np.zeros(3)
    x, _ = levenberg_marquardt(x0, linearize(x0), _counted(linearize, calls), _unconstrained_step, _plus,
                               iterations=50, gain_tolerance=np.inf, on_iteration=lambda i, rms: seen.append(i))
    assert len(calls) == 1 and seen == []  # accepted (it lowers |r|^2), then stopped before the callback
    np.testing.assert_array_equal(x, calls[0])


def test_exhausted_damping_stops_with_the_start():
    """Every trial infeasible: the damping 1e-3 grows by 2, 4, 8, ... and passes 1e8 at the 9th
    rejection (1e-3 2^45); on_iteration reports each earlier one with the start's residual norm."""
    calls, seen = [], []
    lams = []

    def step(x, at, lam):
        lams.append(lam)
        return _unconstrained_step(x, at, lam)

    def infeasible(x, current=None):
        return Linearization(np.array([x[0] - 2.0]), np.eye(1), ok=False)

    x0 = np.zeros(1)
    x, _ = levenberg_marquardt(x0, infeasible(x0), _counted(infeasible, calls), step, _plus, iterations=100,
                               gain_tolerance=0.0, on_iteration=lambda i, rms: seen.append((i, rms)))
    assert x is x0 and len(calls) == 9
    assert seen == [(i, 2.0) for i in range(8)]
    assert lams[0] == 1e-3 and lams[-1] == pytest.approx(1e-3 * 2.0 ** 36)
