"""Reference problems for the chain and their independent answers (closed forms, a BVP solution).

Each problem is written once here, as a design the chain can be built from, and its answer once,
from beam theory and the material constants only: the answers never call the chain, its energy or
its solvers, so agreement is evidence, not a tautology. ``tests/test_core_physics.py`` asserts the
chain against them; ``scripts/studies/core_accuracy.py`` prints the same errors and
``scripts/benchmarks/bench_link_count.py`` their dependence on the number of links.

The problems:

* **Tip-couple cantilever.** The paper's 20 mm, 6 mm Ecoflex 00-30 segment with its N52 tip magnet
  (`tip_magnet_design`), clamped, gravity off. A field ``b`` at angle ``phi`` from the moment bends
  (field in the world x-z plane) or twists (x-y plane) the elastic stretch between the clamp and
  the magnet's proximal face (`ELASTIC_LENGTH`) under the couple ``m b sin(phi - theta)``, so
  ``theta = m b sin(phi - theta) l / K`` with ``K = EI0`` or ``GJ0`` (`closed_form_angle`). The
  straight, anti-aligned state (``phi = pi``) loses stability at ``b = K / (m l)``
  (`critical_field_closed_form`, twist being the softer mode).
* **Hard-magnetic elastica** (Wang et al. 2020). A rod magnetized along its axis
  (`elastica_rod_design`) under a uniform field at ``phi`` from its rest tangent:
  ``theta'' + lam sin(phi - theta) = 0`` on ``[0, 1]``, ``theta(0) = 0``, ``theta'(1) = 0``, with
  ``lam = M A b L^2 / EI``; `elastica_tip_angle` solves it with ``scipy.integrate.solve_bvp`` by
  continuation in ``lam``.

The chain's side of the comparison, `rod_tip_angle` and `rod_tip_bend`, is at the end of the module:
the one place the package's solver runs here.

Units: SI (m, T, A m^2, N m^2, rad).
"""

from __future__ import annotations

import math

import numpy as np

from tentacle_sim.materials import ELASTOMERS, section_bending_stiffness, section_torsional_stiffness

__all__ = [
    "ECOFLEX", "SEGMENT_LENGTH", "DIAMETER", "EI0", "GJ0", "ELASTIC_LENGTH", "ELASTICA_FIELD",
    "N52_REMANENCE", "n52_moment", "tip_magnet_design", "magnetized_rod_design", "elastica_rod_design",
    "elastica_remanence", "tip_couple_field", "elastica_field", "closed_form_angle",
    "critical_field_closed_form", "elastica_tip_angle", "rod_tip_angle", "rod_tip_bend",
]

_MU0 = 4e-7 * math.pi  # written out: the references take nothing from the package but materials

ECOFLEX = ELASTOMERS["ecoflex-00-30"]
"""Matrix of the paper's tentacle (E ~ 98.3 kPa, nu ~ 0.445; docs/conventions.md)."""

SEGMENT_LENGTH = 0.020
"""Length of the paper's single segment [m]."""

DIAMETER = 0.006
"""Its diameter [m]."""

EI0 = section_bending_stiffness(ECOFLEX.youngs_modulus, DIAMETER)
"""Bending stiffness of the unreinforced 6 mm section [N m^2] (~ 6.25e-6)."""

GJ0 = section_torsional_stiffness(ECOFLEX.shear_modulus, DIAMETER)
"""Torsional stiffness of the unreinforced 6 mm section [N m^2] (~ 4.33e-6)."""

ELASTIC_LENGTH = 0.018 - 0.0016
"""Clamp to the tip magnet's proximal face [m]: the magnet (3.2 mm long) is centred at 18 mm."""

ELASTICA_FIELD = 0.010
"""Field of the elastica problem [T]; ``lam`` sets the remanence (`elastica_remanence`)."""

N52_REMANENCE = 1.455
"""Remanence of grade N52 [T]."""


def n52_moment(diameter: float = 3.2e-3, length: float = 3.2e-3) -> float:
    """|m| = Br / mu0 * V of an N52 cylinder [A m^2] (~ 0.0298 for the paper's 3.2 x 3.2 mm)."""
    return N52_REMANENCE / _MU0 * math.pi * diameter**2 / 4 * length


def tip_magnet_design(link_length: float = 1e-3, direction=(1.0, 0.0, 0.0), stiffness=None):
    """The paper's 20 mm single segment with its N52 tip magnet at 18 mm, as a `Design`.

    Args:
        link_length: Chain link length [m].
        direction: Magnet moment direction (local frame; +x: world x at rest).
        stiffness: Optional ``[segment.stiffness]`` table (``EI1``, ``GJ``, ...).
    """
    from tentacle_sim.design.reader import parse_design

    seg = {"length": SEGMENT_LENGTH, "diameter": DIAMETER}
    if stiffness:
        seg["stiffness"] = stiffness
    return parse_design({
        "tentacle": {"name": "tip_magnet", "link_length": link_length},
        "segment": [seg],
        "magnet": [{"position": 0.018, "direction": list(direction), "grade": "N52"}],
    }, "test")


def magnetized_rod_design(remanence: float, link_length: float = 1e-3, length: float = SEGMENT_LENGTH,
                          diameter: float = DIAMETER):
    """A hard-magnetic elastomer rod magnetized along its axis (Wang et al. 2020), as a `Design`.

    Args:
        remanence: Remanent flux density of the magnetized elastomer [T].
        link_length: Chain link length [m].
        length: Rod length [m].
        diameter: Rod diameter [m].
    """
    from tentacle_sim.design.reader import parse_design

    return parse_design({
        "tentacle": {"name": "rod", "link_length": link_length},
        "segment": [{"length": length, "diameter": diameter,
                     "magnetization": {"remanence": remanence, "direction": [0.0, 0.0, 1.0]}}],
    }, "test")


def elastica_remanence(lam: float, b: float = ELASTICA_FIELD) -> float:
    """Remanence [T] that makes ``lam = M A b L^2 / EI0`` for the 20 mm, 6 mm rod in a field ``b``."""
    area = math.pi * DIAMETER**2 / 4
    return lam * EI0 * _MU0 / (area * b * SEGMENT_LENGTH**2)


def elastica_rod_design(lam: float, link_length: float = 1e-3, b: float = ELASTICA_FIELD):
    """The elastica problem's rod (20 mm, 6 mm, Ecoflex) magnetized for ``lam`` at field ``b``."""
    return magnetized_rod_design(elastica_remanence(lam, b), link_length=link_length)


def tip_couple_field(b: float, phi: float, mode: str) -> np.ndarray:
    """Field [T] of the tip-couple problem: ``b`` at ``phi`` [rad] from the magnet's moment (world x).

    ``mode = "bend"``: in the world x-z plane (bends about world y); ``"twist"``: in the x-y plane,
    normal to the rest tangent (a pure twist about the long axis).
    """
    if mode == "bend":
        return b * np.array([math.cos(phi), 0.0, math.sin(phi)])
    if mode == "twist":
        return b * np.array([math.cos(phi), math.sin(phi), 0.0])
    raise ValueError(f"mode: expected 'bend' or 'twist', found {mode!r}")


def elastica_field(b: float, phi: float) -> np.ndarray:
    """Field [T] of the elastica problem: ``b`` at ``phi`` [rad] from the rod's rest tangent (world
    -z), in the world x-z plane."""
    return b * np.array([math.sin(phi), 0.0, -math.cos(phi)])


def closed_form_angle(m: float, b: float, phi: float, length: float, stiffness: float) -> float:
    """theta = m b sin(phi - theta) l / K [rad], the cantilever under a tip couple (0 < phi <= pi).

    Args:
        m: Magnet moment [A m^2].
        b: Field [T].
        phi: Field angle from the moment at rest [rad].
        length: Elastic length l [m].
        stiffness: K, EI (bend) or GJ (twist) [N m^2].
    """
    from scipy.optimize import brentq

    return brentq(lambda t: t - m * b * math.sin(phi - t) * length / stiffness, 0.0, phi)


def critical_field_closed_form(m: float | None = None, length: float = ELASTIC_LENGTH,
                               stiffness: float = GJ0) -> float:
    """Field [T] above which the straight, anti-aligned tip magnet is unstable: ``K / (m l)``.

    Exact for any number of links in series (twist, the softer mode, goes first). ``m`` defaults to
    `n52_moment()`.
    """
    return stiffness / ((n52_moment() if m is None else m) * length)


def elastica_tip_angle(lam: float, phi: float, *, steps: int = 40, tol: float = 1e-10) -> float:
    """Tip angle [rad] of the hard-magnetic elastica, by continuation in ``lam`` with solve_bvp.

    ``theta'' + lam sin(phi - theta) = 0`` on ``[0, 1]``, ``theta(0) = 0``, ``theta'(1) = 0``.

    Raises:
        RuntimeError: when a continuation step does not converge.
    """
    from scipy.integrate import solve_bvp

    x = np.linspace(0.0, 1.0, 201)
    y = np.zeros((2, x.size))
    for lam_k in np.linspace(0.0, lam, steps + 1)[1:]:
        sol = solve_bvp(lambda s, u: np.vstack([u[1], -lam_k * np.sin(phi - u[0])]),
                        lambda ua, ub: np.array([ua[0], ub[1]]), x, y, tol=tol, max_nodes=100000)
        if not sol.success:
            raise RuntimeError(f"solve_bvp: lam = {lam_k:g}, phi = {phi:g}: {sol.message}")
        y = sol.sol(x)
    return float(y[0, -1])


# -- the chain's side: measured on the chain, compared with the references above --------------------

def rod_tip_angle(chain, data) -> float:
    """Tip angle [rad] of a built rod (`elastica_rod_design`) in a posed ``mujoco.MjData``: the swing
    of its last body from the rest orientation (tangent along world -z)."""
    from tentacle_sim.chain.metrics import quat_of_matrix, swing_twist

    r0 = np.diag([1.0, -1.0, -1.0])
    tip = data.xmat[chain.body_ids[-1]].reshape(3, 3)
    return float(swing_twist(quat_of_matrix(r0.T @ tip))[0])


def rod_tip_bend(lam: float, phi: float, link_length: float) -> float:
    """The chain's static tip angle [rad] on the elastica problem (gravity off, 40 ramp steps).

    Raises:
        RuntimeError: when the equilibrium found is not stable.
    """
    from tentacle_sim.chain.builder import build_chain
    from tentacle_sim.chain.energy import ChainState, set_hinges
    from tentacle_sim.statics.field_response import static_equilibrium

    chain = build_chain(elastica_rod_design(lam, link_length), gravity=False)
    result = static_equilibrium(chain, elastica_field(ELASTICA_FIELD, phi), ramp_steps=40)
    if not result.equilibrium.stable:
        raise RuntimeError(f"elastica lam = {lam:g}, phi = {phi:g}: the equilibrium found is unstable")
    state = ChainState.create(chain)
    set_hinges(state, result.equilibrium.q)
    return rod_tip_angle(chain, state.data)
