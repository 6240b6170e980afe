"""The periodic cell of a helix-reinforced section: the fibres' centrelines (`helix_fibers`) and
the finite-element mesh sized for a design at a mesh level (`mesh_for`, `check_mesh`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.errors import InputError

if TYPE_CHECKING:
    from tentacle_sim.homogenization.section import HelixDesign

__all__ = ["ALPHA", "RING_POINTS", "helix_fibers", "mesh_for", "check_mesh", "CellSize", "cell_size",
           "check_cell_size", "MAX_CELL_UNKNOWNS", "MAX_FIBER_NODES", "SUPERLU_MAX_UNKNOWNS"]

ALPHA = 0.25
"""Bond-ring radius floor as a fraction of the local element size (see ``fe``)."""

RING_POINTS = 8
"""Points on each bond ring."""


def helix_fibers(design: HelixDesign, segment_length: float):
    """Fibre polylines of one periodic cell.

    Each hand's N/2 evenly phased helices, cut into one cell of length pitch/(N/2) and joined
    across the periodic faces, form a single curve of one full turn; it is returned unwrapped.

    Args:
        design: Validated design (N > 0).
        segment_length: Target truss member length [m].

    Returns:
        ``(cell_length, [FiberPath, ...])``.
    """
    from tentacle_sim.homogenization.fe import FiberPath

    a, ea = design.fiber_diameter / 2.0, design.fiber_axial_stiffness
    beam = design.fiber_beam_stiffness if design.fiber_model == "beam" else (0.0, 0.0, 0.0)
    L = design.cell_length
    nf = design.helices // 2
    fibers = []
    if design.is_rings:
        R = design.helix_radius
        n = max(24, int(math.ceil(2 * math.pi * R / segment_length)))
        phi = np.linspace(0.0, 2 * math.pi, n + 1)
        for j in range(nf):
            z0 = (j + 0.5) * L / nf
            pts = np.stack([R * np.cos(phi), R * np.sin(phi), np.full_like(phi, z0)], axis=1)
            pts[-1] = pts[0]
            fibers.append(FiberPath(pts, ea, a, *beam))
        return L, fibers
    p = design.pitch  # both hands advance one pitch per turn, whatever their radius
    for hand, R in zip((+1.0, -1.0), design.hand_radii()):
        length = math.hypot(2 * math.pi * R, p)
        n = max(24, int(math.ceil(length / segment_length)))
        phi = np.linspace(0.0, 2 * math.pi, n + 1)
        z = hand * p * phi / (2 * math.pi) + (0.0 if hand > 0 else nf * L)
        pts = np.stack([R * np.cos(phi), R * np.sin(phi), z], axis=1)
        pts[-1, :2] = pts[0, :2]
        fibers.append(FiberPath(pts, ea, a, *beam))
    return L, fibers


MAX_CELL_UNKNOWNS = 400_000
"""Most solid unknowns a cell may have (level 16 of the prototype has 196,304 and takes 14 GB with
PARDISO); a larger cell is refused before any array is allocated."""

MAX_FIBER_NODES = 200_000
"""Most fibre nodes a cell may have (a fibre at a tiny angle to the axis winds over a cell metres
long); refused before any array is allocated."""

SUPERLU_MAX_UNKNOWNS = 40_000
"""Most solid unknowns sent to SciPy's SuperLU (``solver = "superlu"``; a default install uses the
layered solver, ``layered``). Its fill-in on a 3D cell grows so
fast that a default-mesh cell (80k unknowns) ran past 14 min and 10 GB; at 50k unknowns it is 13-14x
slower than PARDISO (scripts/benchmarks/bench_homogenization_solver.py). This bound keeps it to
the coarse mesh of any catheter design (8k-33k unknowns); it is set from those two measurements,
not measured at 40k itself. Beyond it the homogenization is refused up front with the remedy."""


@dataclass(frozen=True)
class CellSize:
    """What a design's cell at a mesh level will cost, by arithmetic alone.

    Attributes:
        n_c, n_r, n_z: Elements per quarter circumference, across the outer ring, along the cell.
        segment: Target fibre member length [m].
        unknowns: Solid unknowns (3 per quadratic node, periodic in z, less 4 pins).
        fiber_nodes: Nodes of all fibre polylines.
    """

    n_c: int
    n_r: int
    n_z: int
    segment: float
    unknowns: int
    fiber_nodes: int


def cell_size(design: HelixDesign, level) -> CellSize:
    """The cell `mesh_for` builds, counted: no array is allocated.

    The radial element size ``h_r`` across the outer ring sets the resolution of the fibres'
    normal plane. A field varying along a fibre's in-surface normal over a length l is resolved
    by z layers when ``h_z sin(theta_H) <~ l`` and by circumferential elements when
    ``h_phi cos(theta_H) <~ l``. The z layers get ``h_z sin(theta_H) = max(h_r, h_phi
    cos(theta_H))``: at 85 deg that is h_r; below about 80 deg the circumference is the limit and
    ``n_z`` no longer grows with n_r (long low-angle cells are not refined in z beyond what the
    circumferential elements can use).
    """
    from tentacle_sim.homogenization.mesh import INNER_FRACTION, circumferential_divisions, mesh_divisions

    n_r = mesh_divisions(level)
    n_c = circumferential_divisions(n_r)
    r = design.diameter / 2.0
    h_c = 2 * math.pi * r / (4 * n_c)
    h_r = r * (1.0 - INNER_FRACTION) / n_r
    L = design.cell_length
    if design.helices == 0:
        n_z = 1.0
    else:
        s = 1.0 if design.is_rings else math.sin(design.angle)
        h_phi = h_c * design.helix_radius / r  # circumferential element size at the helices
        h_normal = max(h_r, h_phi * math.sqrt(max(0.0, 1.0 - s * s)))
        n_z = max(2.0, math.ceil(L * s / h_normal))
    seg = min(h_c * design.helix_radius / r, L / n_z / max(math.sin(design.angle), 1e-3)
              if design.helices else h_c) / 3.0
    if design.helices == 0:
        nodes = 0.0
    elif design.is_rings:
        nodes = design.helices // 2 * max(24.0, 2 * math.pi * design.helix_radius / seg)
    else:
        nodes = sum(max(24.0, math.hypot(2 * math.pi * R, design.pitch) / seg) for R in design.hand_radii())
    unknowns = 3.0 * ((2 * n_c + 1) ** 2 + 16 * n_c * n_r) * 2 * n_z - 4  # floats: no overflow
    big = float("inf")
    return CellSize(n_c, n_r, int(min(n_z, 1e18)), seg, int(min(unknowns, 1e18)) if unknowns < big else 10**18,
                    int(min(nodes, 1e18)) if nodes < big else 10**18)


def check_cell_size(size: CellSize, *, superlu: bool, source: str, key: str = "mesh") -> None:
    """Refuse, before any work, a cell this machine cannot solve (`InputError` with the estimate)."""
    if size.unknowns > MAX_CELL_UNKNOWNS or size.fiber_nodes > MAX_FIBER_NODES:
        raise InputError(source, key, f"a cell of at most {MAX_CELL_UNKNOWNS:,} solid unknowns and "
                         f"{MAX_FIBER_NODES:,} fibre nodes (a coarser --mesh, or a design whose fibre angle "
                         "and sizes are those of a catheter)",
                         f"<about {size.unknowns:,} unknowns and {size.fiber_nodes:,} fibre nodes>")
    if superlu and size.unknowns > SUPERLU_MAX_UNKNOWNS:
        raise InputError(source, key, f"at most {SUPERLU_MAX_UNKNOWNS:,} unknowns for SciPy's SuperLU (it would "
                         "take tens of minutes and GBs); use the layered solver (--solver layered, the default "
                         "without PARDISO), install MKL PARDISO (pip install \"tentacle_sim[fe]\") or ask for a "
                         "coarser mesh (--mesh coarse)",
                         f"<about {size.unknowns:,} unknowns at this mesh>")


def mesh_for(design: HelixDesign, level):
    """Cell mesh and fibre member length for ``level`` (the counts of `cell_size`)."""
    from tentacle_sim.homogenization.mesh import build_cell_mesh

    size = cell_size(design, level)
    cell = build_cell_mesh(design.diameter / 2.0, design.cell_length, size.n_c, size.n_z, size.n_r)
    return cell, size.segment


def check_mesh(mesh, source, keys):
    from tentacle_sim.homogenization.mesh import MESH_LEVELS

    ok = (isinstance(mesh, str) and mesh in MESH_LEVELS) or (
        isinstance(mesh, (int, np.integer)) and not isinstance(mesh, bool) and mesh >= 2)
    if not ok:
        raise InputError(source, (keys or {}).get("mesh", "mesh"),
                         f"one of {list(MESH_LEVELS)} or an int >= 2", mesh)
