"""Where and why a replay's body lies beyond the lumen wall (issue 19: at most 0.2 mm).

Replays each scenario (a `[lumen]` scenario, e.g. ``logs/anatomy_study/B1222_aware.toml``) on the
native path one ``mj_step`` at a time (the same bits as the replay's blocks) and, at every step,
evaluates the replay's own metric, ``lumen.clearance``: min over the exposed body samples of
``Lumen.clearance(axis point) - body radius`` (the sharp union of tubes). At the recorded frame
where it is smallest the script splits that number into its parts:

- ``metric``: the replay's ``lumen.clearance`` [mm] (and, over all frames, what
  `Lumen.least_ball_clearance` of the same samples gives, with its cost a frame);
- ``sharp``: min of the sharp tube-union distance over the surface of the capsule at that sample
  (and its two neighbours), sampled densely: how far the collision geom itself lies beyond the
  sharp wall [mm]. ``metric - sharp`` is what the axis-point estimate adds (it is a lower bound
  in front of a carina's ridge, where the two tubes' distances both undershoot the ridge's);
- ``contact wall``: the same minimum of the plugin's distance, the wall the contacts see (the
  fillet included) [mm]. ``sharp - contact wall`` is the fillet's erosion there;
- the wall contacts of those capsules at that step (MuJoCo's ``dist`` [mm] and force [mN]),
  the sample's branch, its distance to the nearest joint (a branch's start, the carina's end of
  the centreline) [mm], the second tube's distance gap [mm] (below the fillet: inside the blend),
  the sample's speed [mm/s] now and its largest over the previous 0.05 s, and the capsule's radius
  against the sample's radius [mm].

With ``--surface`` it also reports the body's true depth over the whole run: the smallest sharp-wall
distance over the surfaces of all exposed capsules at every recorded frame (negative: the deepest
body point beyond the wall, the quantity of issue 19; the metric above is a lower bound of it).

    python scripts/studies/lumen_penetration.py logs/anatomy_study/B1222_aware.toml
    python scripts/studies/lumen_penetration.py logs/anatomy_study/*_aware.toml --surface --json

About 5-10 s a scenario (two replays: one to find the frame, one to stop at it), 5 s more with
``--surface``.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

SPEED_WINDOW = 0.05
"""How far back the largest speed of the worst sample is looked for [s]."""


def _plugin():
    from tentacle_sim.native.tube_sdf_build import load_tube_sdf_plugin

    lib = ctypes.CDLL(str(load_tube_sdf_plugin()))
    lib.tentacle_tube_sdf_eval.argtypes = [ctypes.c_char_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_int,
                                           ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]
    return lib


def wall_phi(rows: np.ndarray, points: np.ndarray, fillet: float) -> np.ndarray:
    """The plugin's distance [m] of the lumen `rows` with `fillet` [m] at `points` (k, 3) [m]."""
    text = " ".join(f"{v:.17g}" for v in rows.ravel()).encode()
    q = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    phi, grad = np.empty(len(q)), np.empty((len(q), 3))
    if _plugin().tentacle_tube_sdf_eval(text, fillet, q.ctypes.data, len(q), 0, phi.ctypes.data,
                                        grad.ctypes.data) != 0:
        raise ValueError("the tube SDF plugin refused the lumen's segments")
    return phi


def capsule_surface(data: mujoco.MjData, model: mujoco.MjModel, geom: int, around: int = 48,
                    along: int = 13) -> np.ndarray:
    """Points (k, 3) [m] on the surface of capsule `geom`: rings along its cylinder and its caps."""
    r, h = model.geom_size[geom, 0], model.geom_size[geom, 1]
    frame = data.geom_xmat[geom].reshape(3, 3)
    centre = data.geom_xpos[geom]
    theta = np.linspace(0.0, 2 * np.pi, around, endpoint=False)
    ring = np.column_stack([np.cos(theta), np.sin(theta), np.zeros(around)])
    local = [ring * r + [0.0, 0.0, u] for u in np.linspace(-h, h, along)]
    for polar in np.linspace(np.pi / 2 / along, np.pi / 2, max(2, along // 2), endpoint=False):
        for sign in (-1.0, 1.0):
            cap = np.column_stack([np.sin(polar) * ring[:, :2] * r, np.full((around, 1), sign * r * np.cos(polar))])
            local.append(cap + [0.0, 0.0, sign * h])
    local.append(np.array([[0.0, 0.0, h + r], [0.0, 0.0, -h - r]]))
    return centre + np.vstack(local) @ frame.T


class StepRun:
    """A scenario replayed on the native path one step at a time, calling `on_step(step, data)`."""

    def __init__(self, scenario):
        from tentacle_sim.chain.insertion import Introducer
        from tentacle_sim.chain.lumen_wall import BodySamples
        from tentacle_sim.chain.simulator import Simulator
        from tentacle_sim.geometry.rotations import quat_to_matrix
        from tentacle_sim.runs.blocks import replay_inputs
        from tentacle_sim.runs.replay import build_scenario_chain, frame_schedule

        self.scenario = scenario
        self.chain = build_scenario_chain(scenario, native=True)
        self.introducer = Introducer(self.chain, scenario.insertion) if scenario.insertion is not None else None
        self.total, self.per_frame = frame_schedule(scenario.simulation)
        self.sim = Simulator(self.chain)
        if self.introducer is not None:
            self.introducer.before_step(self.sim.data, 0.0)
            mujoco.mj_forward(self.chain.model, self.sim.data)
        self.inputs = replay_inputs(self.chain, scenario.applied_field, self.total, self.introducer, self.sim.data,
                                    external=scenario.external)
        self.body_samples = BodySamples(self.chain.design)
        self.starts = np.array([b.start for b in self.chain.layout.bodies])
        self.axis = quat_to_matrix(self.chain.design.base_quaternion)[:, 2]  # the introducer's

    def samples(self, data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sample indices, axis points (k, 3) [m], body radii (k,) [m]) of the exposed body, as the
        replay's lumen metrics take them (`chain.metrics.FrameMetrics`)."""
        c, s = self.chain, self.body_samples
        length = c.design.total_length
        exposed = length
        if c.carriage_mocap >= 0:
            offset = float((data.mocap_pos[c.carriage_mocap] - c.design.base_position) @ self.axis)
            exposed = min(max(length + offset, 0.0), length)
        out = np.flatnonzero(s.exposed(exposed, length))
        arcs = s.arcs[out]
        index = np.searchsorted(self.starts, arcs, side="right") - 1
        ids = np.where(index >= 0, c.body_ids[np.maximum(index, 0)], c.root_body_id)
        local = arcs - np.where(index >= 0, self.starts[np.maximum(index, 0)], 0.0)
        points = data.xpos[ids] + local[:, None] * data.xmat[ids].reshape(-1, 3, 3)[:, :, 2]
        return out, points, s.radii[out]

    def run(self, on_step, stop: int | None = None) -> None:
        for step in range(1, (stop or self.total) + 1):
            self.inputs.advance(self.sim, step, blocks=False)
            mujoco.mj_kinematics(self.chain.model, self.sim.data)
            on_step(step, self.sim.data)


def diagnose(path: Path, surface: bool = False) -> dict:
    """The worst frame of one scenario, taken apart (see the module docstring)."""
    from tentacle_sim.anatomy.wall import DEFAULT_FILLET_FRACTION
    from tentacle_sim.chain.lumen_wall import wall_segments
    from tentacle_sim.scenario.reader import load_scenario

    scenario = load_scenario(path)
    lumen = scenario.lumen
    if lumen is None:
        raise SystemExit(f"{path}: no [lumen] table: nothing to diagnose")
    rows = wall_segments(lumen)
    fillet = DEFAULT_FILLET_FRACTION * rows[:, 6:].min()
    first = StepRun(scenario)
    worst = {"metric": np.inf, "step": None}
    every_step = [np.inf]

    model = first.chain.model
    capsules = [model.geom(f"{b.name}_geom").id for b in first.chain.layout.bodies]
    body_surface = [np.inf]
    ball = [np.inf, 0.0, 0]  # least Lumen.least_ball_clearance over the frames, its time [s], frames

    def find(step, data):
        out, points, radii = first.samples(data)
        value = float(np.min(lumen.clearance(points) - radii))
        every_step[0] = min(every_step[0], value)
        if step % first.per_frame:
            return
        if value < worst["metric"]:
            worst.update(metric=value, step=step)
        t0 = time.perf_counter()
        ball[0] = min(ball[0], lumen.least_ball_clearance(points, radii))
        ball[1] += time.perf_counter() - t0
        ball[2] += 1
        if surface:  # the exposed capsules' surfaces against the sharp wall
            arcs = first.body_samples.arcs[out]
            exposed = np.unique(np.searchsorted(first.starts, arcs, side="right") - 1)
            pts = np.vstack([capsule_surface(data, model, capsules[b], around=24, along=7) for b in exposed if b >= 0])
            body_surface[0] = min(body_surface[0], float(np.min(wall_phi(rows, pts, 0.0))))

    first.run(find)
    second = StepRun(scenario)
    history: list[tuple[int, np.ndarray]] = []
    window = int(round(SPEED_WINDOW / scenario.simulation.timestep))

    def keep(step, data):
        out, points, _ = second.samples(data)
        full = np.full((len(second.body_samples.arcs), 3), np.nan)
        full[out] = points
        history.append((step, full))
        del history[:-window - 1]

    second.run(keep, stop=worst["step"])
    model, data = second.chain.model, second.sim.data
    out, points, radii = second.samples(data)
    values = lumen.clearance(points) - radii
    i = int(np.argmin(values))
    sample, point = int(out[i]), points[i]
    arc = float(second.body_samples.arcs[sample])
    body = int(np.searchsorted(second.starts, arc, side="right") - 1)
    names = [model.geom(g).name for g in range(model.ngeom)]
    geom_of = {b: names.index(f"{second.chain.layout.bodies[b].name}_geom") for b in range(len(second.starts))}
    near = [geom_of[b] for b in (body - 1, body, body + 1) if b in geom_of]
    near_surface = np.vstack([capsule_surface(data, model, g) for g in near])
    sharp = float(np.min(wall_phi(rows, near_surface, 0.0)))
    filleted = float(np.min(wall_phi(rows, near_surface, fillet)))
    wall = names.index("lumen")
    contacts = []
    for c in range(data.ncon):
        con = data.contact[c]
        other = con.geom2 if con.geom1 == wall else con.geom1 if con.geom2 == wall else None
        if other is None or other not in near:
            continue
        force = np.zeros(6)
        mujoco.mj_contactForce(model, data, c, force)
        contacts.append({"geom": names[other], "dist_mm": 1e3 * float(con.dist),
                         "force_mN": 1e3 * float(force[0]) if con.efc_address >= 0 else 0.0})
    loc = lumen.locate(point[None])
    # the best segment of another branch: how far inside the blend (gap below the fillet) the sample is
    s = lumen.segments
    t = np.clip(np.einsum("mi,mi->m", point - s.p0, s.d) * s.inv_len2, 0.0, 1.0)
    phi = s.r0 + t * s.dr - np.linalg.norm(point - s.p0 - t[:, None] * s.d, axis=1)
    own = int(loc.branch[0])
    other_best = float(np.max(np.where(s.branch != own, phi, -np.inf)))
    dt = scenario.simulation.timestep
    track = np.array([p[sample] for _, p in history])
    speeds = np.linalg.norm(np.diff(track, axis=0), axis=1) / dt
    speeds = speeds[np.isfinite(speeds)]
    return {
        "scenario": str(path),
        "metric_mm": 1e3 * worst["metric"],
        "metric_every_step_mm": 1e3 * every_step[0],
        "body_surface_mm": 1e3 * body_surface[0] if surface else None,
        "ball_metric_mm": 1e3 * ball[0],
        "ball_metric_us_a_frame": 1e6 * ball[1] / max(ball[2], 1),
        "time_s": round(worst["step"] * dt, 9),
        "sample_arc_mm": 1e3 * arc,
        "link": second.chain.layout.bodies[body].name,
        "branch": lumen.branches[own].name,
        "joint_distance_mm": 1e3 * float(np.min(np.linalg.norm(lumen.joints - point, axis=1))),
        "blend_gap_mm": 1e3 * float(np.max(phi) - other_best),
        "fillet_mm": 1e3 * fillet,
        "sharp_surface_mm": 1e3 * sharp,
        "contact_wall_surface_mm": 1e3 * filleted,
        "speed_mm_s": 1e3 * float(speeds[-1]) if len(speeds) else float("nan"),
        "max_speed_mm_s": 1e3 * float(speeds.max()) if len(speeds) else float("nan"),
        "capsule_radius_mm": 1e3 * float(model.geom_size[geom_of[body], 0]),
        "sample_radius_mm": 1e3 * float(radii[i]),
        "contacts": contacts,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenarios", nargs="+", type=Path, help="scenario files with a [lumen] table")
    parser.add_argument("--surface", action="store_true",
                        help="also the smallest sharp-wall distance over the surfaces of all exposed capsules at "
                             "every recorded frame (the body's true depth; about 5 s more a scenario)")
    parser.add_argument("--json", action="store_true", help="print one JSON object per scenario")
    args = parser.parse_args(argv)
    for path in args.scenarios:
        d = diagnose(path, args.surface)
        if args.json:
            print(json.dumps(d))
            continue
        body = "" if d["body_surface_mm"] is None else f"body surface over all frames {d['body_surface_mm']:.3f} mm; "
        body += (f"Lumen.least_ball_clearance over all frames {d['ball_metric_mm']:.3f} mm "
                 f"({d['ball_metric_us_a_frame']:.0f} us a frame); ")
        print(f"{path.name}: {body}metric {d['metric_mm']:.3f} mm at t = {d['time_s']:.4g} s (every step: "
              f"{d['metric_every_step_mm']:.3f}), {d['link']} at arc {d['sample_arc_mm']:.1f} mm in {d['branch']}, "
              f"{d['joint_distance_mm']:.2f} mm from a joint, blend gap {d['blend_gap_mm']:.3f} mm (fillet "
              f"{d['fillet_mm']:.3f}); capsule surface vs sharp wall {d['sharp_surface_mm']:.3f} mm, vs contact wall "
              f"{d['contact_wall_surface_mm']:.3f} mm; speed {d['speed_mm_s']:.1f} mm/s (max "
              f"{d['max_speed_mm_s']:.1f} over {SPEED_WINDOW} s); radius capsule {d['capsule_radius_mm']:.3f} / "
              f"sample {d['sample_radius_mm']:.3f} mm; contacts "
              + (", ".join(f"{c['geom']} dist {c['dist_mm']:.3f} mm {c['force_mN']:.2f} mN" for c in d["contacts"])
                 or "none"))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
