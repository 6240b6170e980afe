"""Planning with robot-held permanent magnets (EPMs): exact pose sensitivities, constraints, the
planted case, the command line and its outputs, and a replay of a plan."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.chain.energy import gradient, hessian, set_hinges
from tentacle_sim.cli import main
from tentacle_sim.constants import MU0
from tentacle_sim.design.reader import load_design
from tentacle_sim.geometry.path import load_path, parse_path
from tentacle_sim.magnetics.dipoles import dipole_field
from tentacle_sim.planning.deployment import Deployment
from tentacle_sim.planning.epm import EpmPoses, angle_between, cube_moment, epm_coupling, tangent_basis, turned
from tentacle_sim.planning.epm_navigation import default_workspace, plan_epm_navigation
from tentacle_sim.planning.epm_planner import EpmSettings, distances
from tentacle_sim.planning.sensitivity import equilibrium_sensitivity
from tentacle_sim.scenario.reader import load_scenario
from test_planning import run_plan

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "models" / "designs"
PATHS = ROOT / "models" / "paths"
TWO_SEGMENT = DESIGNS / "two_segment_unreinforced.toml"
CURVED_TUBE = ROOT / "models" / "anatomy" / "curved_tube.toml"
M_CUBE = cube_moment("N52", 0.05)


@pytest.fixture(scope="module")
def two_segment():
    return load_design(TWO_SEGMENT)


def _settled(design, poses, insertion=None, steps=10):
    """Deployment at `insertion` (default: all out) settled under `poses`, ramping their moment up."""
    dep = Deployment(build_chain(design, insertion=True))
    dep.set_insertion(design.total_length if insertion is None else insertion)
    q = np.zeros(dep.n_hinges)
    for a in np.linspace(0, 1, steps + 1)[1:]:
        dep.state.external = poses.dipoles(a)
        eq = dep.solve(np.zeros(3), q)
        q = eq.q
    return dep, eq


POSE = EpmPoses([[0.09, 0.015, -0.03]], [[-0.4, 0.2, 0.9]], M_CUBE)


# -- the model ------------------------------------------------------------------------------------

def test_cube_moment_is_remanence_over_mu0_times_volume():
    assert cube_moment("N52", 0.05) == pytest.approx(1.455 / MU0 * 0.05 ** 3, rel=1e-12)  # 144.7 A m^2


def test_turned_directions_have_the_tangent_basis_as_derivative():
    u = np.array([0.3, -0.5, 0.81])
    u /= np.linalg.norm(u)
    t = tangent_basis(u)
    np.testing.assert_allclose(t @ u, 0.0, atol=1e-15)
    np.testing.assert_allclose(t @ t.T, np.eye(2), atol=1e-15)
    eps = 1e-7
    for k in range(2):
        step = np.zeros(2)
        step[k] = eps
        np.testing.assert_allclose((turned(u, step) - turned(u, -step)) / (2 * eps), t[k], atol=1e-8)
    assert angle_between(u, turned(u, [np.tan(0.3), 0.0])) == pytest.approx(0.3, rel=1e-12)


def test_epm_coupling_is_the_pose_derivative_of_the_generalized_force(two_segment):
    """d2U/dq dx (closed forms of the point dipole) against central differences of dU/dq (itself
    exact, `energy`) in each pose parameter: 3 of the centre, 2 turning angles."""
    dep, eq = _settled(two_segment, POSE)
    set_hinges(dep.state, eq.q)
    exact = epm_coupling(dep.state, POSE)
    fd = np.zeros_like(exact)
    eps = 1e-6  # [m] for the centre, [rad] for the angles
    for k in range(5):
        step = np.zeros(5)
        step[k] = eps
        dep.state.external = POSE.moved(step).dipoles()
        plus = gradient(dep.state, eq.q, np.zeros(3))
        dep.state.external = POSE.moved(-step).dipoles()
        fd[:, k] = (plus - gradient(dep.state, eq.q, np.zeros(3))) / (2 * eps)
    scale = np.abs(fd).max(axis=0)
    assert np.all(scale > 0)
    np.testing.assert_allclose(exact, fd, atol=1e-7 * scale.max())  # measured: 1e-9 of the largest


def test_epm_coupling_of_two_magnets_is_the_sum_of_each(two_segment):
    two = EpmPoses([[0.09, 0.015, -0.03], [-0.08, -0.02, -0.05]], [[-0.4, 0.2, 0.9], [0.1, 0.9, 0.0]], M_CUBE)
    dep, eq = _settled(two_segment, two)
    set_hinges(dep.state, eq.q)
    both = epm_coupling(dep.state, two)
    for e in range(2):
        one = EpmPoses(two.positions[e:e + 1], two.directions[e:e + 1], M_CUBE)
        np.testing.assert_allclose(both[:, 5 * e:5 * e + 5], epm_coupling(dep.state, one), rtol=1e-12, atol=0)


def test_pose_sensitivity_matches_finite_differences_of_solved_equilibria(two_segment):
    dep, eq = _settled(two_segment, POSE)
    set_hinges(dep.state, eq.q)
    dep.state.external = POSE.dipoles()
    free = dep.free()
    h = hessian(dep.state, eq.q, np.zeros(3))[np.ix_(free, free)]
    dq = equilibrium_sensitivity(h, epm_coupling(dep.state, POSE)[free])
    for k, eps in enumerate([1e-5, 1e-5, 1e-5, 1e-4, 1e-4]):
        step = np.zeros(5)
        step[k] = eps
        sides = []
        for sign in (1, -1):
            dep.state.external = POSE.moved(sign * step).dipoles()
            sides.append(dep.solve(np.zeros(3), eq.q).q[free])
        fd = (sides[0] - sides[1]) / (2 * eps)
        np.testing.assert_allclose(dq[:, k], fd, atol=2e-5 * np.abs(fd).max())


# -- planning ---------------------------------------------------------------------------------------

def _settings(design, **kw):
    base = dict(moment=M_CUBE, min_distance=0.05, workspace=default_workspace(design), max_speed=0.05,
                max_turn_rate=1.0)
    return EpmSettings(**(base | kw))


def _planted(design, poses):
    """The fully deployed equilibrium centreline under `poses`, as a path (`planted.equilibrium_path` for EPMs)."""
    dep, eq = _settled(design, poses, steps=20)
    assert eq.stable
    starts = np.array([b.start for b in dep.chain.layout.bodies])
    arcs = np.concatenate([[0.0], starts[starts > 0], [design.total_length]])
    points = dep.points(eq.q, arcs)
    return parse_path({"path": {"name": "planted_epm", "points": points.tolist()}}, "planted_epm",
                      base_position=design.base_position, base_quaternion=design.base_quaternion)


@pytest.mark.slow
def test_planted_epm_pose_is_recovered_at_the_final_step(two_segment):
    """Settle the tentacle under a known EPM pose and plan along that shape from the default start:
    the final step must reproduce the shape within 0.2 % of the length (the issue's bound)."""
    planted = EpmPoses([[0.07, 0.01, -0.06]], [[-0.3, 0.3, 0.9]], M_CUBE)
    path = _planted(two_segment, planted)
    report = plan_epm_navigation(two_segment, path, count=1, settings=_settings(two_segment), steps=10)
    plan = report.plan
    # measured: 5e-9 of the length, at the planted pose (centre within 1e-8 m, direction 1e-6 rad)
    assert plan.steps[-1].ftl_error_max < 2e-3 * two_segment.total_length
    assert plan.stable
    assert np.linalg.norm(plan.poses[-1].positions[0] - planted.positions[0]) < 1e-5
    assert angle_between(plan.poses[-1].directions[0], planted.directions[0]) < 1e-4
    for s, pose in zip(plan.steps, plan.poses):  # every constraint holds at every step
        assert np.all(distances(pose, s.shape) >= 0.05 * (1 - 1e-9))


def test_plan_keeps_the_workspace_distance_speed_and_turn_limits(two_segment):
    path = load_path(PATHS / "j_curve.toml", base_position=two_segment.base_position,
                     base_quaternion=two_segment.base_quaternion)
    lo, hi = np.array([0.0, -0.05, -0.15]), np.array([0.12, 0.05, 0.05])
    settings = _settings(two_segment, workspace=(lo, hi), min_distance=0.06, max_speed=0.01, max_turn_rate=0.2)
    plan = plan_epm_navigation(two_segment, path, count=1, settings=settings, steps=8).plan
    dt = np.diff(plan.insertions) / settings.speed
    for s, pose in zip(plan.steps, plan.poses):
        assert np.all(pose.positions >= lo - 1e-12) and np.all(pose.positions <= hi + 1e-12)
        assert np.min(s.distances) >= 0.06 * (1 - 1e-9)
    for k in range(1, len(plan.poses)):
        travel = np.linalg.norm(plan.poses[k].positions - plan.poses[k - 1].positions)
        assert travel <= 0.01 * dt[k - 1] * (1 + 1e-9)
        turn = angle_between(plan.poses[k].directions[0], plan.poses[k - 1].directions[0])
        assert turn <= 0.2 * dt[k - 1] * (1 + 1e-9)


def test_step_field_is_the_dipole_field_at_the_tip(two_segment):
    path = load_path(PATHS / "j_curve.toml", base_position=two_segment.base_position,
                     base_quaternion=two_segment.base_quaternion)
    plan = plan_epm_navigation(two_segment, path, count=1, settings=_settings(two_segment), steps=3).plan
    for s, pose in zip(plan.steps, plan.poses):
        expected = dipole_field(s.shape[-1] - pose.positions[0], pose.moments[0])[0]
        np.testing.assert_allclose(s.field, expected, rtol=1e-12)
        assert 0 < s.stability_margin <= 1.0 + 1e-9


# -- the command line ----------------------------------------------------------------------------------

def _plan(tmp_path, *extra):
    return run_plan(tmp_path, "j_curve", 3, "--quiet", "--actuator", "epm", *extra)


def curved_tube_route(tmp_path):
    """The curved tube's lumen and a path file (in `tmp_path`) of its centreline route from the
    two-segment design's exit: (lumen, path file)."""
    from tentacle_sim.anatomy import load_lumen, route, route_path_toml

    design = load_design(TWO_SEGMENT)
    tube = load_lumen(CURVED_TUBE)
    r = route(tube, exit_position=design.base_position, exit_direction=[0.0, 0.0, -1.0],
              min_length=design.total_length)
    route_file = tmp_path / "route.toml"
    route_file.write_text(route_path_toml(r, "curved_route"))
    return tube, route_file


def gap_outside_tube(tube, position) -> float:
    """How far `position` [m] lies outside the wall of the single-branch `tube` [m]: from its
    centreline polyline and its largest radius, independent of the lumen's own distance."""
    centre = np.asarray(tube.root.points, float)
    radius = float(np.max(tube.root.radii))
    p = np.array(position)
    a, b = centre[:-1], centre[1:]
    t = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1))) - radius


def test_cli_epm_json_actuator_block_and_dipole_scenario(tmp_path, capsys):
    code, out = _plan(tmp_path, "--plot", str(tmp_path / "p.png"), "--tolerance", "1")
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("ftl_error_max", "ftl_error_rms", "steps", "baselines", "scenario", "actuator", "epm_min_distance"):
        assert key in report
    assert report["actuator"]["kind"] == "epm"
    (magnet,) = report["actuator"]["magnets"]
    assert magnet["name"] == "epm_1" and magnet["moment"] == pytest.approx(M_CUBE)
    assert len(magnet["keyframes"]) == 3 and all(len(row) == 7 for row in magnet["keyframes"])
    for step in report["steps"]:
        (epm,) = step["epm"]
        assert epm["distance"] >= 0.05 * (1 - 1e-9)
        assert "stability_margin" in step
    assert set(report["baselines"]) == {"constant_pose"}
    table = tomllib.loads(out.read_text())
    assert "keyframes" not in table["field"]  # no homogeneous field
    (dipole,) = table["field"]["dipole"]
    assert dipole["interpolation"] == "cubic"
    scenario = load_scenario(out)
    magnet_model = scenario.external.magnets[0]
    for row in magnet["keyframes"]:  # the scenario's dipole is at the planned pose at each step's time
        position, moment = magnet_model.pose(row[0])
        np.testing.assert_allclose(position, row[1:4], atol=1e-12)
        np.testing.assert_allclose(moment, row[4:], atol=1e-9)  # written to 9 decimals
    np.testing.assert_allclose(np.linalg.norm(scenario.field.field(1.0)), 0.0, atol=0)
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("extra, option", [
    (["--epm-moment", "0"], "--epm-moment"),
    (["--epm-moment", "-3"], "--epm-moment"),
    (["--epm-moment", "nan"], "--epm-moment"),
    (["--epm-moment", "1e6"], "--epm-moment"),
    (["--epm-grade", "N99", "--epm-size", "0.05"], "--epm-grade"),
    (["--epm-grade", "N52", "--epm-size", "1.0"], "--epm-size"),
    (["--epm-grade", "N52"], "--epm-size"),
    (["--epm-min-distance", "0.002"], "--epm-min-distance"),
    (["--epm-workspace", "0.1", "0", "0", "0", "0.1", "0.1"], "--epm-workspace"),
    (["--epm-workspace", "0", "0", "0", "0", "0.1", "0.1"], "--epm-workspace"),
    (["--epm-workspace", "-0.02", "-0.02", "-0.06", "0.02", "0.02", "0.0"], "--epm-workspace"),
    (["--epm-count", "3"], "--epm-count"),
    (["--epm-count", "0"], "--epm-count"),
    (["--epm-speed", "0"], "--epm-speed"),
    (["--epm-start", "0.1", "0", "0"], "--epm-start"),
    (["--epm-start", "0.0", "0", "-0.02", "1", "0", "0"], "--epm-start"),
    (["--robust-plan", "2"], "--robust-plan"),
], ids=lambda v: v if isinstance(v, str) else " ".join(v))
def test_cli_epm_bad_input_exits_2_with_one_message(tmp_path, capsys, extra, option):
    code, out = _plan(tmp_path, *extra)
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and option in err and "Traceback" not in err
    assert not out.exists()


def test_cli_epm_option_without_the_epm_actuator_is_refused(tmp_path, capsys):
    out = tmp_path / "plan.toml"
    code = main(["plan", str(TWO_SEGMENT), str(PATHS / "j_curve.toml"), "--steps", "2", "--out", str(out),
                 "--epm-count", "2"])
    assert code == 2
    assert "--actuator epm" in capsys.readouterr().err


def assert_replay_reproduces(scenario, planned: list[float], steps: int, capsys) -> None:
    """The numpy replay of the plan's `scenario` exits 0 with its ftl.error at each of the `steps`
    steps within 10 % (or 0.3 mm) of the `planned` one [m], both ways."""
    code = main(["replay", str(scenario), "--numpy", "--no-mcap", "--no-rrd", "--json", "--quiet"])
    result = json.loads(capsys.readouterr().out)
    replayed = [e["value"] for e in result["expectations"] if e["description"].startswith("ftl.error")]
    assert len(replayed) == len(planned) == steps
    for p, r in zip(planned, replayed):
        assert abs(r - p) <= max(0.1 * p, 3e-4), (planned, replayed)
    assert code == 0


@pytest.mark.slow
def test_replay_of_an_epm_plan_reproduces_it(tmp_path, capsys):
    """The replayed ftl.error at each step within 10 % (or 0.3 mm) of the planned one, both ways
    (the written [[expect]] entries only bound it from above). The numpy path: the dipole field as
    `energy` has it, independent of the native plugin."""
    code, out = _plan(tmp_path, "--tolerance", "1", "--steps", "6")
    assert code == 0
    planned = [s["ftl_error_max"] for s in json.loads(capsys.readouterr().out)["steps"]]
    assert_replay_reproduces(out, planned, 6, capsys)



def test_cli_epm_robust_seeds_apply_pose_errors(tmp_path, capsys):
    code, _ = _plan(tmp_path, "--tolerance", "1", "--robust-seeds", "2", "--epm-position-error", "0.002",
                    "--epm-angle-error", "0.05")
    assert code == 0
    robust = json.loads(capsys.readouterr().out)["robust"]
    assert robust["seeds"] == 2 and robust["pose_error"] == {"position": 0.002, "angle": 0.05}
    assert len(robust["per_seed_ftl_error_max"]) == 2


def test_pose_error_moves_every_epm_by_the_given_offset_and_turn():
    from tentacle_sim.planning.epm_planner import PoseError

    two = EpmPoses([[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]], [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]], M_CUBE)
    moved = PoseError(position=0.002, angle=0.05, seed=3).apply(two)
    np.testing.assert_allclose(np.linalg.norm(moved.positions - two.positions, axis=1), 0.002, rtol=1e-12)
    for u, v in zip(moved.directions, two.directions):
        assert angle_between(u, v) == pytest.approx(0.05, rel=1e-9)
    assert PoseError().apply(two) is two


def test_cli_epm_with_a_lumen_keeps_the_epms_outside_its_wall(tmp_path, capsys):
    tube, route_file = curved_tube_route(tmp_path)
    out = tmp_path / "plan.toml"
    code = main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "2", "--out", str(out), "--json", "--quiet",
                 "--actuator", "epm", "--lumen", str(CURVED_TUBE), "--tolerance", "1"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and "min_clearance" in report and all("min_clearance" in s for s in report["steps"])
    assert len(tube.branches) == 1
    for step in report["steps"]:
        assert gap_outside_tube(tube, step["epm"][0]["position"]) >= 0.05 * (1 - 1e-9)
    table = tomllib.loads(out.read_text())
    assert (out.parent / table["lumen"]["file"]).resolve() == CURVED_TUBE.resolve()
    assert table["simulation"]["timestep"] == 2.5e-3  # scenario_writer.LUMEN_TIMESTEP (5 ms without a lumen)


def test_video_draws_an_external_magnet_as_a_box_with_its_moment(tmp_path):
    """A robot-held magnet beside the synthetic tentacle changes the picture, and a recording
    without its pose changes nothing (the MCAP and Rerun recorders draw a ball and an arrow)."""
    import sys
    from dataclasses import replace

    sys.path.insert(0, str(Path(__file__).parent))
    import test_video as tv

    pytest.importorskip("av")
    from tentacle_sim.errors import NotAvailableError
    from tentacle_sim.recorders.frame_render import FrameRenderer
    from tentacle_sim.recorders.offscreen import open_gl_context

    try:
        _, context = open_gl_context(16, 16)
    except NotAvailableError as exc:
        pytest.skip(str(exc))
    context.free()
    info = replace(tv.make_info(), external_magnets=("epm_1",))
    frame = tv.make_frame(0, 5, field=0.0)
    with_epm = replace(frame, external_positions=np.array([[0.015, 0.0, -0.02]]),
                       external_moments=np.array([[0.0, 0.0, 145.0]]))

    def render(recording, f):
        renderer = FrameRenderer(recording, tv.W, tv.H)
        try:
            return renderer.render(f)
        finally:
            renderer.close()

    plain = render(tv.make_info(), frame)
    np.testing.assert_array_equal(render(info, replace(with_epm, external_positions=None,
                                                       external_moments=None)), plain)
    changed = np.any(render(info, with_epm) != plain, axis=-1)
    assert changed.sum() > 200  # measured: the 4-thickness box and its arrow, beside the tentacle


@pytest.mark.slow
def test_cli_two_epms_each_keep_the_distance_and_are_written(tmp_path, capsys):
    start = ["0.18", "0", "-0.03", "0.8", "0", "0.6", "-0.25", "0.02", "-0.03", "0", "0", "2"]  # one start, not 3
    code, out = _plan(tmp_path, "--epm-count", "2", "--epm-grade", "N52", "--epm-size", "0.04", "--tolerance", "1",
                      "--epm-start", *start)
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(report["actuator"]["magnets"][1]["start"][3:], [0, 0, cube_moment("N52", 0.04)],
                               atol=1e-9)  # the direction given, at the cube's moment
    assert [m["name"] for m in report["actuator"]["magnets"]] == ["epm_1", "epm_2"]
    assert report["actuator"]["magnets"][0]["moment"] == pytest.approx(cube_moment("N52", 0.04))
    for step in report["steps"]:
        assert len(step["epm"]) == 2 and min(e["distance"] for e in step["epm"]) >= 0.05 * (1 - 1e-9)
    assert report["epm_min_distance"] == pytest.approx(min(e["distance"] for s in report["steps"] for e in s["epm"]))
    assert [d["name"] for d in tomllib.loads(out.read_text())["field"]["dipole"]] == ["epm_1", "epm_2"]
