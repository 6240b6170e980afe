"""The paper's Fig. 4 design-space study: pure bend and pure twist of the 20 mm sample per design.

For each reinforcement design, the homogenized section stiffness goes into the simulator's chain
for the 20 mm x 6 mm single segment with its tip magnet (m along local +x), gravity off, and two
10 mT tests isolate the primitives (paper Sec. 2): B along world -z bends it, B along world +y
twists it. Responses are normalized by the unreinforced sample (the paper's axes: twist ratio on
x, bend ratio on y).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from tentacle_sim.design.model import Design, Stiffness
from tentacle_sim.design.reader import load_design
from tentacle_sim.shipped import DESIGNS_DIR

__all__ = ["DesignPoint", "SweepPoint", "default_grid", "sample_response", "evaluate_designs",
           "unit_gradient", "pareto_front", "dominance", "sweep_findings", "PARAMETER"]

BEND_FIELD = np.array([0.0, 0.0, -0.010])  # [T] paper: B along -z bends the sample
TWIST_FIELD = np.array([0.0, 0.010, 0.0])  # [T] paper: B along +y twists it
SWEEP_VARIABLES = ("angle", "helices", "modulus", "diameter")
PARAMETER = {"angle": "angle_deg", "helices": "angle_deg", "modulus": "fiber_modulus",
             "diameter": "fiber_diameter"}
"""The design parameter each sweep varies (a `SweepPoint.as_row` key)."""


@dataclass(frozen=True)
class DesignPoint:
    """One reinforcement design of a sweep.

    Attributes:
        variable: Which sweep it belongs to (`SWEEP_VARIABLES`).
        helices: N [-].
        angle: Fibre angle from the long axis [rad].
        fiber_modulus: E_f [Pa].
        fiber_diameter: d [m].
    """

    variable: str
    helices: int
    angle: float
    fiber_modulus: float
    fiber_diameter: float

    @property
    def fiber_axial_stiffness(self) -> float:
        """E_f * A [N]."""
        return self.fiber_modulus * math.pi * self.fiber_diameter**2 / 4

    def homogenization_kwargs(self, mesh: str) -> dict:
        return {"helices": self.helices, "angle": self.angle, "fiber_modulus": self.fiber_modulus,
                "fiber_diameter": self.fiber_diameter, "mesh": mesh}


@dataclass(frozen=True)
class SweepPoint:
    """A design and its responses.

    Attributes:
        design: The reinforcement.
        EI: Mean bending stiffness [N m^2]; EI0 and GJ0 the unreinforced ones.
        GJ: Torsional stiffness [N m^2].
        bend: Tip-magnet bend under the bend field [rad].
        twist: Tip-magnet |twist| under the twist field [rad].
        bend_ratio: bend / unreinforced bend [-].
        twist_ratio: twist / unreinforced twist [-].
    """

    design: DesignPoint
    EI: float
    GJ: float
    EI0: float
    GJ0: float
    bend: float
    twist: float
    bend_ratio: float
    twist_ratio: float

    def as_row(self) -> dict:
        d = self.design
        return {"variable": d.variable, "helices": d.helices, "angle_deg": math.degrees(d.angle),
                "fiber_modulus": d.fiber_modulus, "fiber_diameter": d.fiber_diameter,
                "fiber_EA": d.fiber_axial_stiffness, "EI": self.EI, "GJ": self.GJ,
                "EI_ratio": self.EI / self.EI0, "GJ_ratio": self.GJ / self.GJ0,
                "bend_deg": math.degrees(self.bend), "twist_deg": math.degrees(self.twist),
                "bend_ratio": self.bend_ratio, "twist_ratio": self.twist_ratio}


def default_grid(variable: str) -> list[DesignPoint]:
    """The paper's Fig. 4 grids (A: angle, B: helices, C: modulus, D: diameter)."""
    rad = math.radians
    if variable == "angle":  # N = 2, d = 200 um, E = 1 GPa, 30..88 deg plus 90 deg rings
        angles = list(range(30, 89, 4)) + [80, 82, 84, 85, 86, 87, 88, 90]
        return [DesignPoint("angle", 2, rad(a), 1e9, 200e-6) for a in sorted(set(angles))]
    if variable == "helices":  # N = 2, 4, 6, 8 at 50..85 deg
        return [DesignPoint("helices", n, rad(a), 1e9, 200e-6) for n in (2, 4, 6, 8)
                for a in (50, 60, 70, 80, 85)]
    if variable == "modulus":  # 10 MPa .. 100 GPa at d = 200 um, 85 deg, N = 2
        return [DesignPoint("modulus", 2, rad(85), float(e), 200e-6) for e in np.logspace(7, 11, 13)]
    if variable == "diameter":  # 20 um .. 0.75 mm at E = 1 GPa, 85 deg, N = 2
        # the paper's axis runs to 2 mm, but the prototype's build (hands nested on the 4.5 mm
        # core, the outer one inside the 6 mm section) fits fibres up to 0.75 mm
        return [DesignPoint("diameter", 2, rad(85), 1e9, float(d)) for d in np.logspace(np.log10(20e-6),
                                                                                      np.log10(0.75e-3), 11)]
    raise ValueError(f"unknown variable {variable!r}; choose one of {SWEEP_VARIABLES}")


def sample_response(sample: Design, stiffness: Stiffness | None) -> tuple[float, float]:
    """(bend, |twist|) [rad] of the sample's tip magnet under the bend and twist fields."""
    from tentacle_sim.statics.field_response import static_equilibrium
    from tentacle_sim.chain.builder import build_static_chain

    if stiffness is not None:
        sample = dataclasses.replace(sample, segments=tuple(
            dataclasses.replace(s, stiffness=stiffness, reinforcement=None) for s in sample.segments))
    chain = build_static_chain(sample, gravity=False)
    bend = static_equilibrium(chain, BEND_FIELD).magnets[0].bend
    twist = abs(static_equilibrium(chain, TWIST_FIELD).magnets[0].twist)
    return bend, twist


def evaluate_designs(points: Sequence[DesignPoint], *, mesh: str = "default", processes: int = 2,
                     progress: bool | None = None, sample: Design | None = None, client=None) -> list[SweepPoint]:
    """Homogenize every design (in parallel, cached) and simulate both tests for each.

    `client`: a ``distributed.Client`` to solve on a Dask cluster instead of `processes` here.
    """
    from tentacle_sim.homogenization import homogenize_many

    sample = sample or load_design(DESIGNS_DIR / "single_segment_20mm.toml")
    results = homogenize_many([p.homogenization_kwargs(mesh) for p in points], processes=processes,
                              progress=progress, client=client)
    bend0, twist0 = sample_response(sample, None)
    out = []
    for p, r in zip(points, results):
        bend, twist = sample_response(sample, Stiffness(r.EI1, r.GJ, r.EI2, "homogenization"))
        out.append(SweepPoint(p, r.EI, r.GJ, r.EI0, r.GJ0, bend, twist, bend / bend0, twist / twist0))
    return out


_LOG_PARAMETERS = ("fiber_modulus", "fiber_diameter", "fiber_EA")


def trade_gradients(points: Sequence[SweepPoint], parameter: str) -> tuple[np.ndarray, np.ndarray]:
    """Gradient d(bend ratio)/d(twist ratio) of each segment of the curve in order of `parameter`.

    Returns:
        ``(mids, slope)``: segment midpoints of the parameter (geometric for ``fiber_modulus``,
        ``fiber_diameter``, ``fiber_EA``) and the gradient, NaN where the twist ratio does not fall.
    """
    rows = sorted((p.as_row() for p in points), key=lambda r: r[parameter])
    x = np.array([r["twist_ratio"] for r in rows])
    y = np.array([r["bend_ratio"] for r in rows])
    v = np.array([r[parameter] for r in rows], dtype=float)
    dx, dy = np.diff(x), np.diff(y)
    mids = np.sqrt(v[1:] * v[:-1]) if parameter in _LOG_PARAMETERS else 0.5 * (v[1:] + v[:-1])
    trade = dx < 0
    return mids, np.where(trade, dy / np.where(trade, dx, 1.0), np.nan)


def unit_gradient(points: Sequence[SweepPoint], parameter: str) -> float | None:
    """Parameter value where the trade-off curve's gradient d(bend ratio)/d(twist ratio) is one.

    The curve is taken in order of `parameter`; only segments along which the twist ratio falls
    count (more twist suppression bought with some bend: the paper's trade-off). A gradient below
    one means the design loses less bend than it suppresses twist. The crossing is interpolated
    between segment midpoints (in log scale for ``fiber_modulus``, ``fiber_diameter``,
    ``fiber_EA``).

    Returns:
        The parameter at unit gradient, or None where no such segment crosses one.
    """
    mids, slope = trade_gradients(points, parameter)
    log = parameter in _LOG_PARAMETERS
    for i in range(len(slope) - 1):
        a, b = slope[i] - 1.0, slope[i + 1] - 1.0
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if a == 0:
            return float(mids[i])
        if a * b < 0:
            f = a / (a - b)
            if log:
                return float(np.exp(np.log(mids[i]) + f * (np.log(mids[i + 1]) - np.log(mids[i]))))
            return float(mids[i] + f * (mids[i + 1] - mids[i]))
    return None


def pareto_front(points: Sequence[SweepPoint]) -> list[SweepPoint]:
    """Designs no other design beats on both axes (lower twist ratio and higher bend ratio)."""
    return [p for p in points if not any(
        q.twist_ratio <= p.twist_ratio and q.bend_ratio >= p.bend_ratio
        and (q.twist_ratio < p.twist_ratio or q.bend_ratio > p.bend_ratio) for q in points)]


def dominance(points: Sequence[SweepPoint]) -> dict[int, float]:
    """For each N > 2: mean bend-ratio advantage of N = 2 at equal twist ratio [-].

    Positive means N = 2 keeps more bend for the same twist suppression (N = 2 dominates). The
    N = 2 curve is interpolated in twist ratio; points outside its range are skipped.
    """
    two = sorted((p.twist_ratio, p.bend_ratio) for p in points if p.design.helices == 2)
    if len(two) < 2:
        return {}
    tx, ty = np.array(two).T
    out = {}
    for n in sorted({p.design.helices for p in points} - {2}):
        diffs = [float(np.interp(p.twist_ratio, tx, ty)) - p.bend_ratio for p in points
                 if p.design.helices == n and tx[0] <= p.twist_ratio <= tx[-1]]
        if diffs:
            out[n] = float(np.mean(diffs))
    return out


def sweep_findings(points: Sequence[SweepPoint], vary: str) -> dict:
    """What a design sweep over `vary` shows: the strongest twist suppression, unit-gradient
    points, the Pareto front per N (helices sweep) and the trade-off gradient per segment.

    Every number is a plain float at full precision; a unit-gradient point is None where the
    gradient never crosses one, and a segment's gradient is None where the twist ratio does not
    fall along it (no trade-off to measure). Keys ending in ``_deg`` are in degrees, the others SI.
    """
    findings: dict = {}
    helix = [p for p in points if p.design.angle < math.pi / 2 - 1e-9]
    best = min(helix, key=lambda p: p.twist_ratio)
    findings["most_twist_suppression"] = {"angle_deg": math.degrees(best.design.angle),
                                          "helices": int(best.design.helices),
                                          "fiber_EA": float(best.design.fiber_axial_stiffness),
                                          "twist_ratio": float(best.twist_ratio), "bend_ratio": float(best.bend_ratio)}
    if vary == "angle":
        findings["unit_gradient_angle_deg"] = unit_gradient(helix, "angle_deg")
        cheapest = max(helix, key=lambda p: p.bend_ratio)
        findings["least_bend_cost_angle_deg"] = math.degrees(cheapest.design.angle)
    elif vary == "helices":
        front = pareto_front(points)
        findings["pareto_front_designs_per_N"] = {str(n): sum(p.design.helices == n for p in front)
                                                  for n in sorted({p.design.helices for p in points})}
        findings["bend_advantage_of_N2_at_equal_twist"] = {str(k): v for k, v in dominance(points).items()}
    else:
        findings["unit_gradient_fiber_EA"] = unit_gradient(points, "fiber_EA")
        findings[f"unit_gradient_{PARAMETER[vary]}"] = unit_gradient(points, PARAMETER[vary])
    if vary != "helices":
        mids, slope = trade_gradients(helix if vary == "angle" else points, PARAMETER[vary])
        findings["gradient_by_segment"] = [[float(m), float(g) if np.isfinite(g) else None]
                                           for m, g in zip(mids, slope)]
    return findings
