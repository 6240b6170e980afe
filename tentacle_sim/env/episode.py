"""What a `NavigationEnv` is built from, and each episode as the scenario file that replays it.

`resolve_inputs` turns the constructor's design, path and lumen arguments into files and objects
(the shipped two-segment tentacle and J-curve by default; a lumen without a path is routed with
`tentacle_sim.anatomy.route`). `scenario_table` writes the episode in the format
`tentacle_sim.scenario.reader` reads: the design (a file, or an inline table), the settings, the
actuator's ``[field]`` keyframes, the ``[insertion]`` keyframes, the desired path as points, the
lumen file, and ``[[expect]]`` bounds that hold the final tip where the environment left it, so
``tentacle-sim replay EPISODE.toml`` exits 0 exactly when it reproduces the episode.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_sim.design.model import Design
from tentacle_sim.errors import InputError
from tentacle_sim.geometry.path import DesiredPath
from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.shipped import DEFAULT_DESIGN, PATHS_DIR
from tentacle_sim.tomlio import dumps_toml

from tentacle_sim.env.actuators import ENV_SOURCE

__all__ = ["EnvInputs", "resolve_inputs", "scenario_table", "episode_toml", "write_new_file", "DEFAULT_ENV_PATH",
           "PATH_SPACING", "TIP_TOLERANCE"]

DEFAULT_ENV_PATH = PATHS_DIR / "j_curve.toml"
"""The path `NavigationEnv()` follows: the README's main job (`tentacle-sim plan`'s default)."""

PATH_SPACING = 5e-4
"""Spacing of the desired path's points in the scenario [m] (as `plan` writes them): the FTL error
is measured against this polyline, in the environment and in the replay alike."""

TIP_TOLERANCE = 1e-9
"""How far [m] a replayed final tip may be from the environment's, per axis (the episode's
``[[expect]]``): the numpy and native paths agree to about 1e-17 m on the shipped J-curve."""


@dataclass(frozen=True, eq=False)
class EnvInputs:
    """The resolved construction inputs.

    Attributes:
        design: The design (for its length and base pose).
        design_file: Its file, or None for a design given as an object (written inline).
        path: The desired path, world frame [m].
        lumen_file: The lumen file, or None (free space).
    """

    design: Design
    design_file: Path | None
    path: DesiredPath
    lumen_file: Path | None


def _file(value, key: str, what: str) -> Path:
    if not isinstance(value, (str, os.PathLike)):
        raise InputError(ENV_SOURCE, key, f"{what} (a str or Path)", f"<a {type(value).__name__}>")
    path = Path(value)
    if not path.is_file():
        raise InputError(ENV_SOURCE, key, f"an existing {what}", str(path))
    return path.resolve()


def resolve_inputs(design=None, path=None, *, lumen=None, to_branch: str | None = None,
                   target=None) -> EnvInputs:
    """Design, path and lumen of a `NavigationEnv` (see its docstring); `InputError` for bad ones."""
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.geometry.path import load_path

    if design is None or not isinstance(design, Design):
        design_file = _file(DEFAULT_DESIGN if design is None else design, "design", "design file")
        design = load_design(design_file)
    else:
        design_file = None
    lumen_file = None if lumen is None else _file(lumen, "lumen", "lumen file")
    if (to_branch is not None or target is not None) and (lumen is None or path is not None):
        raise InputError(ENV_SOURCE, "to_branch" if to_branch is not None else "target",
                         "a route destination only together with lumen= and without path=",
                         to_branch if to_branch is not None else target)
    if isinstance(path, DesiredPath):
        desired = path
    elif path is None and lumen_file is not None:
        desired = _route(design, lumen_file, to_branch, target)
    else:
        desired = load_path(_file(DEFAULT_ENV_PATH if path is None else path, "path", "path file"),
                            base_position=design.base_position, base_quaternion=design.base_quaternion)
    return EnvInputs(design, design_file, desired, lumen_file)


def _route(design: Design, lumen_file: Path, to_branch, target) -> DesiredPath:
    """The route through the lumen from the design's exit (as `tentacle-sim route` makes it)."""
    from tentacle_sim.anatomy.reader import load_lumen
    from tentacle_sim.anatomy.route import route

    lumen = load_lumen(lumen_file)
    r = route(lumen, exit_position=np.asarray(design.base_position, float),
              exit_direction=quat_to_matrix(design.base_quaternion)[:, 2], to_branch=to_branch, target=target)
    return DesiredPath.from_points(r.points, name=f"{lumen.name} route", source=str(lumen_file))


def _relative(path: Path, out: Path | None) -> str:
    """`path` relative to the folder of `out` (absolute when `out` is None: an in-memory table)."""
    if out is None:
        return str(path)
    return Path(os.path.relpath(path, Path(out).resolve().parent)).as_posix()


def scenario_table(inputs: EnvInputs, *, name: str, description: str, simulation: dict, field: dict,
                   insertion: list, goal: float, out: Path | None = None, final_tip=None) -> dict:
    """The scenario table of an episode (see the module docstring).

    Args:
        inputs: What the environment was built from.
        name, description: The scenario's.
        simulation: The ``[simulation]`` table (duration, timestep, record_interval, ...).
        field: The actuator's ``[field]`` table.
        insertion: ``[t s, exposed length m]`` rows.
        goal: The deployed length the episode aims at [m] (the path is written up to 2 mm past it).
        out: Where the file goes (file references are made relative to it), or None.
        final_tip: The final tip [m], (3,): ``[[expect]]`` bounds on it at the end; None: none.
    """
    head: dict = {"name": name, "description": description}
    table: dict = {"scenario": head}
    if inputs.design_file is not None:
        head["design"] = _relative(inputs.design_file, out)
    else:
        from tentacle_sim.design.writer import design_table

        table["design"] = design_table(inputs.design)
    table["simulation"] = dict(simulation)
    if inputs.design_file is None:  # the design table has no key for it; the simulation table does
        table["simulation"]["magnet_interaction"] = bool(inputs.design.magnet_interaction)
    table["field"] = field
    table["insertion"] = {"keyframes": [[float(t), float(s)] for t, s in insertion]}
    points = inputs.path.sample(PATH_SPACING, up_to=goal + 2e-3)
    table["path"] = {"points": [[float(x) for x in p] for p in points]}
    if inputs.lumen_file is not None:
        table["lumen"] = {"file": _relative(inputs.lumen_file, out)}
    if final_tip is not None:
        end = float(simulation["duration"])
        table["expect"] = [{"metric": f"tip.{axis}", "at": end, "min": float(v) - TIP_TOLERANCE,
                            "max": float(v) + TIP_TOLERANCE,
                            "description": f"the environment's final tip {axis} (within {TIP_TOLERANCE:g} m)"}
                           for axis, v in zip("xyz", final_tip)]
    return table


def episode_toml(table: dict, header: str) -> str:
    """The scenario file text: `header` as comment lines, then the table."""
    return "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines()) + dumps_toml(table)


def write_new_file(folder: Path, stem: str, text: str) -> Path:
    """Write `text` to the first of ``stem_00000.toml``, ``stem_00001.toml`` ... in `folder` that does
    not exist yet (created exclusively: environments in several processes never overwrite each other)."""
    folder.mkdir(parents=True, exist_ok=True)
    index = 0
    while True:
        path = folder / f"{stem}_{index:05d}.toml"
        try:
            with open(path, "x", encoding="utf-8") as f:
                f.write(text)
            return path
        except FileExistsError:
            index += 1
