"""Lumen geometry, phantoms, tube meshes and lumen files: closed forms and every bad-input class."""

from __future__ import annotations

import copy
import math
import tomllib
import types
import warnings
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.anatomy import (
    PHANTOMS,
    Branch,
    Lumen,
    aortic_arch,
    bronchial_tree,
    curved_tube,
    inward_mesh,
    load_lumen,
    parse_lumen,
    read_mesh,
    reader,
    straight_tube,
    tube_mesh,
)
from tentacle_sim.anatomy.phantoms import ARC_STEP, WEIBEL_A
from tentacle_sim.anatomy.lumen import WallProperties
from tentacle_sim.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
ANATOMY = ROOT / "models" / "anatomy"
RNG = np.random.default_rng(1)


def _capsule_clearance(q, a, b, r):
    """Closed form: r - distance from q to the segment ab (a cylinder with hemispherical ends)."""
    axis = (b - a) / np.linalg.norm(b - a)
    s = np.clip((q - a) @ axis, 0.0, np.linalg.norm(b - a))
    return r - np.linalg.norm(q - (a + s[:, None] * axis), axis=1)


# ---- geometry: closed forms --------------------------------------------------------------------


def test_straight_tube_clearance_is_the_capsule_closed_form():
    lumen = Lumen("t", straight_tube())
    q = RNG.uniform([-0.01, -0.01, -0.17], [0.01, 0.01, 0.03], size=(2000, 3))
    a, b = np.array([0, 0, 0.01]), np.array([0, 0, -0.15])
    expected = _capsule_clearance(q, a, b, 0.004)
    np.testing.assert_allclose(lumen.clearance(q, 0.001), expected - 0.001, atol=1e-15)
    inside_z = (q[:, 2] < 0.01) & (q[:, 2] > -0.15)
    np.testing.assert_allclose(lumen.distance(q)[inside_z], np.hypot(q[inside_z, 0], q[inside_z, 1]), atol=1e-15)
    np.testing.assert_array_equal(lumen.contains(q), expected >= 0)
    assert lumen.contains([0.0, 0.0, 0.0]) and not lumen.contains([0.0, 0.0041, 0.0])


def test_tapered_radius_is_linear_along_the_axis():
    lumen = Lumen("taper", [Branch("t", None, [[0, 0, 0], [0, 0, -0.1]], [0.004, 0.002])])
    z = RNG.uniform(-0.1, 0.0, 50)
    q = np.stack([np.full(50, 0.001), np.zeros(50), z], axis=1)
    np.testing.assert_allclose(lumen.local_radius(q), 0.004 + (0.002 - 0.004) * (-z) / 0.1, atol=1e-15)
    np.testing.assert_allclose(lumen.clearance(q), lumen.local_radius(q) - 0.001, atol=1e-15)


def test_curved_tube_clearance_matches_the_arc_within_the_chord_sagitta():
    lumen = Lumen("c", curved_tube())
    R, centre = 0.060, np.array([0.060, 0.0, -0.020])
    angle = RNG.uniform(0.05, math.pi / 2 - 0.05, 3000)
    rho, h = RNG.uniform(-0.006, 0.006, (2, 3000))  # in-plane radial offset, out-of-plane offset
    q = centre + (R + rho)[:, None] * np.stack([-np.cos(angle), 0 * angle, -np.sin(angle)], 1) + h[:, None] * [0, 1, 0]
    exact = 0.004 - np.hypot(rho, h)  # distance to the circle of radius R, inside the arc's range
    sagitta = R * (1 - math.cos(ARC_STEP / 2))  # Hausdorff distance between the arc and its chords
    error = lumen.clearance(q) - exact
    assert np.all(np.abs(error) <= sagitta + 1e-15)
    assert np.abs(error).max() > 0.5 * sagitta  # the polyline really is the model


def test_union_of_tubes_where_branches_join():
    tree = [Branch("p", None, [[0, 0, 0.05], [0, 0, 0]], [0.005, 0.005]),
            Branch("d", "p", [[0, 0, 0], [0.03, 0, 0]], [0.002, 0.002])]
    lumen = Lumen("y", tree)
    q = np.array([[0.010, 0.0, 0.0015],    # in the daughter only
                  [0.0, 0.003, 0.001],     # beside the parent's axis, outside the daughter
                  [0.004, 0.0, 0.0],       # in both: on the daughter's axis, 4 mm from the parent's end
                  [0.0, 0.0045, -0.001]])  # below the parent's end: in its end sphere only
    expected = np.array([0.002 - 0.0015, 0.005 - 0.003, 0.002, 0.005 - math.hypot(0.0045, 0.001)])
    np.testing.assert_allclose(lumen.clearance(q), expected, atol=1e-15)
    np.testing.assert_array_equal(lumen.locate(q).branch, [1, 0, 1, 0])
    assert lumen.contains(q).all() and not lumen.contains([0.0, 0.0, -0.0051])
    np.testing.assert_allclose(lumen.nearest(q[:1]).distance, [0.0015], atol=1e-15)


@pytest.mark.parametrize("branches", [bronchial_tree(3), aortic_arch()], ids=["bronchi", "aorta"])
def test_clearance_gradient_matches_central_differences(branches):
    lumen = Lumen("g", branches)
    low, high = np.min([b.points.min(0) for b in branches], 0), np.max([b.points.max(0) for b in branches], 0)
    q = RNG.uniform(low - 0.01, high + 0.01, size=(600, 3))
    value, grad = lumen.clearance_gradient(q, 0.001)
    np.testing.assert_allclose(value, lumen.clearance(q, 0.001), atol=0)
    h = 1e-7
    fd = np.empty_like(q)
    same = np.ones(len(q), bool)
    ref = lumen.locate(q)
    for i in range(3):
        step = np.zeros(3)
        step[i] = h
        plus, minus = lumen.locate(q + step), lumen.locate(q - step)
        for loc in (plus, minus):  # the same smooth piece: same segment, t on the same side of 0 and 1
            same &= (loc.segment == ref.segment) & ((loc.t > 0) == (ref.t > 0)) & ((loc.t < 1) == (ref.t < 1))
        fd[:, i] = (lumen.clearance(q + step) - lumen.clearance(q - step)) / (2 * h)
    assert same.mean() > 0.9
    np.testing.assert_allclose(grad[same], fd[same], atol=2e-6)
    tapered = same & (lumen.segments.dr[ref.segment] != 0) & (ref.t > 0) & (ref.t < 1)
    assert tapered.sum() > 20 or branches[0].name == "trachea"  # the radius term is exercised


# ---- phantoms ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(PHANTOMS))
def test_phantom_exit_lies_on_the_root_centreline_pointing_down_it(name):
    generator, kwargs, _, _ = PHANTOMS[name]
    lumen = Lumen(name, generator(**kwargs))
    root = lumen.root
    assert lumen.nearest(np.zeros((1, 3))).branch[0] == 0
    assert lumen.distance([0.0, 0.0, 0.0]) < 1e-15
    j = lumen.nearest(np.zeros((1, 3))).segment[0]
    d = root.points[j + 1] - root.points[j]
    np.testing.assert_allclose(d / np.linalg.norm(d), [0, 0, -1], atol=1e-12)


def test_bronchial_tree_follows_weibel_model_a_and_the_angle_bands():
    lumen = Lumen("b", bronchial_tree(seed=0, generations=5))
    assert len(lumen.branches) == 2 ** 6 - 1 and lumen.root.name == "trachea"
    assert [b.name for b in lumen.children("trachea")] == ["B1", "B2"]
    assert lumen.path_to("B1212") == ("trachea", "B1", "B12", "B121", "B1212")
    np.testing.assert_allclose(lumen.root.points[:, 2], [0.090, -0.030], atol=1e-15)
    for b in lumen.branches:
        gen = 0 if b.parent is None else len(b.name) - 1
        diameter, length = WEIBEL_A[gen]
        np.testing.assert_allclose([2 * b.radii[0], b.length], [diameter, length], rtol=1e-12)
        if b.parent is not None:
            u, v = [np.diff(x.points, axis=0)[0] / x.length for x in (lumen.branch(b.parent), b)]
            assert 30.0 - 1e-9 <= math.degrees(math.acos(np.dot(u, v))) <= 45.0 + 1e-9
    for parent in lumen.branches:  # consecutive bifurcation planes are 90 +- 10 deg apart
        kids = lumen.children(parent.name)
        if parent.parent is None or not kids:
            continue
        plane = np.cross(*[np.diff(k.points, axis=0)[0] for k in kids])
        siblings = lumen.children(parent.parent)
        parent_plane = np.cross(*[np.diff(k.points, axis=0)[0] for k in siblings])
        cos = abs(np.dot(plane, parent_plane)) / np.linalg.norm(plane) / np.linalg.norm(parent_plane)
        assert 80.0 - 1e-6 <= math.degrees(math.acos(cos)) <= 90.0 + 1e-6
    assert bronchial_tree(seed=7)[5].points.tolist() == bronchial_tree(seed=7)[5].points.tolist()
    assert bronchial_tree(seed=7)[5].points.tolist() != bronchial_tree(seed=8)[5].points.tolist()


def test_aortic_arch_sizes():
    lumen = Lumen("a", aortic_arch())
    arch = np.vstack([lumen.branch(n).points for n in ("arch_distal", "arch_middle", "arch_proximal")])
    np.testing.assert_allclose(np.linalg.norm(arch - [0.037, 0, -0.080], axis=1), 0.037, rtol=1e-12)
    diameters = {n: 2 * lumen.branch(n).radii[-1] for n in ("brachiocephalic", "left_common_carotid",
                                                            "left_subclavian", "ascending_aorta")}
    assert diameters == pytest.approx({"brachiocephalic": 0.012, "left_common_carotid": 0.007,
                                       "left_subclavian": 0.009, "ascending_aorta": 0.030})
    assert all(lumen.branch(n).points[-1, 2] < -0.12 for n in ("brachiocephalic", "left_common_carotid",
                                                                "left_subclavian"))  # cranial = -z


# ---- tube meshes -------------------------------------------------------------------------------


def test_straight_tube_mesh_volume_within_the_faceting_bounds():
    r, length, n = 0.004, 0.160, 32
    mesh = tube_mesh(straight_tube(), sides=n)

    def capsule(radius):
        return math.pi * radius ** 2 * length + 4 / 3 * math.pi * radius ** 3

    # vertices on the exact surface: the mesh lies inside the capsule and contains the capsule of
    # radius r cos^2(pi/n) (cos for the azimuthal, cos for the cap rings' polar spacing)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.euler_number == 2
    assert capsule(r * math.cos(math.pi / n) ** 2) <= mesh.volume <= capsule(r)
    prism = n / 2 * math.sin(2 * math.pi / n) * r ** 2 * length
    assert prism < mesh.volume < prism + 4 / 3 * math.pi * r ** 3


def test_curved_tube_mesh_volume_by_pappus():
    r, R, n = 0.004, 0.060, 32
    mesh = tube_mesh(curved_tube(), sides=n)
    steps = round((math.pi / 2) / ARC_STEP)
    chords = steps * 2 * R * math.sin(ARC_STEP / 2)  # a mitred polyline tube has volume pi r^2 x its length
    exact = math.pi * r ** 2 * (0.030 + R * math.pi / 2) + 4 / 3 * math.pi * r ** 3
    upper = math.pi * r ** 2 * (0.030 + chords) + 4 / 3 * math.pi * r ** 3
    assert upper < exact and exact - upper < 2e-4 * exact
    assert upper * math.cos(math.pi / n) ** 4 <= mesh.volume <= upper * (1 + 1e-9)
    assert mesh.is_watertight and mesh.euler_number == 2


def test_inward_mesh_reverses_every_face():
    mesh = tube_mesh(straight_tube(), sides=24)
    inner = inward_mesh(mesh)
    assert inner.is_watertight and inner.is_winding_consistent
    assert inner.volume == pytest.approx(-mesh.volume, rel=1e-12)
    np.testing.assert_allclose(inner.face_normals, -mesh.face_normals, atol=1e-12)


@pytest.mark.parametrize("name", list(PHANTOMS))
def test_shipped_meshes_are_closed_small_and_on_the_tubes(name):
    lumen = load_lumen(ANATOMY / f"{name}_mesh.toml")
    tree = load_lumen(ANATOMY / f"{name}.toml")
    assert lumen.mesh_file == (ANATOMY / "meshes" / f"{name}.stl").resolve()
    assert lumen.mesh_file.stat().st_size <= 1_500_000
    mesh = read_mesh(lumen.mesh_file, lumen.mesh_scale)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert mesh.euler_number == 2  # one cavity without handles
    assert len(mesh.faces) <= 30_000
    for a, b in zip(lumen.branches, tree.branches):
        assert a.name == b.name and a.parent == b.parent
        np.testing.assert_array_equal(a.points, b.points)
    # every vertex lies on the union of tubes: inside by at most the faceting depth, outside by
    # at most the mitre bulge of gentle bends and the STL's float32 rounding
    n = 24 if name == "bronchial_tree" else 32
    r_max = max(b.radii.max() for b in tree.branches)
    c = tree.clearance(mesh.vertices)
    assert c.min() >= -2e-5 and c.max() <= r_max * (1 - math.cos(math.pi / n) ** 2)
    assert np.all(mesh.contains(np.vstack([b.points for b in tree.branches])))


# ---- lumen files -------------------------------------------------------------------------------


def _tree_table() -> dict:
    return {"lumen": {"name": "y", "branch": [
        {"name": "trunk", "points": [[0, 0, 0.01], [0, 0, -0.05]], "radius": 0.004},
        {"name": "left", "parent": "trunk", "points": [[0.01, 0, -0.06], [0.02, 0, -0.07]], "radius": 0.002},
        {"name": "right", "parent": "trunk", "points": [[0, 0, -0.05], [-0.02, 0, -0.07], [-0.03, 0, -0.09]],
         "radii": [0.002, 0.002, 0.0015]}]}}


def test_parse_tree_prepends_the_parents_end():
    lumen = parse_lumen(_tree_table(), "y.toml")
    assert [b.name for b in lumen.branches] == ["trunk", "left", "right"]
    np.testing.assert_array_equal(lumen.branch("left").points, [[0, 0, -0.05], [0.01, 0, -0.06], [0.02, 0, -0.07]])
    np.testing.assert_array_equal(lumen.branch("left").radii, [0.002, 0.002, 0.002])
    assert len(lumen.branch("right").points) == 3 and lumen.wall.friction == 0.1 and lumen.mesh_file is None


def _mutate(table: dict, path: str, value) -> dict:
    """A deep copy of `table` with `path` ("lumen.branch.0.radius") set (value ... deletes it)."""
    out = copy.deepcopy(table)
    *head, last = path.split(".")
    node = out
    for part in head:
        node = node[int(part)] if part.isdigit() else node.setdefault(part, {})
    if value is ...:
        del node[int(last) if last.isdigit() else last]
    else:
        node[int(last) if last.isdigit() else last] = value
    return out


BAD_TREES = [  # (mutation path, value, key named in the message)
    ("lumen.branch.0.points", [[0, 0, 0.01]], "lumen.branch[0].points"),
    ("lumen.branch.0.radius", 0.0, "lumen.branch[0].radius"),
    ("lumen.branch.0.radius", -0.004, "lumen.branch[0].radius"),
    ("lumen.branch.0.radius", 5e-324, "lumen.branch[0].radius"),
    ("lumen.branch.0.radius", 1.7e308, "lumen.branch[0].radius"),
    ("lumen.branch.0.radius", 4.0, "lumen.branch[0].radius"),  # millimetres read as metres
    ("lumen.branch.0.radius", 10 ** 400, "lumen.branch[0].radius"),
    ("lumen.branch.0.radius", math.nan, "lumen.branch[0].radius"),
    ("lumen.branch.0.radius", "4 mm", "lumen.branch[0].radius"),
    ("lumen.branch.2.radii", [0.002, 0.002], "lumen.branch[2].radii"),
    ("lumen.branch.2.radii", [0.002, -0.002, 0.002], "lumen.branch[2].radii[1]"),
    ("lumen.branch.2.radii", [0.002, math.inf, 0.002], "lumen.branch[2].radii[1]"),
    ("lumen.branch.1.parent", "trunc", "lumen.branch[1].parent"),
    ("lumen.branch.1.parent", "left", "lumen.branch[1].parent"),
    ("lumen.branch.1.name", "right", "lumen.branch[2].name"),
    ("lumen.branch.0.points", [[0, math.nan, 0.01], [0, 0, -0.05]], "lumen.branch[0].points[0][1]"),
    ("lumen.branch.0.points", [[0, 0, math.inf], [0, 0, -0.05]], "lumen.branch[0].points[0][2]"),
    ("lumen.branch.0.points", [[0, 0, 1.7e308], [0, 0, -0.05]], "lumen.branch[0].points[0]"),
    ("lumen.branch.0.points", [[0, 0, 10.0], [0, 0, -50.0]], "lumen.branch[0].points[0]"),  # mm as m
    ("lumen.branch.0.points", [[0, 0, 5e-324], [0, 0, 0]], "lumen.branch[0].points[1]"),
    ("lumen.branch.0.points", [[0, 0, 0.01], [0, 0, -0.05, 0]], "lumen.branch[0].points[1]"),
    ("lumen.branch.0.points", [[0, 0, 0.01], [0, True, -0.05]], "lumen.branch[0].points[1][1]"),
    ("lumen.branch.1.points", [[0, 0, -0.0500005], [0.02, 0, -0.07]], "lumen.branch[1].points[0]"),
    ("lumen.branch.1.points", [[0.02, 0, -0.07]], "lumen.branch[1].points"),
    ("lumen.branch.0.colour", "red", "lumen.branch[0].colour"),
    ("lumen.branch.2.radius", 0.002, "lumen.branch[2].radius"),
    ("lumen.branch.1.radius", ..., "lumen.branch[1].radius"),
    ("lumen.shape", "tube", "lumen.shape"),
    ("extra", {}, "extra"),
    ("lumen.wall.friction", -0.1, "lumen.wall.friction"),
    ("lumen.wall.timeconst", 0.0, "lumen.wall.timeconst"),
    ("lumen.wall.dampratio", 1.7e308, "lumen.wall.dampratio"),
    ("lumen.wall.stiffness", 1e3, "lumen.wall.stiffness"),
    ("lumen.mesh_scale", 0.001, "lumen.mesh_scale"),
    ("lumen.name", "", "lumen.name"),
    ("lumen.branch", [], "lumen.branch"),
]


@pytest.mark.parametrize("path,value,key", BAD_TREES, ids=[f"{p}={v!r}"[:60] for p, v, _ in BAD_TREES])
def test_bad_tree_raises_input_error_naming_the_key(path, value, key):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow on the way to the refusal
        with pytest.raises(InputError) as info:
            parse_lumen(_mutate(_tree_table(), path, value), "bad.toml")
    assert info.value.key == key and info.value.source == "bad.toml" and "\n" not in str(info.value)


def test_cycle_and_second_root_are_refused():
    table = _tree_table()
    table["lumen"]["branch"][0]["parent"] = "right"  # trunk -> right -> trunk: no root left
    with pytest.raises(InputError, match="root") as info:
        parse_lumen(table, "c.toml")
    assert info.value.key == "lumen.branch[0].parent"
    table = _tree_table()
    table["lumen"]["branch"].append({"name": "a", "parent": "b", "points": [[1e-3, 0, 0], [0, 0, 0]], "radius": 0.001})
    table["lumen"]["branch"].append({"name": "b", "parent": "a", "points": [[0, 0, 0], [1e-3, 0, 0]], "radius": 0.001})
    with pytest.raises(InputError, match="no cycles") as info:
        parse_lumen(table, "c.toml")
    assert info.value.key == "lumen.branch[3].parent"
    table = _tree_table()
    del table["lumen"]["branch"][2]["parent"]
    with pytest.raises(InputError, match="only one root") as info:
        parse_lumen(table, "c.toml")
    assert info.value.key == "lumen.branch[2].parent"


def _box(path: Path, size=0.02, drop=0, invert=False, offset=0.0) -> Path:
    import trimesh

    mesh = trimesh.creation.box(extents=[size, size, size])
    faces = mesh.faces[:, ::-1] if invert else mesh.faces
    faces = faces[drop:]
    trimesh.Trimesh(mesh.vertices + offset, faces, process=False).export(path)
    return path


def _mesh_error(tmp_path: Path, mesh_name: str, scale=None, tree=False) -> InputError:
    table = {"lumen": {"name": "m", "mesh": mesh_name}}
    if scale is not None:
        table["lumen"]["mesh_scale"] = scale
    if tree:
        table["lumen"]["branch"] = _tree_table()["lumen"]["branch"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError) as info:
            parse_lumen(table, str(tmp_path / "m.toml"))
    assert info.value.key in ("lumen.mesh", "lumen.mesh_scale") or tree
    return info.value


def test_bad_meshes_raise_input_error(tmp_path):
    _box(tmp_path / "open.stl", drop=1)
    assert "watertight" in _mesh_error(tmp_path, "open.stl").expected
    _box(tmp_path / "inverted.stl", invert=True)
    assert "outward" in _mesh_error(tmp_path, "inverted.stl").expected
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nf 1 2 3\nf 1 3 2\n")  # closed, flat
    assert _mesh_error(tmp_path, "flat.obj").found.endswith("zero volume>")
    _box(tmp_path / "big.stl", size=2.0)  # a 3.5 m-diagonal "airway": millimetres taken for metres
    assert "across" in _mesh_error(tmp_path, "big.stl").expected
    _box(tmp_path / "far.stl", offset=5.0)
    assert "origin" in _mesh_error(tmp_path, "far.stl").expected
    _box(tmp_path / "tiny.stl", size=20.0)  # 20 mm in millimetres, but scaled as micrometres
    assert "thickness" in _mesh_error(tmp_path, "tiny.stl", scale=1e-6).expected
    assert _mesh_error(tmp_path, "tiny.stl", scale=1.7e308).key == "lumen.mesh_scale"
    assert _mesh_error(tmp_path, "tiny.stl", scale=5e-324).key == "lumen.mesh_scale"
    assert "existing" in _mesh_error(tmp_path, "missing.stl").expected
    (tmp_path / "mesh.vtk").write_text("x")
    assert ".stl" in _mesh_error(tmp_path, "mesh.vtk").expected
    (tmp_path / "junk.stl").write_bytes(b"solid junk\nfacet nonsense\n")
    assert "triangle mesh" in _mesh_error(tmp_path, "junk.stl").expected
    (tmp_path / "noise.stl").write_bytes(bytes(RNG.integers(0, 256, 300, dtype=np.uint8)))
    assert "mesh" in _mesh_error(tmp_path, "noise.stl").expected
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 0.01 0\nv 0 0 0.01\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    assert "finite" in _mesh_error(tmp_path, "nan.obj").expected
    (tmp_path / "huge.obj").write_text("v 0 0 0\nv 1.7e308 0 0\nv 0 0.01 0\nv 0 0 0.01\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    assert "origin" in _mesh_error(tmp_path, "huge.obj").expected
    _box(tmp_path / "elsewhere.stl", size=0.1, offset=0.3)  # a tree in another frame than its mesh
    assert _mesh_error(tmp_path, "elsewhere.stl", tree=True).key == "lumen.branch[0].points"


def test_too_many_triangles(tmp_path):
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=7, radius=0.01)  # 327,680 triangles
    assert len(sphere.faces) > reader.MAX_TRIANGLES
    sphere.export(tmp_path / "dense.stl")
    assert "triangles" in _mesh_error(tmp_path, "dense.stl").expected


def test_mesh_without_tree_uses_the_extracted_centreline(tmp_path, monkeypatch):
    from tentacle_sim.anatomy import skeleton

    mesh = tube_mesh(straight_tube(), sides=16)
    mesh.export(tmp_path / "tube.stl")
    found = [types.SimpleNamespace(points=np.array([[0, 0, 0.01], [0, 0, -0.07]]), radii=np.full(2, 0.004), parent=None),
             types.SimpleNamespace(points=np.array([[0, 0, -0.07], [0, 0, -0.15]]), radii=np.full(2, 0.004), parent=0)]
    seen = {}
    monkeypatch.setattr(skeleton, "extract_centreline", lambda m, **kw: seen.update(kw) or found)
    lumen = parse_lumen({"lumen": {"name": "m", "mesh": "tube.stl"}}, str(tmp_path / "m.toml"))
    np.testing.assert_array_equal(seen["root_hint"], [0.0, 0.0, 0.0])  # rooted at the default entry
    assert [(b.name, b.parent) for b in lumen.branches] == [("b0", None), ("b1", "b0")]
    found[1].radii = np.full(2, 4.0)  # an extraction in the wrong units is refused like a file's
    with pytest.raises(InputError) as info:
        parse_lumen({"lumen": {"name": "m", "mesh": "tube.stl"}}, str(tmp_path / "m.toml"))
    assert info.value.key.startswith("lumen.mesh(extracted b1)")


def test_shipped_lumen_files_parse_and_name_their_generator():
    for name in PHANTOMS:
        text = (ANATOMY / f"{name}.toml").read_text()
        assert "make_phantoms.py" in text.splitlines()[0] and "seed" in text or name != "bronchial_tree"
        assert tomllib.loads(text)["lumen"]["name"] == name
    lumen = load_lumen(ANATOMY / "bronchial_tree.toml")
    assert len(lumen.branches) == 63 and lumen.wall == WallProperties()  # the generator writes the documented defaults
    with pytest.raises(InputError) as info:
        load_lumen(ANATOMY / "no_such.toml")
    assert info.value.key == "<file>"
