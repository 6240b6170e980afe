"""The adaptive ramp of `static_equilibrium` (`statics.equilibrium.ramp`): the same equilibria as the
fixed 20-step ramp it replaced, the closed forms at any link count, and no more work on a fine chain.

References: the tip-couple cantilever's closed form (`testing.reference.closed_form_angle`), the
circular arc a uniform couple bends the chain into (each hinge turns by theta / n, the hinge anchors
are concyclic), and the fixed ramp, written out here as it was.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.chain.energy import ChainState, set_hinges
from tentacle_sim.design.reader import load_design
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.shipped import shipped_model
from tentacle_sim.statics import equilibrium
from tentacle_sim.statics.equilibrium import solve_equilibrium
from tentacle_sim.statics.field_response import static_equilibrium
from tentacle_sim.testing.reference import (EI0, ELASTIC_LENGTH, GJ0, closed_form_angle, n52_moment, tip_couple_field,
                                            tip_magnet_design)

LINKS = (1, 40, 160)


def _tip_chain(links: int):
    return build_chain(tip_magnet_design(link_length=ELASTIC_LENGTH / links), gravity=False)


def _fixed_ramp(chain, field, error=FieldError(), steps=20):
    """The fixed ramp `static_equilibrium` used before the adaptive one: `steps` equal load steps."""
    state = ChainState.create(chain)
    q = None
    b = np.asarray(field, dtype=float)
    for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
        eq = solve_equilibrium(state, error.apply(s * b), q)
        q = eq.q
    return eq


@pytest.mark.parametrize("links", LINKS)
@pytest.mark.parametrize("mode, stiffness, phi_deg", [("bend", EI0, 90.0), ("bend", EI0, 150.0),
                                                      ("twist", GJ0, 120.0)])
def test_tip_couple_matches_the_closed_form_at_any_link_count(links, mode, stiffness, phi_deg):
    b, phi = 0.01, math.radians(phi_deg)
    result = static_equilibrium(_tip_chain(links), tip_couple_field(b, phi, mode))
    expected = closed_form_angle(n52_moment(), b, phi, ELASTIC_LENGTH, stiffness)
    angle = result.magnets[0].bend if mode == "bend" else abs(result.magnets[0].twist)
    assert result.equilibrium.stable
    assert angle == pytest.approx(expected, rel=5e-8)  # achieved: 5e-9 (the solver tolerance)


@pytest.mark.parametrize("links", [40, 160])
def test_a_tip_couple_bends_the_chain_into_a_circular_arc(links):
    b, phi = 0.01, math.radians(90.0)
    chain = _tip_chain(links)
    result = static_equilibrium(chain, tip_couple_field(b, phi, "bend"))
    theta = closed_form_angle(n52_moment(), b, phi, ELASTIC_LENGTH, EI0)
    # the couple is the same at every hinge between the clamp and the magnet: each turns by theta / n
    proximal = [j for j in range(len(chain.layout.bodies)) if chain.layout.bodies[j].start < ELASTIC_LENGTH]
    assert len(proximal) == links
    bend = result.equilibrium.q.reshape(-1, 3)[proximal, 1]  # hinges (bend d1, bend d2, twist) per body
    np.testing.assert_allclose(np.abs(bend), theta / links, rtol=5e-8)
    # their anchors, h apart, are the vertices of a regular polygon: concyclic, radius h / (2 sin(theta / 2n))
    state = ChainState.create(chain)
    set_hinges(state, result.equilibrium.q)
    jids = chain.model.dof_jntid[chain.hinge_dofs[1::3]][proximal]
    p = state.data.xanchor[jids]
    h = ELASTIC_LENGTH / links
    a, bb, c = p[:-2], p[1:-1], p[2:]
    ab, bc, ca = (np.linalg.norm(x, axis=1) for x in (bb - a, c - bb, a - c))
    area2 = np.linalg.norm(np.cross(bb - a, c - a), axis=1)
    np.testing.assert_allclose(ab * bc * ca / (2 * area2), h / (2 * math.sin(theta / (2 * links))), rtol=1e-7)
    # and the arc is the continuum's, radius l / theta, to the chain's second order in h
    assert h / (2 * math.sin(theta / (2 * links))) == pytest.approx(ELASTIC_LENGTH / theta,
                                                                    rel=(theta / links) ** 2 / 20)


SHIPPED_CASES = [(name, field) for name in ("two_segment_unreinforced", "two_segment_reinforced", "bronchial_80x2",
                                            "single_segment_20mm")
                 for field in ([0.02, 0.0, 0.0], [0.0, 0.0, 0.02], [-0.02, 0.001, 0.0], [0.0, 0.02, 0.0])]


@pytest.mark.parametrize("name, field", SHIPPED_CASES)
def test_the_adaptive_ramp_reaches_the_fixed_ramps_equilibrium(name, field):
    # the shipped designs under gravity, including a buckling one (bronchial_80x2 along its axis: the
    # straight state is an equilibrium past its buckling load, and both ramps leave it where the fixed one did)
    chain = build_chain(load_design(shipped_model("designs", name)))
    old = _fixed_ramp(chain, field)
    new = static_equilibrium(chain, field).equilibrium
    assert new.status is old.status and new.stable == old.stable
    np.testing.assert_allclose(new.q, old.q, rtol=0, atol=1e-9)  # achieved: 1e-10 (the solver tolerance)


def test_the_adaptive_ramp_reaches_the_fixed_ramps_equilibrium_with_a_field_error():
    chain = build_chain(load_design(shipped_model("designs", "two_segment_unreinforced")))
    error = FieldError(0.05, seed=3)
    field = [0.015, 0.0, 0.005]
    old = _fixed_ramp(chain, field, error)
    new = static_equilibrium(chain, field, error=error).equilibrium
    assert new.stable and old.stable
    np.testing.assert_allclose(new.q, old.q, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(new.field, old.field)


def test_a_fixed_ramp_is_still_available():
    chain = _tip_chain(4)
    field = tip_couple_field(0.01, math.radians(90.0), "bend")
    np.testing.assert_array_equal(static_equilibrium(chain, field, ramp_steps=20).equilibrium.q,
                                  _fixed_ramp(chain, field).q)


def test_a_finer_chain_takes_no_more_newton_steps(monkeypatch):
    # the work of the ramp, counted in Hessians (each a factorization), does not grow with the links
    calls = []
    hessian = equilibrium.hessian
    monkeypatch.setattr(equilibrium, "hessian", lambda *a, **kw: calls.append(1) or hessian(*a, **kw))
    field = tip_couple_field(0.01, math.radians(90.0), "bend") + tip_couple_field(0.005, math.radians(90.0), "twist")
    counts = []
    for links in LINKS:
        calls.clear()
        static_equilibrium(_tip_chain(links), field)
        counts.append(len(calls))
    assert max(counts) <= counts[0] + 2, counts
    calls.clear()
    _fixed_ramp(_tip_chain(LINKS[-1]), field)
    assert counts[-1] < len(calls) / 3, (counts, len(calls))


def test_the_ramp_leaves_a_held_chain_where_it_is():
    chain = _tip_chain(4)
    state = ChainState.create(chain)
    free = np.zeros(chain.stiffness.size, dtype=bool)
    q0 = np.full(chain.stiffness.size, 0.01)
    eq = equilibrium.ramp(state, lambda s: s * np.array([0.0, 0.0, 0.01]), q0, free=free)
    np.testing.assert_array_equal(eq.q, q0)


def test_the_ramp_refuses_a_non_finite_field():
    from tentacle_sim.errors import SimulationDiverged

    state = ChainState.create(_tip_chain(2))
    with pytest.raises(SimulationDiverged):
        equilibrium.ramp(state, lambda s: np.array([np.nan, 0.0, 0.0]))
