"""Lumen wall contact: the tentacle's capsules against the wall of a lumen, as MuJoCo contacts.

`add_lumen_wall` edits an `mujoco.MjSpec`, adding the wall as static geoms of the world body; after
compiling, `wall_contact_forces` reads the contacts back (points, normals, normal forces [N]).

A mesh geom collides as its convex hull (the cavity would be solid), so the wall is one of:

- ``"tube_sdf"`` (the default when the lumen's centreline tree, ``segments``, is given): the exact
  tube-tree distance in the native SDF plugin ``tentacle_sim.tube_sdf`` (native/tube_sdf.c,
  compiled on first use), junctions rounded (``fillet``) without reaching beyond the sharp union of
  tubes, as a ``type="sdf"`` geom.
- ``"sdf"`` (the default for a bare mesh): a closed cavity mesh (OUTWARD normals [m]) reversed,
  inside a box, as a ``type="sdf"`` geom on MuJoCo's distance octree of it (``mjsMesh.needsdf``,
  ``octree_maxdepth``): any closed mesh, but its accuracy is the octree's.
- ``"coacd"``: CoACD convex hulls of the wall shell (the ``segments`` tubes widened by ``thickness``
  minus the cavity), one ``mesh`` geom each; kept to compare.

Chosen by measurement (scripts/benchmarks/bench_lumen_contact.py, whose docstring has the table):
pushing 25-link chains of 1 mm and 3 mm capsules (0.3 g, 2 g) at 15 mm/s with 0.1 N through straight,
curved and Y lumens, tube_sdf never let a capsule out and never touched the wall (it rests inside
the 0.05 mm margin); a 0.1 N tip force on the 11 mg tip link pressed it 0.24 mm beyond (0.07 mm
with 0.05 N). sdf matched it in straight tubes but lost contacts where its octree is coarse (a long
curved lumen: leaks). CoACD's hulls bulged 0.1-0.9 mm into the lumen, caught the chain on their
seams and let it out of the Y. The SDF contacts cost 40-130 us of CPU a capsule a step, hulls 10-70.

Contact bits: by default the wall geoms have contype 2 and conaffinity 1, the obstacles' bits of
``tentacle_sim.chain.collision``: they collide with the tentacle's capsules (contype 1,
conaffinity 2) and with nothing else. A replay's wall (`tentacle_sim.chain.lumen_wall.LumenWallEdit`)
has its own bit instead, managed by the tube SDF plugin's contact gate (``gate_bit``): MuJoCo's
capsule-SDF narrowphase evaluates the distance at about 86 points of every capsule every step, and
the gate skips the capsules that cannot reach the wall in the coming step. ``priority`` 1 makes the wall's friction, solref and solimp
those of every wall contact (the capsules' are ignored). The model's options are not changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.errors import InputError

if TYPE_CHECKING:
    import mujoco
    import trimesh

__all__ = ["DEFAULT_DAMPRATIO", "DEFAULT_FRICTION", "DEFAULT_GAP", "DEFAULT_MARGIN", "DEFAULT_OCTREE_DEPTH",
           "DEFAULT_SOLIMP_SHAPE", "METHODS", "TIMECONST_STEPS", "WALL_CONAFFINITY", "WALL_CONTYPE",
           "add_lumen_wall", "default_timeconst", "tube_segments", "tube_union_mesh", "wall_contact_forces", "wall_geom_ids",
           "wall_net_force"]

METHODS = ("tube_sdf", "sdf", "coacd")
WALL_CONTYPE, WALL_CONAFFINITY = 2, 1
"""Contact bits of the wall geoms (see the module docstring)."""

DEFAULT_FRICTION = 0.1
"""Sliding friction coefficient [-] (wet mucosa on silicone, about 0.05-0.2)."""
TIMECONST_STEPS = 2.0
"""Default solref time constant, in time steps: twice the model's step, the stiffest that MuJoCo
honours under every integrator (others clamp it to 2 dt; under ``discrete``, rows with timeconst x
dampratio < dt are replaced by the stiffest zero-restitution row; a time constant of one step blew up
a chain in a Y, measured). A stiff wall matters most in impacts: a body point hitting the wall at
speed v sinks about v x timeconst / e beyond it (critical damping), and under a steady force F on a
link of effective mass m (in the discrete integrator's metric, which adds h^2 x the joint stiffness)
about F / m x (1 - 0.9999) x timeconst^2 [m]. Measured on the bronchial study at a 2.5 ms step: a
tip that hit a carina at 86 mm/s sank 0.23 mm with a fixed 10 ms time constant, 0.12 mm with
5 ms; 0.1 N on an 11 mg link 0.155 mm and 0.036 mm (scripts/benchmarks/bench_lumen_contact.py)."""


def default_timeconst(timestep: float) -> float:
    """The wall's solref time constant [s] at a model step of `timestep` [s]: `TIMECONST_STEPS` steps."""
    return TIMECONST_STEPS * float(timestep)


DEFAULT_DAMPRATIO = 1.0
"""solref damping ratio [-]: critical, no bounce."""
DEFAULT_MARGIN = 5e-5
"""Contact margin [m]: contacts act from 0.05 mm off the wall. Measured: without one, a resting link
sits at the surface, a micron of lift drops its contacts for a step, and one 5 ms step of free fall is
g dt^2 = 0.245 mm (into the wall: more than the 0.2 mm allowed)."""
DEFAULT_GAP = 5e-5
"""Contact gap [m]: contacts are looked for out to margin + gap (forces act inside the margin only):
MuJoCo's SDF narrowphase keeps a contact only if a seed point lies that close (measured: a capsule
end 0.02 mm off the wall went unseen with the bare 0.05 mm margin)."""
DEFAULT_SOLIMP_SHAPE = (1e-4, 0.9999, 0.8, 3.0)
"""(d0, dwidth, midpoint, power) of the default solimp, whose width is the margin: the impedance
grows from MuJoCo's least (1e-4) where contact starts to its largest (0.9999, mjMAXIMP) at the wall,
a soft layer in which light loads rest (measured 0.02-0.04 mm off the wall), never losing contact."""
DEFAULT_OCTREE_DEPTH = 7
"""``mjsMesh.octree_maxdepth`` of the ``"sdf"`` method's octree (MuJoCo's default 6)."""
DEFAULT_VOXEL_FRACTION = 0.25
"""``"tube_sdf"``: marching-cubes voxel / smallest tube radius."""
DEFAULT_FILLET_FRACTION = 0.5
"""``"tube_sdf"``: blending distance of the junctions / smallest tube radius. The blend never lies
beyond the sharp union of tubes (a carina's ridge is blunted by a nose an eighth of it high, at most
0.18 of it, into the lumen; see tube_sdf.c). A knife-edge carina let a pressed tip sink 0.6-1.4 mm
into it off its apex (measured, tests/test_lumen_carina.py). 0.25 was measured too: two of the 20
bronchial study replays went unstable (50 and 173 N) and 10 lay beyond 0.2 mm, against none and 4
at 0.5."""
COACD_THRESHOLD = 0.01
"""CoACD concavity threshold [-] (relative to the shell's size)."""

_CACHE: dict = {}


def add_lumen_wall(spec: mujoco.MjSpec, mesh: trimesh.Trimesh | None = None, *,
                   friction: float = DEFAULT_FRICTION, timeconst: float | None = None,
                   dampratio: float = DEFAULT_DAMPRATIO, method: str | None = None, name: str = "lumen",
                   solimp=None, margin: float = DEFAULT_MARGIN, gap: float = DEFAULT_GAP,
                   segments: np.ndarray | None = None, octree_depth: int = DEFAULT_OCTREE_DEPTH,
                   thickness: float = 0.002, voxel: float | None = None, fillet: float | None = None,
                   coacd_threshold: float = COACD_THRESHOLD, query_cache: bool = True,
                   contype: int = WALL_CONTYPE, conaffinity: int = WALL_CONAFFINITY, gate_bit: int = 0,
                   gate_contype: int = 0,
                   rgba=(0.8, 0.55, 0.5, 0.3)) -> tuple[str, ...]:
    """Add the wall of a lumen to `spec`'s world body; returns the names of the geoms added.

    Args:
        spec: The model to edit.
        mesh: Closed cavity surface, outward normals, world frame [m]; unused by ``"tube_sdf"``.
        friction: Sliding friction coefficient [-] (torsional and rolling friction are 0; 0 makes
            the contacts frictionless, condim 1: condim 3 with zero friction diverged).
        timeconst: solref time constant [s]; None: `default_timeconst` of the spec's time step.
        dampratio: solref damping ratio [-].
        method: One of `METHODS` (see the module docstring); default ``"tube_sdf"`` if `segments`
            is given, else ``"sdf"``.
        name: Prefix of the asset, plugin and geom names: geom ``name`` (``name_hull<i>`` for coacd).
        solimp: MuJoCo solimp (5 numbers; width in m); default `DEFAULT_SOLIMP_SHAPE` with width =
            `margin` (or 0.9999 throughout when margin is 0).
        margin: Contact margin [m] (>= 0); see `DEFAULT_MARGIN`.
        gap: Contact gap [m] (>= 0): contacts are looked for out to margin + gap; see `DEFAULT_GAP`.
        segments: ``"tube_sdf"`` and ``"coacd"``: (n, 8) rows ax ay az bx by bz ra rb [m], the lumen
            as the union of tapered tubes from a (radius ra) to b (radius rb); see `tube_segments`.
        octree_depth: ``"sdf"`` only: depth of MuJoCo's distance octree of the mesh.
        thickness: Wall thickness [m] beyond the lumen: coacd's shell; the box around the lumen of
            ``"sdf"``'s mesh and of ``"tube_sdf"``'s visual mesh.
        voxel: ``"tube_sdf"`` only: voxel of its marching-cubes mesh, which seeds the contacts [m]
            (default: `DEFAULT_VOXEL_FRACTION` x the smallest tube radius; see tube_sdf.c).
        fillet: ``"tube_sdf"`` only: junctions (carinas) are rounded over this distance [m], inside
            the sharp union of tubes (default: `DEFAULT_FILLET_FRACTION` x the smallest tube
            radius; 0: sharp).
        coacd_threshold: ``"coacd"`` only: CoACD's concavity threshold.
        query_cache: ``"tube_sdf"`` only: the plugin's per-instance query cache (the same distances,
            about 4x cheaper; see tube_sdf.c); False searches the tree on every query, to measure.
        contype, conaffinity: The wall's contact bits (default: the obstacles' bits, see the module
            docstring).
        gate_bit: ``"tube_sdf"`` only: a contact bit (a power of two, 0: off) that the plugin takes
            out of the conaffinity of every geom whose contype shares a bit with `gate_contype`
            while that geom is too far from the wall to touch it in the coming step, and puts
            back otherwise (the ``gate`` of tube_sdf.c): `contype` should be this bit and
            `conaffinity` 0, so that only those geoms touch the wall
            (`tentacle_sim.chain.lumen_wall.LumenWallEdit` does this). For one stepping mjData per
            model (a second one turns the gate off).
        gate_contype: The contype bits of the geoms the gate manages (with `gate_bit`).
        rgba: Colour of the wall.

    Raises:
        InputError: an unknown method, a mesh that is not closed with outward normals, bad numbers.
        OSError: ``"tube_sdf"`` and the plugin cannot be compiled or loaded.
    """
    import mujoco

    if method is None:
        method = "tube_sdf" if segments is not None else "sdf"
    if method not in METHODS:
        raise InputError("add_lumen_wall", "method", f"one of {', '.join(METHODS)}", method)
    if timeconst is None:
        timeconst = default_timeconst(spec.option.timestep)
    for key, value in (("friction", friction), ("timeconst", timeconst), ("dampratio", dampratio),
                       ("thickness", thickness)):
        if not (np.isfinite(value) and value > 0) and not (key == "friction" and value == 0):
            raise InputError("add_lumen_wall", key, "a positive number", value)
    for key, value in (("margin", margin), ("gap", gap)):
        if not (np.isfinite(value) and value >= 0):
            raise InputError("add_lumen_wall", key, "a number >= 0 [m]", value)
    if solimp is None:
        d0, dw, mid, power = DEFAULT_SOLIMP_SHAPE
        solimp = (d0, dw, margin, mid, power) if margin > 0 else (dw, dw, 1e-4, 0.5, 2.0)
    if not (isinstance(gate_bit, (int, np.integer)) and (gate_bit == 0 or (gate_bit > 0 and gate_bit & (gate_bit - 1) == 0
                                                                          and gate_bit < 2 ** 30))):
        raise InputError("add_lumen_wall", "gate_bit", "0 or a power of two below 2^30", gate_bit)
    if gate_bit and not (isinstance(gate_contype, (int, np.integer)) and 0 < gate_contype < 2 ** 30):
        raise InputError("add_lumen_wall", "gate_contype", "contype bits in (0, 2^30) with gate_bit", gate_contype)
    contact = {"contype": int(contype), "conaffinity": int(conaffinity), "condim": 3 if friction > 0 else 1,
               "priority": 1, "friction": [friction, 0.0, 0.0], "solref": [timeconst, dampratio],
               "solimp": [float(v) for v in solimp], "margin": margin, "gap": gap, "rgba": list(rgba)}
    world = spec.worldbody
    if method == "tube_sdf":
        from tentacle_sim.native.tube_sdf_build import (
            TUBE_SDF_PLUGIN,
            load_tube_sdf_plugin,
        )

        rows = _check_segments(segments)
        load_tube_sdf_plugin()
        spec.activate_plugin(TUBE_SDF_PLUGIN)
        plugin = spec.add_plugin(name=f"{name}_sdf", plugin_name=TUBE_SDF_PLUGIN, active=True)
        voxel = DEFAULT_VOXEL_FRACTION * rows[:, 6:].min() if voxel is None else voxel
        fillet = DEFAULT_FILLET_FRACTION * rows[:, 6:].min() if fillet is None else fillet
        plugin.config = {"segments": " ".join(f"{v:.10g}" for v in rows.ravel()), "pad": f"{thickness:.10g}",
                         "voxel": f"{voxel:.10g}", "fillet": f"{fillet:.10g}", "cache": "1" if query_cache else "0",
                         "gate": str(int(gate_bit)), "gate_contype": str(int(gate_contype))}
        asset = spec.add_mesh(name=name)
        asset.plugin = plugin
        geom = world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SDF, meshname=name, **contact)
        geom.plugin = plugin
        return (name,)
    vertices, faces = _check_mesh(mesh)
    if method == "sdf":
        # the solid shell: a box `thickness` beyond the lumen (outward) and the cavity reversed; the octree
        # spans the mesh's bounding box only: without the box the wall was 0.3 mm deep there (measured)
        lo, hi = vertices.min(0) - thickness, vertices.max(0) + thickness
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        box = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                        [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
        shell_v = np.vstack([corners, vertices])
        shell_f = np.vstack([box, faces[:, ::-1] + len(corners)])  # reversed: the cavity is free
        asset = spec.add_mesh(name=name, uservert=shell_v.ravel().tolist(), userface=shell_f.ravel().tolist())
        asset.needsdf = True
        asset.octree_maxdepth = int(octree_depth)
        asset.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # a static geom: any inertia will do
        world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SDF, meshname=name, **contact)
        return (name,)
    names = []
    for i, (v, f) in enumerate(_coacd_hulls(vertices, faces, _check_segments(segments), thickness,
                                            coacd_threshold)):
        asset = spec.add_mesh(name=f"{name}_hull{i}", uservert=v.ravel().tolist(), userface=f.ravel().tolist())
        asset.maxhullvert = 64  # CoACD's hulls have at most 64 vertices already
        world.add_geom(name=f"{name}_hull{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_hull{i}",
                       **contact)
        names.append(f"{name}_hull{i}")
    return tuple(names)


def tube_segments(points, radii) -> np.ndarray:
    """(n-1, 8) ``segments`` rows of a polyline centreline `points` (n, 3) [m] with `radii` (n,) [m]."""
    p = np.asarray(points, dtype=float)
    r = np.broadcast_to(np.asarray(radii, dtype=float), p.shape[:1])
    return np.column_stack([p[:-1], p[1:], r[:-1], r[1:]])


def tube_union_mesh(segments, *, grow: float = 0.0, quality: int = 48) -> trimesh.Trimesh:
    """Closed outward mesh [m] of the union of the tapered tubes `segments` ((n, 8), see
    `add_lumen_wall`), each radius grown by `grow` [m]; `quality` segments around a circle."""
    import manifold3d as m3
    import trimesh

    parts = []
    for row in _check_segments(segments):
        a, b, ra, rb = row[:3], row[3:6], row[6] + grow, row[7] + grow
        axis = b - a
        length = float(np.linalg.norm(axis))
        if length > 0:
            z = axis / length
            x = np.cross([1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0], z)
            x /= np.linalg.norm(x)
            frame = np.column_stack([x, np.cross(z, x), z, a])
            parts.append(m3.Manifold.cylinder(length, ra, rb, quality).transform(frame))
        parts += [m3.Manifold.sphere(ra, quality).translate(a), m3.Manifold.sphere(rb, quality).translate(b)]
    out = m3.Manifold.batch_boolean(parts, m3.OpType.Add).to_mesh()
    return trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=True)


def wall_geom_ids(model: mujoco.MjModel, names) -> np.ndarray:
    """Geom ids of the geom `names` (as returned by `add_lumen_wall`)."""
    import mujoco

    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names], dtype=int)


def _wall_wrenches(model, data, wall_geom_ids):
    """Active wall contacts: indices, +1/-1 (wall is geom1/geom2), contact-frame wrenches (k, 6)."""
    import mujoco

    ncon = data.ncon
    if ncon == 0:
        return np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, 6))
    contact = data.contact
    ids = np.asarray(wall_geom_ids, dtype=int).ravel()
    g1, g2 = contact.geom1[:ncon], contact.geom2[:ncon]
    if ids.size == 1:  # the tube SDF's one geom: a comparison, not np.isin (10x its cost at this size)
        on1, on2 = g1 == ids[0], g2 == ids[0]
    else:
        on1, on2 = np.isin(g1, ids), np.isin(g2, ids)
    rows = np.flatnonzero((on1 | on2) & (contact.efc_address[:ncon] >= 0))
    wrenches = np.zeros((len(rows), 6))
    for k, i in enumerate(rows):
        mujoco.mj_contactForce(model, data, int(i), wrenches[k])
    return rows, np.where(on1[rows], 1.0, -1.0), wrenches


def wall_contact_forces(model: mujoco.MjModel, data: mujoco.MjData, wall_geom_ids
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The active contacts between the wall and anything: points (k, 3) [m], unit normals (k, 3)
    pointing from the wall into the lumen (the direction of the push on the tentacle) and normal
    forces (k,) [N] (>= 0; their sum is the total normal force on the wall). Call after
    ``mj_forward`` or ``mj_step`` (which leaves ``data.efc_force`` of the step's contacts)."""
    rows, sign, wrenches = _wall_wrenches(model, data, np.asarray(wall_geom_ids, dtype=int))
    points = np.array(data.contact.pos[rows], dtype=float).reshape(-1, 3)
    normals = np.array(data.contact.frame[rows, :3], dtype=float).reshape(-1, 3) * sign[:, None]
    return points, normals, wrenches[:, 0]


def wall_net_force(model: mujoco.MjModel, data: mujoco.MjData, wall_geom_ids) -> np.ndarray:
    """Total force (3,) [N], world frame, that the wall's contacts exert on the other geoms
    (normal and friction), i.e. minus the load on the wall."""
    rows, sign, wrenches = _wall_wrenches(model, data, np.asarray(wall_geom_ids, dtype=int))
    frames = np.array(data.contact.frame[rows], dtype=float).reshape(-1, 3, 3)  # rows: normal, tangents
    return np.einsum("k,kij,ki->j", sign, frames, wrenches[:, :3])


def _check_mesh(mesh) -> tuple[np.ndarray, np.ndarray]:
    if mesh is None or not hasattr(mesh, "faces"):
        raise InputError("add_lumen_wall", "mesh", "a trimesh.Trimesh of the cavity", type(mesh).__name__)
    if not mesh.is_watertight or not mesh.volume > 0:
        raise InputError("add_lumen_wall", "mesh", "a closed mesh with outward normals (positive volume)",
                         f"<watertight={mesh.is_watertight}, volume={mesh.volume:.3g} m^3>")
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)


def _check_segments(segments) -> np.ndarray:
    rows = np.asarray(segments if segments is not None else np.zeros((0, 8)), dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 8 or len(rows) == 0 or not np.isfinite(rows).all() \
            or not (rows[:, 6:] > 0).all():
        raise InputError("add_lumen_wall", "segments", "(n, 8) rows ax ay az bx by bz ra rb, radii > 0",
                         f"<array of shape {rows.shape}>")
    return rows


def _coacd_hulls(vertices, faces, rows, thickness, threshold) -> list:
    """CoACD hulls of (the tubes `rows` grown by `thickness`) minus the cavity; cached in memory and
    in the user cache (a decomposition takes 10 s to minutes)."""
    key = hashlib.sha256(np.ascontiguousarray(vertices).tobytes() + np.ascontiguousarray(faces).tobytes()
                         + rows.tobytes() + f"{thickness:.9g} {threshold:.9g}".encode()).hexdigest()[:16]
    if key in _CACHE:
        return _CACHE[key]
    import platformdirs

    path = Path(platformdirs.user_cache_path("tentacle_sim", appauthor=False)) / "coacd" / f"{key}.npz"
    if path.is_file():
        stored = np.load(path)
        hulls = [(stored[f"v{i}"], stored[f"f{i}"]) for i in range(int(stored["n"]))]
    else:
        import coacd
        import manifold3d as m3

        outer = tube_union_mesh(rows, grow=thickness, quality=24)
        cavity = m3.Manifold(m3.Mesh(vertices.astype(np.float32), faces.astype(np.uint32)))
        outer = m3.Manifold(m3.Mesh(np.asarray(outer.vertices, np.float32), np.asarray(outer.faces, np.uint32)))
        shell = (outer - cavity).to_mesh()
        coacd.set_log_level("error")
        parts = coacd.run_coacd(coacd.Mesh(np.asarray(shell.vert_properties)[:, :3].astype(float),
                                           np.asarray(shell.tri_verts).astype(np.int32)),
                                threshold=threshold, max_ch_vertex=64)
        hulls = [(np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)) for v, f in parts]
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"v{i}": v for i, (v, _) in enumerate(hulls)} | {f"f{i}": f for i, (_, f) in enumerate(hulls)}
        np.savez(path, n=len(hulls), **arrays)
    _CACHE[key] = hulls
    return hulls
