"""`NavigationEnv`: deploy a tentacle through its introducer along a path, steering it with the field
of coils or with robot-held permanent magnets (EPMs).

The environment is the replay of `tentacle_sim.runs.replay` driven one control interval at a time:
the chain of `build_scenario_chain`, the `Introducer` following the insertion keyframes, the m x B
load (the native plugin, or `MagneticWrench`), and the replay's metric functions for the FTL
error and the contacts (`tentacle_sim.chain.metrics`). Every action appends one field keyframe (or
one ``[[field.dipole]]`` keyframe per EPM) and one insertion keyframe, all interpolated linearly
over the next interval, so the episode *is* a scenario file:
`episode_toml()` (or ``record_dir``) writes it, and ``tentacle-sim replay`` reproduces the episode
step for step (docs/env.md).
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from tentacle_sim.chain.insertion import InsertionSchedule, Introducer
from tentacle_sim.chain.metrics import centreline_at, contact_force, ftl_error, quat_of_matrix
from tentacle_sim.chain.simulator import Simulator
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.errors import InputError, SimulationDiverged
from tentacle_sim.geometry.path import DesiredPath
from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.magnetics.sources import MAX_RELATIVE_ERROR, MAX_SEED, RELATIVE_ERROR_LIMIT, FieldError
from tentacle_sim.runs.replay import build_scenario_chain
from tentacle_sim.scenario.model import MAX_STEPS
from tentacle_sim.scenario.reader import parse_scenario

from tentacle_sim.env.actuators import ENV_SOURCE, make_actuator, window
from tentacle_sim.env.epm_actuator import DEFAULT_EPM_MIN_DISTANCE, DEFAULT_EPM_SPEED, DEFAULT_EPM_TURN_RATE, \
    make_epm_actuator
from tentacle_sim.env.pose_controls import PoseControls
from tentacle_sim.env.episode import episode_toml, resolve_inputs, scenario_table, write_new_file
from tentacle_sim.env.reward import RewardWeights, step_reward
from tentacle_sim.env.wall import WallState

__all__ = ["NavigationEnv", "MAX_INSERTION_SPEED", "MAX_SHAPE_SAMPLES", "CONTACT_FORCE_BOUND", "CLEARANCE_SPACING"]

MAX_INSERTION_SPEED = 1.0
"""Largest `max_speed` [m/s]: catheters are pushed at mm/s; a metre a second is a unit mistake."""

MAX_SHAPE_SAMPLES = 1000
"""Most points of the observed shape."""

CONTACT_FORCE_BOUND = 1.0
"""Upper bound of the observed contact force [N] (values beyond are clipped): the shipped tentacles
weigh about a gram and press on walls with millinewtons."""

CLEARANCE_SPACING = 5e-4
"""Spacing of the centreline points an EPM keeps its minimum distance from [m]: between two of
them the body can be at most spacing^2 / (8 d) closer (0.6 um at d = 50 mm)."""

_GOAL_SLACK = 1e-12  # [m]

_DEFAULTS = {"timestep": 5e-3, "control_interval": 0.02, "initial_exposed": 2e-3, "max_field": 0.02,
             "max_field_rate": 0.05, "max_speed": 5e-3}


def _number(value, key: str, expected: str, ok) -> float:
    """`value` as a float when `ok(value)` holds, else `InputError` naming the constructor argument."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
        raise InputError(ENV_SOURCE, key, expected, value)
    return float(value)


class NavigationEnv(gym.Env):
    """Follow-the-leader navigation of a magnetic tentacle (docs/env.md has the spaces and numbers).

    Action, a `Box` of 4 in SI units: ``[dBx, dBy, dBz, v]``, the field change over one control
    interval [T] (each within +-``max_field_rate * control_interval``) and the insertion speed
    [m/s] (within +-``max_speed``; negative retracts). Actions outside the box are clipped; the
    field stays within |B| <= ``max_field``, the deployed length within [``initial_exposed``, goal].
    With ``actuator="epm"`` a `Box` of 6k + 1: per EPM its move [m] and its moment's rotation
    vector [rad] over the interval, then v (`tentacle_sim.env.epm_actuator.EpmActuator`).

    Observation, a `Dict` of float64 `Box` es (world frame, SI units, clipped to their bounds):
    ``tip_position`` (3,) [m]; ``tip_quaternion`` (4,) (w, x, y, z) of the tip's frame;
    ``shape`` (``shape_samples``, 3) [m], the exposed centreline at equal arc steps from the
    introducer exit to the tip; ``exposed_length`` (1,) [m]; ``field`` (3,) [T], the commanded
    field (with ``actuator="epm"`` instead ``epm_position`` (k, 3) [m] and ``epm_direction`` (k, 3));
    ``contact_force`` (1,) [N], the total normal contact force; ``in_contact`` (1,) 0 or 1;
    and with a lumen ``clearance`` (1,) [m], the smallest distance from the body surface to the wall.

    Reward: `tentacle_sim.env.reward` (progress against FTL error and contact, per second).
    The episode terminates when the deployed length reaches the goal (the path's length, at most
    the tentacle's) or the simulation diverges, and is truncated at ``max_time``. ``info`` carries
    ``time`` [s], ``ftl_error`` [m], ``exposed_length`` [m], ``contact_force`` [N],
    ``reward_terms``, and ``episode_file`` once an episode was written.

    Args:
        design: Design file, or a `Design`; default the shipped ``two_segment_unreinforced``.
        path: Path file (`tentacle-sim plan` reads the same), or a `DesiredPath`; default the
            shipped ``j_curve`` (with `lumen` and no path: the route through the lumen).
        lumen: Lumen file (models/anatomy/): the wall is in the model, the observation gains
            ``clearance``, and contact forces enter the reward.
        to_branch, target: The route's destination in a branched lumen (`anatomy.route`).
        actuator: ``"field"`` (a homogeneous field from coils), ``"epm"`` (robot-held permanent
            magnets: docs/env.md, "EPM actuator"), or an object with the
            `tentacle_sim.env.actuators.Actuator` methods.
        timestep: Simulation step [s] (default 5 ms, as `plan` writes).
        control_interval: Time between actions [s], a whole number of timesteps (default 20 ms).
        initial_exposed: Length out of the introducer at reset [m] (default 2 mm).
        max_field: Largest |B| [T] (default 20 mT). max_field_rate: Largest dB/dt per component
            [T/s] (default 50 mT/s). max_speed: Largest insertion speed [m/s] (default 5 mm/s).
        max_time: Episode length before truncation [s] (default twice the time to reach the goal at
            ``max_speed``, plus a second).
        shape_samples: Points of the observed shape (default 16).
        reward: `RewardWeights` (default weights there).
        field_error: Relative out-of-plane field error in [0, 1] (`FieldError`); each episode draws
            its direction from the environment's seed (default 0: none; must be 0 with EPMs).
        gravity: Whether gravity acts (default True).
        native: m x B in the native MuJoCo plugin; None (default): where the plugin loads.
        record_dir: Folder each finished episode is written to as ``episode_NNNNN.toml``; None
            (default): none written (`episode_toml` and `write_episode` still give them).
        render_mode: None (the only mode; recordings come from replaying an episode file).
        epm_count: EPMs with ``actuator="epm"``, 1 or 2 (default 1). The other ``epm_*`` keywords
            are `epm_actuator.make_epm_actuator`'s: ``epm_moment`` [A m^2] (default a 50 mm N52
            cube, 145), ``epm_start`` (k rows ``[x, y, z, ux, uy, uz]``; default the planner's start),
            ``epm_workspace`` ((lower, upper) corners [m]; default the base +- 0.3 m),
            ``epm_min_distance`` [m] (0.05), ``epm_speed`` [m/s] (0.05), ``epm_turn_rate`` [rad/s] (1).

    Attributes:
        inputs: The resolved design, path and lumen (`tentacle_sim.env.episode.EnvInputs`).
        scenario: The scenario the chain was built from (the episode's, less its keyframes).
        chain: The compiled chain; `sim` its `Simulator` in the current episode.
        native: Whether the m x B load runs in the native plugin.
        goal: The deployed length that ends an episode [m].
        tips: The tip [m] at reset and after every step of the current episode, (3,) each.
        episode_file: The last episode file written to `record_dir`, or None.
    """

    metadata = {"render_modes": []}

    def __init__(self, design=None, path=None, *, lumen=None, to_branch: str | None = None, target=None,
                 actuator="field", timestep: float = _DEFAULTS["timestep"],
                 control_interval: float = _DEFAULTS["control_interval"],
                 initial_exposed: float = _DEFAULTS["initial_exposed"], max_field: float = _DEFAULTS["max_field"],
                 max_field_rate: float = _DEFAULTS["max_field_rate"], max_speed: float = _DEFAULTS["max_speed"],
                 max_time: float | None = None, shape_samples: int = 16, reward: RewardWeights | None = None,
                 field_error: float = 0.0, gravity: bool = True, native: bool | None = None,
                 record_dir: str | os.PathLike | None = None, render_mode: str | None = None,
                 epm_count: int = 1, epm_moment: float | None = None, epm_start=None, epm_workspace=None,
                 epm_min_distance: float = DEFAULT_EPM_MIN_DISTANCE, epm_speed: float = DEFAULT_EPM_SPEED,
                 epm_turn_rate: float = DEFAULT_EPM_TURN_RATE):
        if render_mode is not None:
            raise InputError(ENV_SOURCE, "render_mode", "None (replay an episode file for pictures)", render_mode)
        self.timestep = _number(timestep, "timestep", "a positive timestep [s]", lambda v: v > 0)
        self.control_interval = _number(control_interval, "control_interval",
                                        f"a whole number of timesteps of {self.timestep:g} s [s]",
                                        lambda v: v >= self.timestep and _whole(v / self.timestep))
        self.substeps = int(round(self.control_interval / self.timestep))
        self.max_speed = _number(max_speed, "max_speed", f"a speed in (0, {MAX_INSERTION_SPEED:g}] m/s",
                                 lambda v: 0 < v <= MAX_INSERTION_SPEED)
        self.field_error = _number(field_error, "field_error", RELATIVE_ERROR_LIMIT,
                                   lambda v: 0 <= v <= MAX_RELATIVE_ERROR)
        if isinstance(shape_samples, bool) or not isinstance(shape_samples, int) \
                or not 2 <= shape_samples <= MAX_SHAPE_SAMPLES:
            raise InputError(ENV_SOURCE, "shape_samples", f"an integer in [2, {MAX_SHAPE_SAMPLES}]", shape_samples)
        self.shape_samples = shape_samples
        if reward is not None and not isinstance(reward, RewardWeights):
            raise InputError(ENV_SOURCE, "reward", "a RewardWeights", f"<a {type(reward).__name__}>")
        self.weights = reward or RewardWeights()
        if not isinstance(gravity, bool):
            raise InputError(ENV_SOURCE, "gravity", "True or False", gravity)
        self.inputs = resolve_inputs(design, path, lumen=lumen, to_branch=to_branch, target=target)
        self.length = float(self.inputs.design.total_length)
        self.goal = min(self.inputs.path.length, self.length)
        self.initial_exposed = _number(initial_exposed, "initial_exposed",
                                       f"an exposed length in (0, {self.goal:g}] m (the goal)",
                                       lambda v: 0 < v <= self.goal)
        if max_time is None:
            max_time = 2.0 * (self.goal - self.initial_exposed) / self.max_speed + 1.0
        self.max_time = _number(max_time, "max_time",
                                f"a positive duration of at most {MAX_STEPS:.0e} timesteps [s]",
                                lambda v: 0 < v and v / self.timestep <= MAX_STEPS)
        self.max_steps = max(1, math.ceil(self.max_time / self.control_interval - 1e-9))
        if isinstance(actuator, str) and actuator == "epm":
            if self.field_error:
                raise InputError(ENV_SOURCE, "field_error", "0 with actuator=\"epm\" (the error model is a coil "
                                 "system's; docs/env.md)", self.field_error)
            self.actuator = make_epm_actuator(
                self.inputs, control_interval=self.control_interval, initial_exposed=self.initial_exposed,
                goal=self.goal, count=epm_count, moment=epm_moment, start=epm_start, workspace=epm_workspace,
                min_distance=epm_min_distance, max_speed=epm_speed, max_turn_rate=epm_turn_rate)
        else:
            self.actuator = make_actuator(actuator, max_field=max_field, max_rate=max_field_rate,
                                          control_interval=self.control_interval)
        self.actuator.reset(FieldError())
        if record_dir is not None and (not isinstance(record_dir, (str, os.PathLike))
                                       or (Path(record_dir).exists() and not Path(record_dir).is_dir())):
            raise InputError(ENV_SOURCE, "record_dir", "a folder (str or Path; created when missing)", str(record_dir))
        self.record_dir = None if record_dir is None else Path(record_dir)
        self.simulation = {"timestep": self.timestep, "record_interval": self.control_interval, "gravity": gravity}
        self.scenario = self._parse(self._table(duration=self.max_steps * self.control_interval))
        self.native = self._build(native)
        self.introducer = Introducer(self.chain, self.scenario.insertion)
        self.path_curve = DesiredPath.from_points(self.scenario.desired_path)  # the replay's ftl.error path
        self.wall = None if self.scenario.lumen is None else WallState(self.chain, self.scenario.lumen)
        self._axis = quat_to_matrix(self.chain.design.base_quaternion)[:, 2]
        self.action_space = spaces.Box(np.append(self.actuator.action_low, -self.max_speed),
                                       np.append(self.actuator.action_high, self.max_speed), dtype=np.float64)
        self.observation_space = spaces.Dict(self._observation_bounds())
        self._clipped = [k for k in ("tip_position", "shape", "contact_force", "clearance", *self.actuator.observation_space())
                         if k in self.observation_space.spaces]
        self._episode, self._written, self._diverged = 0, True, None
        self._k, self._obs, self.episode_file = 0, None, None

    # -- construction ------------------------------------------------------------------------------

    def _table(self, *, duration: float, out: Path | None = None, final_tip=None, header: str = "") -> dict:
        keys = self.actuator.field_table()  # at construction: the actuator's state at t = 0
        insertion = list(zip(self._times, self._lengths)) if self._started() else [(0.0, self.initial_exposed)]
        return scenario_table(self.inputs, name=f"navigation_episode_{getattr(self, '_episode', 0)}",
                              description=header, simulation={**self.simulation, "duration": round(duration, 9)},
                              field=keys, insertion=insertion, goal=self.goal, out=out, final_tip=final_tip)

    def _started(self) -> bool:
        return getattr(self, "_times", None) is not None

    def _parse(self, table: dict):
        """The scenario of `table` through the scenario reader: the chain, path and lumen exactly as
        `tentacle-sim replay` will read them back."""
        try:
            return parse_scenario(table, Path(ENV_SOURCE + ".toml"))
        except InputError as exc:
            if exc.source == ENV_SOURCE + ".toml":  # a value this class put in the table: name the argument
                raise InputError(ENV_SOURCE, exc.key, exc.expected, exc.found) from None
            raise

    def _build(self, native: bool | None) -> bool:
        """Compile the chain, with the plugin when asked (None: where it loads); whether it has it."""
        if native is not None and not isinstance(native, bool):
            raise InputError(ENV_SOURCE, "native", "True, False or None", native)
        if native is not False:
            from tentacle_sim.native.build import plugin_unavailable_reason

            reason = plugin_unavailable_reason()
            if reason is None:
                self.chain = build_scenario_chain(self.scenario, native=True)
                return True
            if native:
                raise InputError(ENV_SOURCE, "native", "None or False (the native plugin is unavailable)",
                                 f"<{reason}>")
            warnings.warn(f"tentacle_sim.env: {reason}; using the numpy m x B path", RuntimeWarning, stacklevel=3)
        self.chain = build_scenario_chain(self.scenario, native=False)
        return False

    def _observation_bounds(self) -> dict:
        centre = np.asarray(self.chain.design.base_position, float)
        reach = 2.0 * self.length  # the carriage is within L of the exit, every body point within L of it
        box = {"tip_position": (centre - reach, centre + reach, (3,)), "tip_quaternion": (-1.0, 1.0, (4,)),
               "shape": (np.tile(centre - reach, (self.shape_samples, 1)),
                         np.tile(centre + reach, (self.shape_samples, 1)), (self.shape_samples, 3)),
               "exposed_length": (0.0, self.length, (1,))}
        box.update(self.actuator.observation_space())
        box["contact_force"] = (0.0, CONTACT_FORCE_BOUND, (1,))
        box["in_contact"] = (0.0, 1.0, (1,))
        if self.scenario.lumen is not None:
            box["clearance"] = (-self.length, self.length, (1,))
        return {k: spaces.Box(np.broadcast_to(lo, shape).astype(np.float64), np.broadcast_to(hi, shape).astype(np.float64),
                              shape, dtype=np.float64) for k, (lo, hi, shape) in box.items()}

    # -- episodes ----------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode: `initial_exposed` out, no field, at rest; returns (observation, info).
        The seed (gymnasium's) draws the episode's field-error direction; `options` are not used."""
        super().reset(seed=seed)
        if not self._written and self.record_dir is not None:
            self._record()  # an episode cut short by a reset is an episode too
        self._episode += 1
        error_seed = int(self.np_random.integers(0, MAX_SEED, dtype=np.int64))
        self.actuator.reset(FieldError(relative=self.field_error, seed=error_seed))
        self._times, self._lengths = [0.0], [self.initial_exposed]
        self.introducer.schedule = InsertionSchedule(self._times, self._lengths)
        field = self.actuator.applied_field()
        if self.native and len(self.actuator.external):  # the magnets' poses too, one interval at a time
            self._loader = PoseControls(self.chain.model, field, self.actuator.external)
            self.sim = Simulator(self.chain, [], [self.introducer, self._loader])
        elif self.native:  # the load is inside mj_step; a hook writes B(t) into the plugin's controls
            from tentacle_sim.chain.native_wrench import PluginField

            self._loader = PluginField(self.chain.model, field, self.actuator.external)
            self.sim = Simulator(self.chain, [], [self.introducer, self._loader])
        else:
            self._loader = MagneticWrench(self.chain, field, self.actuator.external)
            self.sim = Simulator(self.chain, [self._loader], [self.introducer])
        self.introducer.before_step(self.sim.data, 0.0)  # as the replay starts: the carriage placed
        mujoco.mj_forward(self.chain.model, self.sim.data)
        self._k, self._written, self._diverged, self._return = 0, False, None, 0.0
        self.tips = [self._measure(0.0)["tip"]]
        return self._observe(), self._info(0.0, {})

    def step(self, action):
        """Apply `action` over one control interval; (observation, reward, terminated, truncated, info)."""
        if self._obs is None:
            raise InputError(ENV_SOURCE, "step", "reset() before the first step", "<no episode>")
        if self._diverged is not None:
            raise SimulationDiverged(f"{self._diverged}; reset() the environment")
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise InputError(ENV_SOURCE, "action", f"{self.action_space.shape[0]} finite numbers "
                             f"[{', '.join(self.actuator.action_labels)}, v m/s]", np.asarray(action).tolist())
        a = np.clip(a, self.action_space.low, self.action_space.high)
        t_now = self._times[-1]
        t_next = round((self._k + 1) * self.control_interval, 9)
        dt = t_next - t_now
        self.actuator.command(a[:-1], t_next, self._tentacle)
        s_now = self._lengths[-1]
        s_next = float(np.clip(s_now + a[-1] * dt, self.initial_exposed, self.goal))
        if s_next > self.goal - _GOAL_SLACK:  # arrived, up to the rounding of summed steps
            s_next = self.goal
        self._times.append(t_next)
        self._lengths.append(s_next)
        self.introducer.schedule = InsertionSchedule(*window(self._times, self._lengths))
        self._loader.field = self.actuator.applied_field()  # the keyframes so far, the next one included
        if len(self.actuator.external) and self.native:
            self._loader.plan(self.actuator.external, float(self.sim.data.time), self.substeps)
        elif len(self.actuator.external):
            self._loader.external = self.actuator.external
        self._k += 1
        try:
            self.sim.step(self.substeps)
        except SimulationDiverged as exc:
            self._diverged = str(exc)
            reward = -self.weights.divergence
            self._return += reward
            self._finish()
            info = {**self._info(t_next, {"divergence": reward}), "diverged": self._diverged}
            if self.episode_file is not None:
                info["episode_file"] = str(self.episode_file)
            return self._copy(self._obs), reward, True, False, info
        m = self._measure(t_next)
        self.tips.append(m["tip"])
        reward, terms = step_reward(self.weights, s_next - s_now, m["ftl"], m["force"], dt)
        self._return += reward
        terminated = s_next >= self.goal
        truncated = not terminated and self._k >= self.max_steps
        obs = self._observe()
        info = self._info(t_next, terms)
        if terminated or truncated:
            self._finish()
            if self.episode_file is not None:
                info["episode_file"] = str(self.episode_file)
        return obs, float(reward), bool(terminated), bool(truncated), info

    def close(self):
        if not self._written and self.record_dir is not None and self._obs is not None:
            self._record()
        super().close()

    # -- measurements ------------------------------------------------------------------------------

    def _measure(self, t: float) -> dict:
        """Tip, FTL error, contact force (and the lumen's clearance) now, with the replay's metric
        functions on the replay's path polyline (kinematics recomputed, as before a replay frame)."""
        chain, data = self.chain, self.sim.data
        mujoco.mj_kinematics(chain.model, data)
        exposed = self._exposed()
        m = {"tip": data.site("tip").xpos.copy(), "exposed": exposed,
             "ftl": ftl_error(chain, data, self.path_curve, exposed),
             "force": float(contact_force(chain.model, data))}
        if self.wall is not None:
            m["clearance"], m["in_contact"] = self.wall.state(data, exposed)
        else:
            m["in_contact"] = float(m["force"] > 0.0)
        self._measured = m
        return m

    def _observe(self) -> dict:
        data, chain, m = self.sim.data, self.chain, self._measured
        sigma = np.linspace(0.0, m["exposed"], self.shape_samples)
        obs = {"tip_position": m["tip"].copy(), "tip_quaternion": quat_of_matrix(data.site("tip").xmat.reshape(3, 3)),
               "shape": centreline_at(chain, data, self.length - m["exposed"] + sigma),
               "exposed_length": np.array([m["exposed"]])}
        obs.update(self.actuator.observe())
        obs["contact_force"] = np.array([m["force"]])
        obs["in_contact"] = np.array([m["in_contact"]])
        if self.wall is not None:
            obs["clearance"] = np.array([m["clearance"]])
        for k in self._clipped:  # the others stay inside their boxes by construction
            box = self.observation_space.spaces[k]
            np.clip(obs[k], box.low, box.high, out=obs[k])
        self._obs = obs
        return self._copy(obs)

    def _tentacle(self) -> np.ndarray:
        """The exposed centreline now, points at most `CLEARANCE_SPACING` apart from the exit to the tip [m]."""
        exposed = self._measured["exposed"]
        sigma = np.linspace(0.0, exposed, max(2, math.ceil(exposed / CLEARANCE_SPACING) + 1))
        return centreline_at(self.chain, self.sim.data, self.length - exposed + sigma)

    def _exposed(self) -> float:
        """Length out of the introducer [m], read off the carriage as the FTL metric reads it."""
        chain = self.chain
        offset = float((self.sim.data.mocap_pos[chain.carriage_mocap] - chain.design.base_position) @ self._axis)
        return min(max(self.length + offset, 0.0), self.length)

    @staticmethod
    def _copy(obs: dict) -> dict:
        return {k: v.copy() for k, v in obs.items()}

    def _info(self, t: float, terms: dict) -> dict:
        m = self._measured
        return {"time": float(t), "ftl_error": m["ftl"], "exposed_length": m["exposed"],
                "contact_force": m["force"], "reward_terms": dict(terms)}

    # -- the episode as a scenario file ------------------------------------------------------------

    def episode_toml(self, out: str | os.PathLike | None = None) -> str:
        """The episode so far as a scenario file's text (file references relative to `out`, or
        absolute); ``tentacle-sim replay`` of it reproduces every step's tip to `TIP_TOLERANCE`."""
        if not self._started() or self._k == 0:
            raise InputError(ENV_SOURCE, "episode_toml", "an episode with at least one step", "<no steps yet>")
        diverged = self._diverged is not None
        header = (f"Recorded by tentacle_sim.env.NavigationEnv: episode {self._episode}, {self._k} steps of "
                  f"{self.control_interval:g} s, return {self._return:.6g}"
                  + (", diverged" if diverged else "") + ".\n"
                  + ("Replay it with `tentacle-sim replay FILE` (it diverged in the last step: no expectations)."
                     if diverged else "Replay it with `tentacle-sim replay FILE`; the [[expect]] tables hold the "
                     "final tip where the environment left it."))
        return episode_toml(self._table(duration=self._k * self.control_interval,
                                        out=None if out is None else Path(out),
                                        final_tip=None if diverged else self.tips[-1],
                                        header=header.splitlines()[0]), header)

    def write_episode(self, path: str | os.PathLike) -> Path:
        """Write `episode_toml` to `path` (replaced if it exists; never the design, path or lumen file)."""
        path = Path(path)
        inputs = [p for p in (self.inputs.design_file, self.inputs.lumen_file, Path(self.inputs.path.source or "-"))
                  if p is not None and p.exists()]
        if path.exists() and any(os.path.samefile(path, p) for p in inputs):
            raise InputError(ENV_SOURCE, "write_episode", "an output path other than an input file", str(path))
        text = self.episode_toml(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
        return path

    def _finish(self) -> None:
        if self.record_dir is not None and not self._written:
            self._record()

    def _record(self) -> None:
        if self._k == 0:
            return
        self.episode_file = write_new_file(self.record_dir, "episode", self.episode_toml(self.record_dir / "x.toml"))
        self._written = True


def _whole(x: float) -> bool:
    return abs(x - round(x)) <= 1e-6 * max(1.0, x)
