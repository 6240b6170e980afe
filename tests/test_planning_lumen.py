"""Contact-aware planning (`tentacle-sim plan --lumen`): the wall penalty's exact Jacobian against
solved equilibria, clearance on the shipped curved tube, contact reporting, outputs and bad input."""

from __future__ import annotations

import functools
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.anatomy import load_lumen, route, route_path_toml
from tentacle_sim.chain.builder import build_chain
from tentacle_sim.cli import main
from tentacle_sim.design.reader import load_design
from tentacle_sim.geometry.path import load_path
from tentacle_sim.planning import PlanSettings, plan_navigation
from tentacle_sim.planning.lumen_terms import WallPenalty, body_radius_at
from tentacle_sim.planning.magnetization import (
    DirectionParameters,
    magnetization_groups,
)
from tentacle_sim.planning.planner import Planner
from tentacle_sim.planning.scenario_writer import LUMEN_TIMESTEP
from tentacle_sim.planning.sensitivity import interaction_coupling
from tentacle_sim.scenario.reader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
TWO_SEGMENT = ROOT / "models" / "designs" / "two_segment_unreinforced.toml"
CURVED_TUBE = ROOT / "models" / "anatomy" / "curved_tube.toml"
STRAIGHT_TUBE = ROOT / "models" / "anatomy" / "straight_tube.toml"
J_CURVE = ROOT / "models" / "paths" / "j_curve.toml"


@pytest.fixture(scope="module")
def two_segment():
    return load_design(TWO_SEGMENT)


@pytest.fixture(scope="module")
def curved_tube():
    return load_lumen(CURVED_TUBE)


@pytest.fixture(scope="module")
def route_file(tmp_path_factory, two_segment, curved_tube):
    """The curved tube's centreline route from the exit, as a path file."""
    r = route(curved_tube, exit_position=two_segment.base_position, exit_direction=[0.0, 0.0, -1.0],
              min_length=two_segment.total_length)
    path = tmp_path_factory.mktemp("route") / "curved_route.toml"
    path.write_text(route_path_toml(r, "curved_route"))
    return path


def _path(design, file):
    return load_path(file, base_position=design.base_position, base_quaternion=design.base_quaternion)


def _tight_lumen_file(tmp_path, lumen, radius):
    """The curved tube's centreline with radius `radius` [m] (so the curved route stays inside)."""
    points = ", ".join(f"[{x!r}, {y!r}, {z!r}]" for x, y, z in lumen.root.points.tolist())
    path = tmp_path / "tight.toml"
    path.write_text(f"[lumen]\nname = \"tight\"\n\n[[lumen.branch]]\nname = \"tube\"\npoints = [{points}]\n"
                    f"radius = {radius!r}\n")
    return path


# -- the Jacobian ------------------------------------------------------------------------------------

def _wall_state(design, lumen, path, clearance, settings=PlanSettings()):
    """A planner at 30 mm out under a field that presses the body into the wall; (planner, the
    equilibrium, the field)."""
    planner = Planner(build_chain(design, insertion=True), path, settings,
                      WallPenalty(lumen, design, clearance, 10.0))
    dep = planner.dep
    dep.set_insertion(0.030)
    b = np.array([0.006, 0.002, -0.004])  # pushes the body well into the wall: many active rows
    q = np.zeros(dep.n_hinges)
    for a in np.linspace(0, 1, 11)[1:]:
        q = dep.solve(a * b, q).q
    return planner, dep.solve(b, q), b


def test_wall_penalty_jacobian_matches_finite_differences_of_solved_equilibria(two_segment, curved_tube,
                                                                               route_file):
    planner, eq, b = _wall_state(two_segment, curved_tube, _path(two_segment, route_file), 2e-4)
    n = planner.dep.sigma().size
    r, jac = planner._linearize(eq, b)
    assert r.size == 4 * n and jac.shape == (4 * n, 3)
    wall = r[3 * n:]
    assert np.count_nonzero(wall) >= 5 and np.count_nonzero(wall) < n  # active and inactive rows
    eps = 1e-7
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        rp, _ = planner._linearize(planner.dep.solve(b + d, eq.q), b + d)
        rm, _ = planner._linearize(planner.dep.solve(b - d, eq.q), b - d)
        fd = (rp - rm) / (2 * eps)
        scale = np.max(np.abs(jac[3 * n:, i]))
        assert scale > 0
        assert np.max(np.abs(fd[3 * n:] - jac[3 * n:, i])) < 1e-6 * scale
        assert np.max(np.abs(fd[:3 * n] - jac[:3 * n, i])) < 1e-6 * np.max(np.abs(jac[:3 * n, i]))


def test_wall_penalty_magnetization_columns_match_finite_differences(two_segment, curved_tube, route_file):
    planner, eq, b = _wall_state(two_segment, curved_tube, _path(two_segment, route_file), 2e-4)
    params = DirectionParameters(magnetization_groups(two_segment), "xz")
    p0 = params.initial.copy()
    n = planner.dep.sigma().size

    def at(p, q):
        planner.chain.moments_local[:] = params.moments_local(p)
        planner.dep.state.redirect_magnets(params.design(two_segment, p))
        eq_p = planner.dep.solve(b, q)
        return eq_p, planner._linearize(eq_p, b, params.moments_jacobian(p))

    eq0, _ = at(p0, eq.q)
    inter = interaction_coupling(planner.dep.state, eq0.q, functools.partial(params.design, two_segment), p0)
    _, jac = planner._linearize(eq0, b, params.moments_jacobian(p0), inter)
    eps = 1e-7
    for k in range(params.size):
        step = np.zeros_like(p0)
        step[k] = eps
        _, (rp, _) = at(p0 + step, eq0.q)
        _, (rm, _) = at(p0 - step, eq0.q)
        fd = (rp - rm) / (2 * eps)
        col = jac[3 * n:, 3 + k]
        assert np.max(np.abs(col)) > 0
        assert np.max(np.abs(fd[3 * n:] - col)) < 1e-5 * np.max(np.abs(col))
    at(p0, eq.q)


def test_body_radius_is_the_thicker_of_segment_and_magnet(two_segment):
    arcs = np.array([0.0, 0.010, two_segment.magnets[-1].position])
    np.testing.assert_allclose(body_radius_at(two_segment, arcs), 3e-3)  # 3.2 mm magnets in a 6 mm body


# -- planning on the curved tube ---------------------------------------------------------------------

def _wall_penalty_on_the_way(design, lumen, clearance, insertions, fields):
    """(sum over the steps, sum over the shapes between them) of the unit-weight wall penalty
    sum_i max(0, c0 - c_i)^2 / n of each quasi-static shape of the deployment (`continuation`)."""
    from tentacle_sim.planning.deployment import Deployment
    from tentacle_sim.planning.steps import continuation

    dep = Deployment(build_chain(design, insertion=True))
    wall = WallPenalty(lumen, design, clearance, 1.0)
    total = [0.0, 0.0]

    def add(q, where):
        sigma = dep.sigma()
        r, _ = wall.residual(dep.points(q, sigma), dep.length - dep.insertion + sigma)
        total[where] += float(r @ r) / sigma.size

    for _, eq in continuation(dep, insertions, fields, on_substep=lambda k, a, eq: add(eq.q, 1)):
        add(eq.q, 0)
    return total


def test_lumen_plan_keeps_the_required_clearance_on_the_curved_tube(two_segment, curved_tube, route_file):
    """The 6 mm tentacle in the 8 mm tube: 1 mm to spare on the centreline. Asking for 0.9 mm makes
    the penalty bite where the free-space plan cuts the bend. Planned at the steps only, the plan
    keeps more at its steps but less between them; planned on the way too (the default), its wall
    penalty over the whole deployment is below the free-space plan's (measured: 7.2e-9 against
    9.9e-9 m^2, and 1.3e-8 with the steps only)."""
    path = _path(two_segment, route_file)
    clearance = 9e-4
    free = plan_navigation(two_segment, path, steps=5)
    wall = WallPenalty(curved_tube, two_segment, clearance)
    dep_len = two_segment.total_length
    free_min = min(wall.min_clearance(s.shape, dep_len - s.insertion + s.sigma) for s in free.plan.steps)
    aware = plan_navigation(two_segment, path, steps=5, lumen=curved_tube, clearance=clearance)
    at_steps = plan_navigation(two_segment, path, steps=5, lumen=curved_tube, clearance=clearance,
                               settings=PlanSettings(wall_between_steps=False))
    penalty = {name: sum(_wall_penalty_on_the_way(r.plan.design, curved_tube, clearance, r.plan.insertions,
                                                  r.plan.fields))
               for name, r in (("free", free), ("aware", aware), ("at_steps", at_steps))}
    assert penalty["aware"] < penalty["free"] and penalty["aware"] < penalty["at_steps"], penalty
    assert aware.plan.contact_free and aware.plan.transition_clearance >= 0
    # planned at the steps alone, the steps keep more than the free-space plan's
    assert at_steps.plan.min_clearance is not None
    assert at_steps.plan.min_clearance >= free_min - 1e-9
    assert at_steps.plan.min_clearance >= 0 and at_steps.plan.contact_free
    assert free_min < clearance  # the penalty had something to do
    assert at_steps.plan.min_clearance > free_min
    for b in at_steps.baseline_errors().values():
        assert "min_clearance" in b and "contact_free" in b
    assert all(s.min_clearance is not None for s in at_steps.plan.steps)
    assert all(s.min_clearance is None for s in free.plan.steps)


def test_a_lumen_narrower_than_the_body_reports_contact(tmp_path, curved_tube, route_file, capsys):
    lumen_file = _tight_lumen_file(tmp_path, curved_tube, 2.9e-3)  # radius below the body's 3 mm
    out = tmp_path / "plan.toml"
    code = main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "2", "--lumen", str(lumen_file),
                 "--out", str(out), "--json"])
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert code in (0, 1)
    assert report["contact_free"] is False and report["min_clearance"] < 0
    assert "no contact-free plan" in report["contact"] and "no contact-free plan" in captured.err
    assert all(step["min_clearance"] < 0 for step in report["steps"])


def test_cli_plan_with_a_lumen_json_keys_table_and_scenario(tmp_path, route_file, capsys):
    out = tmp_path / "sub" / "plan.toml"
    out.parent.mkdir()
    code = main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "3", "--lumen", str(CURVED_TUBE),
                 "--clearance", "3e-4", "--out", str(out), "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["lumen"] == str(CURVED_TUBE) and report["clearance"] == 3e-4
    assert report["contact_free"] is True and report["contact"] is None
    assert report["min_clearance"] == min(s["min_clearance"] for s in report["steps"])
    for name in ("tip_tangent", "constant_field"):
        assert "min_clearance" in report["baselines"][name]
    table = tomllib.loads(out.read_text())
    assert (out.parent / table["lumen"]["file"]).resolve() == CURVED_TUBE.resolve()
    assert table["simulation"]["timestep"] == LUMEN_TIMESTEP == 2.5e-3  # 5 ms without a lumen
    assert report["transition_clearance"] == min(s["transition_clearance"] for s in report["steps"][1:])
    assert "--lumen" in out.read_text().splitlines()[0]
    load_scenario(out)  # the written scenario loads (the reader knows [lumen])
    # the printed table has the clearance column
    code = main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "2", "--lumen", str(CURVED_TUBE),
                 "--out", str(out), "--quiet"])
    text = capsys.readouterr().out
    assert code == 0 and "clearance [mm]" in text and "contact-free" in text


def test_cli_plan_without_a_lumen_writes_no_lumen_table(tmp_path, route_file, capsys):
    out = tmp_path / "plan.toml"
    assert main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "1", "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert "min_clearance" not in report and "min_clearance" not in report["steps"][0]
    assert "lumen" not in tomllib.loads(out.read_text())


@pytest.mark.slow
def test_lumen_plan_with_magnetization_and_robust_options(tmp_path, route_file, capsys):
    out = tmp_path / "plan.toml"
    code = main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "3", "--lumen", str(CURVED_TUBE),
                 "--optimize-magnetization", "--magnetization-plane", "xz", "--robust-plan", "1",
                 "--robust-seeds", "2", "--out", str(out), "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["contact_free"] is True
    assert "min_clearance_worst" in report["robust"] and "magnetization" in report
    assert "lumen" in tomllib.loads(out.read_text())


# -- bad input ---------------------------------------------------------------------------------------

def _bad(tmp_path, capsys, args, path=None):
    out = tmp_path / "plan.toml"
    code = main(["plan", str(TWO_SEGMENT), str(path or J_CURVE), "--steps", "1", "--out", str(out), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
    return err


@pytest.mark.parametrize("value", ["-1e-4", "nan", "inf", "0.5"])
def test_cli_plan_refuses_a_bad_clearance(tmp_path, capsys, value):
    assert "--clearance" in _bad(tmp_path, capsys, ["--lumen", str(CURVED_TUBE), "--clearance", value])


def test_cli_plan_refuses_a_clearance_without_a_lumen(tmp_path, capsys):
    assert "--clearance" in _bad(tmp_path, capsys, ["--clearance", "1e-4"])


def test_cli_plan_refuses_a_missing_lumen_file(tmp_path, capsys):
    missing = tmp_path / "nope.toml"
    assert str(missing) in _bad(tmp_path, capsys, ["--lumen", str(missing)])


def test_cli_plan_refuses_an_exit_outside_the_lumen(tmp_path, capsys):
    lumen = tmp_path / "away.toml"
    lumen.write_text("[lumen]\nname = \"away\"\n\n[[lumen.branch]]\nname = \"tube\"\n"
                     "points = [[0.05, 0.0, 0.01], [0.05, 0.0, -0.06]]\nradius = 0.004\n")
    err = _bad(tmp_path, capsys, ["--lumen", str(lumen)])
    assert str(lumen) in err and "exit" in err


def test_cli_plan_refuses_a_path_leaving_the_lumen(tmp_path, capsys):
    err = _bad(tmp_path, capsys, ["--lumen", str(STRAIGHT_TUBE)])  # the J curve bends out of the tube
    assert str(J_CURVE) in err and "path" in err and "leaves the lumen" in err


def test_cli_plan_refuses_to_overwrite_the_lumen(tmp_path, capsys, route_file):
    lumen = tmp_path / "copy.toml"
    lumen.write_text(CURVED_TUBE.read_text())
    code = main(["plan", str(TWO_SEGMENT), str(route_file), "--steps", "1", "--lumen", str(lumen),
                 "--out", str(lumen)])
    assert code == 2 and "lumen" in capsys.readouterr().err
    assert lumen.read_text() == CURVED_TUBE.read_text()


def test_a_scenario_written_with_a_lumen_steps_at_the_lumen_timestep(two_segment, curved_tube, route_file, tmp_path):
    from tentacle_sim.planning.scenario_writer import plan_scenario_toml

    plan = plan_navigation(two_segment, _path(two_segment, route_file), steps=2).plan
    out = tmp_path / "plan.toml"
    written = {name: tomllib.loads(plan_scenario_toml(plan, out, design_path=TWO_SEGMENT, design_table=None,
                                                      name="p", speed=2.5e-3, **kw))["simulation"]["timestep"]
               for name, kw in (("free", {}), ("lumen", {"lumen_path": CURVED_TUBE}),
                                ("asked", {"lumen_path": CURVED_TUBE, "timestep": 1e-3}))}
    assert written == {"free": 5e-3, "lumen": LUMEN_TIMESTEP, "asked": 1e-3}
