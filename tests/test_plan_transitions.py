"""The wall between planned steps: `lumen_terms.wall_rows` (the penalty at any equilibrium, with its
exact Jacobian), the transition clearance `steps.follow` reports, and the planner's rows for the
shapes between steps (`PlanSettings.wall_between_steps`)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from tentacle_sim.planning import PlanSettings
from tentacle_sim.planning.lumen_terms import wall_rows
from tentacle_sim.planning.magnetization import DirectionParameters, magnetization_groups
from tentacle_sim.planning.sensitivity import interaction_coupling, moment_coupling
from tentacle_sim.planning.steps import follow
from test_planning_lumen import _path, _wall_state, curved_tube, route_file, two_segment  # noqa: E402,F401  (fixtures)


@pytest.fixture(scope="module")
def path(two_segment, route_file):
    return _path(two_segment, route_file)


def _pressed(design, lumen, path, settings=PlanSettings()):
    """A planner at 30 mm out under a field that presses the body into the curved tube's wall."""
    return _wall_state(design, lumen, path, 2e-4, settings)


def test_wall_rows_are_the_planners_wall_rows(two_segment, curved_tube, path):
    planner, eq, b = _pressed(two_segment, curved_tube, path)
    n = planner.dep.sigma().size
    r, jac = planner._linearize(eq, b)
    rows, drows = wall_rows(planner.dep, planner.wall, eq.q, b)
    assert np.count_nonzero(rows) >= 5
    np.testing.assert_array_equal(rows, r[3 * n:])
    np.testing.assert_allclose(drows, jac[3 * n:], rtol=0, atol=1e-12 * np.abs(jac[3 * n:]).max())


def test_wall_rows_jacobian_matches_finite_differences_of_solved_equilibria(two_segment, curved_tube, path):
    planner, eq, b = _pressed(two_segment, curved_tube, path)
    dep = planner.dep
    _, jac = wall_rows(dep, planner.wall, eq.q, b)
    eps = 1e-7
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        rp, _ = wall_rows(dep, planner.wall, dep.solve(b + d, eq.q).q, b + d)
        rm, _ = wall_rows(dep, planner.wall, dep.solve(b - d, eq.q).q, b - d)
        fd = (rp - rm) / (2 * eps)
        assert np.abs(jac[:, i]).max() > 0
        assert np.abs(fd - jac[:, i]).max() < 1e-8 * np.abs(jac[:, i]).max()  # achieved: 2e-10 to 4e-10


def test_wall_rows_magnetization_columns_match_finite_differences(two_segment, curved_tube, path):
    planner, eq, b = _pressed(two_segment, curved_tube, path)
    dep = planner.dep
    params = DirectionParameters(magnetization_groups(two_segment), "xz")
    p0 = params.initial.copy()
    design_at = functools.partial(params.design, two_segment)

    def at(p, q):
        planner.chain.moments_local[:] = params.moments_local(p)
        dep.state.redirect_magnets(design_at(p))
        return dep.solve(b, q).q

    q0 = at(p0, eq.q)

    def coupling():
        return moment_coupling(dep.state, b, params.moments_jacobian(p0)) + interaction_coupling(
            dep.state, q0, design_at, p0)

    _, jac = wall_rows(dep, planner.wall, q0, b, coupling, params.size)
    assert jac.shape[1] == 3 + params.size
    eps = 1e-7
    for k in range(params.size):
        step = np.zeros_like(p0)
        step[k] = eps
        rp, _ = wall_rows(dep, planner.wall, at(p0 + step, q0), b)
        rm, _ = wall_rows(dep, planner.wall, at(p0 - step, q0), b)
        fd = (rp - rm) / (2 * eps)
        col = jac[:, 3 + k]
        assert np.abs(col).max() > 0
        assert np.abs(fd - col).max() < 1e-5 * np.abs(col).max()
    at(p0, eq.q)


def test_wall_rows_are_zero_where_the_body_keeps_its_clearance(two_segment, curved_tube, path):
    planner, _, _ = _pressed(two_segment, curved_tube, path)
    dep = planner.dep
    dep.set_insertion(0.010)
    q = dep.solve(np.zeros(3), np.zeros(dep.n_hinges)).q  # straight down the tube's axis
    rows, jac = wall_rows(dep, planner.wall, q, np.zeros(3))
    assert not rows.any() and not jac.any()


def test_follow_reports_the_clearance_between_steps(two_segment, curved_tube, path):
    # the transition clearance is the least clearance over the increments before each step,
    # recomputed here increment by increment from the previous step's shape
    planner, _, _ = _pressed(two_segment, curved_tube, path)
    dep, wall = planner.dep, planner.wall
    insertions = np.array([0.010, 0.020, 0.030])
    fields = np.array([[0.0, 0.0, 0.0], [0.003, 0.0, -0.002], [0.006, 0.002, -0.004]])
    steps = follow(dep, path, insertions, fields, substeps=4, wall=wall)
    assert steps[0].transition_clearance is None
    q = steps[0].q
    for k in (1, 2):
        least = np.inf
        for a in (0.25, 0.5, 0.75):
            dep.set_insertion(insertions[k - 1] + a * (insertions[k] - insertions[k - 1]))
            q = dep.solve(fields[k - 1] + a * (fields[k] - fields[k - 1]), q).q
            sigma = dep.sigma()
            least = min(least, wall.min_clearance(dep.points(q, sigma), dep.length - dep.insertion + sigma))
        dep.set_insertion(insertions[k])
        q = dep.solve(fields[k], q).q
        assert steps[k].transition_clearance == pytest.approx(least, abs=1e-12)
        assert "transition_clearance" in steps[k].as_dict()
    assert steps[2].transition_clearance < steps[1].transition_clearance  # pressed harder on the way


def _stacked_case(two_segment, curved_tube, path, between=True):
    settings = PlanSettings(wall_between_steps=between)
    planner, _, _ = _pressed(two_segment, curved_tube, path, settings)
    params = DirectionParameters(magnetization_groups(two_segment), "xz")
    insertions = np.array([0.010, 0.020, 0.030])
    fields = np.array([[0.001, 0.0, -0.001], [0.003, 0.001, -0.002], [0.006, 0.002, -0.004]])
    return planner, params, insertions, fields


def test_stacked_rows_between_steps_have_their_exact_jacobian(two_segment, curved_tube, path):
    # the joint refinement's rows (steps and the shapes between them) against central differences of
    # the whole continuation, in every step's field and the magnetization
    planner, params, insertions, fields = _stacked_case(two_segment, curved_tube, path)
    p0 = params.initial.copy()
    r, jac, _ = planner._stacked(insertions, fields, params, p0)
    steps_only = _stacked_case(two_segment, curved_tube, path, between=False)[0]
    r_steps, _, _ = steps_only._stacked(insertions, fields, params, p0)
    # 3 increments between each pair of steps add their wall rows, some of them pressed
    assert r.size > r_steps.size and np.count_nonzero(r) > np.count_nonzero(r_steps)
    x0 = np.concatenate([fields.reshape(-1), p0])
    eps = 1e-7
    worst = 0.0
    for i in range(x0.size):
        d = np.zeros_like(x0)
        d[i] = eps
        rp, _, _ = planner._stacked(insertions, (x0 + d)[:9].reshape(-1, 3), params, (x0 + d)[9:])
        rm, _, _ = planner._stacked(insertions, (x0 - d)[:9].reshape(-1, 3), params, (x0 - d)[9:])
        fd = (rp - rm) / (2 * eps)
        scale = np.abs(jac[:, i]).max()
        assert scale > 0
        worst = max(worst, np.abs(fd - jac[:, i]).max() / scale)
    assert worst < 2e-7, worst  # achieved: 3.6e-8 (the solver tolerance through the continuation)
    planner._stacked(insertions, fields, params, p0)


def test_step_rows_between_steps_have_their_exact_jacobian(two_segment, curved_tube, path):
    # the per-step objective with the shapes on the way from the previous step (`_evaluate_all`'s
    # transition rows) against central differences in the step's field, each re-solved
    planner, _, _ = _pressed(two_segment, curved_tube, path)
    dep = planner.dep
    errors = planner._errors()
    dep.set_insertion(0.020)
    b_prev = np.array([0.003, 0.001, -0.002])
    q_prev = np.zeros(dep.n_hinges)
    for a in np.linspace(0, 1, 11)[1:]:
        q_prev = dep.solve(a * b_prev, q_prev).q
    dep.set_insertion(0.030)
    q0 = dep.solve(b_prev, q_prev).q
    transition = (0.020, b_prev, q_prev)
    b = np.array([0.006, 0.002, -0.004])
    eqs, r, jac = planner._evaluate_all(b, [q0], errors, 0.0, transition)
    assert dep.insertion == 0.030  # left at the step's insertion
    _, r_step, _ = planner._evaluate_all(b, [q0], errors, 0.0)
    # one wall row per FTL sample at each of the 3 increments (substeps 4) between 20 and 30 mm
    assert r.size - r_step.size == sum(dep.sigma(0.020 + a * 0.010).size for a in (0.25, 0.5, 0.75))
    assert np.count_nonzero(r[r_step.size:]) > 0  # the shapes on the way are pressed too
    eps = 1e-7
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        _, rp, _ = planner._evaluate_all(b + d, [eqs[0].q], errors, 0.0, transition)
        _, rm, _ = planner._evaluate_all(b - d, [eqs[0].q], errors, 0.0, transition)
        fd = (rp - rm) / (2 * eps)
        assert np.abs(fd - jac[:, i]).max() < 2e-8 * np.abs(jac[:, i]).max()  # achieved: 6e-10 to 1.7e-9
