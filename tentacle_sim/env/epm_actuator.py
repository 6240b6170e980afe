"""The robot-held permanent magnet actuator of `NavigationEnv` (``actuator="epm"``; docs/env.md).

Each EPM is the planner's pose model (`tentacle_sim.planning.epm`, docs/epm.md): a point dipole of
fixed moment magnitude M at centre p with moment direction u. Per control interval dt the agent
moves every EPM by dp [m] and turns its moment by a rotation vector w [rad] (u' = R(w) u), within
the planner's default limits: |dp| <= ``max_speed`` dt (0.05 m/s) and |w| <= ``max_turn_rate`` dt
(1 rad/s), the centre inside the ``workspace`` box (0.3 m around the design's base) and at least
``min_distance`` (0.05 m) from the exposed tentacle.

Keyframes ``[t, x, y, z, mx, my, mz]`` (one ``[[field.dipole]]`` table per EPM) are interpolated
linearly, as `magnetics.external.ExternalMagnet` does, so every simulation step of the interval
feels the field `tentacle-sim replay` computes from the written file. PCHIP, which the planner
writes, would let the next keyframe change the interval already run. A linear blend of moments
turned by w shrinks |m| between keyframes by at most cos(|w|/2) (5e-5 at the default limits).
"""

from __future__ import annotations

import math

import numpy as np

from tentacle_sim.commands.plan_epm import DEFAULT_EPM_SPEED, DEFAULT_EPM_TURN_RATE
from tentacle_sim.design.limits import MAX_POSITION
from tentacle_sim.errors import InputError
from tentacle_sim.magnetics.external import MAX_DIPOLE_MOMENT, ExternalMagnet, ExternalMagnets
from tentacle_sim.magnetics.sequences import KeyframeField
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.planning.epm import cube_moment

from tentacle_sim.env.actuators import ENV_SOURCE, window

__all__ = ["EpmActuator", "make_epm_actuator", "DEFAULT_EPM_MIN_DISTANCE", "DEFAULT_EPM_GRADE", "DEFAULT_EPM_EDGE",
           "MAX_EPMS", "rotate", "keep_clear"]

DEFAULT_EPM_MIN_DISTANCE = 0.05
"""Least distance of an EPM's centre from the exposed tentacle [m] (the planner's ``--epm-min-distance``)."""

DEFAULT_EPM_GRADE, DEFAULT_EPM_EDGE = "N52", 0.05
"""The default EPM: a 50 mm N52 cube (145 A m^2), as the planner's."""

MAX_EPMS = 2
"""Most EPMs (one or two robot arms)."""

_PUSHES = 20  # radial push-outs tried before an EPM holds its pose
_SLACK = 1e-12  # relative: a pushed-out centre lands this far outside the minimum distance


def rotate(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Unit vector `u` turned by the rotation vector `w` [rad] (Rodrigues), renormalized."""
    angle = float(np.linalg.norm(w))
    if angle == 0.0:
        return np.array(u, dtype=float)
    k = w / angle
    v = u * math.cos(angle) + np.cross(k, u) * math.sin(angle) + k * (k @ u) * (1.0 - math.cos(angle))
    return v / np.linalg.norm(v)


def keep_clear(previous: np.ndarray, wanted: np.ndarray, points: np.ndarray, min_distance: float,
               lo: np.ndarray, hi: np.ndarray, reach: float) -> np.ndarray:
    """Where an EPM goes when asked for `wanted` from `previous` [m] (docs/env.md, "EPM actuator").

    `wanted` is clipped into the box [`lo`, `hi`]; while it is closer than `min_distance` to a point
    of the tentacle (`points`, (n, 3)) it is pushed radially out from the nearest one onto the
    sphere of that radius, and clipped into the box again. The result is kept if it is also within
    `reach` of `previous` (the travel limit); else the point of the travel ball nearest to it, if
    that one is clear; else `previous`, if it is clear; else the pushed-out point (the tentacle
    itself came closer than the minimum distance to a magnet: the distance wins over the speed).
    """
    q = np.clip(wanted, lo, hi)
    for _ in range(_PUSHES):
        d = np.linalg.norm(points - q, axis=1)
        i = int(np.argmin(d))
        if d[i] >= min_distance:
            break
        away = q - points[i] if d[i] > 0 else previous - points[i]
        norm = float(np.linalg.norm(away))
        away = away / norm if norm > 0 else np.array([1.0, 0.0, 0.0])
        q = np.clip(points[i] + min_distance * (1.0 + _SLACK) * away, lo, hi)

    def clear(p) -> bool:
        return bool(np.min(np.linalg.norm(points - p, axis=1)) >= min_distance)

    step = q - previous
    travel = float(np.linalg.norm(step))
    if travel <= reach and clear(q):
        return q
    if travel > reach:
        shortened = previous + step * (reach / travel)
        if clear(shortened):
            return shortened
    return previous.copy() if clear(previous) else q


class EpmActuator:
    """One or two robot-held permanent magnets (the module docstring has the model and limits).

    Action slice, per EPM: ``[dx, dy, dz, wx, wy, wz]``, the centre's move [m] and the moment's
    rotation vector [rad] over one control interval, world frame, each component within
    +-``max_speed * control_interval`` (resp. +-``max_turn_rate * control_interval``); a move or a
    turn longer than that limit is scaled back onto it, and the centre is then kept in the workspace
    and clear of the tentacle (`keep_clear`). Observation: ``"epm_position"`` (k, 3) [m], within
    the workspace, and ``"epm_direction"`` (k, 3), the unit moment directions.

    Args:
        start_positions, start_directions: The poses at every reset, (k, 3) each [m], [-]
            (`NavigationEnv` gives the planner's default start, `planning.epm_navigation.default_start`).
        moment: Moment magnitude M of every EPM [A m^2], in (0, `MAX_DIPOLE_MOMENT`].
        control_interval: Time between actions [s] > 0.
        workspace: (lower corner, upper corner) of the box every centre stays in [m].
        min_distance: Least distance of every centre from the exposed tentacle [m].
        max_speed: Largest travel of a centre [m/s] > 0.
        max_turn_rate: Largest turn rate of a moment [rad/s] > 0.
    """

    name = "epm"

    def __init__(self, start_positions, start_directions, *, moment: float, control_interval: float,
                 workspace, min_distance: float = DEFAULT_EPM_MIN_DISTANCE, max_speed: float = DEFAULT_EPM_SPEED,
                 max_turn_rate: float = DEFAULT_EPM_TURN_RATE):
        self.moment = _positive(moment, "epm_moment", f"a moment in (0, {MAX_DIPOLE_MOMENT:g}] A m^2",
                                MAX_DIPOLE_MOMENT)
        self.max_speed = _positive(max_speed, "epm_speed", "a positive, finite EPM speed [m/s]")
        self.max_turn_rate = _positive(max_turn_rate, "epm_turn_rate", "a positive, finite turn rate [rad/s]")
        self.min_distance = _positive(min_distance, "epm_min_distance", "a positive, finite distance [m]")
        self.lo, self.hi = (np.array(c, dtype=float).reshape(3) for c in workspace)
        self.start_positions = np.array(start_positions, dtype=float).reshape(-1, 3)
        d = np.array(start_directions, dtype=float).reshape(-1, 3)
        self.start_directions = d / np.linalg.norm(d, axis=1, keepdims=True)
        self.count = len(self.start_positions)
        self.reach = self.max_speed * control_interval
        self.turn = self.max_turn_rate * control_interval
        per = np.array([self.reach] * 3 + [self.turn] * 3)
        self.action_high = np.tile(per, self.count)
        self.action_low = -self.action_high
        self.action_labels = tuple(f"EPM{e + 1} {c}" for e in range(self.count)
                                   for c in ("dx [m]", "dy [m]", "dz [m]", "wx [rad]", "wy [rad]", "wz [rad]"))
        self.names = tuple(f"epm_{e + 1}" for e in range(self.count))
        self._field = KeyframeField([0.0], np.zeros((1, 3)), "linear")  # no homogeneous field
        self.reset(FieldError())

    def reset(self, field_error: FieldError) -> None:
        """Back to the start poses at t = 0 (the field error acts on homogeneous fields only: none here)."""
        self._times: list[float] = [0.0]
        self._positions = [self.start_positions.copy()]
        self._directions = [self.start_directions.copy()]
        self._update()

    def command(self, action: np.ndarray, t_next: float, tentacle=None) -> None:
        """Append the poses reached at `t_next` [s]; `tentacle()` gives the exposed centreline (n, 3) [m]."""
        a = np.asarray(action, float).reshape(self.count, 6)
        points = np.asarray(tentacle(), float).reshape(-1, 3) if tentacle is not None else np.zeros((0, 3))
        positions, directions = [], []
        for e in range(self.count):
            p, u = self._positions[-1][e], self._directions[-1][e]
            dp, w = _onto_ball(a[e, :3], self.reach), _onto_ball(a[e, 3:], self.turn)
            wanted = p + dp
            if len(points):
                positions.append(keep_clear(p, wanted, points, self.min_distance, self.lo, self.hi, self.reach))
            else:
                positions.append(np.clip(wanted, self.lo, self.hi))
            directions.append(rotate(u, w))
        self._times.append(float(t_next))
        self._positions.append(np.array(positions))
        self._directions.append(np.array(directions))
        self._update()

    def _update(self) -> None:
        times, rows = window(self._times, self._positions)
        dirs = window(self._times, self._directions)[1]
        self.external = ExternalMagnets(tuple(
            ExternalMagnet(name, np.array(times), np.array([p[e] for p in rows]),
                           np.array([self.moment * u[e] for u in dirs]), "linear", f"field.dipole[{e}].keyframes")
            for e, name in enumerate(self.names)))

    def applied_field(self) -> KeyframeField:
        return self._field

    def observation_space(self) -> dict:
        return {"epm_position": (np.tile(self.lo, (self.count, 1)), np.tile(self.hi, (self.count, 1)), (self.count, 3)),
                "epm_direction": (-1.0, 1.0, (self.count, 3))}

    def observe(self) -> dict[str, np.ndarray]:
        return {"epm_position": self._positions[-1].copy(), "epm_direction": self._directions[-1].copy()}

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres [m] and unit moment directions at every keyframe so far, (n, k, 3) each."""
        return np.array(self._positions), np.array(self._directions)

    def field_table(self) -> dict:
        return {"dipole": [{"name": name, "interpolation": "linear",
                            "keyframes": [[t, *map(float, p[e]), *map(float, self.moment * u[e])]
                                          for t, p, u in zip(self._times, self._positions, self._directions)]}
                           for e, name in enumerate(self.names)]}


def make_epm_actuator(inputs, *, control_interval: float, initial_exposed: float, goal: float, count=1,
                      moment=None, start=None, workspace=None, min_distance=DEFAULT_EPM_MIN_DISTANCE,
                      max_speed=DEFAULT_EPM_SPEED, max_turn_rate=DEFAULT_EPM_TURN_RATE) -> EpmActuator:
    """The `EpmActuator` of a `NavigationEnv` built from `inputs` (`episode.EnvInputs`), its options
    checked (`InputError` naming the constructor argument) and its defaults the planner's.

    Args:
        count: EPMs, 1 or 2 (`epm_count`).
        moment: M [A m^2]; None: a 50 mm N52 cube (`planning.epm.cube_moment`).
        start: (k, 6) rows ``[x, y, z, ux, uy, uz]`` [m, -] of the poses at reset; None: the
            planner's default start (beside the path's end, 3 mT there along its end tangent).
        workspace: (lower, upper) corners [m]; None: 0.3 m around the design's base.
        min_distance, max_speed, max_turn_rate: As `EpmActuator`.
        control_interval, initial_exposed, goal: The environment's [s], [m], [m].
    """
    from tentacle_sim.geometry.rotations import quat_to_matrix
    from tentacle_sim.planning.epm_navigation import default_start, default_workspace
    from tentacle_sim.planning.epm_results import EpmSettings

    if isinstance(count, bool) or count not in range(1, MAX_EPMS + 1):
        raise InputError(ENV_SOURCE, "epm_count", f"1 or {MAX_EPMS} EPMs", count)
    moment = _positive(cube_moment(DEFAULT_EPM_GRADE, DEFAULT_EPM_EDGE) if moment is None else moment, "epm_moment",
                       f"a moment in (0, {MAX_DIPOLE_MOMENT:g}] A m^2 (a 50 mm N52 cube is 145)", MAX_DIPOLE_MOMENT)
    design = inputs.design
    radius = 0.5 * max(s.diameter for s in design.segments)
    min_distance = _positive(min_distance, "epm_min_distance", f"a distance above the tentacle's radius {radius:g} m")
    if not min_distance > radius:
        raise InputError(ENV_SOURCE, "epm_min_distance", f"a distance above the tentacle's radius {radius:g} m",
                         min_distance)
    if workspace is None:
        lo, hi = default_workspace(design)
    else:
        box = np.asarray(workspace, dtype=float) if _numeric(workspace) else np.zeros(0)
        if box.size != 6 or not np.all(np.isfinite(box)) or np.any(np.abs(box) > MAX_POSITION) \
                or not np.all(box.reshape(2, 3)[1] > box.reshape(2, 3)[0]):
            raise InputError(ENV_SOURCE, "epm_workspace", f"two corners (lower, upper) with upper > lower, within "
                             f"{MAX_POSITION:g} m [m]", np.asarray(workspace, dtype=object).tolist())
        lo, hi = box.reshape(2, 3)
    axis = quat_to_matrix(design.base_quaternion)[:, 2]
    reset_body = np.asarray(design.base_position, float) + np.linspace(0.0, initial_exposed, 9)[:, None] * axis
    if start is None:
        settings = EpmSettings(moment=moment, min_distance=min_distance, workspace=(lo, hi))
        lumen = None
        if inputs.lumen_file is not None:  # as the planner's start: outside the wall by the distance too
            from tentacle_sim.anatomy.reader import load_lumen

            lumen = load_lumen(inputs.lumen_file)
        poses = default_start(inputs.path, goal, count, settings, lumen=lumen)
        positions, directions = poses.positions, poses.directions
    else:
        rows = np.asarray(start, dtype=float) if _numeric(start) else np.zeros(0)
        if rows.size != 6 * count or not np.all(np.isfinite(rows)) \
                or np.any(np.linalg.norm(rows.reshape(-1, 6)[:, 3:], axis=1) == 0):
            raise InputError(ENV_SOURCE, "epm_start", f"{count} rows [x, y, z, ux, uy, uz] (finite, u non-zero)",
                             np.asarray(start, dtype=object).tolist())
        positions, directions = rows.reshape(-1, 6)[:, :3], rows.reshape(-1, 6)[:, 3:]
    for e, p in enumerate(positions):
        if np.any(p < lo) or np.any(p > hi) or np.min(np.linalg.norm(reset_body - p, axis=1)) < min_distance:
            key = "epm_start" if start is not None else "epm_workspace"  # the default start found no room
            raise InputError(ENV_SOURCE, key, f"centres inside the workspace {lo.tolist()}-{hi.tolist()} m "
                             f"and at least {min_distance:g} m from the tentacle at reset", p.tolist())
    return EpmActuator(positions, directions, moment=moment, control_interval=control_interval, workspace=(lo, hi),
                       min_distance=min_distance, max_speed=max_speed, max_turn_rate=max_turn_rate)


def _numeric(value) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _onto_ball(v: np.ndarray, radius: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (radius / n) if n > radius else np.array(v, dtype=float)


def _positive(value, key: str, expected: str, top: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0.0 < value <= top) \
            or not math.isfinite(value):
        raise InputError(ENV_SOURCE, key, expected, value)
    return float(value)
