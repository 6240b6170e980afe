"""Centreline extraction from closed lumen meshes, against tubes and bifurcations of known centreline."""

from __future__ import annotations

import math

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
manifold3d = pytest.importorskip("manifold3d")
pytest.importorskip("kimimaro")

from tentacle_sim.anatomy import skeleton  # noqa: E402
from tentacle_sim.anatomy.skeleton import extract_centreline  # noqa: E402
from tentacle_sim.errors import InputError  # noqa: E402

from tentacle_sim.testing.shapes import (BEND, POSE, RADIUS, STRAIGHT, TUBE_LENGTH, Y_CHILD, Y_PARENT, tree_mesh, tube_distance, tube_mesh, y_mesh)  # noqa: E402


def _direction(points: np.ndarray) -> np.ndarray:
    """Unit principal direction of the middle half of (n, 3) `points` (away from junctions), outwards."""
    middle = points[len(points) // 4:3 * len(points) // 4 + 1]
    u = np.linalg.svd(middle - middle.mean(axis=0))[2][0]
    return u * np.sign(u @ (points[-1] - points[0]))


@pytest.fixture(scope="module")
def tube() -> trimesh.Trimesh:
    return tube_mesh()


@pytest.fixture(scope="module")
def y_case():
    mesh, junction, directions = y_mesh()
    return mesh, junction, directions, extract_centreline(mesh)


@pytest.mark.parametrize("posed", [False, True], ids=["grid-aligned", "rotated"])
def test_curved_tube_follows_its_centreline(tube, posed):
    mesh, pitch = tube.copy(), RADIUS / 6
    rotation, shift = POSE if posed else (np.eye(3), np.zeros(3))
    mesh.vertices = mesh.vertices @ rotation.T + shift
    branches = extract_centreline(mesh, pitch=pitch, root_hint=shift)
    assert len(branches) == 1 and branches[0].parent is None
    points = (branches[0].points - shift) @ rotation  # back in the tube's own frame
    distance, s = tube_distance(points)
    inner = (s > RADIUS) & (s < TUBE_LENGTH - RADIUS)  # one radius away from the caps
    assert inner.mean() > 0.85
    assert distance[inner].max() < 0.01 * RADIUS  # measured 0.24 % (aligned), 0.30 % (rotated)
    assert distance.max() < 0.01 * RADIUS  # near the caps too: the free ends are regrown to the wall
    assert np.linalg.norm(points[0]) < 0.01 * RADIUS  # on the caps' centres: measured below 0.3 %
    assert np.linalg.norm(points[-1] - [STRAIGHT + BEND, BEND, 0.0]) < 0.01 * RADIUS
    # a 64-gon's inscribed radius is RADIUS cos(pi / 64) = 0.9988 RADIUS
    assert np.abs(branches[0].radii / RADIUS - 1).max() < 0.01  # measured 0.36-0.40 %
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert abs(steps.sum() / TUBE_LENGTH - 1) < 0.001  # measured -0.016 %
    assert steps.max() <= pitch * (1 + 1e-9) and steps.min() > 0.5 * pitch


def test_y_bifurcation_three_branches_rooted_at_the_thick_end(y_case):
    _, junction, directions, branches = y_case
    assert [b.parent for b in branches] == [None, 0, 0]
    steps = np.concatenate([np.linalg.norm(np.diff(b.points, axis=0), axis=1) for b in branches])
    # the default pitch: the smallest radius / 6 (the faceted child's inscribed radius is 0.12 % less)
    assert steps.max() <= Y_CHILD[0] / 6 and np.median(steps) > 0.95 * Y_CHILD[0] / 6
    parent, children = branches[0], branches[1:]
    assert np.linalg.norm(parent.points[0]) < 0.02 * Y_PARENT[0]  # default root: the thickest free end
    assert abs(np.median(parent.radii) / Y_PARENT[0] - 1) < 0.01
    assert abs(_direction(parent.points) @ [0.0, 0.0, 1.0]) > math.cos(math.radians(0.5))
    found = sorted(children, key=lambda b: -b.points[-1, 0])  # the +x child first
    for child, u in zip(found, directions):
        np.testing.assert_array_equal(child.points[0], parent.points[-1])
        # the skeleton's junction lies a little into the fork from the axes' crossing: measured 0.12 rp
        assert np.linalg.norm(child.points[0] - junction) < 0.25 * Y_PARENT[0]
        angle = math.degrees(math.acos(np.clip(_direction(child.points) @ u, -1.0, 1.0)))
        assert angle < 0.25  # measured below 0.01 deg
        assert np.linalg.norm(child.points[-1] - (junction + Y_CHILD[1] * u)) < 0.02 * Y_CHILD[0]
        assert abs(np.median(child.radii) / Y_CHILD[0] - 1) < 0.01


def test_root_hint_picks_the_branch_with_the_nearest_free_end(y_case):
    mesh, junction, directions, _ = y_case
    tip = junction + Y_CHILD[1] * directions[1]
    branches = extract_centreline(mesh, root_hint=tip + [0.0, 0.0, 1e-3])
    assert [b.parent for b in branches] == [None, 0, 0]
    assert np.linalg.norm(branches[0].points[0] - tip) < 0.02 * Y_CHILD[0]
    ends = sorted(np.linalg.norm(b.points[-1]) for b in branches[1:])
    assert ends[0] < 0.02 * Y_PARENT[0]  # one child runs down the parent to its base


def test_two_generations_give_seven_branches_in_breadth_first_order():
    mesh, tubes = tree_mesh()
    branches = extract_centreline(mesh, pitch=0.5e-3)
    assert [b.parent for b in branches] == [None, 0, 0, 1, 1, 2, 2]
    for i, branch in enumerate(branches):
        start, end = min(tubes, key=lambda t: np.linalg.norm(t[1] - branch.points[-1]))
        if i >= 3:  # a leaf: its free end is on its cap's centre
            assert np.linalg.norm(branch.points[-1] - end) < 0.02 * 2.5e-3
        cosine = _direction(branch.points) @ (end - start) / np.linalg.norm(end - start)
        assert math.degrees(math.acos(min(cosine, 1.0))) < 0.25  # measured below 0.02 deg
        if branch.parent is not None:
            np.testing.assert_array_equal(branch.points[0], branches[branch.parent].points[-1])


def test_default_pitch_is_coarsened_to_the_memory_limit(tube, monkeypatch):
    fine = skeleton._grid_bytes(tube, RADIUS / 3)
    monkeypatch.setattr(skeleton, "MAX_GRID_BYTES", fine)
    (branch,) = extract_centreline(tube, root_hint=np.zeros(3))
    steps = np.linalg.norm(np.diff(branch.points, axis=0), axis=1)
    assert steps.max() > RADIUS / 4  # coarser than the radius / 6 it would choose
    assert tube_distance(branch.points)[0].max() < 0.05 * RADIUS  # measured 2.4 % at radius / 2.9


def test_open_mesh_is_refused(tube):
    open_mesh = trimesh.Trimesh(tube.vertices, tube.faces[1:])
    with pytest.raises(InputError) as info:
        extract_centreline(open_mesh, source="lung.stl")
    assert info.value.source == "lung.stl" and info.value.key == "mesh" and "watertight" in str(info.value)


def test_grid_too_large_is_refused_before_allocating(tube, monkeypatch):
    monkeypatch.setattr(skeleton, "_voxelize", lambda *args: pytest.fail("a grid was allocated"))
    with pytest.raises(InputError) as info:
        extract_centreline(tube, pitch=1e-6)
    assert info.value.key == "pitch" and "GiB" in str(info.value)
    estimate = float(str(info.value).split("estimated ")[1].split(" GiB")[0])
    assert estimate * 2**30 > skeleton.MAX_GRID_BYTES


@pytest.mark.parametrize(("kwargs", "key"), [
    ({"pitch": -1e-3}, "pitch"), ({"pitch": float("nan")}, "pitch"), ({"pitch": "1e-3"}, "pitch"),
    ({"pitch": True}, "pitch"), ({"pitch": 0.05}, "pitch"), ({"root_hint": [0.0, 0.0]}, "root_hint"),
    ({"root_hint": [0.0, np.inf, 0.0]}, "root_hint"),
])
def test_malformed_arguments_are_refused(tube, kwargs, key):
    with pytest.raises(InputError) as info:
        extract_centreline(tube, **kwargs)
    assert info.value.key == key


def test_not_a_mesh_is_refused():
    with pytest.raises(InputError) as info:
        extract_centreline(np.zeros((4, 3)))
    assert info.value.key == "mesh"


@pytest.mark.slow
def test_marching_cubes_lumen_with_a_bumpy_wall():
    """A segmentation-like mesh: marching cubes (0.4 mm grid) of a tube whose radius varies by 3 % over
    7 mm, ends rounded (all points within the radius of the centreline), faces wound inwards."""
    measure = pytest.importorskip("skimage.measure")
    step, low = 0.4e-3, np.array([-6e-3, -6e-3, -6e-3])
    axes = [np.arange(lo, hi, step) for lo, hi in zip(low, [STRAIGHT + BEND + 6e-3, BEND + 6e-3, 6e-3])]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    distance, s = tube_distance(grid.reshape(-1, 3))
    wall = RADIUS * (1 + 0.03 * np.sin(2 * math.pi * s / 7e-3))
    field = np.pad((wall - distance).reshape(grid.shape[:3]), 1, constant_values=-RADIUS)
    vertices, faces, _, _ = measure.marching_cubes(field, 0.0, spacing=(step,) * 3, allow_degenerate=False)
    mesh = trimesh.Trimesh(vertices + low - step, faces)
    assert mesh.is_watertight
    (branch,) = extract_centreline(mesh, root_hint=[-RADIUS, 0.0, 0.0])
    distance, s = tube_distance(branch.points)
    inner = (s > RADIUS) & (s < TUBE_LENGTH - RADIUS)
    assert distance[inner].max() < 0.015 * RADIUS  # measured 0.56 %
    assert np.linalg.norm(branch.points[0] - [-RADIUS, 0.0, 0.0]) < 0.015 * RADIUS  # the tip: 0.46 %
    radius = RADIUS * (1 + 0.03 * np.sin(2 * math.pi * s[inner] / 7e-3))
    assert np.abs(branch.radii[inner] / radius - 1).max() < 0.025  # measured 1.2 % (marching cubes' wall)
