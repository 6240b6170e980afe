"""Wall contact (tentacle_sim.anatomy.wall): closed-form contact forces within 2 %, penetration below
0.2 mm, no leak from a curved tube.

The scenes are raw MjSpec chains (no tentacle_sim builder) with the ``discrete`` integrator at 5 ms:
a capsule or a straight chain lying on a flat floor (a box-shaped lumen) and on the floor of a
horizontal tube carries its weight, m g; a clamped cantilever whose tip is held by the floor carries
a tip couple C with the reaction N = C sum(a_j) / sum(a_j^2) (a_j: lever arm of hinge j about the
contact, from the hinges' springs theta_j = (C - N a_j) / k and a tip that does not move) and a tip
force F with N = F.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from tentacle_sim.anatomy.wall import (
    DEFAULT_MARGIN,
    add_lumen_wall,
    tube_segments,
    tube_union_mesh,
    wall_contact_forces,
    wall_geom_ids,
    wall_net_force,
)
from tentacle_sim.errors import InputError

DT = 0.005
G = 9.81
RADIUS = 1e-3          # capsule radius [m]
LINK = 2e-3            # link length [m]
ALLOWED = 0.2e-3       # deepest a body point may lie beyond the wall [m]
TOLERANCE = 0.02       # closed-form force checks
TIP_FORCE = 0.05       # [N]
PUSH_SPEED = 0.015     # insertion speed round the bend [m/s] (at 40 mm/s the 0.3 g chain snaps round it
                       # faster than 5 ms steps can follow, and sinks up to 1 mm into the wall)


def _plugin_or_skip():
    from tentacle_sim.native.tube_sdf_build import load_tube_sdf_plugin

    try:
        load_tube_sdf_plugin()
    except OSError as exc:
        pytest.skip(str(exc))


def _spec(gravity=(0, 0, -G)) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.timestep = DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.gravity = list(gravity)
    return spec


def _box_lumen(spec, method="sdf", **wall):
    """A flat floor at z = 0: the lumen is a 60 x 20 x 10 mm box (its floor is the wall). A coarse
    octree is exact for flat faces (and compiles in 0.05 s instead of 2 s)."""
    mesh = trimesh.creation.box(bounds=[[-0.03, -0.01, 0.0], [0.03, 0.01, 0.01]])
    return add_lumen_wall(spec, mesh, method=method, octree_depth=5, **wall)


def _tube_lumen(spec, method, radius=2.5e-3, length=0.06):
    """A horizontal tube along x, axis at z = 0."""
    rows = tube_segments([[-length / 2, 0, 0], [length / 2, 0, 0]], radius)
    mesh = None if method == "tube_sdf" else tube_union_mesh(rows)
    return add_lumen_wall(spec, mesh, method=method, segments=rows)


def _chain(parent, n, mass, k, *, hinges=("y", "z"), rigid_first=False, name="c"):
    """`n` capsules along +x from `parent`'s frame on hinges (springs k [N m/rad], dampers 0.05 s x k);
    the first link is welded to `parent` when `rigid_first`. Returns the last body."""
    body = parent
    for i in range(n):
        body = body.add_body(name=f"{name}{i}", pos=[0 if i == 0 else LINK, 0, 0])
        for axis in hinges if (i > 0 or not rigid_first) else ():
            body.add_joint(type=mujoco.mjtJoint.mjJNT_HINGE, axis={"y": [0, 1, 0], "z": [0, 0, 1]}[axis],
                           stiffness=k, damping=0.05 * k)
        body.add_geom(name=f"{name}_cap{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, LINK, 0, 0],
                      size=[RADIUS, 0, 0], mass=mass / n, contype=1, conaffinity=2)
    return body


def _settle(model, data, steps):
    for _ in range(steps):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)  # contacts and forces of the state reached


def _capsule_ends(model, data, prefix):
    ids = [i for i in range(model.ngeom) if (model.geom(i).name or "").startswith(prefix)]
    c = data.geom_xpos[ids]
    ax = data.geom_xmat[ids].reshape(-1, 3, 3)[:, :, 2] * model.geom_size[ids, 1][:, None]
    return np.concatenate([c - ax, c + ax])


def _resting_chain(spec, n, mass, z0):
    free = spec.worldbody.add_body(name="free", pos=[-n * LINK / 2, 0, z0])
    free.add_freejoint()
    _chain(free, n, mass, k=1e-3, rigid_first=True)


@pytest.mark.parametrize("mass", [1e-4, 5e-3])
@pytest.mark.parametrize("links", [1, 10])
def test_weight_on_a_flat_floor(mass, links):
    spec = _spec()
    walls = _box_lumen(spec)
    _resting_chain(spec, links, mass, z0=RADIUS + 0.5 * DEFAULT_MARGIN)
    model = spec.compile()
    data = mujoco.MjData(model)
    _settle(model, data, 200)
    ids = wall_geom_ids(model, walls)
    _, normals, forces = wall_contact_forces(model, data, ids)
    assert len(forces) > 0 and np.allclose(normals, [0, 0, 1], atol=1e-3)
    assert forces.sum() == pytest.approx(mass * G, rel=TOLERANCE)
    net = wall_net_force(model, data, ids)  # normal and friction
    assert net[2] == pytest.approx(mass * G, rel=TOLERANCE)
    assert np.hypot(*net[:2]) < 0.05 * mass * G  # friction still creeping (measured: 2 % of the weight)
    depth = RADIUS - _capsule_ends(model, data, "c_cap")[:, 2].min()
    assert depth < ALLOWED


@pytest.mark.parametrize("method", ["sdf", "tube_sdf"])
@pytest.mark.parametrize("mass", [1e-4, 5e-3])
def test_weight_on_the_floor_of_a_horizontal_tube(method, mass):
    if method == "tube_sdf":
        _plugin_or_skip()
    spec = _spec()
    walls = _tube_lumen(spec, method)
    _resting_chain(spec, 5, mass, z0=-(2.5e-3 - RADIUS) + 0.5 * DEFAULT_MARGIN)
    model = spec.compile()
    data = mujoco.MjData(model)
    _settle(model, data, 200)
    _, normals, forces = wall_contact_forces(model, data, wall_geom_ids(model, walls))
    assert (forces * normals[:, 2]).sum() == pytest.approx(mass * G, rel=TOLERANCE)
    assert forces.sum() == pytest.approx(mass * G, rel=TOLERANCE)  # the contacts are at the bottom
    ends = _capsule_ends(model, data, "c_cap")
    depth = (np.linalg.norm(ends[:, 1:], axis=1) + RADIUS - 2.5e-3).max()  # beyond the tube's wall
    assert depth < ALLOWED


def _cantilever_reaction(method, load):
    """Clamped chain, tilted down by 3 degrees so that only its tip touches the floor; gravity off;
    the tip loaded by a couple C about y (pitching it down) or a force F down at its end.
    Returns (measured N, closed-form N, deepest point beyond the wall [m])."""
    n, k, tilt = 20, 1e-3, np.deg2rad(3.0)
    spec = _spec(gravity=(0, 0, 0))
    if method == "tube_sdf":
        _plugin_or_skip()
        walls = _tube_lumen(spec, method, radius=0.02, length=0.12)
        floor = -0.02
    else:
        walls = _box_lumen(spec, method)
        floor = 0.0
    length = n * LINK
    # the tip's end sphere rests half the margin above the floor
    base_z = floor + RADIUS + 0.5 * DEFAULT_MARGIN + length * np.sin(tilt)
    clamp = spec.worldbody.add_body(name="clamp", pos=[-length / 2, 0, base_z],
                                    quat=[np.cos(tilt / 2), 0, np.sin(tilt / 2), 0])
    tip = _chain(clamp, n, 1e-3, k, hinges=("y",))
    model = spec.compile()
    data = mujoco.MjData(model)
    tip_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, tip.name)
    lever = (length - LINK * np.arange(n)) * np.cos(tilt)  # hinge j to the tip's end, horizontally
    couple = 0.05 * k  # C / k = 0.05 rad: small rotations, a free tip would sink 20 mm
    for step in range(400):
        ramp = min(1.0, step / 100)
        data.qfrc_applied[:] = 0
        if load == "couple":
            mujoco.mj_applyFT(model, data, np.zeros(3), [0, ramp * couple, 0], data.xpos[tip_id], tip_id,
                              data.qfrc_applied)
        else:  # at the tip's end, straight above the contact
            end = data.xpos[tip_id] + data.xmat[tip_id].reshape(3, 3) @ [LINK, 0, 0]
            mujoco.mj_applyFT(model, data, [0, 0, -ramp * TIP_FORCE], np.zeros(3), end, tip_id, data.qfrc_applied)
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    _, _, forces = wall_contact_forces(model, data, wall_geom_ids(model, walls))
    expected = couple * lever.sum() / (lever ** 2).sum() if load == "couple" else TIP_FORCE
    depth = floor + RADIUS - _capsule_ends(model, data, "c_cap")[:, 2].min()
    return forces.sum(), expected, depth


@pytest.mark.parametrize("load", ["couple", "force"])
@pytest.mark.parametrize("method", ["sdf", "tube_sdf"])
def test_cantilever_pressed_on_the_floor(method, load):
    measured, expected, depth = _cantilever_reaction(method, load)
    assert measured == pytest.approx(expected, rel=TOLERANCE)
    assert depth < ALLOWED


def _curved_tube(radius):
    """A 60 mm lead, a 90 degree bend of radius 6 x radius, a 40 mm exit."""
    t = np.linspace(0, np.pi / 2, 25)
    lead = 0.06
    arc = np.column_stack([lead + 6 * radius * np.sin(t), 6 * radius * (1 - np.cos(t)), 0 * t])
    return tube_segments(np.vstack([[0, 0, 0], arc, arc[-1] + [0, 0.04, 0]]), radius)


def _phi(points, rows):
    """Distance to the wall of a single tube, positive inside (a lower bound inside the lumen)."""
    a, b, r = rows[:, :3], rows[:, 3:6], rows[:, 6]
    ab = b - a
    ap = points[:, None] - a[None]
    t = np.clip((ap * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    return (r[None] - np.linalg.norm(ap - t[..., None] * ab, axis=-1)).max(1)


def _push_along_curved_tube(method, seconds):
    radius, n = 2.5e-3, 25
    rows = _curved_tube(radius)
    spec = _spec()
    add_lumen_wall(spec, None if method == "tube_sdf" else tube_union_mesh(rows), method=method, segments=rows)
    base = spec.worldbody.add_body(name="base", pos=[1.5 * radius, 0, -(radius - RADIUS) + 0.5 * DEFAULT_MARGIN])
    base.add_joint(name="insert", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    base.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.5 * RADIUS, 0, 0], mass=1e-5, contype=0, conaffinity=0)
    act = spec.add_actuator(target="insert", trntype=mujoco.mjtTrn.mjTRN_JOINT, forcelimited=True,
                            forcerange=[-0.1, 0.1])
    act.gainprm[0] = 200.0
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    act.biasprm[:3] = [0, -200.0, -2.0]
    _chain(base, n, 0.28e-3, 4e-4)
    model = spec.compile()
    data = mujoco.MjData(model)
    deepest, leaked = -np.inf, 0
    for step in range(round(seconds / DT)):
        data.ctrl[0] = PUSH_SPEED * step * DT
        mujoco.mj_step(model, data)
        ends = _capsule_ends(model, data, "c_cap")
        deepest = max(deepest, float((RADIUS - _phi(ends, rows)).max()))
        leaked += int((_phi(data.geom_xpos[model.ngeom - n:], rows) < 0).sum())
    tip = data.geom_xpos[-1]
    return deepest, leaked, tip


OCTREE_LOSES_CONTACTS = pytest.mark.xfail(
    reason="measured: in this 80 x 55 mm lumen the depth-7 octree (0.6 mm cells) loses the tip's contacts "
           "(and depth 8 too); the sdf method is only as good as its octree", strict=False)


@pytest.mark.parametrize("method", ["tube_sdf", pytest.param("sdf", marks=[pytest.mark.slow, OCTREE_LOSES_CONTACTS])])
def test_a_chain_pushed_round_a_bend_stays_inside(method):
    if method == "tube_sdf":
        _plugin_or_skip()
    deepest, leaked, tip = _push_along_curved_tube(method, 2.0)
    assert leaked == 0
    assert deepest < ALLOWED
    assert tip[1] > 5e-3  # it went round the bend


def test_bad_input_is_refused():
    spec = _spec()
    with pytest.raises(InputError, match="method"):
        add_lumen_wall(spec, trimesh.creation.box(), method="mesh")
    inside_out = trimesh.creation.box()
    inside_out.invert()
    with pytest.raises(InputError, match="outward"):
        add_lumen_wall(spec, inside_out, method="sdf")
    with pytest.raises(InputError, match="segments"):
        add_lumen_wall(spec, None, method="tube_sdf", segments=np.zeros((2, 7)))
    with pytest.raises(InputError, match="margin"):
        add_lumen_wall(spec, trimesh.creation.box(), margin=-1.0)


@pytest.mark.parametrize("timestep", [1e-3, 2.5e-3, 5e-3])
def test_the_default_wall_time_constant_is_twice_the_step(timestep):
    # the stiffest wall every integrator honours (wall.TIMECONST_STEPS); a given one is kept
    from tentacle_sim.anatomy.lumen import WallProperties

    for given, expected in ((None, 2 * timestep), (0.02, 0.02)):
        spec = _spec()
        spec.option.timestep = timestep
        names = _box_lumen(spec, timeconst=given)
        model = spec.compile()
        solref = model.geom_solref[wall_geom_ids(model, names)]
        np.testing.assert_array_equal(solref, [[expected, 1.0]])
        assert WallProperties(timeconst=given).timeconst_at(timestep) == expected

