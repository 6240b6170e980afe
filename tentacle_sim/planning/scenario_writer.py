"""A plan as a scenario file that `tentacle-sim replay` runs through the introducer.

Timing: at t = 0 the first step's length is out and the field is zero; the field ramps to B_1
over `ramp_time`; then the tentacle is pushed out at `speed` and reaches s_k at t_k with the field
at B_k (keyframes interpolated with PCHIP, "cubic", so the field moves smoothly; "linear" under a
rate limit, whose secant bound then holds at every instant); the last state is held for
`hold_time`. With a `dwell`, insertion and field pause for that long at every step, so that slow
modes (a twist near the instability relaxes slowly) settle before the next step. Keyframe times are
rounded to the record interval, so every step is a recorded frame. Each step gets an ``[[expect]]``
on ``ftl.error`` at the end of its dwell: the expected error (by default the planned one) plus 10 %
or 0.3 mm, whichever is larger (what a dynamic replay of a quasi-static plan should meet).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from tentacle_sim.tomlio import dumps_toml

from tentacle_sim.fields import FieldError

__all__ = ["schedule_times", "plan_scenario_table", "plan_scenario_toml", "REPLAY_TOLERANCE"]

REPLAY_TOLERANCE = (0.10, 3e-4)
"""(relative, absolute [m]): how far a replayed step's FTL error may exceed the planned one."""


def schedule_times(insertions, *, speed: float, ramp_time: float, record_interval: float,
                   dwell: float = 0.0) -> np.ndarray:
    """t_k [s] at which the scenario reaches insertion s_k, shape (K,), on the record grid."""
    s = np.asarray(insertions, float)
    raw = ramp_time + (s - s[0]) / speed + dwell * np.arange(len(s))
    grid = np.maximum(np.round(raw / record_interval), 1) * record_interval
    for k in range(1, len(grid)):  # keep them strictly increasing after rounding
        grid[k] = max(grid[k], grid[k - 1] + record_interval)
    return np.round(grid, 9)


def _floats(a, quantum: float | None = None) -> list:
    a = np.asarray(a, float).reshape(-1)
    if quantum is not None:  # drop round-off digits (1e-19 T components) a person would only stumble on
        a = np.round(a / quantum) * quantum + 0.0
    return [float(x) for x in a]


def plan_scenario_table(plan, *, name: str, design: str | dict, speed: float, ramp_time: float = 0.5,
                        hold_time: float = 0.5, timestep: float = 5e-3, record_interval: float = 0.02,
                        interpolation: str = "cubic", field_error: FieldError = FieldError(),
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
        interpolation: Field keyframe interpolation.
        field_error: Field error the replay applies (none by default: the plan as planned).
        description: Scenario description.
        dwell: Pause at every step [s] (rounded to the record interval).
        step_errors: Expected FTL error per step [m] (default: the planned ones), shape (K,).
        extra_expectations: More ``[[expect]]`` tables, appended as given.
    """
    dwell = float(np.round(dwell / record_interval) * record_interval)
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
            field_rows.append([float(when), *_floats(b, 1e-10)])
            insertion_rows.append([float(when), float(s)])
    table["field"] = {"interpolation": interpolation, "keyframes": field_rows}
    if field_error.relative or field_error.noise:
        table["field"]["error"] = {"relative": field_error.relative, "seed": field_error.seed}
    table["insertion"] = {"keyframes": insertion_rows}
    table["path"] = {"points": [_floats(p, 1e-12) for p in plan.path.sample(5e-4)]}
    rel, absolute = REPLAY_TOLERANCE
    expected = [st.ftl_error_max for st in plan.steps] if step_errors is None else list(step_errors)
    what = "planned" if step_errors is None else "expected"
    table["expect"] = [{"metric": "ftl.error", "at": float(t), "max": float(e + max(rel * e, absolute)),
                        "description": f"step {k + 1}: {what} {e * 1e3:.3f} mm at s = {s * 1e3:.2f} mm"}
                       for k, (t, s, e) in enumerate(zip(settled, plan.insertions, expected))]
    table["expect"] += [dict(e) for e in extra_expectations]
    return table


def plan_scenario_toml(plan, out_path: str | Path, *, design_path: str | Path | None, design_table: dict | None,
                       header: str = "", **options) -> str:
    """The scenario file text; the design is referenced relative to `out_path`, or inlined."""
    if design_path is not None:
        rel = os.path.relpath(Path(design_path).resolve(), Path(out_path).resolve().parent)
        design = Path(rel).as_posix()
    else:
        design = design_table
    table = plan_scenario_table(plan, design=design, **options)
    comments = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comments + dumps_toml(table)
