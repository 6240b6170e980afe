"""`metrics.FrameMetrics` and `magnet_poses`, vectorized, against the implementation they replaced.

The reference below is the per-magnet, per-name code as it stood (copied, renamed `*_ref`), with
the desired path's evaluation and the FTL samples as they stood too (`path_points_ref`,
`exposed_samples_ref`: `geometry.path` before its per-frame costs were cut), run on the same MuJoCo
states: shipped scenarios (two magnets, an introducer and a path, an external magnet), a replay
inside a lumen, random hinge angles and fields (stability checks both ways), and stepped runs
(the introducer deploying the tentacle along its path). The rewrites reorder no arithmetic, so the
metrics agree to rounding: 1e-15 relative (they are bitwise equal on the development machine; the
margin is a few units in the last place for another BLAS). Random states are checked at 1e-12.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import mujoco
import numpy as np
import pytest

from tentacle_sim.chain.builder import CLAMP, Chain
from tentacle_sim.chain.energy import ChainState, hessian
from tentacle_sim.chain.insertion import Introducer
from tentacle_sim.chain.metrics import (FrameMetrics, MagnetPose, centreline_at, ftl_error, magnet_poses,
                                        path_distance)
from tentacle_sim.chain.simulator import Simulator
from tentacle_sim.chain.wrench import MagneticWrench
from tentacle_sim.constants import MU0
from tentacle_sim.geometry.path import DesiredPath, exposed_samples, load_path
from tentacle_sim.geometry.rotations import quat_to_matrix
from tentacle_sim.runs.replay import build_scenario_chain, run_replay
from tentacle_sim.scenario.reader import load_scenario, parse_scenario
from tentacle_sim.shipped import shipped_model

if TYPE_CHECKING:
    from tentacle_sim.anatomy.lumen import Lumen

ROOT = Path(__file__).resolve().parents[1]


# ---- the reference: tentacle_sim/geometry/path.py before its per-frame costs were cut -----------------

def path_points_ref(path: DesiredPath, sigma, tangent: bool = False) -> np.ndarray:
    """`DesiredPath.points` (or `tangents`) as `_locate` and `_evaluate` stood."""
    s = np.atleast_1d(np.asarray(sigma, dtype=float))
    if s.ndim != 1:
        raise ValueError(f"sigma must be a 1-D array, got shape {s.shape}")
    length = float(path.knots[-1])
    slack = 1e-12 * length
    if not np.all(np.isfinite(s)) or np.any(s < -slack) or np.any(s > length + slack):
        raise ValueError(f"sigma must lie in [0, {length:.9g}] m (path {path.name!r})")
    s = np.clip(s, 0.0, length)
    index = np.clip(np.searchsorted(path.knots, s, side="right") - 1, 0, len(path.knots) - 2)
    if path.polyline is not None:
        step = path.polyline[index + 1] - path.polyline[index]
        lengths = np.diff(path.knots)[index][:, None]
        if tangent:
            return step / lengths
        return path.polyline[index] + step * ((s - path.knots[index])[:, None] / lengths)
    out = np.empty((len(s), 3))
    for i, piece in enumerate(path.pieces):
        mask = index == i
        u = s[mask] - piece.sigma0
        out[mask] = piece.evaluate(u, tangent)
    return out


def exposed_samples_ref(exposed: float, spacing: float) -> np.ndarray:
    """`exposed_samples` as it stood."""
    n = max(2, math.ceil(exposed / spacing - 1e-9) + 1)
    return np.linspace(0.0, exposed, n)


# ---- the reference: tentacle_sim/chain/metrics.py before vectorization -------------------------------

def quat_of_matrix_ref(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix, shape (3, 3)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return q


def swing_twist_ref(q_rel: np.ndarray) -> tuple[float, float]:
    """Bend and twist [rad] of the rotation `q_rel` (w, x, y, z) from rest, about local z.

    Q = Q_swing * Q_twist, Q_twist about d3 by psi in (-pi, pi], Q_swing about an axis normal to
    d3 by theta >= 0 (the angle between the rest and current tangent).

    Returns:
        (theta, psi) [rad].
    """
    w, x, y, z = q_rel
    psi = 2.0 * np.arctan2(z, w)
    psi = (psi + np.pi) % (2 * np.pi) - np.pi
    if psi <= -np.pi:
        psi += 2 * np.pi
    # the tangent d3 is rotated only by the swing: cos(theta) = R[2, 2]
    r22 = 1.0 - 2.0 * (x * x + y * y)
    theta = float(np.arccos(np.clip(r22, -1.0, 1.0)))
    return theta, float(psi)


def _rest_rotation_ref(chain: Chain) -> np.ndarray:
    return quat_to_matrix(chain.design.base_quaternion)


def magnet_poses_ref(chain: Chain, data: mujoco.MjData) -> list[MagnetPose]:
    """Bend, twist, position and moment of each magnet (kinematics must be current).

    A magnet flush with the clamp is part of it (see `tentacle_sim.chain.builder.CLAMP`): bend and twist
    0, position the clamp's (or the insertion carriage's) frame plus its offset along the axis.
    """
    r0 = _rest_rotation_ref(chain)
    out = []
    offsets = chain.magnet_offsets()
    body_ids = chain.magnet_body_ids
    for i, m in enumerate(chain.design.magnets):
        bid = body_ids[i]
        rot = data.xmat[bid].reshape(3, 3)
        if chain.layout.magnet_bodies[i] == CLAMP:  # the clamp's frame is the rest frame
            theta, psi = 0.0, 0.0
        else:
            theta, psi = swing_twist_ref(quat_of_matrix_ref(r0.T @ rot))
        position = data.xpos[bid] + rot @ offsets[i]
        moment = rot @ (m.remanence / MU0 * m.volume * np.asarray(m.direction, dtype=float))
        out.append(MagnetPose(m.name, theta, psi, position.copy(), moment))
    return out


def centreline_ref(chain: Chain, data: mujoco.MjData) -> np.ndarray:
    """Polyline proximal end -> joints -> tip, world frame [m], shape (nbody + 2, 3).

    The proximal end is the clamp, or the insertion carriage when the tentacle is deployed
    through an introducer (then part of the polyline lies inside the introducer).
    """
    root = chain.root_body_id
    tip = data.site("tip").xpos
    return np.vstack([data.xpos[root], data.xpos[chain.body_ids], tip])


def tip_position_ref(chain: Chain, data: mujoco.MjData) -> np.ndarray:
    """Tip of the tentacle, world frame [m], shape (3,)."""
    return data.site("tip").xpos.copy()


def centreline_at_ref(chain: Chain, data: mujoco.MjData, arcs: np.ndarray) -> np.ndarray:
    """Centreline points at material arc lengths `arcs` from the proximal end [m], world frame.

    A point on body b lies on b's local z axis, ``arc - start_b`` from its joint; arcs before the
    first joint lie on the clamp (or the insertion carriage). Kinematics must be current.

    Args:
        chain: The chain.
        data: Its data, kinematics computed.
        arcs: Material arc lengths in [0, total length] [m], shape (n,).

    Returns:
        Points [m], shape (n, 3).
    """
    arcs = np.asarray(arcs, dtype=float).reshape(-1)
    starts = np.array([b.start for b in chain.layout.bodies])
    index = np.searchsorted(starts, arcs, side="right") - 1
    root = chain.root_body_id
    ids = np.where(index >= 0, chain.body_ids[np.maximum(index, 0)], root)
    local = arcs - np.where(index >= 0, starts[np.maximum(index, 0)], 0.0)
    rot_z = data.xmat[ids].reshape(-1, 3, 3)[:, :, 2]
    return data.xpos[ids] + local[:, None] * rot_z


def path_distance_ref(point: np.ndarray, path: np.ndarray) -> float:
    """Distance from `point` to the polyline `path` [m], shape (n, 3)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30), 0, 1)
    closest = a + t[:, None] * ab
    return float(np.min(np.linalg.norm(closest - point, axis=1)))


def ftl_error_ref(chain: Chain, data: mujoco.MjData, path: DesiredPath, exposed: float) -> float:
    """Follow-the-leader error [m]: max over the exposed body of |body(sigma) - P(sigma)|.

    sigma is the arc length from the introducer exit (body) and from the path's first point
    (path), sampled every half link length on [0, exposed]; body points beyond the path's end
    are compared with its end point. Kinematics must be current.
    """
    sigma = exposed_samples_ref(exposed, 0.5 * chain.design.link_length)  # as the planner measures it
    body = centreline_at_ref(chain, data, chain.design.total_length - exposed + sigma)
    target = path_points_ref(path, np.minimum(sigma, float(path.knots[-1])))
    return float(np.max(np.linalg.norm(body - target, axis=1)))


def contact_force_ref(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Sum of the normal contact forces [N] (the tentacle only touches obstacles)."""
    total = 0.0
    wrench = np.zeros(6)
    for i in range(data.ncon):
        mujoco.mj_contactForce(model, data, i, wrench)
        total += abs(wrench[0])
    return total


class FrameMetricsRef:
    """`metrics.FrameMetrics` as it was before it was vectorized."""

    def __init__(self, names: Sequence[str], chain: Chain, introducer: Introducer | None, stability_interval: float,
                 *, path: np.ndarray | None = None, lumen: Lumen | None = None,
                 deployed_length: float | None = None):
        """
        Args:
            names: Metric names, in order (`scenario.expectations.metric_names`).
            chain: The chain whose data `compute` reads.
            introducer: The introducer, or None.
            stability_interval: Time between stability checks [s].
            path: Desired path points (n, 3) [m], world frame, or None.
            lumen: The lumen the run is in, or None.
            deployed_length: The longest exposed length [m] (the target is the path point this
                far from the exit, or the path's end); None: the path's end.
        """
        self.names = tuple(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.chain = chain
        self.path = path
        self.path_curve = DesiredPath.from_points(self.path) if self.path is not None else None
        # the target: where the deployment ends on the path, at the longest exposed length
        self.target = (None if self.path is None else
                       path_points_ref(self.path_curve, np.array([min(deployed_length or np.inf,
                                                                      float(self.path_curve.knots[-1]))]))[0])
        self.introducer = introducer
        self.axis = quat_to_matrix(chain.design.base_quaternion)[:, 2]  # the introducer's axis, fixed
        self.state = ChainState.create(chain)
        self.stability_interval = stability_interval
        self.last_check = -np.inf
        self.stable = 1.0
        self.lumen = lumen
        if self.lumen is not None:
            from tentacle_sim.chain.lumen_wall import WALL_NAME, BodySamples

            self.samples = BodySamples(chain.design)
            names = [chain.model.geom(i).name for i in range(chain.model.ngeom)]
            self.wall_ids = np.array([i for i, n in enumerate(names) if n.startswith(WALL_NAME)], dtype=int)

    def compute(self, data: mujoco.MjData, t: float, field: np.ndarray):
        poses = magnet_poses_ref(self.chain, data)
        values = np.full(len(self.names), np.nan)
        for p in poses:
            values[self.index[f"{p.name}.bend_deg"]] = np.degrees(p.bend)
            values[self.index[f"{p.name}.twist_deg"]] = np.degrees(p.twist)
            values[self.index[f"{p.name}.abs_twist_deg"]] = abs(np.degrees(p.twist))
        tip = data.site("tip").xpos
        for axis, v in zip("xyz", tip):
            values[self.index[f"tip.{axis}"]] = v
        values[self.index["field.magnitude"]] = float(np.linalg.norm(field))
        values[self.index["contact.force"]] = contact_force_ref(self.chain.model, data)
        if self.path is not None:
            values[self.index["path.error"]] = path_distance_ref(tip, self.path)
            exposed = self._exposed(data)
            values[self.index["ftl.error"]] = ftl_error_ref(self.chain, data, self.path_curve, exposed)
        if self.lumen is not None:
            self._lumen_metrics(data, values, tip)
        if t - self.last_check >= self.stability_interval - 1e-12:
            self.last_check = t
            self.stable = self._stable(data, field)
        values[self.index["stable"]] = self.stable
        return poses, values

    def _lumen_metrics(self, data: mujoco.MjData, values: np.ndarray, tip: np.ndarray) -> None:
        """`LUMEN_METRICS` of this frame into `values`."""
        from tentacle_sim.anatomy.wall import wall_contact_forces
        from tentacle_sim.chain.lumen_wall import IN_CONTACT_DISTANCE

        s = self.samples
        out = s.exposed(self._exposed(data), self.chain.design.total_length)
        clearance = float(np.min(self.lumen.clearance(centreline_at_ref(self.chain, data, s.arcs[out]))
                                 - s.radii[out]))
        _, _, forces = wall_contact_forces(self.chain.model, data, self.wall_ids)
        values[self.index["lumen.clearance"]] = clearance
        values[self.index["lumen.contact_force"]] = float(forces.sum())
        values[self.index["lumen.in_contact"]] = float(clearance < IN_CONTACT_DISTANCE or forces.size > 0)
        if self.path is not None:
            values[self.index["target.error"]] = float(np.linalg.norm(tip - self.target))

    def _exposed(self, data: mujoco.MjData) -> float:
        """Length outside the introducer [m], from where the carriage is now."""
        c = self.chain
        if c.carriage_mocap < 0:
            return c.design.total_length
        offset = float((data.mocap_pos[c.carriage_mocap] - c.design.base_position) @ self.axis)
        return float(np.clip(c.design.total_length + offset, 0.0, c.design.total_length))

    def _stable(self, data: mujoco.MjData, field: np.ndarray) -> float:
        """1.0 when the energy is locally convex in the free hinges here (stable), else 0.0."""
        st = self.state
        st.data.qpos[:] = data.qpos
        st.data.mocap_pos[:] = data.mocap_pos
        st.data.mocap_quat[:] = data.mocap_quat
        q = data.qpos[self.chain.hinge_qpos]
        h = hessian(st, q, field)
        if self.introducer is not None:
            free = self.introducer.free
            h = h[np.ix_(free, free)]
        if h.size == 0:
            return 1.0
        return float(np.linalg.eigvalsh(h)[0] > 0)


# ---- the comparison ---------------------------------------------------------------------------------

from test_lumen_recording import SCENARIO as LUMEN_SCENARIO  # noqa: E402  (the catheter leaning on the curved tube)


def _scenario(name: str, tmp_path: Path):
    if name == "lumen":
        path = tmp_path / "lumen_metrics.toml"
        path.write_text(LUMEN_SCENARIO)
        return load_scenario(path)
    return load_scenario(shipped_model("scenarios", name))


class _Held:
    """The introducer as the metrics see it: which hinges are out (`free`)."""

    def __init__(self, free: np.ndarray):
        self.free = free


def _states(scenario, chain, seed: int, count: int):
    """(data, t, field, introducer stand-in) at random hinge angles, insertions and fields."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(chain.model)
    design = chain.design
    axis = quat_to_matrix(design.base_quaternion)[:, 2]
    hinge_start = np.array([chain.layout.bodies[b].start for b in chain.dof_body])
    for k in range(count):
        data.qpos[chain.hinge_qpos] = rng.normal(0.0, 0.1 if k % 2 else 0.02, chain.hinge_qpos.size)
        held = None
        if chain.carriage_mocap >= 0:
            exposed = rng.uniform(0.3, 1.0) * design.total_length
            data.mocap_pos[chain.carriage_mocap] = np.asarray(design.base_position) + (exposed - design.total_length) * axis
            held = _Held(hinge_start >= design.total_length - exposed)
        mujoco.mj_forward(chain.model, data)  # kinematics and contacts
        # fields up to 50 mT in any direction: some frames stable, some not
        field = rng.normal(0.0, 0.03, 3) if k % 3 else np.zeros(3)
        yield data, 0.04 * k, field, held


@pytest.mark.parametrize("name", ["fig7_unreinforced", "fig7_reinforced", "ftl_j_curve", "epm_pull_and_steer",
                                  "insertion", "rotating_field", "lumen"])
def test_frame_metrics_match_the_per_magnet_reference(name, tmp_path):
    scenario = _scenario(name, tmp_path)
    chain = build_scenario_chain(scenario)
    stable = set()
    new = old = None
    for data, t, field, held in _states(scenario, chain, seed=len(name), count=40):
        if new is None or (held is not None):  # a new introducer state: new metric objects, as a replay has one
            kwargs = dict(path=scenario.desired_path, lumen=scenario.lumen, deployed_length=scenario.deployed_length)
            if new is None:
                new = FrameMetrics(scenario.metric_names, chain, held, 0.1, **kwargs)
                old = FrameMetricsRef(scenario.metric_names, chain, held, 0.1, **kwargs)
                if scenario.lumen is not None:  # random states press the wall as no body can: the
                    new._force_bound = np.inf   # bound's divergence is tested in test_lumen_unstable.py
            new.introducer = old.introducer = held
        new.state.external = old.state.external = scenario.external.at(t)
        poses, values = new.compute(data, t, field)
        poses_ref, values_ref = old.compute(data, t, field)
        np.testing.assert_allclose(values, values_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(new.values(data, t, field), values)  # the replay's call: the same row
        assert np.array_equal(np.isnan(values), np.isnan(values_ref))
        for p, r in zip(poses, poses_ref, strict=True):
            assert p.name == r.name
            assert p.bend == pytest.approx(r.bend, rel=1e-12, abs=1e-12)
            assert p.twist == pytest.approx(r.twist, rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(p.position, r.position, rtol=0, atol=1e-15)  # [m]
            np.testing.assert_allclose(p.moment, r.moment, rtol=1e-13, atol=1e-18)  # [A m^2]
        stable.add(values[new.index["stable"]])
    assert stable <= {0.0, 1.0}


def test_the_stability_check_decides_both_ways_as_the_eigenvalue_did():
    scenario = load_scenario(shipped_model("scenarios", "fig7_unreinforced"))
    chain = build_scenario_chain(scenario)
    new = FrameMetrics(scenario.metric_names, chain, None, 0.0)
    old = FrameMetricsRef(scenario.metric_names, chain, None, 0.0)
    seen = []
    rng = np.random.default_rng(7)
    data = mujoco.MjData(chain.model)
    # the two-segment tentacle straight, magnets along x: a field against them past ~10 mT buckles it
    for b in np.linspace(0.0, 0.06, 25):
        data.qpos[chain.hinge_qpos] = rng.normal(0.0, 1e-3, chain.hinge_qpos.size)
        mujoco.mj_kinematics(chain.model, data)
        field = np.array([-b, 0.0, 0.0])
        a = new.compute(data, b, field)[1][new.index["stable"]]
        r = old.compute(data, b, field)[1][old.index["stable"]]
        assert a == r
        seen.append(a)
    assert set(seen) == {0.0, 1.0}


def test_magnet_poses_follow_the_chain_they_are_asked_about():
    # the per-chain cache is by identity: a second chain of another design gets its own magnets
    a = build_scenario_chain(load_scenario(shipped_model("scenarios", "fig7_unreinforced")))
    b = build_scenario_chain(load_scenario(shipped_model("scenarios", "epm_pull_and_steer")))
    for chain in (a, b, a):
        data = mujoco.MjData(chain.model)
        data.qpos[chain.hinge_qpos] = 0.05
        mujoco.mj_kinematics(chain.model, data)
        got, ref = magnet_poses(chain, data), magnet_poses_ref(chain, data)
        assert [p.name for p in got] == [p.name for p in ref]
        for p, r in zip(got, ref):
            assert (p.bend, p.twist) == pytest.approx((r.bend, r.twist), rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(p.position, r.position, rtol=0, atol=1e-15)


def _stepped(scenario, chain, introducer, steps: int, every: int):
    """(data, t, field) every `every` steps of a numpy-stepped run (the introducer deploying), `steps` in all."""
    sim = Simulator(chain, [MagneticWrench(chain, scenario.applied_field, scenario.external)],
                    [introducer] if introducer is not None else [])
    if introducer is not None:
        introducer.before_step(sim.data, 0.0)
        mujoco.mj_forward(chain.model, sim.data)
    dt = scenario.simulation.timestep
    for k in range(0, steps, every):
        sim.step(every)
        mujoco.mj_kinematics(chain.model, sim.data)
        t = round((k + every) * dt, 9)
        yield sim.data, t, np.asarray(scenario.applied_field.field(t), dtype=float)


@pytest.mark.parametrize("name", ["fig7_unreinforced", "ftl_j_curve", "insertion", "epm_pull_and_steer", "lumen"])
def test_stepped_frames_match_the_reference_to_rounding(name, tmp_path):
    # the states a replay meets: the introducer deploying the tentacle, the exposed length growing
    # frame by frame (the FTL samples and the path's pieces change every frame), contacts
    scenario = _scenario(name, tmp_path)
    chain = build_scenario_chain(scenario)
    introducer = Introducer(chain, scenario.insertion) if scenario.insertion is not None else None
    kwargs = dict(path=scenario.desired_path, lumen=scenario.lumen, deployed_length=scenario.deployed_length)
    new = FrameMetrics(scenario.metric_names, chain, introducer, 0.1, **kwargs)
    old = FrameMetricsRef(scenario.metric_names, chain, introducer, 0.1, **kwargs)
    sim = scenario.simulation
    steps = min(int(round(sim.duration / sim.timestep)), 1600)
    every = max(1, int(round(sim.record_interval / sim.timestep)))
    exposed = []
    for data, t, field in _stepped(scenario, chain, introducer, steps, every):
        new.state.external = old.state.external = scenario.external.at(t)
        values = new.values(data, t, field)
        poses, row = new.compute(data, t, field)  # the same frame again: no second check
        poses_ref, values_ref = old.compute(data, t, field)
        np.testing.assert_allclose(values, values_ref, rtol=1e-15, atol=0)
        np.testing.assert_array_equal(row, values)
        for p, r in zip(poses, poses_ref, strict=True):
            assert (p.bend, p.twist) == pytest.approx((r.bend, r.twist), rel=1e-15, abs=0)
            np.testing.assert_allclose(p.position, r.position, rtol=0, atol=2e-17)  # [m], 3 ulp at 4 cm
            # one product per magnet before, one einsum now: a few ulp of the moment's size
            np.testing.assert_allclose(p.moment, r.moment, rtol=0, atol=1e-15 * np.linalg.norm(r.moment))  # [A m^2]
        exposed.append(new._exposed(data))
    if introducer is not None:  # the run deployed: the samples changed from frame to frame
        assert exposed[-1] > exposed[0] + 5 * chain.design.link_length


def _paths():
    """A polyline path (a scenario's [path], as the metrics measure it) and an exact composite one."""
    scenario = load_scenario(shipped_model("scenarios", "ftl_j_curve"))
    polyline = DesiredPath.from_points(scenario.desired_path)
    design = scenario.design
    composite = load_path(shipped_model("paths", "j_curve"), base_position=design.base_position,
                          base_quaternion=design.base_quaternion)
    return polyline, composite


def test_desired_paths_evaluate_as_the_reference():
    rng = np.random.default_rng(11)
    for path in _paths():
        length = float(path.knots[-1])
        slack = 0.5e-12 * length  # inside the slack `points` accepts, either side
        sigma = np.concatenate([rng.uniform(0.0, length, 500), path.knots, [-slack, length + slack, 0.0, length],
                                np.nextafter(path.knots[1:-1], 0.0), np.nextafter(path.knots[1:-1], np.inf)])
        for s in (sigma, np.sort(sigma), sigma[:1], np.array([]), 0.5 * length):
            np.testing.assert_array_equal(path.points(s), path_points_ref(path, s))
            np.testing.assert_array_equal(path.tangents(s), path_points_ref(path, s, tangent=True))
        assert path.points(0.5 * length).shape == (1, 3)
        assert path.points(np.array([])).shape == (0, 3)
        for bad in ([np.nan], [np.inf], [-np.inf], [-1e-9 * length], [length * (1 + 1e-9)], [0.0, np.nan]):
            with pytest.raises(ValueError, match="sigma must lie in"):
                path.points(np.array(bad))
        with pytest.raises(ValueError, match="1-D"):
            path.points(np.zeros((2, 2)))


def test_exposed_samples_are_linspace_to_the_bit():
    rng = np.random.default_rng(5)
    spacings = (5e-4, 1e-3, 0.3e-3)
    for exposed in [0.0, 5e-324, 1e-310, 1e-9, *rng.uniform(0.0, 0.08, 300), 0.04, 0.0405]:
        for spacing in spacings:
            got = exposed_samples(exposed, spacing)
            ref = exposed_samples_ref(exposed, spacing)
            assert got.dtype == ref.dtype and got.shape == ref.shape
            assert np.array_equal(got, ref), (exposed, spacing)
            assert got[0] == 0.0 and got[-1] == exposed and np.all(np.diff(got) <= spacing * (1 + 1e-9))


def test_public_helpers_match_the_reference():
    scenario = load_scenario(shipped_model("scenarios", "ftl_j_curve"))
    chain = build_scenario_chain(scenario)
    polyline, composite = _paths()
    for data, t, field, _ in _states(scenario, chain, seed=2, count=20):
        tip = data.site("tip").xpos
        assert path_distance(tip, scenario.desired_path) == pytest.approx(
            path_distance_ref(tip, scenario.desired_path), rel=1e-15, abs=0)
        exposed = float(np.clip(chain.design.total_length + (data.mocap_pos[chain.carriage_mocap]
                                                              - chain.design.base_position)
                                @ quat_to_matrix(chain.design.base_quaternion)[:, 2], 0.0, chain.design.total_length))
        for path in (polyline, composite):
            assert ftl_error(chain, data, path, exposed) == pytest.approx(ftl_error_ref(chain, data, path, exposed),
                                                                        rel=1e-15, abs=0)
        arcs = np.linspace(0.0, chain.design.total_length, 57)
        np.testing.assert_allclose(centreline_at(chain, data, arcs), centreline_at_ref(chain, data, arcs),
                                   rtol=0, atol=1e-17)  # [m]


def test_the_stability_checks_of_a_replay_see_the_external_magnets_of_their_time(monkeypatch):
    # the replay reads the external magnets only where something uses them (a check, a recorder):
    # each check must still see the magnets where they are at that frame, not where they last were
    scenario = load_scenario(shipped_model("scenarios", "epm_pull_and_steer"))
    checked = []
    stable = FrameMetrics._stable

    def spy(self, data, field):
        now = scenario.external.at(self.last_check)
        np.testing.assert_array_equal(self.state.external.positions, now.positions)
        np.testing.assert_array_equal(self.state.external.moments, now.moments)
        checked.append(self.last_check)
        return stable(self, data, field)

    monkeypatch.setattr(FrameMetrics, "_stable", spy)
    result = run_replay(scenario)
    assert result.diverged is None
    assert len(checked) >= 0.9 * scenario.simulation.duration / 0.1
    moved = [np.linalg.norm(scenario.external.at(t).positions - scenario.external.at(0.0).positions) for t in checked]
    assert max(moved) > 1e-3  # [m] the magnet moved between checks: a stale pose would have been seen
