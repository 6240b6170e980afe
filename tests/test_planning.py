"""Follow-the-leader planning: sensitivities against finite differences, planted paths with a known
answer, constrained steps against an independent solve, baselines, outputs and the CLI."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize

from helpers import n52_moment
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.cli import main
from tentacle_sim.constants import MU0
from tentacle_sim.design.reader import load_design, parse_design
from tentacle_sim.geometry.path import load_path
from tentacle_sim.chain.energy import gradient, set_hinges
from tentacle_sim.statics.equilibrium import solve_equilibrium
from tentacle_sim.chain.insertion import Introducer
from tentacle_sim.chain.metrics import centreline_at
from tentacle_sim.planning import PlanSettings, plan_navigation
from tentacle_sim.planning.baselines import baseline_fields
from tentacle_sim.planning.deployment import Deployment
from tentacle_sim.planning.least_squares import Ball, damped_step
from tentacle_sim.planning.magnetization import DirectionParameters, magnetization_groups
from tentacle_sim.planning.planted import equilibrium_path
from tentacle_sim.planning.scenario_writer import plan_scenario_table, schedule_times
from tentacle_sim.planning.sensitivity import (equilibrium_sensitivity, field_coupling, moment_coupling,
                                               point_jacobian)
from tentacle_sim.planning.steps import step_result
from tentacle_sim.chain.metrics import ftl_error
from tentacle_sim.scenario.model import InsertionSchedule
from tentacle_sim.scenario.reader import parse_scenario

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "models" / "designs"
PATHS = ROOT / "models" / "paths"
TWO_SEGMENT = DESIGNS / "two_segment_unreinforced.toml"


def _path(design, name):
    return load_path(PATHS / f"{name}.toml", base_position=design.base_position,
                     base_quaternion=design.base_quaternion)


@pytest.fixture(scope="module")
def two_segment():
    return load_design(TWO_SEGMENT)


def _bent_state(design, insertion, field):
    dep = Deployment(build_chain(design, insertion=True))
    dep.set_insertion(insertion)
    q = np.zeros(dep.n_hinges)
    for a in np.linspace(0, 1, 11)[1:]:
        q = dep.solve(a * np.asarray(field), q).q
    return dep, q


# -- sensitivities ------------------------------------------------------------------------------

def test_field_sensitivity_matches_finite_differences_of_solved_equilibria(two_segment):
    b = np.array([0.006, 0.002, -0.004])
    dep, q = _bent_state(two_segment, 0.030, b)
    free = dep.free()
    from tentacle_sim.chain.energy import hessian

    h = hessian(dep.state, q, b)[np.ix_(free, free)]
    analytic = equilibrium_sensitivity(h, field_coupling(dep.state)[free])
    eps = 1e-7
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        qp = dep.solve(b + d, q).q[free]
        qm = dep.solve(b - d, q).q[free]
        fd = (qp - qm) / (2 * eps)
        assert np.max(np.abs(fd - analytic[:, i])) < 1e-6 * np.max(np.abs(analytic[:, i]))


def test_field_coupling_is_the_field_derivative_of_the_gradient(two_segment):
    dep, q = _bent_state(two_segment, 0.040, [0.004, -0.003, 0.002])
    b = np.array([0.004, -0.003, 0.002])
    set_hinges(dep.state, q)
    coupling = field_coupling(dep.state)
    eps = 1e-6
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        fd = (gradient(dep.state, q, b + d) - gradient(dep.state, q, b - d)) / (2 * eps)
        np.testing.assert_allclose(coupling[:, i], fd, atol=1e-9 * np.abs(coupling).max())


def test_moment_coupling_and_point_jacobian_match_finite_differences(two_segment):
    b = np.array([0.004, -0.003, 0.002])
    dep, q = _bent_state(two_segment, 0.040, b)
    chain = dep.chain
    params = DirectionParameters(magnetization_groups(two_segment))
    p0 = params.initial.copy()
    set_hinges(dep.state, q)
    coupling = moment_coupling(dep.state, b, params.moments_jacobian(p0))
    eps = 1e-6
    for i in range(params.size):
        grads = []
        for sign in (1, -1):
            p = p0.copy()
            p[i] += sign * eps
            chain.moments_local[:] = params.moments_local(p)
            grads.append(gradient(dep.state, q, b))
        fd = (grads[0] - grads[1]) / (2 * eps)
        np.testing.assert_allclose(coupling[:, i], fd, atol=1e-8 * max(np.abs(coupling).max(), 1e-12))
    chain.moments_local[:] = params.moments_local(p0)

    arcs = np.linspace(0.0, two_segment.total_length, 17)
    set_hinges(dep.state, q)
    jac = point_jacobian(dep.state, arcs, centreline_at(chain, dep.state.data, arcs))
    for j in (0, 10, 50, jac.shape[2] - 1):
        dq = np.zeros_like(q)
        dq[j] = 1e-7
        set_hinges(dep.state, q + dq)
        plus = centreline_at(chain, dep.state.data, arcs)
        set_hinges(dep.state, q - dq)
        minus = centreline_at(chain, dep.state.data, arcs)
        np.testing.assert_allclose(jac[:, :, j], (plus - minus) / 2e-7, atol=1e-9)


def test_magnetization_sensitivity_with_the_interaction_matches_solved_equilibria(two_segment):
    """dq*/dp from the field term (moment_coupling) and the magnet-magnet interaction's term
    (interaction_coupling) against central differences of solved equilibria whose magnets (field
    moments and interacting dipoles alike) point as p +- eps says. Without the interaction's term
    the same comparison is off by far more than the tolerance: the term matters."""
    from tentacle_sim.chain.energy import hessian
    from tentacle_sim.planning.sensitivity import interaction_coupling

    b = np.array([0.004, -0.003, 0.002])
    dep, q = _bent_state(two_segment, 0.040, b)
    assert dep.state.interacting is not None
    chain, free = dep.chain, dep.free()
    params = DirectionParameters(magnetization_groups(two_segment))
    p0 = params.initial.copy()

    def design_at(p):
        return params.design(two_segment, p)

    set_hinges(dep.state, q)
    field_term = moment_coupling(dep.state, b, params.moments_jacobian(p0))
    pair_term = interaction_coupling(dep.state, q, design_at, p0)
    h = hessian(dep.state, q, b)[np.ix_(free, free)]
    full = equilibrium_sensitivity(h, (field_term + pair_term)[free])
    field_only = equilibrium_sensitivity(h, field_term[free])
    eps = 1e-6
    moving = []
    for i in range(params.size):
        solved = []
        for sign in (1, -1):
            p = p0.copy()
            p[i] += sign * eps
            chain.moments_local[:] = params.moments_local(p)
            dep.state.redirect_magnets(design_at(p))
            solved.append(dep.solve(b, q).q[free])
        fd = (solved[0] - solved[1]) / (2 * eps)
        scale = np.max(np.abs(fd))
        assert np.max(np.abs(fd - full[:, i])) <= 1e-5 * scale, i
        moving.append(scale > 0)
        if scale > 0:
            assert np.max(np.abs(fd - field_only[:, i])) > 1e-3 * scale, i
    # p holds both magnets' direction vectors, normalized: only the upper magnet's component along
    # its own direction (0, 0, 1) moves nothing
    assert moving == [True, True, False, True, True, True]
    chain.moments_local[:] = params.moments_local(p0)
    dep.state.redirect_magnets(design_at(p0))


def test_magnetization_strengths_are_the_magnets_moments():
    design = parse_design({"segment": [{"length": 0.02, "diameter": 0.006,
                                        "magnetization": {"remanence": 0.1, "direction": [0, 0, 1]}},
                                       {"length": 0.02, "diameter": 0.006}],
                           "magnet": [{"position": 0.03, "direction": [1, 0, 0]}]}, "test")
    groups = {g.name: g for g in magnetization_groups(design)}
    assert groups["magnet_1"].strength.sum() == pytest.approx(n52_moment(), rel=1e-12)
    assert np.count_nonzero(groups["magnet_1"].strength) == 1
    volume = math.pi * 0.003 ** 2 * 0.0195  # the first half link (0.5 mm) is held by the clamp
    assert groups["segment[0]"].strength.sum() == pytest.approx(0.1 / MU0 * volume, rel=1e-12)


def test_direction_parameter_jacobians_match_finite_differences(two_segment):
    for plane in (None, "xz"):
        params = DirectionParameters(magnetization_groups(two_segment), plane)
        p = params.initial + 0.1
        jac = params.moments_jacobian(p)
        for i in range(params.size):
            d = np.zeros(params.size)
            d[i] = 1e-7
            fd = (params.moments_local(p + d) - params.moments_local(p - d)) / 2e-7
            np.testing.assert_allclose(jac[:, :, i], fd, atol=1e-7 * np.abs(jac).max())


# -- the bounded least-squares step --------------------------------------------------------------

def test_damped_step_on_the_ball_matches_an_independent_constrained_solve():
    rng = np.random.default_rng(3)
    jac = rng.standard_normal((12, 3))
    x = np.array([0.004, 0.0, 0.0])
    r = jac @ np.array([-0.05, 0.03, 0.01])  # the unconstrained optimum lies far outside |x| <= 0.02
    d = damped_step(jac, r, x, 0.0, [Ball(np.arange(3), 0.02)])
    assert np.linalg.norm(x + d) == pytest.approx(0.02, rel=1e-9)

    def on_sphere(angles):
        th, ph = angles
        return 0.02 * np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])

    cost = lambda a: float(np.sum((r + jac @ (on_sphere(a) - x)) ** 2))  # noqa: E731
    best = min((scipy.optimize.minimize(cost, a0, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-20})
                for a0 in ([1.0, 0.5], [2.0, 2.5], [0.3, -2.0])), key=lambda res: res.fun)
    np.testing.assert_allclose(x + d, on_sphere(best.x), atol=1e-8)


def test_rate_ball_keeps_the_step_near_the_previous_field():
    jac = np.eye(3)
    x = np.zeros(3)
    r = np.array([-0.01, 0.0, 0.0])  # wants +10 mT along x
    prev = np.array([0.0, 0.001, 0.0])
    d = damped_step(jac, r, x, 0.0, [Ball(np.arange(3), 0.02), Ball(np.arange(3), 0.002, centre=prev)])
    assert np.linalg.norm(x + d - prev) <= 0.002 * (1 + 1e-9)
    assert d[0] > 0.0015  # it moves as far towards +x as the rate allows


# -- the model -------------------------------------------------------------------------------------

def test_deployment_frees_the_same_hinges_as_the_introducer(two_segment):
    chain = build_chain(two_segment, insertion=True)
    dep = Deployment(chain)
    for s in (0.0031, 0.0199, 0.02, 0.0275, 0.04):
        intro = Introducer(chain, InsertionSchedule(np.array([0.0]), np.array([s])))
        import mujoco

        intro.before_step(mujoco.MjData(chain.model), 0.0)
        np.testing.assert_array_equal(intro.free, dep.free(s))


def test_ftl_error_of_a_straight_tentacle_against_an_offset_line(two_segment):
    chain = build_chain(two_segment, insertion=True)
    dep = Deployment(chain)
    dep.set_insertion(0.025)
    q = np.zeros(dep.n_hinges)
    dep.points(q, np.array([0.0]))  # kinematics at rest, carriage placed
    offset = np.array([0.001, 0.0, 0.0])
    from tentacle_sim.geometry.path import DesiredPath

    line = DesiredPath.from_points(np.array([[0, 0, 0], [0, 0, -0.05]]) + offset)
    assert ftl_error(chain, dep.state.data, line, 0.025) == pytest.approx(1e-3, rel=1e-12)
    on_axis = DesiredPath.from_points(np.array([[0, 0, 0], [0, 0, -0.05]]))
    assert ftl_error(chain, dep.state.data, on_axis, 0.025) < 1e-15


def test_unstable_equilibrium_is_flagged(two_segment):
    """The untwisted branch at 20 mT along +x is a saddle (the paper's instability): held in the
    bending plane it is an equilibrium, and the planner's evaluation must call it unstable."""
    from tentacle_sim.statics.field_response import planar_mask

    dep = Deployment(build_chain(two_segment, insertion=True))
    b = np.array([0.02, 0.0, 0.0])
    q = np.zeros(dep.n_hinges)
    for a in np.linspace(0, 1, 21)[1:]:
        eq = solve_equilibrium(dep.state, a * b, q, free=planar_mask(dep.chain))
        q = eq.q
    path = _path(two_segment, "fig2_two_step")
    result = step_result(dep, path, b, b, eq)
    assert result.min_eigenvalue < 0 and not result.stable and result.stability_margin < 0


# -- planted paths: the answer is known ------------------------------------------------------------

@pytest.mark.parametrize("design_name, field", [
    ("single_segment_20mm", [0.0, 0.0, -0.010]),
    ("two_segment_unreinforced", [0.005, 0.0, 0.0]),
    ("two_segment_unreinforced", [0.004, 0.003, -0.002]),  # 3D
], ids=["single-planar", "two-planar", "two-3d"])
def test_planted_path_is_found_at_the_final_step(design_name, field):
    design = load_design(DESIGNS / f"{design_name}.toml")
    path, stable = equilibrium_path(design, field)
    assert stable
    plan = plan_navigation(design, path, steps=5).plan
    # the issue asks for 0.2 % of the length; the Gauss-Newton solve reaches ~1e-8 of it
    assert plan.steps[-1].ftl_error_max < 1e-6 * design.total_length
    if design_name.startswith("two"):  # two magnets: the field is unique
        np.testing.assert_allclose(plan.fields[-1], field, atol=1e-8)
    assert plan.stable


def test_magnetization_optimization_reduces_the_error_of_a_mismatched_design(two_segment):
    """Plan along the 3D equilibrium of a design whose lower magnet points elsewhere: freeing the
    magnetization must cut the error the fixed design leaves (measured: 3.4 mm -> 0.9 mm RMS; the
    directions are not unique, so they are not compared with the planted ones)."""
    import dataclasses

    turned = np.array([-0.5, 0.5, -0.7071067811865476])
    truth = dataclasses.replace(two_segment, magnets=(two_segment.magnets[0],
                                                      dataclasses.replace(two_segment.magnets[1],
                                                                          direction=turned / np.linalg.norm(turned))))
    path, _ = equilibrium_path(truth, [0.006, 0.004, -0.003])
    settings = PlanSettings(magnetization_iterations=30)
    fixed = plan_navigation(two_segment, path, steps=3, settings=settings)
    free = plan_navigation(two_segment, path, steps=3, settings=settings, optimize_magnetization=True)
    assert free.plan.ftl_error_rms < 0.5 * fixed.plan.ftl_error_rms
    assert free.plan.directions is not None
    for n in free.plan.directions.values():
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)


# -- baselines and the shipped paths -----------------------------------------------------------------

def test_tip_tangent_baseline_points_along_the_path(two_segment):
    path = _path(two_segment, "j_curve")
    fields = baseline_fields(path, np.array([0.005, 0.025, 0.04]), 0.02, np.zeros((3, 3)))["tip_tangent"]
    # the J: 10 mm down world -z, then an arc of 25 mm radius towards +x
    for s, b in zip((0.005, 0.025, 0.04), fields):
        angle = max(s - 0.010, 0.0) / 0.025
        np.testing.assert_allclose(b, 0.02 * np.array([math.sin(angle), 0.0, -math.cos(angle)]), atol=1e-15)


@pytest.mark.parametrize("path_name, steps", [("j_curve", 20), ("s_curve", 20), ("arcs_3d", 20),
                                              ("fig2_two_step", 2)])
def test_plan_beats_both_baselines_on_every_shipped_path(two_segment, path_name, steps):
    report = plan_navigation(two_segment, _path(two_segment, path_name), steps=steps)
    for name, b in report.baseline_errors().items():
        assert b["max_ratio"] > 1.5 and b["rms_ratio"] > 1.5, (name, b)
    assert report.plan.stable
    assert report.plan.ftl_error_max < 0.05 * two_segment.total_length


def test_shipped_plan_scenarios_are_current(two_segment):
    """Regression: models/scenarios/ftl_j_curve.toml holds today's plan (regenerate with
    `python scripts/studies/plan_shipped_paths.py --write`)."""
    plan = plan_navigation(two_segment, _path(two_segment, "j_curve"), steps=20).plan
    table = tomllib.loads((ROOT / "models" / "scenarios" / "ftl_j_curve.toml").read_text())
    written = np.array(table["field"]["keyframes"])[1:, 1:]
    np.testing.assert_allclose(written, plan.fields, atol=1e-9)


# -- outputs -----------------------------------------------------------------------------------------

def test_scenario_table_runs_the_plan_through_the_introducer(two_segment, tmp_path):
    plan = plan_navigation(two_segment, _path(two_segment, "fig2_two_step"), steps=2).plan
    table = plan_scenario_table(plan, name="t", design=str(TWO_SEGMENT), speed=0.01, dwell=0.3)
    scenario = parse_scenario(table, tmp_path / "t.toml")
    times = schedule_times(plan.insertions, speed=0.01, ramp_time=0.5, record_interval=0.02, dwell=0.3)
    np.testing.assert_allclose(times, [0.5, 0.5 + 0.3 + 2.0])
    for t, s, b in zip(times, plan.insertions, plan.fields):
        for when in (t, t + 0.3):  # arrives, then dwells
            assert scenario.insertion.exposed_length(when) == pytest.approx(s, abs=1e-12)
            np.testing.assert_allclose(scenario.field.field(when), b, atol=1e-9)
    assert [e.metric for e in scenario.expectations] == ["ftl.error", "ftl.error"]
    assert scenario.expectations[1].at == pytest.approx(times[1] + 0.3)


# -- the command line --------------------------------------------------------------------------------

def run_plan(tmp_path, path_name: str, steps: int, *extra):
    """`tentacle-sim plan --json` of the two-segment design along models/paths/`path_name`.toml in
    `steps` steps, then `extra`, writing tmp_path/plan.toml; returns (exit code, that path)."""
    out = tmp_path / "plan.toml"
    return main(["plan", str(TWO_SEGMENT), str(PATHS / f"{path_name}.toml"), "--steps", str(steps), "--out", str(out),
                 "--json", *extra]), out


def _plan(tmp_path, *extra):
    return run_plan(tmp_path, "fig2_two_step", 2, *extra)


def test_cli_plan_json_keys_and_written_scenario(tmp_path, capsys):
    code, out = _plan(tmp_path, "--plot", str(tmp_path / "p.png"), "--robust-seeds", "3")
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("ftl_error_max", "ftl_error_rms", "steps", "baselines", "scenario", "wall_seconds", "robust"):
        assert key in report
    for step in report["steps"]:
        for key in ("insertion", "field", "ftl_error_max", "stable", "min_eigenvalue"):
            assert key in step
    for name in ("tip_tangent", "constant_field"):
        assert {"ftl_error_max", "ftl_error_rms"} <= set(report["baselines"][name])
    assert report["robust"]["seeds"] == 3
    table = tomllib.loads(out.read_text())
    assert Path(out.parent / table["scenario"]["design"]).resolve() == TWO_SEGMENT.resolve()
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_plan_exit_1_when_the_tolerance_is_missed(tmp_path, capsys):
    code, _ = _plan(tmp_path, "--tolerance", "1e-6")
    assert code == 1
    assert "exceeds the tolerance" in json.loads(capsys.readouterr().out)["reason"]


def test_cli_plan_writes_the_optimized_design(tmp_path, capsys):
    design_out = tmp_path / "opt.toml"
    code, out = _plan(tmp_path, "--optimize-magnetization", "--magnetization-plane", "xz",
                      "--out-design", str(design_out))
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    optimized = load_design(design_out)
    for m in optimized.magnets:
        np.testing.assert_allclose(m.direction, report["magnetization"][m.name], atol=1e-12)
        assert m.direction[1] == 0.0  # kept in the x-z plane
    assert tomllib.loads(out.read_text())["scenario"]["design"] == "opt.toml"


@pytest.mark.parametrize("args, key", [
    (["--b-max", "0"], "--b-max"),
    (["--b-max", "11"], "--b-max"),
    (["--b-max", "nan"], "--b-max"),
    (["--steps", "0"], "--steps"),
    (["--speed", "-1"], "--speed"),
    (["--b-rate", "0"], "--b-rate"),
    (["--magnetization-plane", "xz"], "--magnetization-plane"),
])
def test_cli_plan_bad_options_exit_2(tmp_path, capsys, args, key):
    code, out = _plan(tmp_path, *args)
    assert code == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert not out.exists()


def test_cli_plan_refuses_to_overwrite_its_inputs(tmp_path, capsys):
    design = tmp_path / "d.toml"
    design.write_bytes(TWO_SEGMENT.read_bytes())
    before = design.read_bytes()
    code = main(["plan", str(design), str(PATHS / "j_curve.toml"), "--out", str(tmp_path / "." / "d.toml")])
    assert code == 2 and "--out" in capsys.readouterr().err
    assert design.read_bytes() == before


@pytest.mark.parametrize("text, key", [
    ('[[segment]]\nkind = "line"\nlength = 0.03\n', "path"),  # shorter than the 40 mm tentacle
    ('[path]\npoints = [[0.001, 0, 0], [0.001, 0, -0.05]]\n', "path.points[0]"),
    ('[path]\npoints = [[0, 0, 0], [0.01, 0, -0.05]]\n', "path.points[1]"),
    ('[path]\npoints = [[0, 0, 0], [0, 0, nan]]\n', "path.points[1][2]"),
])
def test_cli_plan_bad_path_exits_2_naming_the_key(tmp_path, capsys, text, key):
    _plan_refuses_path(tmp_path, capsys, text, key)


def _plan_refuses_path(tmp_path, capsys, text, key):
    """`plan` on a path file with `text`: exit 2, one message naming the file and `key`."""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["plan", str(TWO_SEGMENT), str(path), "--out", str(tmp_path / "o.toml")])
    err = capsys.readouterr().err
    assert code == 2 and f": {key}:" in err and str(path) in err and "Traceback" not in err


# -- robustness -----------------------------------------------------------------------------------------

def test_field_error_jacobian_matches_finite_differences():
    from tentacle_sim.magnetics.sources import FieldError

    for seed in (1, 5, 9):
        error = FieldError(relative=0.02, seed=seed)
        b = np.array([0.01, -0.004, 0.007])
        h = 1e-9
        fd = np.array([(error.apply(b + h * e) - error.apply(b - h * e)) / (2 * h) for e in np.eye(3)]).T
        np.testing.assert_allclose(error.jacobian(b), fd, atol=1e-8)
    np.testing.assert_array_equal(FieldError().jacobian(b), np.eye(3))


def test_robust_plan_holds_the_fig2_navigation_under_field_errors(two_segment):
    """Planning for 4 seeded 2 % errors besides the nominal field moves the unreinforced Fig. 2
    plan away from the instability (measured: margin 0.08 -> 0.25, median error under 20 other
    seeds 3.75 -> 0.94 mm), at a cost in nominal accuracy."""
    path = _path(two_segment, "fig2_two_step")
    nominal = plan_navigation(two_segment, path, steps=2, robust_seeds=20)
    robust = plan_navigation(two_segment, path, steps=2, robust_seeds=20, settings=PlanSettings(robust_seeds=4))
    assert robust.plan.steps[-1].stability_margin > 2 * nominal.plan.steps[-1].stability_margin
    assert np.median(robust.robustness.ftl_error_max) < 0.5 * np.median(nominal.robustness.ftl_error_max)
    assert robust.plan.ftl_error_max > nominal.plan.ftl_error_max  # the price


# -- hostile input and limits (from a review) ---------------------------------------------------------

@pytest.mark.parametrize("text, key", [
    ('[[segment]]\nkind = "line"\nlength = 1' + "0" * 400 + '\n', "segment[0].length"),  # beyond float
    ('[[segment]]\nkind = "line"\nlength = 1e308\n', "segment[0].length"),  # over 100 m
    ('[[segment]]\nkind = "arc"\nlength = 0.05\nradius = 1e-300\n', "segment[0].radius"),
    ('[[segment]]\nkind = "arc"\nlength = 0.05\nradius = 0.02\nplane_deg = 1e300\n', "segment[0].plane_deg"),
    ('[path]\npoints = [[0, 0, 0], [0, 0, -0.05], [1e300, 1e300, 1e300]]\n', "path.points"),
])
def test_cli_plan_absurd_paths_exit_2(tmp_path, capsys, text, key):
    _plan_refuses_path(tmp_path, capsys, text, key)


def test_cli_plan_refuses_a_scenario_too_long_to_replay(tmp_path, capsys):
    code, out = _plan(tmp_path, "--speed", "1e-30")
    assert code == 2 and "--speed" in capsys.readouterr().err and not out.exists()


def test_cli_plan_refuses_a_folder_spelled_with_a_slash(tmp_path, capsys):
    code = main(["plan", str(TWO_SEGMENT), str(PATHS / "j_curve.toml"), "--out", str(tmp_path / "new") + "/"])
    assert code == 2 and "a file path, not a folder" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_a_step_with_every_hinge_inside_the_introducer(two_segment):
    """0.1 mm out: no joint has left the introducer; the step is the straight, stable rest state."""
    report = plan_navigation(two_segment, _path(two_segment, "j_curve"), insertions=[1e-4, 0.04])
    first = report.plan.steps[0]
    assert first.stable and first.ftl_error_max < 1e-15 and first.min_eigenvalue == math.inf


def test_written_scenario_keeps_the_field_limits_between_keyframes(two_segment, tmp_path):
    path = _path(two_segment, "j_curve")
    for settings, kwargs in ((PlanSettings(b_max=0.006), {"b_max": 0.006}),
                             (PlanSettings(b_rate=0.004), {"b_max": 0.02, "b_rate": 0.004})):
        plan = plan_navigation(two_segment, path, steps=8, settings=settings).plan
        table = plan_scenario_table(plan, name="t", design=str(TWO_SEGMENT), speed=settings.speed, **kwargs)
        scenario = parse_scenario(table, tmp_path / "t.toml")
        ts = np.linspace(0.0, scenario.simulation.duration, 20001)
        b = np.array([scenario.field.field(t) for t in ts])
        assert np.max(np.linalg.norm(b, axis=1)) <= kwargs["b_max"] * (1 + 1e-9)
        if "b_rate" in kwargs:
            rate = np.linalg.norm(np.diff(b, axis=0), axis=1) / np.diff(ts)
            assert np.max(rate) <= kwargs["b_rate"] * (1 + 1e-6)


def test_planner_reports_the_design_its_moments_belong_to(two_segment):
    from tentacle_sim.planning import Planner

    path = _path(two_segment, "arcs_3d")
    planner = Planner(build_chain(two_segment, insertion=True), path, PlanSettings(magnetization_iterations=3))
    insertions = np.array([0.02, 0.04])
    optimized = planner.plan(insertions, optimize_magnetization=True)
    again = planner.plan(insertions)
    for a, b in zip(optimized.design.magnets, again.design.magnets):
        np.testing.assert_array_equal(a.direction, b.direction)
    fresh = plan_navigation(again.design, path, insertions=insertions).plan
    np.testing.assert_allclose(again.fields, fresh.fields, atol=1e-12)


def test_scenario_with_ftl_expectation_needs_a_path_covering_the_body(tmp_path):
    from tentacle_sim.errors import InputError

    table = {"scenario": {"design": str(TWO_SEGMENT)}, "simulation": {"duration": 1.0},
             "path": {"points": [[0, 0, 0], [0, 0, -0.01]]},
             "expect": [{"metric": "ftl.error", "max": 0.001}]}
    with pytest.raises(InputError) as err:
        parse_scenario(table, tmp_path / "s.toml")
    assert err.value.key == "path.points" and "40 mm" in str(err.value)
    table["expect"] = [{"metric": "path.error", "max": 0.001}]  # a tip path may be short
    parse_scenario(table, tmp_path / "s.toml")


def test_written_files_get_ordinary_permissions(tmp_path, capsys):
    import os
    import stat

    code, out = _plan(tmp_path)
    umask = os.umask(0)
    os.umask(umask)
    assert code == 0 and stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask
