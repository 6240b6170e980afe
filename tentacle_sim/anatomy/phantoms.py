"""Centreline trees of the shipped anatomical phantoms (lists of `Branch`, world frame [m]).

Placement: a tentacle leaves its introducer at the world origin along world -z by default, so every
phantom puts the origin on its root branch's centreline with the root running along -z there:

* `bronchial_tree`: the trachea runs from z = +0.090 m down to the carina at z = -0.030 m, so the
  default exit is 30 mm above the carina; the first bifurcation lies in the x-z plane.
* `aortic_arch`: entered retrograde from the descending aorta, as a femoral catheter is. The phantom
  hangs head down (cranial = world -z): the descending aorta runs from z = +0.040 m to -0.080 m
  along the z axis, the arch curves in the x-z plane towards +x over the top (its outer curvature
  faces -z), the ascending aorta comes back up towards +z at x = 0.074 m, ending at the aortic root,
  and the three supra-aortic branches leave the outer curvature towards -z.
* `straight_tube`: along -z from z = +0.010 m to -0.150 m, radius 4 mm.
* `curved_tube`: 30 mm straight along -z from z = +0.010 m, then a 90 deg arc of radius 60 mm
  bending towards +x, radius 4 mm.
"""

from __future__ import annotations

import math

import numpy as np

from tentacle_sim.anatomy.lumen import Branch

__all__ = ["bronchial_tree", "aortic_arch", "straight_tube", "curved_tube", "PHANTOMS",
           "WEIBEL_A", "ARC_STEP"]

WEIBEL_A = (  # (diameter [m], length [m]) of generations 0-5, Weibel 1963, model A
    (0.0180, 0.1200),
    (0.0122, 0.0476),
    (0.0083, 0.0190),
    (0.0056, 0.0076),
    (0.0045, 0.0127),
    (0.0035, 0.0107),
)
"""Regular dichotomy model A of the human conducting airways, generations z = 0..5."""
BRANCH_ANGLE_DEG = (30.0, 45.0)
"""Band of the angle between a daughter and its parent [deg] (Kitaoka et al. 1999: 30-45 deg in
the proximal generations), drawn uniformly per daughter."""
PLANE_ROTATION_DEG = 90.0
"""Rotation of each bifurcation plane about the parent axis from the parent's own plane [deg]."""
PLANE_JITTER_DEG = 10.0
"""Half-width of the uniform random deviation from that rotation [deg]."""
ARC_STEP = math.radians(3.0)
"""Angle between consecutive centreline points on curved pieces [rad]."""


def _arc(centre, radius: float, a0: float, a1: float) -> np.ndarray:
    """Points c + R (-cos a, 0, -sin a) for a from a0 to a1 [rad], at most `ARC_STEP` apart."""
    n = max(1, math.ceil(abs(a1 - a0) / ARC_STEP - 1e-9))
    a = np.linspace(a0, a1, n + 1)
    return np.asarray(centre, float) + radius * np.stack([-np.cos(a), 0.0 * a, -np.sin(a)], axis=1)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """`v` turned about the unit `axis` by `angle` [rad] (Rodrigues)."""
    return v * math.cos(angle) + np.cross(axis, v) * math.sin(angle) + axis * np.dot(axis, v) * (1 - math.cos(angle))


def straight_tube(radius: float = 0.004, top: float = 0.010, bottom: float = -0.150) -> list[Branch]:
    """A straight tube along -z.

    Args:
        radius: Tube radius [m].
        top: z of the upper (start) end [m].
        bottom: z of the lower (far) end [m].
    """
    return [Branch("tube", None, [[0.0, 0.0, top], [0.0, 0.0, bottom]], [radius, radius])]


def curved_tube(radius: float = 0.004, top: float = 0.010, straight: float = 0.030,
                bend_radius: float = 0.060, bend_deg: float = 90.0) -> list[Branch]:
    """A tube whose centreline is a line along -z, then an arc bending towards +x.

    Args:
        radius: Tube radius [m].
        top: z of the start [m].
        straight: Length of the straight piece [m].
        bend_radius: Radius of curvature of the arc [m].
        bend_deg: Angle the arc turns through [deg].
    """
    z1 = top - straight
    arc = _arc((bend_radius, 0.0, z1), bend_radius, 0.0, math.radians(bend_deg))
    points = np.vstack([[[0.0, 0.0, top]], arc])
    return [Branch("tube", None, points, np.full(len(points), radius))]


def bronchial_tree(seed: int = 0, generations: int = 5, carina_z: float = -0.030) -> list[Branch]:
    """A symmetric bronchial tree after Weibel's model A, with seeded branching angles.

    Every branch is straight, with the diameter and length of its generation (`WEIBEL_A`). Each
    parent splits into two daughters in a plane through its axis, on opposite sides, each at an
    angle drawn uniformly from `BRANCH_ANGLE_DEG`; the daughters' own plane is the parent's turned
    about the daughter's axis by `PLANE_ROTATION_DEG` +- `PLANE_JITTER_DEG` (uniform). Names are
    path codes: "trachea", then "B1" and "B2" (towards +x and -x), "B11", "B12", ... (one digit per
    generation; 1 = the +side of the plane).

    Args:
        seed: Seed of the angles (numpy default_rng).
        generations: Deepest generation (1..5).
        carina_z: z of the carina, the trachea's lower end [m]; the trachea goes up from there.
    """
    if not 1 <= generations < len(WEIBEL_A):
        raise ValueError(f"generations must be 1..{len(WEIBEL_A) - 1}")
    rng = np.random.default_rng(seed)
    d0, l0 = WEIBEL_A[0]
    top = np.array([0.0, 0.0, carina_z + l0])
    tree = [Branch("trachea", None, [top, top - [0.0, 0.0, l0]], [d0 / 2, d0 / 2])]
    # per open branch: (name, end point, unit direction, side vector of the plane its daughters lie in)
    frontier = [("trachea", tree[0].points[-1], np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]))]
    for gen in range(1, generations + 1):
        diameter, length = WEIBEL_A[gen]
        nxt = []
        for name, end, u, side in frontier:
            for digit, sign in (("1", 1.0), ("2", -1.0)):
                angle = math.radians(rng.uniform(*BRANCH_ANGLE_DEG))
                v = math.cos(angle) * u + sign * math.sin(angle) * side
                normal = np.cross(v, side)
                normal /= np.linalg.norm(normal)
                jitter = math.radians(PLANE_ROTATION_DEG - 90.0 + rng.uniform(-PLANE_JITTER_DEG, PLANE_JITTER_DEG))
                child = ("B" if name == "trachea" else name) + digit
                tree.append(Branch(child, name, [end, end + length * v], [diameter / 2, diameter / 2]))
                nxt.append((child, end + length * v, v, _rotate(normal, v, jitter)))
        frontier = nxt
    return tree


def aortic_arch(arch_radius: float = 0.037, top: float = 0.040, arch_start_z: float = -0.080) -> list[Branch]:
    """A planar aortic arch with its three supra-aortic branches, entered from the descending aorta.

    Typical adult sizes: descending aorta 24 mm diameter, the arch widening linearly to the
    ascending aorta's 30 mm, arch radius of curvature `arch_radius`; the brachiocephalic trunk
    (12 mm diameter, 40 mm long), left common carotid (7 mm, 60 mm) and left subclavian (9 mm,
    50 mm) leave the outer curvature at 115, 90 and 65 deg along the 180 deg arch (from its
    descending end), each straight, half-way between the arch's outward normal and the cranial
    direction, from the arch centreline (the lengths count from there).

    Args:
        arch_radius: Radius of curvature of the arch centreline [m].
        top: z of the descending aorta's (caudal, entry) end [m].
        arch_start_z: z where the descending aorta joins the arch [m].
    """
    r_desc, r_asc = 0.012, 0.015
    centre = np.array([arch_radius, 0.0, arch_start_z])

    def radius_at(a):  # linear in the arch angle a [rad]
        return r_desc + (r_asc - r_desc) * np.asarray(a) / math.pi

    def arch(name, parent, a0, a1, tail=()):
        pts = _arc(centre, arch_radius, math.radians(a0), math.radians(a1))
        angles = np.linspace(math.radians(a0), math.radians(a1), len(pts))
        radii = radius_at(angles)
        if len(tail):
            pts = np.vstack([pts, tail])
            radii = np.concatenate([radii, np.full(len(tail), r_asc)])
        return Branch(name, parent, pts, radii)

    def side(name, parent, a_deg, diameter, length):
        a = math.radians(a_deg)
        start = centre + arch_radius * np.array([-math.cos(a), 0.0, -math.sin(a)])
        direction = np.array([-math.cos(a), 0.0, -math.sin(a) - 1.0])
        direction /= np.linalg.norm(direction)
        return Branch(name, parent, [start, start + length * direction], [diameter / 2, diameter / 2])

    ascending_end = centre + [arch_radius, 0.0, 0.050]
    return [
        Branch("descending_aorta", None, [[0.0, 0.0, top], [0.0, 0.0, arch_start_z]], [r_desc, r_desc]),
        arch("arch_distal", "descending_aorta", 0.0, 65.0),
        side("left_subclavian", "arch_distal", 65.0, 0.009, 0.050),
        arch("arch_middle", "arch_distal", 65.0, 90.0),
        side("left_common_carotid", "arch_middle", 90.0, 0.007, 0.060),
        arch("arch_proximal", "arch_middle", 90.0, 115.0),
        side("brachiocephalic", "arch_proximal", 115.0, 0.012, 0.040),
        arch("ascending_aorta", "arch_proximal", 115.0, 180.0, tail=[ascending_end]),
    ]


PHANTOMS = {
    "bronchial_tree": (bronchial_tree, {"seed": 0, "generations": 5},
                       "bronchial tree to generation 5 (Weibel 1963 model A sizes, seeded 30-45 deg "
                       "branching angles, planes rotated ~90 deg per generation)",
                       "Weibel ER, Morphometry of the Human Lung, Springer 1963, model A; "
                       "Kitaoka H et al. 1999, J Appl Physiol 87:2207 (branching angles, plane rotation)"),
    "aortic_arch": (aortic_arch, {},
                    "aortic arch entered from the descending aorta, head down, with brachiocephalic, "
                    "left common carotid and left subclavian arteries",
                    "typical adult anatomy: ascending aorta 30 mm, descending 24 mm, arch radius 37 mm, "
                    "branch diameters 12 / 7 / 9 mm"),
    "straight_tube": (straight_tube, {}, "straight tube along -z, radius 4 mm", "test geometry"),
    "curved_tube": (curved_tube, {}, "30 mm straight then a 90 deg arc of radius 60 mm towards +x, "
                    "radius 4 mm", "test geometry"),
}
"""name -> (generator, keyword arguments, description, sources) of each shipped phantom."""
