"""Replay a scenario headless: step the chain, compute metrics, feed recorders, check expectations."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, Sequence

import mujoco
import numpy as np

from tentacle_sim.chain.builder import Chain, build_chain
from tentacle_sim.chain.collision import cannot_collide, skip_collision_detection
from tentacle_sim.errors import InputError, NotAvailableError, SimulationDiverged
from tentacle_sim.scenario.expectations import ExpectationResult, evaluate_all
from tentacle_sim.chain.insertion import Introducer
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.chain.metrics import FrameMetrics, centreline, magnet_poses
from tentacle_sim.chain.obstacles import Obstacle, ObstacleEdit
from tentacle_sim.runs.recording import Frame, LumenMesh, MagnetInfo, Recorder, RecordingInfo
from tentacle_sim.runs.signals import deferred, signal_of, stop_on
from tentacle_sim.scenario.model import Scenario
from tentacle_sim.chain.simulator import Simulator
from tentacle_sim.threads import single_threaded_blas

__all__ = ["ReplayResult", "StoredFrame", "frame_from_state", "write_stored_frames", "build_scenario_chain",
           "run_replay"]


@dataclass(frozen=True)
class ReplayResult:
    """What a replay produced.

    Attributes:
        name: Scenario name.
        times: Recorded times [s], shape (n,).
        metrics: Metric name -> values at `times`, shape (n,) each.
        expectations: Result of each ``[[expect]]``.
        wall_seconds: Wall-clock time of the simulation loop [s].
        sim_seconds: Simulated time reached [s].
        diverged: The divergence message, or None.
        interrupted: True when stopped by Ctrl-C or another stop signal.
        stop_signal: The signal that stopped the run (``signal.SIGINT`` for Ctrl-C), or None.
        engine: ``"native"`` (m x B in the plugin, stepped in blocks) or ``"numpy"`` (per step).
        notice: Why a run that could have been native ran on the numpy path (one line), or None.
    """

    name: str
    times: np.ndarray
    metrics: dict[str, np.ndarray]
    expectations: tuple[ExpectationResult, ...]
    wall_seconds: float
    sim_seconds: float
    diverged: str | None = None
    interrupted: bool = False
    stop_signal: int | None = None
    engine: str = "numpy"
    notice: str | None = None

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")

    @property
    def passed(self) -> bool:
        return self.diverged is None and not self.interrupted and all(e.passed for e in self.expectations)


def lumen_summary(result: ReplayResult) -> dict | None:
    """What a replay inside a lumen did to its wall, over the recorded frames: the fraction of frames
    in contact (`lumen.in_contact`), the largest and mean total normal force [N], the smallest
    clearance [m]; None for a run in free space."""
    m = result.metrics
    if "lumen.in_contact" not in m or not len(result.times):
        return None
    force = m["lumen.contact_force"]
    return {"contact_fraction": float(np.mean(m["lumen.in_contact"] > 0.5)),
            "max_contact_force": float(np.max(force)), "mean_contact_force": float(np.mean(force)),
            "min_clearance": float(np.min(m["lumen.clearance"]))}


def build_scenario_chain(scenario: Scenario, *, native: bool = False) -> Chain:
    """The chain for a scenario: its design at the scenario's base pose, introducer, obstacles
    (with the native m x B plugin inside the model when `native`; see `tentacle_sim.native`)."""
    sim = scenario.simulation
    design = dataclasses.replace(scenario.design, base_position=np.asarray(sim.base_position, float),
                                 base_quaternion=np.asarray(sim.base_quaternion, float),
                                 link_length=sim.link_length or scenario.design.link_length)
    if getattr(sim, "magnet_interaction", None) is not None:
        design = dataclasses.replace(design, magnet_interaction=sim.magnet_interaction)
    build, extra = build_chain, {}
    if native:  # the plugin models the external magnets too: six pose controls each
        from tentacle_sim.chain.native_wrench import build_native_chain as build

        extra = {"external": scenario.external}
    try:
        chain = build(design, timestep=sim.timestep, gravity=sim.gravity,
                      insertion=scenario.insertion is not None, links_per_twist=sim.links_per_twist,
                      spec_edits=_spec_edits(scenario), **extra)
    except ValueError as exc:  # MuJoCo refused the model: the input is at fault, say which file
        raise InputError(scenario.path, "<model>", "a design and scenario MuJoCo can compile", f"<{exc}>") from None
    skip_collision_detection(chain.model)  # nothing to touch (no obstacle, no lumen): no broad phase either
    return chain


def _spec_edits(scenario: Scenario) -> list:
    """What the scenario adds to the chain's model: obstacles, the lumen's wall."""
    edits = [ObstacleEdit(tuple(scenario.obstacles))] if scenario.obstacles else []
    if scenario.lumen is not None:
        from tentacle_sim.chain.lumen_wall import LumenWallEdit

        edits.append(LumenWallEdit(scenario.lumen))
    return edits


def recording_info(scenario: Scenario, chain: Chain) -> RecordingInfo:
    layout = chain.layout
    offsets = chain.magnet_offsets()
    magnets = tuple(MagnetInfo(m.name, layout.magnet_bodies[i], m.diameter, m.length, offsets[i])
                    for i, m in enumerate(chain.design.magnets))
    obstacles = tuple(scenario.obstacles)
    if chain.carriage_mocap >= 0:  # draw the introducer the tentacle is deployed from
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, chain.design.base_quaternion)
        length = chain.design.total_length
        centre = np.asarray(chain.design.base_position, float) - 0.5 * length * rot.reshape(3, 3)[:, 2]
        obstacles += (Obstacle("capsule", centre, np.asarray(chain.design.base_quaternion, float),
                               np.array([1.25 * layout.bodies[0].radius, 0.5 * length]), "introducer"),)
    lumen_wall = None
    if scenario.lumen is not None:  # the cavity surface the wall's geoms were made of (built once per lumen)
        from tentacle_sim.chain.lumen_wall import wall_mesh

        mesh = wall_mesh(scenario.lumen)
        lumen_wall = LumenMesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    return RecordingInfo(
        name=scenario.name,
        body_names=tuple(b.name for b in layout.bodies),
        body_radii=np.array([b.radius for b in layout.bodies]),
        body_lengths=np.array([b.length for b in layout.bodies]),
        magnets=magnets,
        obstacles=obstacles,
        desired_path=scenario.desired_path,
        metric_names=tuple(scenario.metric_names),
        attachments=dict(scenario.attachments),
        base_position=np.asarray(chain.design.base_position, float),
        base_quaternion=np.asarray(chain.design.base_quaternion, float),
        external_magnets=tuple(m.name for m in scenario.external.magnets),
        lumen_wall=lumen_wall,
    )


def _wall_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the lumen wall's geoms (names starting with `lumen_wall.WALL_NAME`)."""
    from tentacle_sim.chain.lumen_wall import WALL_NAME

    return np.array([i for i in range(model.ngeom) if model.geom(i).name.startswith(WALL_NAME)], dtype=int)


def frame_schedule(settings) -> tuple[int, int]:
    """(total steps, steps between recorded frames) of a scenario's `simulation` settings.

    The record interval is rounded to whole steps, at least one.
    """
    return (int(round(settings.duration / settings.timestep)),
            max(1, int(round(settings.record_interval / settings.timestep))))


def frame_steps(total_steps: int, steps_per_frame: int) -> Iterator[int]:
    """Step indices of the recorded frames: every `steps_per_frame`-th step and always the last.

    A generator, so a long run holds no schedule in memory.
    """
    yield from range(0, total_steps + 1, steps_per_frame)
    if total_steps % steps_per_frame:
        yield total_steps  # always record the end of the run


def _close_all(recorders: Iterable[Recorder]) -> int | None:
    """Close every recorder with stop signals held back; the signal that arrived meanwhile, or None."""
    try:
        with deferred():
            for rec in recorders:
                rec.close()
    except KeyboardInterrupt as exc:
        return signal_of(exc)
    return None


@single_threaded_blas
def run_replay(scenario: Scenario, recorders: Sequence[Recorder] = (), *,
               progress: Callable[[float], None] | None = None,
               stability_interval: float = 0.1, stop_signals: Iterable[int] = (),
               native: bool | None = None, blocks: bool = True) -> ReplayResult:
    """Replay `scenario`, writing every recorded frame to each recorder.

    Recorders are opened here and closed in every exit path (end, divergence, Ctrl-C, the
    `stop_signals`). A divergence or a stop signal ends the run early and is reported in the
    result, not raised. Memory: the time and the metric row of every frame are kept (the
    expectations and the result need them), so they grow with the run; the frame schedule is a
    generator and the recorders stream to disk.

    Args:
        scenario: A `tentacle_sim.scenario.model.Scenario`.
        recorders: Sinks for the frames.
        progress: Called with the simulation time [s] after each recorded frame.
        stability_interval: Time between stability checks (Hessian eigenvalue) [s].
        stop_signals: Signals that stop the run like Ctrl-C, for example ``(signal.SIGTERM,)``;
            their handlers are replaced for the run only (main thread), and restored after. By
            default no process-wide handler changes.
        native: Where the m x B load is computed. None (the default): in the native MuJoCo plugin
            wherever it loads and models the scenario (`native_wrench.unsupported_by_plugin`),
            else the numpy `MagneticWrench` (the result's `notice` says why). True: the plugin
            (OSError when it does not load, NotAvailableError when it cannot model the
            scenario). False: numpy, per step (the check; the same steps to rounding).
        blocks: On the native path, step between recorded frames in ``mujoco.rollout``
            (`runs.blocks`); False steps the same inputs one ``mj_step`` at a time from Python
            (a check: the same bits).
    """
    with stop_on(stop_signals):
        return _run(scenario, recorders, progress, stability_interval, native, blocks)


def native_engine(scenario: Scenario, native: bool | None) -> tuple[bool, str | None]:
    """(whether the replay runs on the native plugin, why not when it could have: one line or None)."""
    if native is False:
        return False, None
    from tentacle_sim.chain.native_wrench import unsupported_by_plugin

    reason = unsupported_by_plugin(scenario)
    if native and reason:
        raise NotAvailableError(f"{scenario.path}: {reason}; replay it without --native")
    if native:
        return True, None
    if reason is None:
        from tentacle_sim.native.build import plugin_unavailable_reason

        reason = plugin_unavailable_reason()
    return reason is None, reason


RECORD_BLOCK = 250
"""Frames simulated before they are written: recorders are out of the stepping loop, memory bounded."""

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # physics, controls and mocap (the carriage)


def _state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    out = np.empty(mujoco.mj_stateSize(model, _STATE))
    mujoco.mj_getState(model, data, out, _STATE)
    return out


@dataclass(frozen=True, eq=False)
class StoredFrame:
    """A recorded instant as the stepping loop keeps it for the recorders.

    Attributes:
        time: Simulation time [s].
        state: MuJoCo integration state (``mjSTATE_INTEGRATION``): time, qpos, qvel, act, controls, mocap.
        field: Applied homogeneous field [T], shape (3,).
        metrics: The frame's metric row (`metrics.FrameMetrics`).
        wall_time: Wall-clock time since the loop started [s].
        external_positions, external_moments: External magnets [m], [A m^2], shape (n, 3).
        contact_points, contact_normals, contact_forces: The lumen wall's contacts after the
            step (`anatomy.wall.wall_contact_forces`), or None without a lumen.
    """

    time: float
    state: np.ndarray
    field: np.ndarray
    metrics: np.ndarray
    wall_time: float
    external_positions: np.ndarray
    external_moments: np.ndarray
    contact_points: np.ndarray | None = None
    contact_normals: np.ndarray | None = None
    contact_forces: np.ndarray | None = None


def frame_from_state(chain: Chain, data: mujoco.MjData, stored: StoredFrame) -> Frame:
    """The recorders' `Frame` of a stored instant (kinematics recomputed in `data`, a scratch MjData)."""
    mujoco.mj_setState(chain.model, data, stored.state, _STATE)
    mujoco.mj_kinematics(chain.model, data)
    poses = magnet_poses(chain, data)
    contacts = {} if stored.contact_forces is None else {
        "contact_points": stored.contact_points, "contact_normals": stored.contact_normals,
        "contact_forces": stored.contact_forces}
    return Frame(
        time=stored.time,
        body_positions=data.xpos[chain.body_ids].copy(),
        body_quaternions=data.xquat[chain.body_ids].copy(),
        centreline=centreline(chain, data),
        magnet_positions=np.array([p.position for p in poses]).reshape(-1, 3),
        magnet_moments=np.array([p.moment for p in poses]).reshape(-1, 3),
        field=stored.field,
        metrics=stored.metrics,
        wall_time=stored.wall_time,
        external_positions=stored.external_positions,
        external_moments=stored.external_moments,
        **contacts,
    )


def write_stored_frames(chain: Chain, data: mujoco.MjData, stored: list[StoredFrame],
                        recorders: Sequence[Recorder]) -> None:
    """Hand stored frames to every recorder, in order, removing each from `stored` once written:
    a frame reaches every recorder or none, and after an interrupt `stored` holds exactly the
    frames not written yet."""
    while stored:
        frame = frame_from_state(chain, data, stored[0])
        with deferred():  # written everywhere and dropped together
            for rec in recorders:
                rec.write(frame)
            del stored[0]


LOOKAHEAD_STEPS = 1000
"""Most steps one ``mujoco.rollout`` call of a native replay runs past the frame it was asked for
(`blocks.ReplayInputs.advance`'s `ahead`), for chains that cannot collide: the later frames are
then set from its stored states instead of a rollout call each (a call costs about as much as
a few steps)."""


def _run(scenario: Scenario, recorders: Sequence[Recorder], progress, stability_interval: float,
         native: bool | None = None, blocks: bool = True) -> ReplayResult:
    use_native, notice = native_engine(scenario, native)
    chain = build_scenario_chain(scenario, native=use_native)
    collision_free = cannot_collide(chain.model)  # before the introducer clears any contact bits
    field = scenario.applied_field
    introducer = Introducer(chain, scenario.insertion) if scenario.insertion is not None else None
    settings = scenario.simulation
    total_steps, steps_per_frame = frame_schedule(settings)

    def frame_field(step: int, t: float) -> np.ndarray:
        """The applied field at a recorded frame [T]."""
        return np.asarray(field.field(t), dtype=float)

    if use_native:  # the load is inside mj_step and every per-step input is known: MuJoCo's own loop
        from tentacle_sim.runs.blocks import replay_inputs

        sim = Simulator(chain)
        if introducer is not None:
            introducer.before_step(sim.data, 0.0)
            mujoco.mj_forward(chain.model, sim.data)
        try:
            inputs = replay_inputs(chain, field, total_steps, introducer, sim.data, external=scenario.external)
        except NotAvailableError:  # inputs the plan does not know: Python writes them every step
            from tentacle_sim.chain.native_wrench import PluginField

            sim.hooks = [*([introducer] if introducer else []), PluginField(chain.model, field, scenario.external)]
            advance = sim.step
        else:
            # a chain that cannot touch anything: one rollout spans many frames, each frame set from its stored state
            ahead = LOOKAHEAD_STEPS if collision_free else 0

            def advance(n: int) -> None:
                inputs.advance(sim, inputs.done + n, blocks=blocks, ahead=ahead)

            # the frames' fields too, all at once (a cubic or rotating field costs a SciPy call each)
            from tentacle_sim.runs.blocks import field_sequence

            at = np.fromiter(frame_steps(total_steps, steps_per_frame), dtype=np.int64)
            fields = dict(zip(at.tolist(), field_sequence(field, np.round(at * settings.timestep, 9))))
            frame_field = lambda step, t: fields[step]  # noqa: E731
    else:
        hooks = [introducer] if introducer else []
        sim = Simulator(chain, [MagneticWrench(chain, field, scenario.external)], hooks)
        if introducer is not None:
            introducer.before_step(sim.data, 0.0)
            mujoco.mj_forward(chain.model, sim.data)
        advance = sim.step
    metrics = FrameMetrics(scenario.metric_names, chain, introducer, stability_interval,
                           path=scenario.desired_path, lumen=scenario.lumen,
                           deployed_length=scenario.deployed_length)
    times, rows = [], []
    diverged, stopped_by = None, None
    info = recording_info(scenario, chain)
    opened = []
    block: list[StoredFrame] = []  # simulated frames not yet handed to the recorders
    scratch = mujoco.MjData(chain.model) if recorders else None
    wall_ids = _wall_geom_ids(chain.model) if recorders and scenario.lumen is not None else None
    if wall_ids is not None:
        from tentacle_sim.anatomy.wall import wall_contact_forces
    try:
        for rec in recorders:
            opened.append(rec)  # closed even if open() stops half-way (an interrupt)
            rec.open(info)
        t_start = time.perf_counter()  # the loop's cost; opening (imports) is not per-step work
        previous = 0
        for step in frame_steps(total_steps, steps_per_frame):
            if step > previous:
                try:
                    advance(step - previous)
                except SimulationDiverged as exc:
                    diverged = str(exc)
                    break
                previous = step
            t = round(step * settings.timestep, 9)  # no drift from summed steps
            mujoco.mj_kinematics(chain.model, sim.data)
            b = frame_field(step, t)
            if not np.isfinite(b).all():
                diverged = f"the field source returned a non-finite field {b.tolist()} T at t = {t:.6g} s"
                break
            if opened or metrics.check_due(t):  # the stored frame and the stability check read the external magnets
                dipoles = scenario.external.at(t)
                metrics.state.external = dipoles
            try:
                values = metrics.values(sim.data, t, b)  # the poses are the recorders', from the stored state
            except SimulationDiverged as exc:  # e.g. a wall force no body can make (lumen_wall.contact_force_bound)
                diverged = str(exc)
                break
            times.append(t)
            rows.append(values)
            if opened:
                # the wall's contacts of the step, as the lumen metrics read them (mj_kinematics keeps them)
                contacts = wall_contact_forces(chain.model, sim.data, wall_ids) if wall_ids is not None else ()
                block.append(StoredFrame(t, _state(chain.model, sim.data), b, values, time.perf_counter() - t_start,
                                         dipoles.positions, dipoles.moments, *contacts))
                if len(block) >= RECORD_BLOCK:
                    write_stored_frames(chain, scratch, block, opened)
            if progress is not None:
                progress(t)
        write_stored_frames(chain, scratch, block, opened)
    except KeyboardInterrupt as exc:
        stopped_by = signal_of(exc)
    finally:
        try:
            if block:  # what was simulated before a divergence or a stop still reaches the files
                write_stored_frames(chain, scratch, block, opened)
        except KeyboardInterrupt as exc:  # a second stop: close what there is
            stopped_by = stopped_by if stopped_by is not None else signal_of(exc)
        late = _close_all(opened)  # a signal while closing still ends the run as an interrupt
        stopped_by = stopped_by if stopped_by is not None else late
        wall = time.perf_counter() - t_start if "t_start" in locals() else 0.0
    times_arr = np.array(times)
    values = np.array(rows).reshape(len(rows), len(metrics.names))
    series = {n: values[:, i] for i, n in enumerate(metrics.names)}
    results = evaluate_all(scenario.expectations, times_arr, series) if len(times_arr) else ()
    return ReplayResult(scenario.name, times_arr, series, tuple(results), wall,
                        float(times_arr[-1]) if len(times_arr) else 0.0, diverged, stopped_by is not None,
                        stopped_by, "native" if use_native else "numpy", notice)
