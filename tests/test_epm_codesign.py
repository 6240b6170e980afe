"""Co-design of the magnetization with the EPM poses (`plan --actuator epm --optimize-magnetization`):
the exact derivatives in the directions, the joint Jacobian against finite differences of the
follow-through, a planted magnetization, the command line and a replay of a co-designed plan."""

from __future__ import annotations

import dataclasses
import functools
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.chain.energy import gradient, set_hinges
from tentacle_sim.chain.magnet_points import field_points
from tentacle_sim.cli import main
from tentacle_sim.design.reader import load_design
from tentacle_sim.geometry.path import parse_path
from tentacle_sim.planning.deployment import Deployment
from tentacle_sim.planning.epm import EpmPoses, angle_between, cube_moment
from tentacle_sim.planning.epm_codesign import DirectedPoints, DirectedState, EpmCoDesign, magnetization_coupling
from tentacle_sim.planning.epm_navigation import default_workspace, plan_epm_navigation
from tentacle_sim.planning.epm_planner import EpmPlanner, EpmSettings, distances
from tentacle_sim.planning.magnetization import DirectionParameters, magnetization_groups
from tentacle_sim.planning.sensitivity import interaction_coupling
from tentacle_sim.scenario.reader import load_scenario
from test_epm_planning import CURVED_TUBE, assert_replay_reproduces, curved_tube_route, gap_outside_tube

ROOT = Path(__file__).resolve().parents[1]
TWO_SEGMENT = ROOT / "models" / "designs" / "two_segment_unreinforced.toml"
J_CURVE = ROOT / "models" / "paths" / "j_curve.toml"
M_CUBE = cube_moment("N52", 0.05)
POSE = EpmPoses([[0.09, 0.015, -0.03]], [[-0.4, 0.2, 0.9]], M_CUBE)
PLANTED = EpmPoses([[0.07, 0.01, -0.06]], [[-0.3, 0.3, 0.9]], M_CUBE)
TRUE_LOWER = np.array([-0.5, 0.5, -0.7071067811865476])  # the file has (-1, 0, -1)/sqrt 2: 31 deg apart


@pytest.fixture(scope="module")
def two_segment():
    return load_design(TWO_SEGMENT)


def _settings(design, **kw):
    base = dict(moment=M_CUBE, min_distance=0.05, workspace=default_workspace(design), max_speed=0.05,
                max_turn_rate=1.0)
    return EpmSettings(**(base | kw))


def _with_lower(design, direction):
    lower = dataclasses.replace(design.magnets[1], direction=np.asarray(direction) / np.linalg.norm(direction))
    return dataclasses.replace(design, magnets=(design.magnets[0], lower))


def _settled(dep, poses, steps=10):
    q = np.zeros(dep.n_hinges)
    for a in np.linspace(0, 1, steps + 1)[1:]:
        dep.state.external = poses.dipoles(a)
        eq = dep.solve(np.zeros(3), q)
        q = eq.q
    return eq


def _planted_path(design, poses):
    """The fully deployed equilibrium centreline of `design` under `poses`, as a path."""
    dep = Deployment(build_chain(design, insertion=True))
    eq = _settled(dep, poses, steps=20)
    assert eq.stable
    starts = np.array([b.start for b in dep.chain.layout.bodies])
    arcs = np.concatenate([[0.0], starts[starts > 0], [design.total_length]])
    return parse_path({"path": {"name": "planted_epm", "points": dep.points(eq.q, arcs).tolist()}}, "planted_epm",
                      base_position=design.base_position, base_quaternion=design.base_quaternion)


# -- the model -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("plane", [None, "xz"])
def test_directed_points_are_the_field_points_of_a_chain_built_with_those_directions(two_segment, plane):
    """The moving moments as a linear function of p against `field_points` of a chain compiled from
    the design with those directions (an independent build)."""
    chain = build_chain(two_segment, insertion=True)
    params = DirectionParameters(magnetization_groups(two_segment), plane)
    p = params.normalized(params.initial + (np.array([0.3, -0.2, 0.1, 0.2, 0.4, -0.3]) if plane is None
                                            else np.array([0.4, -0.7])))
    ours = DirectedPoints(chain, params).points(p)
    reference = field_points(build_chain(params.design(two_segment, p), insertion=True))
    np.testing.assert_array_equal(ours.body, reference.body)
    np.testing.assert_allclose(ours.offsets, reference.offsets, atol=1e-15)
    np.testing.assert_allclose(ours.moments_local, reference.moments_local, rtol=0,
                               atol=1e-12 * np.abs(reference.moments_local).max())


@pytest.mark.parametrize("plane", [None, "xz"])
def test_magnetization_coupling_is_the_direction_derivative_of_the_generalized_force(two_segment, plane):
    """d2U/dq dp (closed form, plus the interaction's) against central differences of the exact
    generalized force dU/dq (`energy`) with the EPM's field acting on the moments of p +- eps."""
    dep = Deployment(build_chain(two_segment, insertion=True))
    params = DirectionParameters(magnetization_groups(two_segment), plane)
    points = DirectedPoints(dep.chain, params)
    state = dep.state = DirectedState.of(dep.state)
    p = params.initial
    state.directed = points.points(p)
    eq = _settled(dep, POSE)
    set_hinges(state, eq.q)
    design_at = functools.partial(params.design, two_segment)
    exact = (magnetization_coupling(state, POSE, points.moments_jacobian(p))
             + interaction_coupling(state, eq.q, design_at, p))
    fd = np.zeros_like(exact)
    eps = 1e-6
    for k in range(p.size):
        step = np.zeros_like(p)
        step[k] = eps
        sides = []
        for sign in (1, -1):
            state.directed = points.points(p + sign * step)
            state.redirect_magnets(design_at(p + sign * step))
            sides.append(gradient(state, eq.q, np.zeros(3)))
        fd[:, k] = (sides[0] - sides[1]) / (2 * eps)
    assert np.abs(fd).max() > 0
    np.testing.assert_allclose(exact, fd, atol=1e-8 * np.abs(fd).max())  # measured: 2e-10 of the largest


@pytest.mark.slow
def test_joint_jacobian_matches_finite_differences_of_the_follow_through(two_segment):
    """dr/d(poses of every step, p) of the stacked follow-through residual against central
    differences of the follow-through itself (2 steps: each step's pose, and the shared directions)."""
    planner = EpmPlanner(build_chain(two_segment, insertion=True), _planted_path(two_segment, PLANTED),
                         _settings(two_segment))
    params = DirectionParameters(magnetization_groups(two_segment), "xz")
    codesign = EpmCoDesign(planner, params)
    insertions = np.array([0.03, 0.04])
    poses = [PLANTED.moved([0.01 * k, 0.0, 0.005, 0.1, -0.05]) for k in range(2)]
    p = params.initial
    r, jac, *_ = codesign.stacked(insertions, poses, p)
    assert jac.shape == (r.size, 2 * 5 + 2)
    eps = 1e-6
    for i in range(jac.shape[1]):
        sides = []
        for sign in (1, -1):
            d = np.zeros(jac.shape[1])
            d[i] = sign * eps
            moved = [pose.moved(d[5 * k:5 * k + 5]) for k, pose in enumerate(poses)]
            sides.append(codesign.stacked(insertions, moved, p + d[10:])[0])
        fd = (sides[0] - sides[1]) / (2 * eps)
        assert np.abs(fd).max() > 0
        np.testing.assert_allclose(jac[:, i], fd, atol=1e-6 * np.abs(fd).max())  # measured: 3e-8


# -- the planted magnetization -----------------------------------------------------------------------

@pytest.mark.slow
def test_planted_magnetization_and_pose_are_recovered(two_segment):
    """Settle a design whose lower magnet points 31 deg away from the file's under a known EPM pose,
    and plan the file's design along that shape: with its magnetization fixed the best pose leaves
    0.25 mm; co-designed, the shape is recovered within 0.2 % of the length (the issue's bound;
    measured 1.2 um) and the lower magnet's direction comes back near the planted one."""
    path = _planted_path(_with_lower(two_segment, TRUE_LOWER), PLANTED)
    start = PLANTED.moved([0.01, -0.01, 0.01, 0.05, 0.0])  # 17 mm and 3 deg off
    kw = dict(count=1, settings=_settings(two_segment), steps=1, start=start)
    fixed = plan_epm_navigation(two_segment, path, **kw).plan
    assert fixed.steps[-1].ftl_error_max > 2e-3 * two_segment.total_length
    plan = plan_epm_navigation(two_segment, path, optimize_magnetization=True, **kw).plan
    lower = plan.directions["magnet_2"]
    truth = TRUE_LOWER / np.linalg.norm(TRUE_LOWER)
    print(f"\nplanted magnetization: FTL error fixed {fixed.steps[-1].ftl_error_max * 1e3:.4f} mm, co-designed "
          f"{plan.steps[-1].ftl_error_max * 1e3:.4f} mm; lower magnet {angle_between(lower, truth):.4f} rad from "
          f"the planted direction (the file's: {angle_between(two_segment.magnets[1].direction, truth):.4f} rad)")
    assert plan.steps[-1].ftl_error_max < 2e-3 * two_segment.total_length
    assert plan.stable
    assert angle_between(lower, truth) < 0.1  # measured 0.036 rad; the file's is 0.548 rad off
    assert plan.design.magnets[1].direction == pytest.approx(lower, abs=1e-15)
    assert np.all(distances(plan.poses[0], plan.steps[0].shape) >= 0.05 * (1 - 1e-9))


@pytest.mark.slow
def test_codesigned_plan_keeps_the_workspace_distance_speed_and_turn_limits(two_segment):
    path = _planted_path(two_segment, PLANTED)
    lo, hi = np.array([0.0, -0.05, -0.15]), np.array([0.12, 0.05, 0.05])
    settings = _settings(two_segment, workspace=(lo, hi), min_distance=0.06, max_speed=0.01, max_turn_rate=0.2)
    plan = plan_epm_navigation(_with_lower(two_segment, TRUE_LOWER), path, count=1, settings=settings, steps=3,
                               optimize_magnetization=True, magnetization_plane="xz",
                               magnetization_iterations=10).plan
    dt = np.diff(plan.insertions) / settings.speed
    for s, pose in zip(plan.steps, plan.poses):
        assert np.all(pose.positions >= lo - 1e-12) and np.all(pose.positions <= hi + 1e-12)
        assert np.min(s.distances) >= 0.06 * (1 - 1e-9)
        assert s.stable
    for k in range(1, len(plan.poses)):
        travel = np.linalg.norm(plan.poses[k].positions - plan.poses[k - 1].positions)
        assert travel <= 0.01 * dt[k - 1] * (1 + 1e-9)
        assert angle_between(plan.poses[k].directions[0], plan.poses[k - 1].directions[0]) <= 0.2 * dt[k - 1] * (1 + 1e-9)
    for n in plan.directions.values():  # confined to the local x-z plane
        assert n[1] == pytest.approx(0.0, abs=1e-15) and np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)


# -- the command line and a replay ---------------------------------------------------------------------

@pytest.mark.slow
def test_cli_codesign_writes_the_directions_and_its_replay_reproduces_the_plan(tmp_path, capsys):
    """JSON `magnetization` = the chosen directions, the scenario's inline design and --out-design
    carry them, and the replay (`--numpy`) of the co-designed plan gives every step's ftl.error
    within 10 % or 0.3 mm of the planned one."""
    out, design_out = tmp_path / "plan.toml", tmp_path / "codesigned.toml"
    code = main(["plan", str(TWO_SEGMENT), str(J_CURVE), "--steps", "3", "--out", str(out), "--json", "--quiet",
                 "--actuator", "epm", "--optimize-magnetization", "--tolerance", "1"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    chosen = report["magnetization"]
    assert set(chosen) == {"magnet_1", "magnet_2"}
    original = load_design(TWO_SEGMENT)
    assert max(angle_between(np.array(chosen[m.name]), m.direction) for m in original.magnets) > 1e-3
    scenario = load_scenario(out)
    for m in scenario.design.magnets:
        np.testing.assert_allclose(m.direction, chosen[m.name], atol=1e-12)
    assert "design" in tomllib.loads(out.read_text())  # inline: the file's design is not the one planned
    assert_replay_reproduces(out, [s["ftl_error_max"] for s in report["steps"]], 3, capsys)
    code = main(["plan", str(TWO_SEGMENT), str(J_CURVE), "--steps", "1", "--out", str(out), "--json", "--quiet",
                 "--actuator", "epm", "--optimize-magnetization", "--magnetization-plane", "xz", "--tolerance", "1",
                 "--out-design", str(design_out)])
    assert code == 0
    chosen = json.loads(capsys.readouterr().out)["magnetization"]
    written = load_design(design_out)
    for m in written.magnets:
        np.testing.assert_allclose(m.direction, chosen[m.name], atol=1e-12)


@pytest.mark.slow
def test_cli_codesign_with_a_lumen_keeps_the_epms_outside_its_wall(tmp_path, capsys):
    tube, route_file = curved_tube_route(tmp_path)
    code = main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "2", "--out", str(tmp_path / "plan.toml"),
                 "--json", "--quiet", "--actuator", "epm", "--lumen", str(CURVED_TUBE), "--tolerance", "1",
                 "--optimize-magnetization"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and "magnetization" in report and all("min_clearance" in s for s in report["steps"])
    for step in report["steps"]:
        assert gap_outside_tube(tube, step["epm"][0]["position"]) >= 0.05 * (1 - 1e-9)
        assert step["epm"][0]["distance"] >= 0.05 * (1 - 1e-9)


def test_cli_codesign_of_a_design_without_magnetization_is_refused(tmp_path, capsys):
    text = TWO_SEGMENT.read_text()
    design = tmp_path / "unmagnetized.toml"
    design.write_text(text[:text.index("[[magnet]]")])
    out = tmp_path / "plan.toml"
    code = main(["plan", str(design), str(J_CURVE), "--steps", "2", "--out", str(out), "--actuator", "epm",
                 "--optimize-magnetization"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(design) in err and "magnet" in err and "Traceback" not in err
    assert not out.exists()
