"""The tube SDF plugin (tentacle_sim/native/tube_sdf.c): its distance against an independent numpy
reference, its query cache against its full search, its contact gate against a replay without it,
and `chain.lumen_wall.contact_force_bound` against its closed form.

The distance is read through the plugin library's test entry point ``tentacle_tube_sdf_eval``
(ctypes): phi and its gradient at given points, by the full tree search or through one query cache
as a run-time instance uses it.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools

import numpy as np
import pytest

from tentacle_sim.anatomy.reader import load_lumen
from tentacle_sim.chain.lumen_wall import wall_segments
from tentacle_sim.shipped import DESIGNS_DIR, MODELS_DIR

BRONCHI = MODELS_DIR / "anatomy" / "bronchial_tree.toml"
MU0 = 4e-7 * np.pi


@functools.lru_cache(maxsize=1)
def _library():
    from tentacle_sim.native.tube_sdf_build import load_tube_sdf_plugin

    try:
        path = load_tube_sdf_plugin()
    except OSError as exc:
        pytest.skip(str(exc))
    lib = ctypes.CDLL(str(path))
    lib.tentacle_tube_sdf_eval.argtypes = [ctypes.c_char_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_int,
                                           ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p]
    return lib


def _phi(rows: np.ndarray, points: np.ndarray, fillet: float, cached: bool) -> tuple[np.ndarray, np.ndarray]:
    text = " ".join(f"{v:.17g}" for v in rows.ravel()).encode()
    q = np.ascontiguousarray(points, dtype=float)
    phi, grad = np.empty(len(q)), np.empty((len(q), 3))
    assert _library().tentacle_tube_sdf_eval(text, fillet, q.ctypes.data, len(q), int(cached), phi.ctypes.data,
                                             grad.ctypes.data) == 0
    return phi, grad


def _capsule_bursts(lumen, n: int, seed: int) -> np.ndarray:
    """Points as MuJoCo's narrowphase asks for them: rings round `n` short capsules (radius 1-3 mm)
    scattered near the centreline, one capsule after the other."""
    rng = np.random.default_rng(seed)
    centreline = np.vstack([b.points for b in lumen.branches])
    out = []
    for _ in range(n):
        c = centreline[rng.integers(len(centreline))] + rng.normal(scale=3e-3, size=3)
        r = rng.uniform(1e-3, 3e-3)
        ring = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        for z in np.linspace(-r, r, 7):
            rr = np.sqrt(max(r * r - z * z, 0.0))
            out.append(c + np.column_stack([rr * np.cos(ring), rr * np.sin(ring), np.full(12, z)]))
    return np.vstack(out)


def _sharp_reference(rows: np.ndarray, q: np.ndarray) -> np.ndarray:
    """max over segments of r(t) - |q - foot|, computed here."""
    a, b, ra, rb = rows[:, :3], rows[:, 3:6], rows[:, 6], rows[:, 7]
    ab = b - a
    t = np.clip(np.einsum("kmi,mi->km", q[:, None] - a[None], ab) / np.einsum("mi,mi->m", ab, ab), 0, 1)
    foot = a[None] + t[..., None] * ab[None]
    return np.max(ra + t * (rb - ra) - np.linalg.norm(q[:, None] - foot, axis=2), axis=1)


def test_distance_without_fillet_is_the_union_of_tubes():
    lumen = load_lumen(BRONCHI)
    rows = wall_segments(lumen)
    q = _capsule_bursts(lumen, 60, seed=1)
    for cached in (False, True):
        phi, grad = _phi(rows, q, 0.0, cached)
        assert np.max(np.abs(phi - _sharp_reference(rows, q))) < 1e-15
        assert np.max(np.abs(phi - lumen.clearance(q))) < 1e-15
        _, expected = lumen.clearance_gradient(q)
        assert np.max(np.abs(grad - expected)) < 1e-9


def test_query_cache_returns_the_full_search_values():
    lumen = load_lumen(BRONCHI)
    rows = wall_segments(lumen)
    fillet = 0.5 * rows[:, 6:].min()  # the default of anatomy.wall
    q = _capsule_bursts(lumen, 150, seed=2)
    full, full_grad = _phi(rows, q, fillet, cached=False)
    cached, cached_grad = _phi(rows, q, fillet, cached=True)
    np.testing.assert_array_equal(cached, full)
    np.testing.assert_array_equal(cached_grad, full_grad)


def test_fillet_rounds_by_at_most_a_quarter_of_it():
    """The polynomial smooth maximum a + k/4 h^2 lies between the sharp maximum and k/4 above it,
    and reaches k/4 where two tubes tie (a carina's ridge)."""
    lumen = load_lumen(BRONCHI)
    rows = wall_segments(lumen)
    k = 0.5 * rows[:, 6:].min()
    q = _capsule_bursts(lumen, 60, seed=3)
    blended, _ = _phi(rows, q, k, cached=False)
    sharp = _sharp_reference(rows, q)
    assert np.all(blended >= sharp - 1e-15)
    assert np.all(blended <= sharp + k / 4 + 1e-15)
    # on the bisecting plane of two straight daughters, at their shared start: a tie
    child = lumen.branches[1]
    sibling = next(b for b in lumen.branches[2:] if b.parent == child.parent)
    mid = 0.5 * (child.points[1] + sibling.points[1])
    tie = child.points[0] + 0.2 * (mid - child.points[0])
    value, _ = _phi(rows, tie[None], k, cached=False)
    base = _sharp_reference(rows, tie[None])
    assert value[0] - base[0] == pytest.approx(k / 4, rel=0.05)


def _replay(gate: bool, duration: float):
    import tentacle_sim.chain.lumen_wall as lumen_wall
    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.reader import parse_scenario
    from tentacle_sim.tomlio import dumps_toml

    table = {
        "scenario": {"name": "gate", "design": str(DESIGNS_DIR / "two_segment_unreinforced.toml")},
        "simulation": {"timestep": 5e-3, "duration": duration, "record_interval": 0.02},
        "field": {"keyframes": [[0.0, 0.01, 0.0, 0.0]]},
        "insertion": {"keyframes": [[0.0, 0.005], [duration, 0.04]]},
        "lumen": {"file": str(BRONCHI)},
    }
    edit = lumen_wall.LumenWallEdit
    lumen_wall.LumenWallEdit = functools.partial(edit, gate=gate)
    try:
        return run_replay(parse_scenario(table, "<gate test>", scenario_text=dumps_toml(table).encode()))
    finally:
        lumen_wall.LumenWallEdit = edit


@pytest.mark.slow
def test_contact_gate_changes_no_contact():
    """The gate only skips capsules that cannot reach the wall: the replay's lumen metrics (its
    contacts' forces, the clearance) are those of the replay that tests every capsule."""
    _library()
    plain, gated = _replay(False, 2.0), _replay(True, 2.0)
    assert plain.diverged is None and gated.diverged is None
    assert np.max(plain.metrics["lumen.in_contact"]) == 1.0  # it does touch the wall
    for name in ("lumen.contact_force", "lumen.clearance", "lumen.in_contact", "tip.x", "tip.y", "tip.z"):
        np.testing.assert_allclose(gated.metrics[name], plain.metrics[name], rtol=0, atol=1e-9, err_msg=name)


def test_contact_force_bound_is_its_closed_form():
    """For a design of uniform segments of radius r, density rho and remanence Br, n links, length
    L of its links: F(B) - F(0) = 2 B Br pi r^2 n / mu0 (the field's couples: |m| / l = Br pi r^2 /
    mu0 per link), the weight term is M g with M = rho pi r^2 L, the impact term M v / tc, and the
    elastic rest is positive."""
    from tentacle_sim.chain.builder import chain_layout
    from tentacle_sim.chain.lumen_wall import IMPACT_SPEED, contact_force_bound
    from tentacle_sim.design.reader import load_design

    design = load_design(DESIGNS_DIR / "bronchial_80x2.toml")
    layout = chain_layout(design)
    n = len(layout.bodies)
    r = 0.5 * design.segments[0].diameter
    br = design.segments[0].magnetization.remanence
    assert all(s.magnetization is not None and s.magnetization.remanence == br and s.diameter == 2 * r
               for s in design.segments)
    b = 0.02
    magnetic = contact_force_bound(design, b) - contact_force_bound(design, 0.0)
    assert magnetic == pytest.approx(2 * b * br * np.pi * r * r * n / MU0, rel=1e-9)
    free_length = sum(x.end - x.start for x in layout.bodies)  # the links outside the clamp
    mass = design.segments[0].elastomer.density * np.pi * r * r * free_length
    weight = contact_force_bound(design, 0.0, gravity=9.81) - contact_force_bound(design, 0.0, gravity=0.0)
    assert weight == pytest.approx(mass * 9.81, rel=1e-9)
    impact = (contact_force_bound(design, 0.0, gravity=0.0, timeconst=0.01)
              - contact_force_bound(design, 0.0, gravity=0.0, speed=0.0))
    assert impact == pytest.approx(mass * IMPACT_SPEED / 0.01, rel=1e-9)
    assert contact_force_bound(design, 0.0, gravity=0.0, speed=0.0) > 0  # the elastic term
    # the 2 mm catheter: a few tens of newtons, a thousand times the forces of a sound replay
    assert 5.0 < contact_force_bound(design, b) < 50.0
    heavier = dataclasses.replace(design, segments=tuple(dataclasses.replace(s, diameter=2 * s.diameter)
                                                         for s in design.segments))
    assert contact_force_bound(heavier, b) > contact_force_bound(design, b)
