"""The Gymnasium environment (tentacle_sim.env, extra [rl]): gymnasium's own checker, the shipped
default job, closed-form kinematics and FTL errors, seeded determinism, episodes that replay step
for step, vectorized use, and bad input. Speed: scripts/benchmarks/bench_env.py, never here."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from tentacle_sim.design.reader import load_design  # noqa: E402
from tentacle_sim.env import ENV_ID, NavigationEnv, RewardWeights  # noqa: E402
from tentacle_sim.env.reward import step_reward  # noqa: E402
from tentacle_sim.errors import InputError  # noqa: E402
from tentacle_sim.runs.replay import run_replay  # noqa: E402
from tentacle_sim.scenario.reader import load_scenario  # noqa: E402
from tentacle_sim.shipped import DEFAULT_DESIGN, MODELS_DIR, PATHS_DIR  # noqa: E402

CURVED_TUBE = MODELS_DIR / "anatomy" / "curved_tube.toml"
PUSH = np.array([0.0, 0.0, 0.0, 5e-3])  # no field change, full insertion speed [T, T, T, m/s]


def _straight_design():
    """The shipped design without magnet-magnet forces: at B = 0 nothing bends it."""
    return dataclasses.replace(load_design(DEFAULT_DESIGN), magnet_interaction=False)


def _j_curve_distance(exposed: float) -> float:
    """Closed form: the largest distance between a straight body along world -z and the shipped J-curve
    (10 mm line, then an arc of radius 25 mm towards +x) at equal arc length, over [0, exposed] [m]."""
    sigma = np.linspace(0.0, exposed, 4001)
    radius, line = 0.025, 0.010
    phi = np.clip(sigma - line, 0.0, None) / radius
    arc = np.column_stack([radius * (1 - np.cos(phi)), 0 * phi, -(np.minimum(sigma, line) + radius * np.sin(phi))])
    return float(np.max(np.linalg.norm(arc - np.column_stack([0 * sigma, 0 * sigma, -sigma]), axis=1)))


def test_gymnasium_env_checker_passes_without_warnings():
    env = gym.make(ENV_ID)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from gymnasium.utils.env_checker import check_env

        check_env(env.unwrapped)
    assert [str(w.message) for w in caught if "gymnasium" in w.filename] == []
    env.close()


def test_default_is_the_shipped_two_segment_tentacle_along_the_j_curve():
    env = NavigationEnv()
    assert env.inputs.design_file == DEFAULT_DESIGN.resolve()
    assert env.inputs.path.source == str((PATHS_DIR / "j_curve.toml").resolve())
    assert env.goal == pytest.approx(0.040, abs=1e-12)  # the path is as long as the tentacle
    assert env.action_space.shape == (4,)
    assert env.action_space.high.tolist() == pytest.approx([0.05 * 0.02] * 3 + [5e-3])
    assert set(env.observation_space.spaces) == {"tip_position", "tip_quaternion", "shape", "exposed_length",
                                                 "field", "contact_force", "in_contact"}
    obs, info = env.reset(seed=0)
    # at reset 2 mm hang straight out of the exit (the origin) along world -z, the base's +z
    assert obs["tip_position"] == pytest.approx([0.0, 0.0, -2e-3], abs=1e-12)
    assert obs["shape"] == pytest.approx(np.column_stack([np.zeros(16), np.zeros(16), -np.linspace(0, 2e-3, 16)]),
                                         abs=1e-12)
    assert obs["exposed_length"][0] == pytest.approx(2e-3, abs=1e-15)
    assert info["time"] == 0.0 and info["ftl_error"] == pytest.approx(0.0, abs=1e-12)


def test_registered_id_builds_the_environment_with_keywords():
    env = gym.make(ENV_ID, shape_samples=5, max_speed=2e-3)
    assert isinstance(env.unwrapped, NavigationEnv)
    assert env.observation_space["shape"].shape == (5, 3) and env.action_space.high[-1] == 2e-3


def test_a_straight_push_has_the_closed_form_insertion_and_ftl_error():
    """B = 0 and no magnet forces: the body stays straight along -z while the carriage pushes it at
    5 mm/s; the exposed length follows the schedule, the FTL error is the straight line's distance
    from the J-curve (to the 0.5 mm polyline's chords), and the reward has its closed form."""
    env = NavigationEnv(_straight_design())
    env.reset()
    weights = RewardWeights()
    for k in range(1, 400):
        obs, reward, terminated, truncated, info = env.step(PUSH)
        # the carriage sits where the schedule was at the step's last substep, one timestep back
        expected = min(2e-3 + 5e-3 * (k * 0.02 - 5e-3), 0.040)
        assert info["exposed_length"] == pytest.approx(expected, abs=1e-12)
        assert np.abs(obs["shape"][:, :2]).max() < 1e-12  # straight
        assert obs["tip_position"][2] == pytest.approx(-info["exposed_length"], abs=1e-12)
        # the FTL error is measured against the scenario's path, points 0.5 mm apart on the arc: their
        # chords sag 1.25 um inside it and are 0.5 um shorter than the 30 mm arc in all
        assert info["ftl_error"] == pytest.approx(_j_curve_distance(info["exposed_length"]), abs=2e-6)
        progress = min(2e-3 + 5e-3 * k * 0.02, 0.040) - min(2e-3 + 5e-3 * (k - 1) * 0.02, 0.040)
        assert reward == pytest.approx(weights.progress * progress - weights.ftl * info["ftl_error"] * 0.02,
                                       rel=1e-9, abs=1e-12)
        if terminated:
            break
    assert terminated and not truncated and k == 380  # 38 mm at 0.1 mm a step
    assert info["time"] == pytest.approx(7.6, abs=1e-9)


def test_the_shipped_plan_driven_through_the_environment_matches_its_replay():
    """The plan of the README's main job (models/scenarios/ftl_j_curve.toml) as actions: the
    environment reproduces the replay of the scenario itself (PCHIP field, computed independently by
    `run_replay`) to the difference of linear and cubic interpolation over 20 ms."""
    from tentacle_sim.env.baselines import scenario_actions
    from tentacle_sim.shipped import SCENARIOS_DIR

    scenario = load_scenario(SCENARIOS_DIR / "ftl_j_curve.toml")
    reference = run_replay(scenario)
    env = NavigationEnv(max_time=scenario.simulation.duration)
    env.reset(seed=0)
    errors = [0.0]
    for k, action in enumerate(scenario_actions(scenario, env.control_interval)):
        _, _, terminated, truncated, info = env.step(action)
        errors.append(info["ftl_error"])
        if terminated:
            break
    assert terminated and info["time"] == pytest.approx(15.7)  # 40 mm out when the plan's last step is
    n = len(errors)
    replayed = np.column_stack([reference.metrics[f"tip.{a}"] for a in "xyz"])[:n]
    assert np.abs(np.array(env.tips) - replayed).max() < 2e-6  # 0.7 um measured
    assert np.abs(np.array(errors) - reference.metrics["ftl.error"][:n]).max() < 2e-6
    assert max(errors) == pytest.approx(reference.metrics["ftl.error"].max(), abs=2e-6)  # 0.877 mm


def test_step_reward_terms():
    w = RewardWeights(progress=2.0, ftl=3.0, contact=5.0)
    total, terms = step_reward(w, 1e-4, 2e-3, 0.01, 0.02)
    assert terms == pytest.approx({"progress": 2e-4, "ftl": -3 * 2e-3 * 0.02, "contact": -5 * 0.01 * 0.02})
    assert total == pytest.approx(2e-4 - 1.2e-4 - 1e-3)


def test_the_field_stays_within_max_field_and_changes_at_the_rate_limit():
    env = NavigationEnv(max_field=0.003, max_field_rate=0.05)
    env.reset()
    step = 0.05 * 0.02  # [T] per control interval
    for k in range(1, 6):
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0, 0.0]))  # clipped to the rate limit
        assert obs["field"] == pytest.approx([min(k * step, 0.003), 0.0, 0.0], abs=1e-15)
    obs, *_ = env.step(np.array([0.0, step, 0.0, 0.0]))
    assert np.linalg.norm(obs["field"]) == pytest.approx(0.003, rel=1e-12)  # scaled back onto the ball


def _rollout(env, seed, steps, action_seed=7):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(action_seed)
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(env.action_space.sample())
        out.append(obs)
    return np.array([np.concatenate([o[k].ravel() for k in sorted(o)]) for o in out])


def test_deterministic_under_a_seed_and_the_seed_draws_the_field_error():
    a = _rollout(NavigationEnv(field_error=0.2), seed=5, steps=40)
    b = _rollout(NavigationEnv(field_error=0.2), seed=5, steps=40)
    c = _rollout(NavigationEnv(field_error=0.2), seed=6, steps=40)
    assert np.array_equal(a, b)
    assert np.abs(a - c).max() > 1e-9  # another seed, another error direction


@pytest.mark.parametrize("native", [False, True])
def test_an_episode_replays_step_for_step(tmp_path, native):
    env = NavigationEnv(field_error=0.02, native=native)
    if native and not env.native:
        pytest.skip("the native plugin is unavailable here")
    env.reset(seed=3)
    env.action_space.seed(1)
    for _ in range(120):
        env.step(env.action_space.sample() * np.array([1, 1, 1, 0]) + PUSH / 2)
    tips = np.array(env.tips)
    scenario = load_scenario(env.write_episode(tmp_path / "episode.toml"))
    assert scenario.design_path == DEFAULT_DESIGN.resolve()
    for replay_native in (native, not native):
        result = run_replay(scenario, native=replay_native)
        assert result.times == pytest.approx(0.02 * np.arange(121), abs=1e-12)
        replayed = np.column_stack([result.metrics[f"tip.{a}"] for a in "xyz"])
        assert np.abs(replayed - tips).max() <= 1e-15  # rounding: 1e-21 m measured between the paths
        assert result.passed  # the [[expect]] bounds on the final tip


def test_tentacle_sim_replay_of_an_episode_exits_0_and_1_when_it_differs(tmp_path):
    import tomllib

    from tentacle_sim.tomlio import dumps_toml

    env = NavigationEnv()
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([2e-4, 0.0, 1e-4, 4e-3]))
    path = env.write_episode(tmp_path / "ep.toml")
    cmd = [sys.executable, "-m", "tentacle_sim", "replay", str(path), "--no-mcap", "--no-rrd", "--quiet"]
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=120).returncode == 0
    # another trajectory (1 mT more in the last interval) misses the episode's final tip: exit 1
    table = tomllib.loads(path.read_text())
    table["field"]["keyframes"][-1][1] += 1e-3
    path.write_text(dumps_toml(table))
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=120).returncode == 1


def test_record_dir_writes_every_episode_once_and_never_overwrites(tmp_path):
    envs = [NavigationEnv(max_time=0.1, record_dir=tmp_path) for _ in range(2)]
    for env in envs:
        env.reset(seed=1)
        for k in range(5):
            _, _, terminated, truncated, info = env.step(PUSH)
        assert truncated and not terminated and "episode_file" in info
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["episode_00000.toml", "episode_00001.toml"]
    envs[0].reset()
    envs[0].step(PUSH)
    envs[0].reset()  # an episode cut short by a reset is written too
    assert len(list(tmp_path.iterdir())) == 3
    scenario = load_scenario(tmp_path / "episode_00000.toml")
    assert scenario.simulation.duration == pytest.approx(0.1) and scenario.insertion.lengths[-1] == pytest.approx(
        2e-3 + 5 * 0.02 * 5e-3)


def test_a_divergence_ends_the_episode_with_its_penalty(tmp_path):
    from tentacle_sim.errors import SimulationDiverged

    env = NavigationEnv(record_dir=tmp_path)
    env.reset()
    env.step(PUSH)

    def diverge(n):
        raise SimulationDiverged("state became non-finite at t = 0.02 s")

    env.sim.step = diverge
    obs, reward, terminated, truncated, info = env.step(PUSH)
    assert terminated and not truncated and reward == -RewardWeights().divergence
    assert "non-finite" in info["diverged"] and obs["exposed_length"][0] > 2e-3  # the last finite state
    with pytest.raises(SimulationDiverged, match="reset"):
        env.step(PUSH)
    written = info["episode_file"]
    assert "\n[[expect]]\n" not in open(written).read()  # nothing to hold a replay to


def test_design_objects_are_written_inline_and_replay(tmp_path):
    env = NavigationEnv(_straight_design(), max_time=0.2)
    env.reset()
    for _ in range(10):
        env.step(PUSH)
    text = env.episode_toml()
    assert "[design.tentacle]" in text and "magnet_interaction = false" in text
    result = run_replay(load_scenario(env.write_episode(tmp_path / "inline.toml")), native=env.native)
    assert np.column_stack([result.metrics[f"tip.{a}"] for a in "xyz"]) == pytest.approx(np.array(env.tips), abs=1e-15)


def test_in_a_lumen_the_route_is_the_path_and_the_clearance_is_observed(tmp_path):
    env = NavigationEnv(lumen=CURVED_TUBE)
    assert env.inputs.path.points(np.array([0.0]))[0] == pytest.approx([0, 0, 0], abs=1e-12)  # from the exit
    assert "clearance" in env.observation_space.spaces
    obs, _ = env.reset(seed=0)
    # 6 mm body on the 4 mm-radius tube's centreline: 1 mm to the wall
    assert obs["clearance"][0] == pytest.approx(1e-3, abs=1e-9) and obs["in_contact"][0] == 0.0
    for _ in range(40):
        obs, reward, *_ = env.step(PUSH)
    assert obs["clearance"][0] == pytest.approx(1e-3, abs=2e-5)  # still straight down the straight part
    scenario = load_scenario(env.write_episode(tmp_path / "lumen_episode.toml"))
    assert scenario.lumen_path == CURVED_TUBE.resolve()
    result = run_replay(scenario, native=env.native)
    assert np.column_stack([result.metrics[f"tip.{a}"] for a in "xyz"]) == pytest.approx(np.array(env.tips), abs=1e-15)


def test_vectorized_environments_step_in_lockstep():
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync")
    obs, _ = envs.reset(seed=[1, 1])
    for _ in range(3):
        obs, reward, terminated, truncated, info = envs.step(np.tile(PUSH, (2, 1)))
    assert obs["tip_position"].shape == (2, 3) and np.array_equal(obs["tip_position"][0], obs["tip_position"][1])
    assert info["time"] == pytest.approx([0.06, 0.06])
    envs.close()


@pytest.mark.parametrize("kwargs, key", [
    ({"max_speed": -1.0}, "max_speed"),
    ({"max_speed": 2.0}, "max_speed"),
    ({"control_interval": 0.012}, "control_interval"),
    ({"timestep": 0.0}, "timestep"),
    ({"design": "no_such_design.toml"}, "design"),
    ({"design": 3}, "design"),
    ({"path": "no_such_path.toml"}, "path"),
    ({"actuator": "coils"}, "actuator"),
    ({"actuator": object()}, "actuator"),
    ({"shape_samples": 1}, "shape_samples"),
    ({"initial_exposed": 0.05}, "initial_exposed"),
    ({"max_field": 0.0}, "max_field"),
    ({"max_field": 11.0}, "max_field"),
    ({"max_field_rate": float("inf")}, "max_field_rate"),
    ({"field_error": 2.0}, "field_error"),
    ({"max_time": -1.0}, "max_time"),
    ({"max_time": 1e9}, "max_time"),
    ({"to_branch": "tube"}, "to_branch"),
    ({"reward": {"ftl": 1.0}}, "reward"),
    ({"native": "yes"}, "native"),
    ({"record_dir": DEFAULT_DESIGN}, "record_dir"),
    ({"render_mode": "human"}, "render_mode"),
])
def test_bad_constructor_input_names_the_argument(kwargs, key):
    with pytest.raises(InputError) as info:
        NavigationEnv(**kwargs)
    assert info.value.source == "NavigationEnv" and info.value.key == key


def test_bad_reward_weights_and_actions_are_refused():
    with pytest.raises(InputError, match="ftl"):
        RewardWeights(ftl=-1.0)
    env = NavigationEnv()
    with pytest.raises(InputError, match="reset"):
        env.step(PUSH)
    env.reset()
    for bad in ([0.0, 0.0, 0.0], [0.0, 0.0, float("nan"), 0.0]):
        with pytest.raises(InputError, match="action"):
            env.step(np.array(bad))
    with pytest.raises(InputError, match="episode_toml"):
        env.episode_toml()  # no step yet


def test_without_gymnasium_the_import_says_which_extra_to_install():
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "try:\n    import tentacle_sim.env\nexcept ModuleNotFoundError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    assert 'pip install "tentacle_sim[rl]"' in out
