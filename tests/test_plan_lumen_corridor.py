"""The contact-aware planner's corridor (`lumen_terms.corridor`): in a branched lumen the wall
penalty measures clearance against the branches the desired path runs through, so a sibling branch
is wall (against the whole tree a tip that strayed into it was walled off from the route by the
carina's penalty). Clearances are checked against point-to-segment distances computed here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.anatomy import load_lumen, route
from tentacle_sim.anatomy.lumen import Branch, Lumen
from tentacle_sim.design.reader import load_design
from tentacle_sim.geometry.path import DesiredPath
from tentacle_sim.planning.lumen_terms import WallPenalty, corridor
from tentacle_sim.planning.navigation import deployment_inputs

ROOT = Path(__file__).resolve().parents[1]
TWO_SEGMENT = ROOT / "models" / "designs" / "two_segment_unreinforced.toml"
BRONCHIAL = ROOT / "models" / "anatomy" / "bronchial_tree.toml"
CATHETER = ROOT / "models" / "designs" / "bronchial_80x2.toml"

RADIUS = 4e-3  # [m] every tube of the Y below


def _y_lumen() -> Lumen:
    """A trunk down -z to a joint at z = -50 mm, two daughters 45 deg to +x and -x, each with one
    child straight on."""
    joint = np.array([0.0, 0.0, -0.05])
    left = joint + 0.03 * np.array([np.sin(np.pi / 4), 0.0, -np.cos(np.pi / 4)])
    right = joint + 0.03 * np.array([-np.sin(np.pi / 4), 0.0, -np.cos(np.pi / 4)])
    tubes = [("trunk", None, [[0.0, 0.0, 0.01], joint]), ("left", "trunk", [joint, left]),
             ("right", "trunk", [joint, right]), ("left_end", "left", [left, 2 * left - joint])]
    return Lumen("y", tuple(Branch(n, p, np.array(pts), np.full(2, RADIUS)) for n, p, pts in tubes))


def _segment_clearance(q: np.ndarray, segments) -> float:
    """max over segments (p0, p1) of RADIUS - distance(q, segment) [m], by hand."""
    best = -np.inf
    for p0, p1 in segments:
        d = p1 - p0
        t = np.clip(np.dot(q - p0, d) / np.dot(d, d), 0.0, 1.0)
        best = max(best, RADIUS - float(np.linalg.norm(q - p0 - t * d)))
    return best


def test_corridor_of_a_path_down_one_daughter_leaves_out_the_sibling():
    lumen = _y_lumen()
    left = lumen.branch("left").points
    path = DesiredPath.from_points(np.array([[0.0, 0.0, 0.0], left[0], left[1]]))
    names = [b.name for b in corridor(lumen, path).branches]
    assert names == ["trunk", "left", "left_end"]  # the route's branches and the last one's child
    single = Lumen("tube", (lumen.branch("trunk"),))
    assert corridor(single, DesiredPath.from_points(np.array([[0, 0, 0], [0, 0, -0.01]]))) is single


def test_a_point_in_the_sibling_is_wall_for_the_penalty_but_not_for_the_reported_clearance():
    lumen = _y_lumen()
    left, right = lumen.branch("left").points, lumen.branch("right").points
    path = DesiredPath.from_points(np.array([[0.0, 0.0, 0.0], left[0], left[1]]))
    design = load_design(TWO_SEGMENT)
    clearance = 2e-4
    wall = WallPenalty(lumen, design, clearance, 10.0, corridor=corridor(lumen, path))
    q = right[0] + 0.8 * (right[1] - right[0])  # on the sibling's centreline, 24 mm past the joint
    arcs = np.array([design.total_length])  # the tip: body radius 3 mm (its magnet's)
    rho = 3e-3
    route_segments = [lumen.branch(n).points for n in ("trunk", "left", "left_end")]
    expected = _segment_clearance(q, route_segments) - rho
    assert expected < -0.01  # far outside the corridor's tubes
    r, grad = wall.residual(q[None], arcs)
    np.testing.assert_allclose(r[0], 10.0 * (clearance - expected), rtol=1e-12)
    # the whole tree's clearance, reported: the sibling is free space (RADIUS - 0 - rho)
    np.testing.assert_allclose(wall.clearances(q[None], arcs)[0], RADIUS - rho, rtol=1e-12)
    # the point gradient is the corridor's exact one: central differences of the residual
    eps = 1e-7
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        fd = (wall.residual((q + d)[None], arcs)[0][0] - wall.residual((q - d)[None], arcs)[0][0]) / (2 * eps)
        assert abs(fd - grad[0, i]) < 1e-6 * 10.0


@pytest.mark.parametrize("branch, sibling", [("B111", "B112"), ("B1111", "B1112")])
def test_planned_wall_in_the_bronchial_tree_is_the_route_corridor(branch, sibling):
    """`deployment_inputs` (both planners' set-up) gives the wall the route's corridor."""
    lumen = load_lumen(BRONCHIAL)
    design = load_design(CATHETER)
    r = route(lumen, exit_position=design.base_position, exit_direction=[0.0, 0.0, -1.0], to_branch=branch,
              min_length=design.total_length, corner_deviation=1e-3)
    path = DesiredPath.from_points(r.points, source="route")
    _, wall = deployment_inputs(design, path, 4, None, lumen, 2e-4, 10.0, str(BRONCHIAL))
    names = {b.name for b in wall.corridor.branches}
    assert set(r.branches) <= names and sibling not in names
    assert names == set(lumen.path_to(branch)) | {b.name for b in lumen.children(branch)}
    assert wall.lumen is lumen  # reported clearances: the whole tree


# -- the co-designed plan in a lumen is never worse than the free-space one under the wall -------------

CURVED_TUBE = ROOT / "models" / "anatomy" / "curved_tube.toml"


def _objective(planner, plan):
    """The joint refinement's objective (FTL and wall rows) of a co-designed plan, under `planner`'s wall."""
    from tentacle_sim.planning.magnetization import (
        DirectionParameters,
        magnetization_groups,
    )

    params = DirectionParameters(magnetization_groups(plan.design), "xz")
    return planner._objective(plan.insertions, plan.fields, params, params.initial)


@pytest.mark.slow
def test_codesigned_lumen_plan_is_no_worse_than_the_free_space_plan_under_the_wall():
    """0.9 mm clearance for the 6 mm tentacle in the 8 mm curved tube binds in the bend. The free-space
    co-designed plan, scored with the wall penalty, is the warm start's starting point, and Levenberg-
    Marquardt accepts only decreasing steps: the contact-aware plan's objective cannot be larger."""
    from tentacle_sim.chain.builder import build_chain
    from tentacle_sim.planning import PlanSettings, plan_navigation
    from tentacle_sim.planning.planner import Planner

    design = load_design(TWO_SEGMENT)
    lumen = load_lumen(CURVED_TUBE)
    r = route(lumen, exit_position=design.base_position, exit_direction=[0.0, 0.0, -1.0],
              min_length=design.total_length)
    path = DesiredPath.from_points(r.points, source="route")
    settings = PlanSettings(magnetization_plane="xz", magnetization_iterations=8)
    clearance = 9e-4
    free = plan_navigation(design, path, steps=3, settings=settings, optimize_magnetization=True)
    aware = plan_navigation(design, path, steps=3, settings=settings, optimize_magnetization=True, lumen=lumen,
                            clearance=clearance)
    _, wall = deployment_inputs(design, path, 3, None, lumen, clearance, settings.wall_weight, None)
    scorer = Planner(build_chain(design, insertion=True), path, settings, wall)
    f_free, f_aware = _objective(scorer, free.plan), _objective(scorer, aware.plan)
    free_clearance = min(wall.min_clearance(s.shape, design.total_length - s.insertion + s.sigma)
                         for s in free.plan.steps)
    assert free_clearance < clearance  # the free-space plan violates the clearance: the wall rows bind
    assert f_aware <= f_free * (1 + 1e-9)


# -- the target term ---------------------------------------------------------------------------------

def test_target_rows_are_the_weighted_tip_error_with_their_exact_jacobian():
    """`_linearize(..., target_weight=w)` appends w (x_tip - P(s)); its Jacobian rows against central
    differences of solved equilibria, and the rows against the tip's own distance to the path."""
    from tentacle_sim.chain.builder import build_chain
    from tentacle_sim.planning import PlanSettings
    from tentacle_sim.planning.planner import Planner

    design = load_design(TWO_SEGMENT)
    lumen = load_lumen(CURVED_TUBE)
    r = route(lumen, exit_position=design.base_position, exit_direction=[0.0, 0.0, -1.0],
              min_length=design.total_length)
    path = DesiredPath.from_points(r.points, source="route")
    planner = Planner(build_chain(design, insertion=True), path, PlanSettings(),
                      WallPenalty(lumen, design, 2e-4, 10.0))
    dep = planner.dep
    dep.set_insertion(0.030)
    b = np.array([0.006, 0.002, -0.004])
    q = np.zeros(dep.n_hinges)
    for a in np.linspace(0, 1, 11)[1:]:
        q = dep.solve(a * b, q).q
    eq = dep.solve(b, q)
    w = 3.0
    r0, _ = planner._linearize(eq, b)
    r1, j1 = planner._linearize(eq, b, target_weight=w)
    assert r1.size == r0.size + 3
    np.testing.assert_array_equal(r1[:-3], r0)
    tip = dep.points(eq.q, np.array([dep.insertion]))[0] - path.points(np.array([dep.insertion]))[0]
    np.testing.assert_allclose(r1[-3:], w * tip, rtol=1e-12, atol=1e-15)
    assert np.linalg.norm(tip) > 1e-4  # a real tip error
    eps = 1e-7
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        rp, _ = planner._linearize(dep.solve(b + d, eq.q), b + d, target_weight=w)
        rm, _ = planner._linearize(dep.solve(b - d, eq.q), b - d, target_weight=w)
        fd = (rp[-3:] - rm[-3:]) / (2 * eps)
        assert np.max(np.abs(fd - j1[-3:, i])) < 1e-6 * np.max(np.abs(j1[-3:, i]))


@pytest.mark.parametrize("extra, expected", [
    (["--target-weight", "-1"], "--target-weight: expected a weight in [0, 100], found -1.0"),
    (["--target-weight", "nan"], "--target-weight: expected a weight in [0, 100], found nan"),
    (["--target-weight", "2", "--actuator", "epm"], "--target-weight: expected not with --actuator epm"),
])
def test_cli_target_weight_bad_input_exits_2_with_one_line(extra, expected):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "tentacle_sim.cli", "plan", *extra], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert expected in proc.stderr and proc.stderr.strip().count("\n") == 0


def test_cli_target_weight_reaches_the_planner(monkeypatch, tmp_path):
    """`plan --target-weight W` plans with `PlanSettings.target_weight = W` (the planner's own tests
    check what the term does)."""
    import tentacle_sim.planning as planning
    from tentacle_sim.cli import main

    seen = {}

    def fake(*args, settings=None, **kw):
        seen["weight"] = settings.target_weight
        raise SystemExit(0)

    monkeypatch.setattr(planning, "plan_navigation", fake)
    with pytest.raises(SystemExit):
        main(["plan", "--target-weight", "2.5", "--out", str(tmp_path / "x.toml"), "--quiet"])
    assert seen == {"weight": 2.5}
