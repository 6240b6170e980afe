"""The periodic cell of a helix-reinforced section: the fibres' centrelines (`helix_fibers`) and
the finite-element mesh sized for a design at a mesh level (`mesh_for`, `check_mesh`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tentacle_sim.errors import InputError

if TYPE_CHECKING:
    from tentacle_sim.homogenization.section import HelixDesign

__all__ = ["ALPHA", "RING_POINTS", "helix_fibers", "mesh_for", "check_mesh"]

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


def mesh_for(design: HelixDesign, level):
    """Cell mesh and truss member length for ``level``.

    The radial element size ``h_r`` across the outer ring sets the resolution of the fibres'
    normal plane. A field varying along a fibre's in-surface normal over a length l is resolved
    by z layers when ``h_z sin(theta_H) <~ l`` and by circumferential elements when
    ``h_phi cos(theta_H) <~ l``. The z layers get ``h_z sin(theta_H) = max(h_r, h_phi
    cos(theta_H))``: at 85 deg that is h_r; below about 80 deg the circumference is the limit and
    ``n_z`` no longer grows with n_r (long low-angle cells are not refined in z beyond what the
    circumferential elements can use).
    """
    from tentacle_sim.homogenization.mesh import (
        INNER_FRACTION,
        build_cell_mesh,
        circumferential_divisions,
        mesh_divisions,
    )

    n_r = mesh_divisions(level)
    n_c = circumferential_divisions(n_r)
    r = design.diameter / 2.0
    h_c = 2 * math.pi * r / (4 * n_c)
    h_r = r * (1.0 - INNER_FRACTION) / n_r
    L = design.cell_length
    if design.helices == 0:
        n_z = 1
    else:
        s = 1.0 if design.is_rings else math.sin(design.angle)
        h_phi = h_c * design.helix_radius / r  # circumferential element size at the helices
        h_normal = max(h_r, h_phi * math.sqrt(max(0.0, 1.0 - s * s)))
        n_z = max(2, int(math.ceil(L * s / h_normal)))
    cell = build_cell_mesh(r, L, n_c, n_z, n_r)
    seg = min(h_c * design.helix_radius / r, L / n_z / max(math.sin(design.angle), 1e-3)
              if design.helices else h_c) / 3.0
    return cell, seg


def check_mesh(mesh, source, keys):
    from tentacle_sim.homogenization.mesh import MESH_LEVELS

    ok = (isinstance(mesh, str) and mesh in MESH_LEVELS) or (
        isinstance(mesh, (int, np.integer)) and not isinstance(mesh, bool) and mesh >= 2)
    if not ok:
        raise InputError(source, (keys or {}).get("mesh", "mesh"),
                         f"one of {list(MESH_LEVELS)} or an int >= 2", mesh)
