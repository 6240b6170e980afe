"""The EPM actuator of the Gymnasium environment (`NavigationEnv(actuator="epm")`): gymnasium's own
checker, episodes whose ``[[field.dipole]]`` keyframes replay step for step on both m x B paths,
seeded determinism, the pose limits (travel, turn, workspace, minimum distance: closed forms), and
bad input. Speed: scripts/benchmarks/bench_env.py --epm, never here."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from tentacle_sim.chain.metrics import centreline_at  # noqa: E402
from tentacle_sim.env import ENV_ID, EpmActuator, NavigationEnv  # noqa: E402
from tentacle_sim.env.epm_actuator import keep_clear, rotate  # noqa: E402
from tentacle_sim.errors import InputError  # noqa: E402
from tentacle_sim.magnetics.external import ExternalMagnets  # noqa: E402
from tentacle_sim.geometry.rotations import quat_from_rotvec, quat_rotate  # noqa: E402
from tentacle_sim.runs.replay import run_replay  # noqa: E402
from tentacle_sim.scenario.reader import load_scenario  # noqa: E402

DT = 0.02  # the default control interval [s]


def _angle(u, v) -> float:
    return float(2.0 * np.arctan2(np.linalg.norm(u - v), np.linalg.norm(u + v)))


@pytest.mark.parametrize("count", [1, 2])
def test_gymnasium_env_checker_passes_with_the_epm_actuator(count):
    env = gym.make(ENV_ID, actuator="epm", epm_count=count)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from gymnasium.utils.env_checker import check_env

        check_env(env.unwrapped)
    assert [str(w.message) for w in caught if "gymnasium" in w.filename] == []
    assert env.action_space.shape == (6 * count + 1,)
    assert env.observation_space["epm_position"].shape == (count, 3)
    assert "field" not in env.observation_space.spaces
    env.close()


def test_action_bounds_are_the_planners_default_limits():
    env = NavigationEnv(actuator="epm", epm_count=2)
    # 0.05 m/s and 1 rad/s over 20 ms, then the insertion speed
    assert env.action_space.high.tolist() == pytest.approx(([1e-3] * 3 + [0.02] * 3) * 2 + [5e-3], rel=1e-12)
    assert env.action_space.low.tolist() == pytest.approx((-env.action_space.high).tolist(), rel=0)
    ws = env.observation_space["epm_position"]
    assert ws.low[0].tolist() == pytest.approx([-0.3] * 3) and ws.high[0].tolist() == pytest.approx([0.3] * 3)
    assert env.actuator.moment == pytest.approx(1.455 / (4e-7 * np.pi) * 0.05 ** 3, rel=1e-3)  # 50 mm N52 cube


def _episode(env, steps: int, seed: int = 3):
    env.reset(seed=seed)
    env.action_space.seed(seed)
    push = np.zeros(env.action_space.shape)
    push[-1] = 2.5e-3
    for _ in range(steps):
        a = env.action_space.sample()
        a[-1] = 0.0
        env.step(a + push)
    return np.array(env.tips)


@pytest.mark.parametrize("native,count", [(False, 1), (True, 1), (True, 2)])
def test_an_epm_episode_replays_step_for_step(tmp_path, native, count):
    """The written ``[[field.dipole]]`` keyframes, replayed by `run_replay` (its own reader, field
    and magnet code) on both paths, give the environment's tip at every control instant."""
    env = NavigationEnv(actuator="epm", epm_count=count, native=native)
    if native and not env.native:
        pytest.skip("the native plugin is unavailable here")
    tips = _episode(env, 100)
    positions, directions = env.actuator.poses()
    scenario = load_scenario(env.write_episode(tmp_path / "episode.toml"))
    assert len(scenario.external) == count and scenario.applied_field.field(1.0).tolist() == [0.0, 0.0, 0.0]
    for e, magnet in enumerate(scenario.external.magnets):
        assert magnet.interpolation == "linear"
        assert np.array_equal(magnet.positions, positions[:, e])
        assert np.array_equal(magnet.moments, env.actuator.moment * directions[:, e])
    assert np.ptp(positions[:, 0], axis=0).max() > 1e-3  # the magnets did move
    for replay_native in (native, not native):
        result = run_replay(scenario, native=replay_native)
        assert result.times == pytest.approx(0.02 * np.arange(101), abs=1e-12)
        replayed = np.column_stack([result.metrics[f"tip.{a}"] for a in "xyz"])
        assert np.abs(replayed - tips).max() <= 1e-15  # rounding only
        assert result.passed  # the [[expect]] bounds on the final tip
    # the magnets matter: the same file without them ends elsewhere (59 um measured for one EPM)
    without = run_replay(dataclasses.replace(scenario, external=ExternalMagnets()), native=False)
    assert np.abs(np.column_stack([without.metrics[f"tip.{a}"] for a in "xyz"]) - tips).max() > 1e-5


def test_an_epm_episode_in_a_lumen_replays_and_starts_outside_the_wall(tmp_path):
    from tentacle_sim.anatomy.reader import load_lumen
    from tentacle_sim.shipped import MODELS_DIR

    tube = MODELS_DIR / "anatomy" / "curved_tube.toml"
    env = NavigationEnv(actuator="epm", lumen=tube)
    assert -load_lumen(tube).clearance(env.actuator.start_positions)[0] >= 0.05  # the planner's start rule
    tips = _episode(env, 40)
    scenario = load_scenario(env.write_episode(tmp_path / "episode.toml"))
    assert scenario.lumen is not None and len(scenario.external) == 1
    result = run_replay(scenario, native=env.native)
    replayed = np.column_stack([result.metrics[f"tip.{a}"] for a in "xyz"])
    assert np.abs(replayed - tips).max() <= 1e-15 and result.passed


def test_tentacle_sim_replay_of_an_epm_episode_exits_0(tmp_path):
    import subprocess
    import sys

    env = NavigationEnv(actuator="epm")
    _episode(env, 25)
    path = env.write_episode(tmp_path / "ep.toml")
    cmd = [sys.executable, "-m", "tentacle_sim", "replay", str(path), "--no-mcap", "--no-rrd", "--quiet"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr


def test_deterministic_under_a_seed():
    a = _episode(NavigationEnv(actuator="epm", epm_count=2), 30, seed=4)
    b = _episode(NavigationEnv(actuator="epm", epm_count=2), 30, seed=4)
    c = _episode(NavigationEnv(actuator="epm", epm_count=2), 30, seed=5)
    assert np.array_equal(a, b)
    assert np.abs(a - c).max() > 1e-9  # other actions, another episode


def test_moves_and_turns_are_limited_to_the_speed_and_turn_rate():
    env = NavigationEnv(actuator="epm", epm_count=2)
    env.reset(seed=0)
    big = np.full(env.action_space.shape, 1.0)  # far outside the box: clipped, then onto the balls
    for _ in range(5):
        env.step(big)
    positions, directions = env.actuator.poses()
    travel = np.linalg.norm(np.diff(positions, axis=0), axis=2)
    turns = np.array([[_angle(u, v) for u, v in zip(a, b)] for a, b in zip(directions[:-1], directions[1:])])
    assert travel == pytest.approx(np.full_like(travel, 0.05 * DT), rel=1e-12)  # |dp| = v dt exactly
    # |w| = W dt along (1, 1, 1) / sqrt(3): a vector at angle phi to that axis turns by
    # 2 asin(sin(|w| / 2) sin(phi)) (the component of w along u does not turn it)
    axis = np.ones(3) / np.sqrt(3)
    sin_phi = np.linalg.norm(np.cross(directions[:-1], axis), axis=2)
    assert turns == pytest.approx(2 * np.arcsin(np.sin(1.0 * DT / 2) * sin_phi), rel=1e-9)
    assert turns.max() <= 1.0 * DT
    # the direction of the move is the action's: (1, 1, 1) / sqrt(3)
    assert (positions[1, 0] - positions[0, 0]) / (0.05 * DT) == pytest.approx(np.ones(3) / np.sqrt(3), rel=1e-12)


def test_rotate_is_the_rotation_by_the_rotation_vector():
    rng = np.random.default_rng(0)
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        w = rng.normal(size=3) * 0.3
        assert rotate(u, w) == pytest.approx(quat_rotate(quat_from_rotvec(w), u), abs=1e-15)


def test_keep_clear_pushes_out_radially_shortens_or_holds():
    """Closed forms on a straight tentacle along -z (points every 0.5 mm over 40 mm)."""
    d, reach = 0.05, 1e-3
    points = np.column_stack([np.zeros(81), np.zeros(81), -np.linspace(0.0, 0.04, 81)])
    lo, hi = np.full(3, -0.3), np.full(3, 0.3)
    previous = np.array([d + 2e-4, 0.0, -0.02])
    # 0.9 mm towards the body: pushed back radially from the nearest point (0, 0, -0.02) to x = d
    got = keep_clear(previous, previous - [9e-4, 0, 0], points, d, lo, hi, reach)
    assert got == pytest.approx([d, 0.0, -0.02], abs=1e-13) and np.linalg.norm(got - points, axis=1).min() >= d
    # a clear move within reach is taken as asked
    assert np.array_equal(keep_clear(previous, previous + [0, 5e-4, 0], points, d, lo, hi, reach),
                          previous + [0, 5e-4, 0])
    # a wanted point clipped into the box
    corner = np.array([0.2999, 0.0, -0.02])
    assert keep_clear(corner, corner + [5e-4, 0, 0], points, d, lo, hi, reach) == pytest.approx([0.3, 0, -0.02],
                                                                                                 abs=1e-15)
    # the tentacle came closer than d to a magnet that cannot get clear within reach: pushed out
    # onto the sphere anyway (the distance wins over the speed)
    near = np.array([d - 5e-3, 0.0, -0.02])
    got = keep_clear(near, near, points, d, lo, hi, reach)
    assert got == pytest.approx([d, 0.0, -0.02], abs=1e-13)


def test_the_minimum_distance_holds_while_pushing_the_magnet_into_the_tentacle():
    """EPM 1 starts 0.5 mm outside the minimum distance beside the exit and is driven straight at
    the tentacle at full speed: every pose it is given is at least 50 mm from the centreline as it
    was when the action was taken (measured here on 2001 points), sliding along the sphere instead
    of holding still; the body moves during the interval, so the documented guarantee is that one."""
    env = NavigationEnv(actuator="epm", epm_start=[[0.0505, 0.0, -0.001, 0.0, 0.0, 1.0]])
    obs, _ = env.reset(seed=0)
    toward = np.zeros(env.action_space.shape)
    toward[0], toward[2], toward[-1] = -1e-3, -1e-4, 5e-3
    previous = obs["epm_position"][0]
    for _ in range(30):
        exposed = obs["exposed_length"][0]
        body = centreline_at(env.chain, env.sim.data, env.length - exposed + np.linspace(0, exposed, 2001))
        obs, *_ = env.step(toward)
        p = obs["epm_position"][0]
        assert np.linalg.norm(body - p, axis=1).min() >= 0.05 - 1e-6  # the sampling's 0.6 um
        assert np.linalg.norm(p - previous) <= 0.05 * DT * (1 + 1e-12)
        previous = p
    # the radial push-out keeps the action's tangential part: 0.1 mm a step down along -z (3 mm),
    # less what the body's bending towards the magnet turns into the radial direction
    assert -0.001 - 3e-3 <= p[2] < -0.001 - 2.5e-3


@pytest.mark.parametrize("kwargs,key", [
    ({"epm_count": 3}, "epm_count"),
    ({"epm_count": True}, "epm_count"),
    ({"epm_moment": 0.0}, "epm_moment"),
    ({"epm_moment": 2e4}, "epm_moment"),
    ({"epm_min_distance": 1e-3}, "epm_min_distance"),  # inside the 3 mm radius... below it
    ({"epm_workspace": [[0, 0, 0], [-1, 1, 1]]}, "epm_workspace"),
    ({"epm_workspace": "box"}, "epm_workspace"),
    ({"epm_start": [[0.5, 0, 0, 0, 0, 1]]}, "epm_start"),  # outside the 0.3 m box
    ({"epm_start": [[0.01, 0, 0, 0, 0, 1]]}, "epm_start"),  # 10 mm from the exit
    ({"epm_start": [[0.1, 0, 0, 0, 0, 0]]}, "epm_start"),  # no direction
    ({"epm_speed": -1.0}, "epm_speed"),
    ({"epm_turn_rate": float("nan")}, "epm_turn_rate"),
    ({"field_error": 0.1}, "field_error"),
])
def test_bad_epm_input_names_the_argument(kwargs, key):
    with pytest.raises(InputError) as exc:
        NavigationEnv(actuator="epm", **kwargs)
    assert exc.value.key == key and exc.value.source == "NavigationEnv"


def test_the_actuator_class_is_exported():
    env = NavigationEnv(actuator="epm")
    assert isinstance(env.actuator, EpmActuator) and env.actuator.name == "epm"
