"""Lumen files (``models/anatomy/*.toml``): a centreline tree, a closed surface mesh, or both.

See docs/anatomy.md ("Lumen files") for the format. Every bad input raises `InputError` naming the
file, the key, what was expected and what was found; every number is bounded before any arithmetic.
"""

from __future__ import annotations

import io
import math
import os
import stat
from pathlib import Path

import numpy as np

from tentacle_sim.anatomy.lumen import (NAME_RULE, valid_name,
    MIN_SEGMENT_LENGTH,
    Branch,
    Lumen,
    WallProperties,
    check_tree,
)
from tentacle_sim.errors import InputError
from tentacle_sim.tomlio import TableReader, check_number, read_toml_file

__all__ = ["load_lumen", "parse_lumen", "read_mesh", "MAX_COORDINATE", "MAX_EXTENT", "MIN_RADIUS",
           "MAX_RADIUS", "MAX_TRIANGLES", "MAX_MESH_BYTES", "MAX_BRANCHES", "MAX_POINTS", "MESH_SCALE_RANGE",
           "MESH_FORMATS"]

MAX_COORDINATE = 1.0
"""Largest |x|, |y| or |z| of a centreline point or a scaled mesh vertex [m] (world frame, near the exit)."""
MAX_EXTENT = 1.0
"""Largest bounding-box diagonal of a lumen [m]: a longer one is in the wrong units (mm read as m)."""
MIN_RADIUS = 1e-4
"""Smallest lumen radius [m] (0.1 mm); for a mesh, its mean thickness 2 V / A (a long tube's radius)."""
MAX_RADIUS = 0.1
"""Largest lumen radius [m]."""
MAX_TRIANGLES = 200_000
"""Most triangles in a lumen mesh (a shipped phantom has about 20,000)."""
MAX_MESH_BYTES = 64 * 1024 * 1024
"""Largest mesh file read [bytes]."""
MAX_BRANCHES = 10_000
"""Most branches in a centreline tree."""
MAX_POINTS = 100_000
"""Most centreline points in all branches together."""
MESH_SCALE_RANGE = (1e-6, 1e3)
"""Allowed `mesh_scale` [m per file unit]."""
MESH_FORMATS = ("stl", "obj", "ply")
"""Mesh file extensions read (via trimesh)."""
JOIN_TOLERANCE = 1e-9
"""A child's first point this close to its parent's last point [m] is that point."""
WALL_BOUNDS = {"friction": (0.0, 10.0, "-"), "timeconst": (1e-5, 10.0, "s"), "dampratio": (1e-3, 100.0, "-")}
"""Allowed range (low, high, unit) of each `[lumen.wall]` key."""

_LUMEN_KEYS = ("name", "description", "branch", "mesh", "mesh_scale", "wall", "entry")
_BRANCH_KEYS = ("name", "parent", "points", "radius", "radii")


def _finite(v) -> bool:
    """Whether `v` is a real number (not a bool) that converts to a finite float."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    return abs(v) < 1e300 if isinstance(v, int) else math.isfinite(v)


def _bounded(value, source: str, key: str, low: float, high: float, unit: str) -> float:
    """A real number in [low, high]; bools, strings, NaN, inf and huge integers are refused."""
    kind = f"a number in [{low:g}, {high:g}] [{unit}]"
    if not _finite(value) or not low <= float(value) <= high:
        raise InputError(source, key, kind, value)
    return float(value)


def _array(value, source: str, key: str, shape_text: str, width: int | None, limit: int, unit: str) -> np.ndarray:
    """A non-empty list of at most `limit` finite numbers (width None: shape (n,)) or rows of `width`
    finite numbers (shape (n, width)); the caller checks the bounds."""
    if not isinstance(value, list) or not value or len(value) > limit:
        raise InputError(source, key, f"{shape_text} [{unit}] (1 to {limit} entries)",
                         value if not isinstance(value, list) else f"<{len(value)} entries>")
    rows = value if width is not None else [[v] for v in value]
    for i, row in enumerate(rows):
        if width is not None and (not isinstance(row, list) or len(row) != width):
            raise InputError(source, f"{key}[{i}]", f"a row of {width} numbers [{unit}]", row)
        for j, v in enumerate(row):
            if not _finite(v):
                where = f"{key}[{i}][{j}]" if width is not None else f"{key}[{i}]"
                raise InputError(source, where, f"a finite number [{unit}]", v)
    out = np.array(rows, dtype=float)
    return out if width is not None else out[:, 0]


def _check_points(points: np.ndarray, source: str, key: str) -> None:
    bad = np.flatnonzero(np.any(np.abs(points) > MAX_COORDINATE, axis=1))
    if len(bad):
        raise InputError(source, f"{key}[{bad[0]}]", f"coordinates within +-{MAX_COORDINATE:g} m of the "
                         "world origin (metres, not millimetres)", points[bad[0]].tolist())
    h = np.linalg.norm(np.diff(points, axis=0), axis=1)
    short = np.flatnonzero(h < MIN_SEGMENT_LENGTH)
    if len(short):
        raise InputError(source, f"{key}[{short[0] + 1}]", f"a point at least {MIN_SEGMENT_LENGTH:g} m from "
                         "the one before", points[short[0] + 1].tolist())


def _check_radii(radii: np.ndarray, source: str, key: str, scalar: bool) -> None:
    for i, r in enumerate(radii):
        where = key if scalar else f"{key}[{i}]"
        if not r > 0:
            raise InputError(source, where, "a positive radius [m]", float(r))
        if not MIN_RADIUS <= r <= MAX_RADIUS:
            raise InputError(source, where, f"a radius in [{MIN_RADIUS:g}, {MAX_RADIUS:g}] m (metres, not "
                             "millimetres)", float(r))


def _branch_table(t: TableReader) -> tuple[str, str | None, np.ndarray, np.ndarray, bool]:
    """One ``[[lumen.branch]]``: (name, parent, points, radii, radius given as a scalar)."""
    t.check_keys(_BRANCH_KEYS)
    name = t.string("name")
    if not valid_name(name):
        raise t.error("name", NAME_RULE, name)
    parent = t.string("parent") if t.has("parent") else None
    points = _array(t.raw("points"), t.source, t.key("points"), "a list of [x, y, z] points", 3, MAX_POINTS, "m")
    if len(points) < 2:
        raise t.error("points", "at least two points [[x, y, z], ...] [m]", t.raw("points"))
    _check_points(points, t.source, t.key("points"))
    if t.has("radius") == t.has("radii"):
        raise t.error("radius", "exactly one of radius (one for the branch) and radii (one per point)",
                      "<both>" if t.has("radius") else "<neither>")
    if t.has("radius"):
        radii = np.full(len(points), check_number(t.raw("radius"), t.source, t.key("radius"), unit="m"))
    else:
        radii = _array(t.raw("radii"), t.source, t.key("radii"), "a list of radii", None, MAX_POINTS, "m")
        if len(radii) != len(points):
            raise t.error("radii", f"one radius per point ({len(points)})", f"<{len(radii)} radii>")
    _check_radii(radii, t.source, t.key("radius" if t.has("radius") else "radii"), t.has("radius"))
    return name, parent, points, radii, t.has("radius")


def _build_tree(raw: list, source: str, keys: list[str]) -> list[Branch]:
    """Order the branches parents first and prepend each parent's end point where it is missing."""
    order = check_tree([r[0] for r in raw], [r[1] for r in raw], source, keys)
    ends: dict[str, np.ndarray] = {}
    out = []
    for i in order:
        name, parent, points, radii = raw[i][:4]
        if parent is not None:
            end = ends[parent]
            gap = float(np.linalg.norm(points[0] - end))
            if gap <= JOIN_TOLERANCE:
                points = np.vstack([end, points[1:]])
            elif gap < MIN_SEGMENT_LENGTH:
                raise InputError(source, f"{keys[i]}.points[0]", f"the parent's end point {end.tolist()} or a "
                                 f"point at least {MIN_SEGMENT_LENGTH:g} m from it", points[0].tolist())
            else:  # the branch starts at its parent's end, with its own first radius
                points, radii = np.vstack([end, points]), np.concatenate([radii[:1], radii])
        ends[name] = points[-1]
        out.append(Branch(name, parent, points, radii))
    if sum(len(b.points) for b in out) > MAX_POINTS:
        raise InputError(source, keys[0].rsplit("[", 1)[0], f"at most {MAX_POINTS} points in all",
                         f"<{sum(len(b.points) for b in out)} points>")
    return out


def _check_extent(points: np.ndarray, source: str, key: str) -> None:
    diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if diagonal > MAX_EXTENT:
        raise InputError(source, key, f"a lumen at most {MAX_EXTENT:g} m across (bounding-box diagonal; "
                         "metres, not millimetres)", f"<{diagonal:.4g} m across>")


def read_mesh(path: str | Path, scale: float = 1.0, *, source: str | None = None, key: str = "lumen.mesh"):
    """A closed lumen surface mesh (STL, OBJ or PLY), scaled to metres and checked.

    Args:
        path: The mesh file.
        scale: Factor from file units to metres [m per unit].
        source: Origin for messages (the lumen file); default the mesh path.
        key: Key for messages.

    Returns:
        The trimesh.Trimesh, vertices in metres.

    Raises:
        InputError: Missing or unreadable file, unknown format, too many triangles, non-finite or
            out-of-range vertices, an open or inverted surface, zero volume, or wrong units.
    """
    import trimesh

    path, source = Path(path), str(source if source is not None else path)
    shown = str(path)
    scale = _bounded(scale, source, "mesh_scale", *MESH_SCALE_RANGE, "m per file unit")
    ext = path.suffix.lower().lstrip(".")
    if ext not in MESH_FORMATS:
        raise InputError(source, key, "a mesh file ending in " + ", ".join("." + f for f in MESH_FORMATS), shown)
    try:
        info = os.stat(path)
    except OSError:
        raise InputError(source, key, "an existing mesh file (relative to the lumen file)", shown) from None
    if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_MESH_BYTES:
        raise InputError(source, key, f"a regular mesh file of at most {MAX_MESH_BYTES // 2**20} MiB",
                         f"<{shown}: {info.st_size} bytes>" if stat.S_ISREG(info.st_mode) else shown)
    with open(path, "rb") as f:
        data = f.read(MAX_MESH_BYTES + 1)
    try:
        mesh = trimesh.load(io.BytesIO(data), file_type=ext, force="mesh", process=False)
        vertices = np.asarray(mesh.vertices, dtype=float)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except Exception as exc:  # a parser's failure on a malformed file, whatever its kind
        raise InputError(source, key, f"a readable {ext.upper()} mesh", f"<{shown}: {type(exc).__name__}>") from None
    if not len(faces) or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(source, key, "a triangle mesh", f"<{shown}: no triangles>")
    if len(faces) > MAX_TRIANGLES:
        raise InputError(source, key, f"a mesh of at most {MAX_TRIANGLES} triangles", f"<{len(faces)} triangles>")
    if not np.all(np.isfinite(vertices)):
        raise InputError(source, key, "finite vertex coordinates", f"<{shown}: NaN or inf vertices>")
    largest = float(np.abs(vertices).max())
    if largest > MAX_COORDINATE / scale:
        raise InputError(source, key, f"vertices within +-{MAX_COORDINATE:g} m of the world origin after "
                         f"mesh_scale {scale:g} (wrong units?)", f"<a coordinate {largest:.4g} file units>")
    with np.errstate(all="ignore"):  # degenerate triangles: trimesh divides by zero areas
        mesh = trimesh.Trimesh(vertices * scale, faces, process=True)
        _check_extent(mesh.vertices, source, key)
        if not (mesh.is_watertight and mesh.is_winding_consistent):
            raise InputError(source, key, "a closed (watertight), consistently oriented surface",
                             f"<{shown}: open or inconsistently wound>")
        volume, area = float(mesh.volume), float(mesh.area)
    if abs(volume) <= 1e-9 * area ** 1.5:
        raise InputError(source, key, "a surface enclosing a volume", f"<{shown}: zero volume>")
    if volume < 0:
        raise InputError(source, key, "outward-facing normals (positive enclosed volume)",
                         f"<{shown}: inward normals>")
    if 2 * volume / area < MIN_RADIUS:
        raise InputError(source, key, f"a mean thickness 2 V / A of at least {MIN_RADIUS:g} m (wrong units "
                         "or mesh_scale?)", f"<{2 * volume / area:.4g} m>")
    return mesh


def _wall(t: TableReader | None) -> WallProperties:
    if t is None:
        return WallProperties()
    t.check_keys(tuple(WALL_BOUNDS))
    values = {name: _bounded(t.raw(name), t.source, t.key(name), lo, hi, unit)
              for name, (lo, hi, unit) in WALL_BOUNDS.items() if t.has(name)}
    return WallProperties(**values)


def _extracted(mesh, source: str, entry: np.ndarray) -> list[Branch]:
    """The centreline tree extracted from `mesh`, rooted at the free end nearest `entry` [m], named
    b0, b1, ... and checked like a file's."""
    from tentacle_sim.anatomy.skeleton import extract_centreline

    found = extract_centreline(mesh, root_hint=entry, source=source)
    if not found:
        raise InputError(source, "lumen.mesh", "a mesh whose centreline can be extracted", "<no branches>")
    raw, keys = [], []
    for i, b in enumerate(found):
        key = f"lumen.mesh(extracted b{i})"
        points = np.asarray(b.points, dtype=float).reshape(-1, 3)
        radii = np.asarray(b.radii, dtype=float).reshape(-1)
        if (len(points) < 2 or radii.shape != (len(points),) or not np.all(np.isfinite(points))
                or not np.all(np.isfinite(radii))):
            raise InputError(source, key, "at least two finite points and a finite radius at each",
                             f"<{len(points)} points, {radii.size} radii>")
        _check_points(points, source, f"{key}.points")
        _check_radii(radii, source, f"{key}.radii", False)
        raw.append((f"b{i}", None if b.parent is None else f"b{b.parent}", points, radii))
        keys.append(key)
    return _build_tree(raw, source, keys)


def parse_lumen(table: dict, source: str) -> Lumen:
    """A parsed lumen file -> `Lumen`; a mesh path is taken relative to the file `source`.

    Args:
        table: The parsed TOML table (one top-level key, ``lumen``).
        source: The file's path (for messages, and the folder ``mesh`` is relative to).

    Raises:
        InputError: Any malformed, inconsistent or out-of-range value (docs/anatomy.md).
    """
    source = str(source)
    root = TableReader(table, source)
    root.check_keys(("lumen",))
    t = root.sub("lumen")
    t.check_keys(_LUMEN_KEYS)
    name = t.string("name")
    if not valid_name(name):
        raise t.error("name", NAME_RULE, name)
    description = t.string("description", "")
    wall = _wall(t.sub("wall", None))
    tables = t.tables("branch")
    if len(tables) > MAX_BRANCHES:
        raise t.error("branch", f"at most {MAX_BRANCHES} [[lumen.branch]] tables", f"<{len(tables)} tables>")
    if not tables and not t.has("mesh"):
        raise t.error("branch", "a centreline tree ([[lumen.branch]]) or a mesh (lumen.mesh = \"FILE\")",
                      "<neither>")
    if t.has("mesh_scale") and not t.has("mesh"):
        raise t.error("mesh_scale", "no mesh_scale without a mesh", t.raw("mesh_scale"))
    tree = None
    if tables:
        raw = [_branch_table(b) for b in tables]
        keys = [b.prefix for b in tables]
        tree = _build_tree(raw, source, keys)
        _check_extent(np.vstack([b.points for b in tree]), source, "lumen.branch")
    mesh_file, scale = None, 1.0
    if t.has("mesh"):
        scale = _bounded(t.raw("mesh_scale", 1.0), source, t.key("mesh_scale"), *MESH_SCALE_RANGE, "m per file unit")
        mesh_name = t.string("mesh")
        if not mesh_name or "\0" in mesh_name or len(mesh_name) > 4096:
            raise t.error("mesh", "a mesh file name", mesh_name)
        mesh_file = (Path(source).parent / mesh_name).resolve()
        mesh = read_mesh(mesh_file, scale, source=source, key=t.key("mesh"))
        if tree is None:
            # where the introducer enters: the world origin, the default exit, unless the file says
            entry = t.vector("entry", 3, [0.0, 0.0, 0.0], unit="m")
            _check_points(entry.reshape(1, 3), source, t.key("entry"))
            tree = _extracted(mesh, source, entry)
        elif t.has("entry"):
            raise t.error("entry", "no entry point beside a centreline tree (it roots an extracted one)", t.raw("entry"))
        else:
            _check_inside_box(tree, mesh, source, {r[0]: k for r, k in zip(raw, keys)})
    return Lumen(name, tuple(tree), source, wall, mesh_file, scale, description)


def _check_inside_box(tree: list[Branch], mesh, source: str, keys: dict[str, str]) -> None:
    """Refuse a centreline outside the mesh's bounding box (different units or frames)."""
    low, high = mesh.bounds
    margin = 0.05 * float(np.linalg.norm(high - low))
    for b in tree:
        outside = np.flatnonzero(np.any((b.points < low - margin) | (b.points > high + margin), axis=1))
        if len(outside):
            raise InputError(source, f"{keys[b.name]}.points", "centreline points inside "
                             "the mesh's bounding box (same units and frame as the mesh)",
                             b.points[outside[0]].tolist())


def load_lumen(path: str | Path) -> Lumen:
    """Read and parse a lumen file (`parse_lumen`); every bad input raises `InputError`."""
    table, _ = read_toml_file(path, "lumen file")
    return parse_lumen(table, str(path))
