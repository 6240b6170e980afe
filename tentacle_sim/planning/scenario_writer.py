"""A plan as a scenario file that `tentacle-sim replay` runs through the introducer.

Timing: at t = 0 the first step's length is out and the field is zero; the field ramps to B_1
over `ramp_time` (longer when a rate limit asks for it); then the tentacle is pushed out at `speed`
and reaches s_k at t_k with the field at B_k; the last state is held for `hold_time`. Keyframes are
interpolated with PCHIP ("cubic") so the field moves smoothly, except under a rate limit, or where
the PCHIP curve would leave the |B| <= b_max ball between keyframes (it interpolates each component
on its own): there "linear", which stays inside the ball and keeps the secant rate at every instant. With a `dwell`, insertion and field pause for that long at every step, so that slow
modes (a twist near the instability relaxes slowly) settle before the next step. Every interval is
rounded up to the record interval (never shortened, so rate limits hold), so every step is a
recorded frame. Each step gets an ``[[expect]]``
on ``ftl.error`` at the end of its dwell: the expected error (by default the planned one) plus 10 %
or 0.3 mm, whichever is larger (what a dynamic replay of a quasi-static plan should meet).

An EPM plan (`epm_planner.EpmPlan`) is written by `epm_scenario_toml`: the same table, with one
``[[field.dipole]]`` per external magnet (`epm_dipole_tables`) instead of the field keyframes.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from tentacle_sim.tomlio import dumps_toml

from tentacle_sim.magnetics.sources import FieldError

__all__ = ["schedule_times", "plan_scenario_table", "plan_scenario_toml", "REPLAY_TOLERANCE", "epm_dipole_tables",
           "epm_scenario_toml", "LUMEN_TIMESTEP"]

REPLAY_TOLERANCE = (0.10, 3e-4)
"""(relative, absolute [m]): how far a replayed step's FTL error may exceed the planned one."""
LUMEN_TIMESTEP = 2.5e-3
"""Simulation step of a scenario written with a lumen [s] (5 ms without): the wall contact needs
it. At 5 ms the bronchial catheter's 2.5 mm links (a bending period of about 1.5 ms) wedged on
carinas and the contact went unstable (0.5-12 kN, measured in scripts/studies/anatomy_baselines.py),
and the wall's time constant, twice the step (`anatomy.wall.default_timeconst`), let a fast tip
sink twice as deep."""


def schedule_times(insertions, *, speed: float, ramp_time: float, record_interval: float,
                   dwell: float = 0.0) -> np.ndarray:
    """t_k [s] at which the scenario reaches insertion s_k, shape (K,), on the record grid."""
    s = np.asarray(insertions, float)
    # each interval rounded up to the grid: no interval is ever shorter than planned (rate limits hold)
    ticks = [max(1, math.ceil(ramp_time / record_interval - 1e-9))]
    for gap in np.diff(s) / speed + dwell:
        ticks.append(ticks[-1] + max(1, math.ceil(gap / record_interval - 1e-9)))
    return np.round(np.array(ticks) * record_interval, 9)


def _floats(a, decimals: int | None = None) -> list:
    a = np.asarray(a, float).reshape(-1)
    if decimals is not None:  # drop round-off digits (1e-19 T components) a person would only stumble on
        return [round(float(x), decimals) + 0.0 for x in a]
    return [float(x) for x in a]


def _smooth_or_linear(rows, b_max: float | None) -> str:
    """"cubic" when the PCHIP field stays within b_max between keyframes, else "linear"."""
    if b_max is None or len(rows) < 3:
        return "cubic"
    from tentacle_sim.magnetics.sequences import KeyframeField

    keys = np.array(rows, float)
    field = KeyframeField(keys[:, 0], keys[:, 1:], "cubic")
    ts = np.concatenate([np.linspace(a, b, 41) for a, b in zip(keys[:-1, 0], keys[1:, 0])])
    peak = float(np.max(np.linalg.norm(field.field_many(ts), axis=1)))
    return "cubic" if peak <= b_max * (1 + 1e-9) else "linear"


def plan_scenario_table(plan, *, name: str, design: str | dict, speed: float, ramp_time: float = 0.5,
                        hold_time: float = 0.5, timestep: float = 5e-3, record_interval: float = 0.02,
                        interpolation: str = "auto", field_error: FieldError = FieldError(),
                        b_max: float | None = None, b_rate: float | None = None,
                        description: str = "", dwell: float = 0.0, step_errors=None,
                        extra_expectations: tuple[dict, ...] = ()) -> dict:
    """The scenario table of `plan` (a `planner.Plan`).

    Args:
        plan: The plan.
        name: Scenario name.
        design: Design file path relative to the scenario file, or an inline design table.
        speed: Insertion speed [m/s].
        ramp_time: Time to ramp the first field up from zero [s].
        hold_time: Time the final state is held [s].
        timestep: Simulation step [s].
        record_interval: Recording interval [s] (a multiple of `timestep`).
        interpolation: Field keyframe interpolation, or "auto" (see the module docstring).
        field_error: Field error the replay applies (none by default: the plan as planned).
        b_max: The plan's field limit [T], for "auto".
        b_rate: The plan's rate limit [T/s] or None: "auto" then interpolates linearly, and the
            first ramp lasts at least |B_1| / b_rate.
        description: Scenario description.
        dwell: Pause at every step [s] (rounded to the record interval).
        step_errors: Expected FTL error per step [m] (default: the planned ones), shape (K,).
        extra_expectations: More ``[[expect]]`` tables, appended as given.
    """
    dwell = math.ceil(dwell / record_interval - 1e-9) * record_interval if dwell > 0 else 0.0
    if b_rate is not None:
        ramp_time = max(ramp_time, float(np.linalg.norm(plan.fields[0])) / b_rate)
    times = schedule_times(plan.insertions, speed=speed, ramp_time=ramp_time, record_interval=record_interval,
                           dwell=dwell)
    settled = np.round(times + dwell, 9)
    duration = float(np.round((settled[-1] + hold_time) / record_interval) * record_interval)
    head = {"name": name, "description": description}
    table: dict = {"scenario": head}
    if isinstance(design, str):
        head["design"] = design
    else:
        table["design"] = design
    table["simulation"] = {"timestep": timestep, "duration": round(duration, 9),
                           "record_interval": record_interval, "gravity": bool(plan.gravity),
                           "link_length": float(plan.design.link_length)}
    field_rows, insertion_rows = [[0.0, 0.0, 0.0, 0.0]], [[0.0, float(plan.insertions[0])]]
    for t, t_end, b, s in zip(times, settled, plan.fields, plan.insertions):
        for when in ((t, t_end) if dwell > 0 else (t,)):
            field_rows.append([float(when), *_floats(b, 10)])
            insertion_rows.append([float(when), float(s)])
    if interpolation == "auto":
        interpolation = "linear" if b_rate is not None else _smooth_or_linear(field_rows, b_max)
    table["field"] = {"interpolation": interpolation, "keyframes": field_rows}
    if field_error.relative or field_error.noise:
        table["field"]["error"] = {"relative": field_error.relative, "seed": field_error.seed}
    table["insertion"] = {"keyframes": insertion_rows}
    # the deployed prefix (and 2 mm more), every 0.5 mm: what ftl.error and the recordings use
    table["path"] = {"points": [_floats(p, 12) for p in plan.path.sample(5e-4, up_to=plan.insertions[-1] + 2e-3)]}
    rel, absolute = REPLAY_TOLERANCE
    expected = [st.ftl_error_max for st in plan.steps] if step_errors is None else list(step_errors)
    what = "planned" if step_errors is None else "expected"
    table["expect"] = [{"metric": "ftl.error", "at": float(t), "max": float(e + max(rel * e, absolute)),
                        "description": f"step {k + 1}: {what} {e * 1e3:.3f} mm at s = {s * 1e3:.2f} mm"}
                       for k, (t, s, e) in enumerate(zip(settled, plan.insertions, expected))]
    table["expect"] += [dict(e) for e in extra_expectations]
    return table


def _relative(path: str | Path, out_path: str | Path) -> str:
    return Path(os.path.relpath(Path(path).resolve(), Path(out_path).resolve().parent)).as_posix()


def plan_scenario_toml(plan, out_path: str | Path, *, design_path: str | Path | None, design_table: dict | None,
                       header: str = "", lumen_path: str | Path | None = None, **options) -> str:
    """The scenario file text; the design is referenced relative to `out_path`, or inlined.

    With `lumen_path`, a ``[lumen]`` table references the lumen file (``file``, relative to
    `out_path` as the design is), and the scenario steps at `LUMEN_TIMESTEP` unless `options` say."""
    design = _relative(design_path, out_path) if design_path is not None else design_table
    if lumen_path is not None:
        options.setdefault("timestep", LUMEN_TIMESTEP)
    table = plan_scenario_table(plan, design=design, **options)
    if lumen_path is not None:
        table["lumen"] = {"file": _relative(lumen_path, out_path)}
    comments = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comments + dumps_toml(table)


def epm_dipole_tables(plan, *, speed: float, ramp_time: float = 0.5, record_interval: float = 0.02,
                      dwell: float = 0.0, substeps: int = 4) -> list[dict]:
    """The ``[[field.dipole]]`` tables of an EPM plan (`epm_planner.EpmPlan`), one per EPM.

    Keyframes ``[t, x, y, z, mx, my, mz]``: the first step's pose from t = 0 (the tentacle settles
    under it while the first ramp would run), then between steps `substeps` poses blended as the
    quasi-static follow-through blends them (centres linear, directions normalized, |m| fixed), on
    the same schedule as the insertion; interpolated with PCHIP ("cubic"), so the EPMs move smoothly.
    """
    dwell = math.ceil(dwell / record_interval - 1e-9) * record_interval if dwell > 0 else 0.0
    times = schedule_times(plan.insertions, speed=speed, ramp_time=ramp_time, record_interval=record_interval,
                           dwell=dwell)
    settled = np.round(times + dwell, 9)
    keys = [(0.0, plan.poses[0]), (float(times[0]), plan.poses[0])]
    if dwell > 0:
        keys.append((float(settled[0]), plan.poses[0]))
    for k in range(1, len(plan.poses)):
        t0, t1 = float(settled[k - 1]), float(times[k])
        for a in np.linspace(0.0, 1.0, substeps + 1)[1:]:
            keys.append((round(t0 + a * (t1 - t0), 9), plan.poses[k - 1].blend(plan.poses[k], float(a))))
        if dwell > 0:
            keys.append((float(settled[k]), plan.poses[k]))
    tables = []
    for e, name in enumerate(plan.names):
        rows = [[t, *_floats(p.positions[e], 12), *_floats(p.moments[e], 9)] for t, p in keys]
        tables.append({"name": name, "interpolation": "cubic", "keyframes": rows})
    return tables


def epm_scenario_toml(plan, out_path: str | Path, *, design_path: str | Path | None, design_table: dict | None,
                      header: str = "", lumen_path: str | Path | None = None, speed: float, dwell: float = 0.0,
                      substeps: int = 4, **options) -> str:
    """The scenario file text of an EPM plan: `plan_scenario_toml`'s, with ``[[field.dipole]]``
    keyframes (`epm_dipole_tables`) and no homogeneous field."""
    design = _relative(design_path, out_path) if design_path is not None else design_table
    if lumen_path is not None:
        options.setdefault("timestep", LUMEN_TIMESTEP)
    table = plan_scenario_table(plan, design=design, speed=speed, dwell=dwell, interpolation="linear", **options)
    table["field"] = {"dipole": epm_dipole_tables(plan, speed=speed, dwell=dwell, substeps=substeps,
                                                  record_interval=table["simulation"]["record_interval"])}
    if lumen_path is not None:
        table["lumen"] = {"file": _relative(lumen_path, out_path)}
    comments = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comments + dumps_toml(table)
