"""Scenario files (TOML) -> a validated, frozen `Scenario` (`tentacle_sim.scenario.model`). SI units; angles only in ``*_deg`` keys.

A scenario names a design (a file relative to the scenario, or an inline ``[design]`` table), the
simulation settings, the field sequence B(t) and its seeded errors, an optional insertion schedule,
obstacles, a desired tip path and expectations on the recorded metrics. Every bad value raises
`InputError` naming the file and the dotted key (``field.keyframes[2][0]``).

Schema (every key other than those marked *required* is optional)::

    [scenario]
    name = "fig7"                 # default: the file stem
    description = "..."
    design = "../designs/x.toml"  # a design file, relative to this file; or an inline [design]
                                  # table with the design-file keys ([design.tentacle],
                                  # [[design.segment]], [[design.magnet]], [design.elastomer])
    [simulation]
    duration = 4.0                # required [s] > 0
    timestep = 1e-3               # [s], 0 < timestep <= duration
    record_interval = 0.01        # [s] >= timestep (default max(0.01, timestep))
    gravity = true
    magnet_interaction = true     # dipole-dipole forces between the rigid magnets; default: the design's
    base_position = [0, 0, 0]     # [m]; default: the design's
    base_euler_deg = [180, 0, 0]  # intrinsic x-y-z [deg]; default: the design's
    link_length = 1e-3            # [m] > 0, <= the tentacle's length; default: the design's
    links_per_twist = 1           # integer in [1, 1000]: one twist hinge per this many links
                                  # (builder.twist_hinges; cheaper for many links, docs/performance.md)
    [field]                       # missing: no field
    interpolation = "linear"      # "step" | "linear" | "cubic" (PCHIP, see field_sequence)
    keyframes = [[0.0, 0, 0, 0], [1.0, 0.02, 0, 0]]   # rows [t s, Bx T, By T, Bz T], t >= 0
                                  # strictly increasing; before the first / after the last: hold
    rotating = { axis = [0, 0, 1], rate_deg = 90.0, magnitude = 0.02, initial = [1, 0, 0],
                 start = 0.0, stop = 4.0 }   # added to the keyframes (or alone); rate [deg/s],
                                  # magnitude [T]; axis, magnitude, rate_deg, initial required;
                                  # start default 0, stop default never
    [[field.dipole]]              # external permanent magnets (point dipoles), any number;
    name = "epm"                  # default "dipole_<index>"; unique
    keyframes = [[0.0, 0.05, 0, -0.03, 0, 0, 10.0]]   # rows [t s, x m, y m, z m, mx, my, mz A m^2],
                                  # world frame, t >= 0 strictly increasing, moments non-zero
    interpolation = "linear"      # as [field].interpolation (default: [field]'s)
    [[field.coil]]                # electromagnets of a coil array, any number: a linear calibration
    name = "coil_x"               # B(p) = sum over coils of I_c(t) * b_c(p), each coil a point dipole
    position = [0.1, 0, -0.02]    # at `position` [m] with moment I_c * moment_per_ampere [A m^2/A];
    moment_per_ampere = [-0.5, 0, 0]  # required, non-zero; name default "coil_<index>", unique
    currents = [[0.0, 0.0], [1.0, 8.0]]   # rows [t s, I A], t >= 0 strictly increasing, |I| <= 1e4
    interpolation = "linear"      # as [field].interpolation (default: [field]'s)
    [field.error]                 # -> fields.FieldError; default: no error (the homogeneous part only)
    relative = 0.02               # [-] >= 0
    noise = 0.0                   # [-] >= 0
    noise_interval = 0.01         # [s] > 0
    seed = 1                      # integer >= 0
    [insertion]
    keyframes = [[0.0, 0.004], [2.0, 0.040]]   # rows [t s, exposed length m], required;
                                  # t >= 0 strictly increasing; lengths in (0, design length]
    [[obstacle]]
    kind = "box"                  # required: box | capsule | plane
    position = [0.01, 0, -0.02]   # required [m]
    size = [0.002, 0.01, 0.01]    # required [m] > 0: box half extents (3) / capsule
                                  # [radius, half_length] / plane [half_x, half_y]
    euler_deg = [0, 0, 0]         # intrinsic x-y-z [deg]
    name = "wall"                 # default: "<kind>_<index>"; unique
    [path]
    points = [[0, 0, 0], [0, 0, -0.04]]   # required, >= 2 rows [m]
    [[expect]]
    metric = "magnet_2.twist_deg" # required, see expectations.metric_names
    at = 3.0                      # [s] in [0, duration]; or interval = [2.0, 4.0]; neither: whole run
    max = 10.0                    # at least one of min, max, abs_max (abs_max >= 0, min <= max)
    description = "..."
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tentacle_sim.errors import InputError
from tentacle_sim.geometry.vectors import readonly as _readonly
from tentacle_sim.scenario.expectations import Expectation, metric_names
from tentacle_sim.magnetics.sequences import SumField
from tentacle_sim.magnetics.sources import FIELD_LIMIT, MAX_FIELD, ConstantField
from tentacle_sim.design.limits import MAX_POSITION, within_reach
from tentacle_sim.chain.insertion import InsertionSchedule
from tentacle_sim.chain.obstacles import MAX_OBSTACLE_SIZE, OBSTACLE_KINDS, Obstacle
from tentacle_sim.tomlio import TableReader, read_toml_file
from tentacle_sim.scenario.fields import check_times, keyframe_rows, read_field, require
from tentacle_sim.scenario.model import MAX_FRAMES, MAX_STEPS, NAME_PATTERN, Scenario, SimulationSettings

__all__ = ["load_scenario", "parse_scenario", "OBSTACLE_KINDS"]


_TOP_KEYS = ("scenario", "design", "simulation", "field", "insertion", "obstacle", "path", "expect", "lumen")
_SCENARIO_KEYS = ("name", "description", "design")
_SIMULATION_KEYS = ("duration", "timestep", "record_interval", "gravity", "base_position", "base_euler_deg",
                    "link_length", "magnet_interaction", "links_per_twist")
_INSERTION_KEYS = ("keyframes",)
_OBSTACLE_KEYS = ("kind", "position", "size", "euler_deg", "name")
_PATH_KEYS = ("points",)
_EXPECT_KEYS = ("metric", "at", "interval", "min", "max", "abs_max", "description")








# --------------------------------------------------------------------------------------------
# Reading


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file and the design it names.

    Args:
        path: The scenario file (TOML).

    Returns:
        The validated scenario.

    Raises:
        InputError: the file (or its design) is missing, malformed or inconsistent; the message
            names the file, the dotted key, what was expected and what was found.
    """
    path = Path(path)
    table, data = read_toml_file(path, "scenario file")
    return parse_scenario(table, path, scenario_text=data)


def parse_scenario(table: dict, path: str | Path, *, scenario_text: bytes = b"") -> Scenario:
    """Validate a parsed scenario table.

    Args:
        table: The parsed TOML.
        path: The file it came from: names it in messages and anchors a relative design path.
        scenario_text: The file's bytes, kept for recordings.

    Raises:
        InputError: as `load_scenario`.
    """
    path = Path(path)
    source = str(path)
    root = TableReader(table, source)
    root.check_keys(_TOP_KEYS)
    head = root.sub("scenario", {})
    head.check_keys(_SCENARIO_KEYS)
    name = head.string("name", path.stem)
    if not NAME_PATTERN.fullmatch(name) or name.strip(". ") == "":
        raise head.error("name", "a name of 1 to 100 characters without slashes or control characters "
                         "(it names the recordings)", name)
    description = head.string("description", "")

    design, design_path, design_text = _read_design(root, head, path)
    simulation = _read_simulation(root.sub("simulation", {}), design)
    keyframes, rotating, field_error, external = read_field(root.sub("field", {}))
    parts = [p for p in (keyframes, rotating) if p is not None]
    if keyframes is not None and rotating is not None:
        peak = float(np.max(np.linalg.norm(keyframes.values, axis=1))) + rotating.magnitude
        if peak > MAX_FIELD:
            raise InputError(source, "field.rotating.magnitude", "keyframes and rotating field summing to " + FIELD_LIMIT, f"<up to {peak:g} T together>")
    nominal = parts[0] if len(parts) == 1 else SumField(tuple(parts)) if parts else ConstantField(np.zeros(3))
    insertion = _read_insertion(root.sub("insertion"), design) if root.has("insertion") else None
    if len(external):
        from tentacle_sim.magnetics.reach import check_outside_rest_body

        check_outside_rest_body(root.sub("field"), external, design, simulation, insertion)
    obstacles = _read_obstacles(root)
    desired_path = _read_path(root.sub("path")) if root.has("path") else None
    lumen, lumen_path = None, None
    if root.has("lumen"):
        from tentacle_sim.scenario.lumen import read_lumen_table

        lumen, lumen_path = read_lumen_table(root.sub("lumen"), path, simulation.base_position)
    names = metric_names((m.name for m in design.magnets), lumen=lumen is not None)
    expectations = _read_expectations(root, names, simulation.duration, desired_path is not None)
    if desired_path is not None and any(e.metric == "ftl.error" for e in expectations):
        _check_path_covers(root, desired_path, insertion.max_length if insertion is not None else design.total_length)
    return Scenario(name, description, path, design, design_path, design_text, bytes(scenario_text),
                    simulation, nominal, field_error, keyframes, rotating, insertion, obstacles,
                    desired_path, expectations, external, lumen, lumen_path)


def _read_design(root: TableReader, head: TableReader, path: Path):
    from tentacle_sim.design.reader import parse_design
    from tentacle_sim.design.stiffness import resolve_stiffness

    source = str(path)
    if head.has("design") and root.has("design"):
        raise head.error("design", "either scenario.design (a file) or an inline [design] table, not both",
                         "<both given>")
    if head.has("design"):
        relative = head.string("design")
        design_path = Path(os.path.normpath(path.parent / relative))
        if not design_path.is_file():
            raise head.error("design", "an existing design file (path relative to the scenario file)",
                             str(design_path))
        table, design_text = read_toml_file(design_path, "design file")
        return resolve_stiffness(parse_design(table, str(design_path))), design_path, design_text
    if root.has("design"):
        if not isinstance(root.raw("design"), dict):
            raise root.error("design", "an inline [design] table (a design file goes in scenario.design)",
                             root.raw("design"))
        try:
            return resolve_stiffness(parse_design(root.raw("design"), source)), None, b""
        except InputError as exc:
            if exc.source != source or exc.key.startswith("design"):
                raise
            key = "design" if exc.key.startswith("<") else f"design.{exc.key}"
            raise InputError(source, key, exc.expected, exc.found) from None
    raise head.error("design", "a design file (scenario.design) or an inline [design] table", "<missing key>")


def _read_simulation(t: TableReader, design) -> SimulationSettings:
    from tentacle_sim.design.model import euler_xyz_to_quat

    t.check_keys(_SIMULATION_KEYS)
    require(t, "duration", "a positive number [s] (the simulated time)")
    duration = t.number("duration", positive=True, unit="s")
    timestep = t.number("timestep", 1e-3, positive=True, unit="s")
    if timestep > duration:
        raise t.error("timestep", f"a timestep <= duration ({duration:g} s)", timestep)
    record_interval = t.number("record_interval", max(0.01, timestep), positive=True, unit="s")
    if record_interval > duration:  # before any step count: 1.7e308 / 1e-3 overflows
        raise t.error("record_interval", f"a record interval <= duration ({duration:g} s)", record_interval)
    if record_interval < timestep:
        raise t.error("record_interval", f"a record interval >= timestep ({timestep:g} s)", record_interval)
    steps = duration / timestep  # checked first: an overflowing count cannot be rounded
    if not steps <= MAX_STEPS:
        raise t.error("duration", f"at most {MAX_STEPS:.0e} steps of {timestep:g} s (this run: {steps:.3g} steps, "
                      f"about {steps * 2e-4 / 3600:.3g} h at 0.2 ms a step)", duration)
    for key, value in (("record_interval", record_interval), ("duration", duration)):
        steps = value / timestep
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise t.error(key, f"a whole number of timesteps ({timestep:g} s each)", value)
    if duration / record_interval > MAX_FRAMES:
        raise t.error("record_interval", f"at most {MAX_FRAMES:.0e} recorded frames over {duration:g} s "
                      f"(a record interval >= {duration / MAX_FRAMES:g} s)", record_interval)
    gravity = t.boolean("gravity", True)
    base_position = t.vector("base_position", 3, unit="m") if t.has("base_position") else design.base_position
    if not within_reach(base_position):
        raise t.error("base_position", f"a position within {MAX_POSITION:g} m of the origin",
                      list(map(float, base_position)))
    if t.has("base_euler_deg"):
        base_quaternion = euler_xyz_to_quat(np.radians(t.vector("base_euler_deg", 3, unit="deg")))
    else:
        base_quaternion = design.base_quaternion
    link_length = t.number("link_length", positive=True, unit="m") if t.has("link_length") else None
    interaction = t.boolean("magnet_interaction") if t.has("magnet_interaction") else None
    if link_length is not None:
        from tentacle_sim.design.discretization import check_body_count
        from tentacle_sim.design.limits import MIN_LENGTH

        if not MIN_LENGTH <= link_length <= design.total_length:  # bounded before any element count
            raise t.error("link_length", f"a link length in [{MIN_LENGTH:g}, {design.total_length:g}] m (at "
                          "most the tentacle's length)", link_length)
        check_body_count(design, link_length, t.source, t.key("link_length"))
    return SimulationSettings(duration, timestep, record_interval, gravity,
                              _readonly(np.array(base_position, dtype=float)),
                              _readonly(np.array(base_quaternion, dtype=float)), link_length, interaction,
                              _links_per_twist(t))


def _links_per_twist(t: TableReader) -> int:
    from tentacle_sim.chain.builder import MAX_LINKS_PER_TWIST

    value = t.integer("links_per_twist", 1, minimum=1)
    if value > MAX_LINKS_PER_TWIST:
        raise t.error("links_per_twist", f"an integer in [1, {MAX_LINKS_PER_TWIST}] (links per twist hinge)", value)
    return value


def _read_insertion(t: TableReader, design) -> InsertionSchedule:
    t.check_keys(_INSERTION_KEYS)
    require(t, "keyframes", "rows [t s, exposed length m]")
    rows = keyframe_rows(t, "keyframes", 2, ("t s", "exposed length m"))
    check_times(t, "keyframes", rows[:, 0])
    total = design.total_length
    for i, s in enumerate(rows[:, 1]):
        if not 0.0 < s <= total * (1 + 1e-12):
            raise InputError(t.source, f"{t.key('keyframes')}[{i}][1]",
                             f"an exposed length in (0, {total:g}] m (the design is {total:g} m long)", float(s))
    return InsertionSchedule(rows[:, 0], np.minimum(rows[:, 1], total))


def _read_obstacles(root: TableReader) -> tuple[Obstacle, ...]:
    from tentacle_sim.design.model import euler_xyz_to_quat

    out = []
    names: dict[str, int] = {}
    for i, t in enumerate(root.tables("obstacle")):
        t.check_keys(_OBSTACLE_KEYS)
        for key in ("kind", "position", "size"):
            require(t, key, "kind, position [m] and size [m] for every obstacle")
        kind = t.string("kind")
        if kind not in OBSTACLE_KINDS:
            raise t.error("kind", "one of " + ", ".join(f'"{k}"' for k in OBSTACLE_KINDS), kind)
        position = t.vector("position", 3, unit="m")
        size = t.vector("size", OBSTACLE_KINDS[kind], unit="m")
        if np.any(size <= 0) or np.any(size > MAX_OBSTACLE_SIZE):
            raise t.error("size", f"{OBSTACLE_KINDS[kind]} positive sizes of at most {MAX_OBSTACLE_SIZE:g} m for a {kind}",
                          t.raw("size"))
        if not within_reach(position):
            raise t.error("position", f"a position within {MAX_POSITION:g} m of the origin", t.raw("position"))
        quaternion = euler_xyz_to_quat(np.radians(t.vector("euler_deg", 3, [0.0, 0.0, 0.0], unit="deg")))
        name = t.string("name", f"{kind}_{i}")
        if name in names:
            raise t.error("name", f"a name not used by obstacle[{names[name]}]", name)
        names[name] = i
        out.append(Obstacle(kind, _readonly(position), _readonly(np.array(quaternion, dtype=float)),
                            _readonly(size), name))
    return tuple(out)


def _read_path(t: TableReader) -> np.ndarray:
    t.check_keys(_PATH_KEYS)
    require(t, "points", "rows [x m, y m, z m], at least 2")
    points = keyframe_rows(t, "points", 3, ("x m", "y m", "z m"), min_rows=2)
    with np.errstate(over="ignore", invalid="ignore"):
        length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    if not np.isfinite(length):
        raise t.error("points", "points whose distances are finite (within about 1e150 m)", "<an overflowing length>")
    if not length > 0:
        raise t.error("points", "a path of non-zero length (at least two different points)", t.raw("points"))
    return _readonly(points)


def _check_path_covers(root: TableReader, points: np.ndarray, exposed: float) -> None:
    """An ftl.error expectation compares the whole exposed body with the path: it must be long enough."""
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    if length < exposed * (1 - 1e-3):  # slack: a dense polyline of a curve is shorter by its chords
        raise InputError(root.source, "path.points",
                         f"a path at least as long as the exposed length {exposed * 1e3:.6g} mm (an ftl.error "
                         "expectation compares the whole exposed body with it)", f"<{length * 1e3:.6g} mm long>")


def _read_expectations(root: TableReader, names: tuple[str, ...], duration: float,
                       has_path: bool) -> tuple[Expectation, ...]:
    out = []
    for t in root.tables("expect"):
        t.check_keys(_EXPECT_KEYS)
        require(t, "metric", "a metric name (see expectations.metric_names)")
        metric = t.string("metric")
        if metric not in names:
            raise t.error("metric", "one of " + ", ".join(names), metric)
        if metric in ("path.error", "ftl.error") and not has_path:
            raise t.error("metric", f"a metric other than {metric} (the scenario has no [path])", metric)
        if t.has("at") and t.has("interval"):
            raise t.error("interval", "either at or interval, not both", "<both given>")
        at = interval = None
        if t.has("at"):
            at = t.number("at", unit="s")
            if not 0.0 <= at <= duration:
                raise t.error("at", f"a time in [0, {duration:g}] s (the simulation duration)", at)
        if t.has("interval"):
            a, b = t.vector("interval", 2, unit="s")
            if not 0.0 <= a <= b <= duration:
                raise t.error("interval", f"[start, end] with 0 <= start <= end <= {duration:g} s",
                              t.raw("interval"))
            interval = (float(a), float(b))
        bounds = {k: t.number(k) if t.has(k) else None for k in ("min", "max", "abs_max")}
        if all(v is None for v in bounds.values()):
            raise t.error("max", "at least one of min, max, abs_max", "<missing key>")
        if bounds["min"] is not None and bounds["max"] is not None and bounds["min"] > bounds["max"]:
            raise t.error("max", f"max >= min ({bounds['min']:g})", bounds["max"])
        if bounds["abs_max"] is not None and bounds["abs_max"] < 0:
            raise t.error("abs_max", "a non-negative number", bounds["abs_max"])
        out.append(Expectation(metric, at, interval, bounds["min"], bounds["max"], bounds["abs_max"],
                               t.string("description", "")))
    return tuple(out)
