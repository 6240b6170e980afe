"""The outputs and report of `tentacle-sim plan`, shared by the field planner (`commands.plan`) and
`plan --actuator epm` (`commands.plan_epm`, which must not import `commands.plan`): the planned
design file, the plot, and the printed lines of errors, lumen clearance, magnetization, files and
the exit code."""

from __future__ import annotations

import sys

from tentacle_sim.commands.common import write_text_atomically

__all__ = ["write_planned_design", "plot_plan_if_asked", "plan_error_summary", "print_lumen_clearance",
           "print_magnetization", "print_plan_files", "plan_exit_code"]


def write_planned_design(plan, design_file: str, outputs: dict, header: str):
    """Write the planned design to ``--out-design`` (when given, with `header`); returns what the
    scenario refers to as (design path, inline design table): the written design, else the design
    inline when its magnetization was optimized, else `design_file` as given."""
    from pathlib import Path

    from tentacle_sim.design.writer import design_table, design_toml

    if "--out-design" in outputs:
        write_text_atomically(outputs["--out-design"], design_toml(plan.design, header=header))
        return outputs["--out-design"], None
    if plan.directions is not None:
        return None, design_table(plan.design)
    return Path(design_file), None


def plot_plan_if_asked(report, outputs: dict, title: str, **options) -> None:
    """With ``--plot``: the planned against the desired shapes, and the error against insertion
    (`planning.plot.plot_plan`, `options` passed on)."""
    if "--plot" in outputs:
        from tentacle_sim.planning.plot import plot_plan

        plan = report.plan
        plot_plan(outputs["--plot"], plan.path, list(plan.steps), baselines=report.baselines, title=title, **options)


def plan_error_summary(out: dict) -> str:
    """The plan's line of FTL errors (max, its share of the length, RMS) from the report `out`."""
    return (f"plan: FTL error max {out['ftl_error_max'] * 1e3:.3f} mm ({out['ftl_error_max_relative'] * 100:.2f} % "
            f"of the length), RMS {out['ftl_error_rms'] * 1e3:.3f} mm")


def print_lumen_clearance(out: dict) -> None:
    """The lumen line of a plan's report `out`: its min clearance, the required one, any contact."""
    between = (f", {out['transition_clearance'] * 1e3:.3f} mm between the steps" if "transition_clearance" in out
               else "")
    on_the_way = out.get("transition_clearance", 0.0) < 0.0
    state = ("contact-free" + (" at the steps, but the body cuts into the wall between them" if on_the_way else "")
             if out["contact_free"] else out["contact"])
    print(f"lumen {out['lumen']}: min clearance {out['min_clearance'] * 1e3:.3f} mm{between} (required "
          f"{out['clearance'] * 1e3:.3g} mm); " + state)


def print_magnetization(out: dict, title: str) -> None:
    """The magnetization directions of a plan's report `out`, under `title`, when it has them."""
    if "magnetization" in out:
        print(f"\n{title} (local rest frame):")
        for name, n in out["magnetization"].items():
            print(f"  {name}: [{n[0]:+.4f}, {n[1]:+.4f}, {n[2]:+.4f}]")


def print_plan_files(out: dict) -> None:
    """The files a plan wrote (the scenario, with how to replay it, the design file and the plot)."""
    print(f"\nscenario: {out['scenario']}  (replay: tentacle-sim replay {out['scenario']})")
    for key in ("design_file", "plot"):
        if key in out:
            print(f"{key.replace('_', ' ')}: {out[key]}")


def plan_exit_code(out: dict) -> int:
    """0 when the report `out` says planned; else 1, after saying why on stderr."""
    if not out["planned"]:
        print(f"tentacle-sim: plan not good enough: {out['reason']}", file=sys.stderr)
        return 1
    return 0
