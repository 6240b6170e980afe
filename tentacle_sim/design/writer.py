"""Write a validated `Design` back to a design TOML file that `parse_design` reads to the same design.

Every number round-trips exactly: floats are written as Python reprs, and where the parser transforms
a value (degrees -> radians, direction -> unit vector) the written value is the float nearest the
stored one that the parser maps back onto it exactly. The clamp orientation (a quaternion) comes back
to ~1e-16.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tentacle_sim.constants import MAGNET_GRADES, NDFEB_DENSITY
from tentacle_sim.geometry.vectors import unit_vector
from tentacle_sim.tomlio import dumps_toml
from tentacle_sim.design.model import Design, Magnetization, MagnetSpec, Reinforcement, SegmentSpec, Stiffness
from tentacle_sim.materials import ELASTOMERS, FIBERS, Elastomer

__all__ = ["design_table", "design_toml", "write_design"]


def _ulps(x: float, k: int) -> float:
    for _ in range(abs(k)):
        x = math.nextafter(x, math.inf if k > 0 else -math.inf)
    return x


def _degrees(angle: float) -> float:
    """Degrees d (as a float) with math.radians(d) == angle, as the parser reads ``*_deg``."""
    d = math.degrees(angle)
    return next((c for c in (_ulps(d, k) for k in (0, 1, -1, 2, -2, 3, -3)) if math.radians(c) == angle), d)




_STEPS = sorted(itertools.product(range(-2, 3), repeat=3), key=lambda ks: sum(map(abs, ks)))


def _direction(v: np.ndarray) -> list[float]:
    """A vector that the parser normalizes to exactly `v`: the unit vector within 2 ulps per entry of
    `v` if there is one, else `v` scaled to a largest entry of +-1 (what the parser divides by its norm)."""
    v = [float(x) for x in v]
    big = int(np.argmax(np.abs(v)))
    scaled = [math.copysign(1.0, x) if i == big else x / abs(v[big]) for i, x in enumerate(v)]
    candidates = itertools.chain(
        ([_ulps(x, k) for x, k in zip(v, ks)] for ks in _STEPS),
        ([x if i == big else _ulps(x, k) for i, (x, k) in enumerate(zip(scaled, ks))] for ks in _STEPS))
    return next((c for c in candidates if np.array_equal(unit_vector(np.array(c)), v)), v)


def _vector(v) -> list[float]:
    return [float(x) for x in v]


def _elastomer(e: Elastomer) -> dict:
    if any(e == named for named in ELASTOMERS.values()):
        return {"name": e.name}
    return {"name": e.name, "yeoh": _vector(e.yeoh), "bulk_modulus": float(e.bulk_modulus),
            "density": float(e.density)}


def _stiffness(s: Stiffness) -> dict:
    out = {"EI": float(s.EI), "GJ": float(s.GJ)}
    if s.EI2 is not None:
        out["EI2"] = float(s.EI2)
    return out


def _reinforcement(r: Reinforcement) -> dict:
    out = {"helices": int(r.helices), "angle_deg": _degrees(float(r.angle))}
    if r.fiber is not None:
        out["fiber"] = r.fiber
    out["fiber_diameter"] = float(r.fiber_diameter)
    if r.fiber is None or r.fiber_modulus != FIBERS[r.fiber].youngs_modulus:
        out["fiber_modulus"] = float(r.fiber_modulus)
    if r.helix_radius is not None:
        out["helix_radius"] = float(r.helix_radius)
    if r.layout is not None:
        out["layout"] = r.layout
    if getattr(r, "fiber_model", None) is not None:
        out["fiber_model"] = r.fiber_model
    return out


def _magnetization(m: Magnetization) -> dict:
    return {"remanence": float(m.remanence), "direction": _direction(m.direction)}


def _segment(s: SegmentSpec, default: Elastomer) -> dict:
    out = {"length": float(s.length), "diameter": float(s.diameter)}
    if s.elastomer != default:
        out["elastomer"] = _elastomer(s.elastomer)
    if s.stiffness is not None and s.stiffness.source == "override":
        out["stiffness"] = _stiffness(s.stiffness)  # a derived stiffness is recomputed by the parser
    if s.reinforcement is not None:
        out["reinforcement"] = _reinforcement(s.reinforcement)
    if s.magnetization is not None:
        out["magnetization"] = _magnetization(s.magnetization)
    return out


def _magnet(m: MagnetSpec) -> dict:
    out = {"name": m.name, "position": float(m.position), "direction": _direction(m.direction),
           "diameter": float(m.diameter), "length": float(m.length)}
    grade = next((g for g, br in MAGNET_GRADES.items() if br == m.remanence), None)
    if grade is not None:
        out["grade"] = grade
    else:
        out["remanence"] = float(m.remanence)
    if m.density != NDFEB_DENSITY:
        out["density"] = float(m.density)
    return out


def design_table(design: Design, *, name: str | None = None) -> dict:
    """The TOML table (plain Python types, SI units) that `parse_design` reads back to `design`."""
    euler = Rotation.from_quat(np.asarray(design.base_quaternion, float), scalar_first=True).as_euler(
        "XYZ", degrees=True)  # intrinsic x-y-z, as `euler_xyz_to_quat`
    default = Counter(s.elastomer for s in design.segments).most_common(1)[0][0]
    tentacle = {"name": design.name if name is None else name, "link_length": float(design.link_length),
                "base_position": _vector(design.base_position), "base_euler_deg": _vector(euler),
                "damping_time": float(design.damping_time)}
    if not design.magnet_interaction:  # written only when off, so files of the default stay as they were
        tentacle["magnet_interaction"] = False
    return {
        "tentacle": tentacle,
        "elastomer": _elastomer(default),
        "segment": [_segment(s, default) for s in design.segments],
        "magnet": [_magnet(m) for m in design.magnets],
    }


def design_toml(design: Design, *, name: str | None = None, header: str = "") -> str:
    """The design file's text: `header` as ``#`` comment lines, then the table."""
    comments = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return comments + dumps_toml(design_table(design, name=name))


def write_design(design: Design, path: str | Path, *, name: str | None = None, header: str = "") -> None:
    """Write `design` to the TOML file `path` (UTF-8), readable by `load_design`."""
    Path(path).write_text(design_toml(design, name=name, header=header), encoding="utf-8")
