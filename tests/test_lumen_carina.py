"""A tip pressed onto a carina (tube_sdf.c's junction blend, issue 19): it rests on the ridge, within
0.2 mm of the sharp union of tubes that `Lumen.clearance` measures against, and the wall carries the
push (closed form: the net wall force along the push equals it, 2 %).

The scene is a raw MjSpec (no tentacle_sim builder), the ``discrete`` integrator at 5 ms and the wall
defaults of `anatomy.wall.add_lumen_wall`: a Y (a trunk of radius 2.5 mm along -z, two 2 mm
daughters at +-35 deg in the x-z plane, so the carina's ridge crosses the trunk's axis at
z = -2 mm / sin 35 deg) and one capsule (radius 1 mm, a 2.5 mm link of 14 mg, the study's catheter)
on a vertical slide along the trunk's axis or 0.3 mm (in the bifurcation's plane) or 0.5 mm (across
it) off it, its tip started inside the contact margin above the ridge and pushed down by a constant
force. With the junction's blend of the previous release, a smooth maximum that cut the ridge by up
to k/4 = 0.25 mm (k the fillet, half the smallest radius), the tip sank 1.8-1.9 mm into the sharp
wall under 2 mN (measured), and 0.6-1.4 mm off the axis on the sharp (unblended) ridge.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tentacle_sim.anatomy.wall import DEFAULT_MARGIN, add_lumen_wall, tube_segments, wall_geom_ids, wall_net_force

DT = 0.005
ALLOWED = 0.2e-3      # deepest a body point may lie beyond the wall [m]
TOLERANCE = 0.02      # closed-form force check
RADIUS = 1e-3         # capsule radius [m]
HALF = 1.25e-3        # capsule half-length [m]
MASS = 1.4e-5         # [kg]
ANGLE = np.radians(35.0)
TRUNK, DAUGHTER, LENGTH = 2.5e-3, 2e-3, 0.02
RIDGE = -DAUGHTER / np.sin(ANGLE)  # where the daughters' inner walls meet on the trunk's axis [m]


def _rows() -> np.ndarray:
    ends = [np.array([np.sin(s * ANGLE), 0.0, -np.cos(s * ANGLE)]) * LENGTH for s in (1, -1)]
    return np.vstack([tube_segments([[0, 0, LENGTH], [0, 0, 0]], TRUNK)]
                     + [tube_segments([[0, 0, 0], e], DAUGHTER) for e in ends])


def _sharp_phi(rows: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The sharp union's distance, computed here: max over segments of r - |q - foot| (untapered)."""
    a, ab = rows[:, :3], rows[:, 3:6] - rows[:, :3]
    t = np.clip(np.einsum("kmi,mi->km", q[:, None] - a[None], ab) / np.einsum("mi,mi->m", ab, ab), 0, 1)
    return np.max(rows[:, 6] - np.linalg.norm(q[:, None] - a[None] - t[..., None] * ab[None], axis=2), axis=1)


def _surface_offsets() -> np.ndarray:
    """Points on the vertical capsule's surface relative to its centre (k, 3) [m]: 11 rings of 64
    round the cylinder, and its lower cap (the one on the ridge) every 1.5 deg of polar angle."""
    theta = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)])
    side = (RADIUS * ring[None] + np.array([0, 0, 1.0])[None, None] * np.linspace(-HALF, HALF, 11)[:, None, None])
    polar = np.linspace(0, np.pi / 2, 61)[:, None]
    cap = RADIUS * np.stack([np.sin(polar) * ring[None, :, 0], np.sin(polar) * ring[None, :, 1],
                             -np.cos(polar) + 0 * ring[None, :, 0]], axis=-1) - [0, 0, HALF]
    return np.vstack([side.reshape(-1, 3), cap.reshape(-1, 3)])


SURFACE = _surface_offsets()


def _capsule_surface(centre: np.ndarray) -> np.ndarray:
    return centre + SURFACE


def _touching_height(rows: np.ndarray, x: float, y: float) -> float:
    """Height of the capsule's centre on the vertical line (x, y) where its surface comes within half
    the contact margin of the sharp wall (bisection between clear, z = 0, and deep in the ridge)."""
    clear, deep = 0.0, RIDGE + HALF
    for _ in range(30):
        z = 0.5 * (clear + deep)
        if np.min(_sharp_phi(rows, _capsule_surface(np.array([x, y, z])))) > 0.5 * DEFAULT_MARGIN:
            clear = z
        else:
            deep = z
    return clear


@pytest.mark.parametrize("offset", [(0.0, 0.0), (3e-4, 0.0), (0.0, 5e-4)])
@pytest.mark.parametrize("force", [2e-3, 1e-2])
def test_a_tip_pressed_onto_a_carina_rests_on_the_ridge(force, offset):
    from tentacle_sim.native.tube_sdf_build import load_tube_sdf_plugin

    try:
        load_tube_sdf_plugin()
    except OSError as exc:
        pytest.skip(str(exc))
    rows = _rows()
    spec = mujoco.MjSpec()
    spec.option.timestep = DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.gravity = [0, 0, 0]
    names = add_lumen_wall(spec, None, segments=rows)
    start = _touching_height(rows, *offset)  # the tip inside the contact margin
    body = spec.worldbody.add_body(name="tip", pos=[*offset, start])
    body.add_joint(name="slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], damping=1e-3)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[RADIUS, HALF, 0], mass=MASS, contype=1, conaffinity=2)
    model = spec.compile()
    data = mujoco.MjData(model)
    tip = model.body("tip").id
    data.xfrc_applied[tip, 2] = -force
    deepest = -np.inf
    for step in range(200):  # 1 s
        mujoco.mj_step(model, data)
        if step % 5 == 0:
            deepest = max(deepest, -np.min(_sharp_phi(rows, _capsule_surface(data.xpos[tip]))))
    mujoco.mj_forward(model, data)
    assert deepest < ALLOWED
    assert data.xpos[tip, 2] > start - ALLOWED  # on the ridge, not through the seam
    assert wall_net_force(model, data, wall_geom_ids(model, names))[2] == pytest.approx(force, rel=TOLERANCE)
    assert abs(data.qvel[0]) < 1e-4  # at rest
