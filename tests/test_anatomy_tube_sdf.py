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
from tentacle_sim.anatomy.wall import DEFAULT_FILLET_FRACTION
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
    fillet = DEFAULT_FILLET_FRACTION * rows[:, 6:].min()
    q = _capsule_bursts(lumen, 150, seed=2)
    full, full_grad = _phi(rows, q, fillet, cached=False)
    cached, cached_grad = _phi(rows, q, fillet, cached=True)
    np.testing.assert_array_equal(cached, full)
    np.testing.assert_array_equal(cached_grad, full_grad)


def _tubes(rows: np.ndarray) -> np.ndarray:
    """Tube of each segment, as tube_sdf.c joins them: two segments sharing an end point (1e-9 m)
    where only they meet are one tube."""
    n = len(rows)
    ends = np.concatenate([rows[:, :3], rows[:, 3:6]])  # end u of segment u % n
    same = np.abs(ends[:, None] - ends[None]).sum(-1) < 1e-9
    tube = np.arange(n)
    for u, w in zip(*np.nonzero(same & (same.sum(1) == 2)[:, None])):
        if u % n != w % n:
            tube[tube == max(tube[u % n], tube[w % n])] = min(tube[u % n], tube[w % n])
    return tube


def _blend_reference(rows: np.ndarray, q: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(phi, gradient, (best segment, best segment of another tube or -1)) of the conservative blend,
    computed here: phi = a - k (1 - x)^2 (1/8 + 3 x / 4), x = (a - b) / k < 1, a the best segment's
    value, b the best value of another tube's segment; gradient (1 - u') grad a + u' grad b."""
    a, b, ra, rb = rows[:, :3], rows[:, 3:6], rows[:, 6], rows[:, 7]
    ab = b - a
    raw = np.einsum("kmi,mi->km", q[:, None] - a[None], ab) / np.einsum("mi,mi->m", ab, ab)
    t = np.clip(raw, 0, 1)
    v = q[:, None] - a[None] - t[..., None] * ab[None]
    d = np.linalg.norm(v, axis=2)
    phi = ra + t * (rb - ra) - d
    grad = -v / d[..., None] + np.where(((raw > 0) & (raw < 1))[..., None],
                                        ((rb - ra) / np.einsum("mi,mi->m", ab, ab))[:, None] * ab, 0.0)
    rows_k = np.arange(len(q))
    best = np.argmax(phi, axis=1)
    tube = _tubes(rows)
    other = np.where(tube[None] != tube[best][:, None], phi, -np.inf)
    second = np.argmax(other, axis=1)
    x = (phi[rows_k, best] - other[rows_k, second]) / k
    blended = x < 1
    u = np.where(blended, k * (1 - x) ** 2 * (0.125 + 0.75 * x), 0.0)
    du = np.where(blended, (1 - x) * (0.5 - 2.25 * x), 0.0)
    g = (1 - du)[:, None] * grad[rows_k, best] + du[:, None] * grad[rows_k, second]
    return phi[rows_k, best] - u, g, np.column_stack([best, np.where(blended, second, -1)])


def _around_joints(lumen, n: int, seed: int) -> np.ndarray:
    """`n` points uniform in a ball of 1.5 parent radii round each joint (where branches meet: the
    carinas and the inner corners of the daughters' bends)."""
    rng = np.random.default_rng(seed)
    out = []
    for branch in lumen.branches[1:]:
        r = 1.5 * lumen.branch(branch.parent).radii[-1]
        u = rng.normal(size=(n, 3))
        u *= (r * rng.uniform(size=n) ** (1 / 3) / np.linalg.norm(u, axis=1))[:, None]
        out.append(branch.points[0] + u)
    return np.vstack(out)


def test_fillet_never_puts_the_contact_wall_beyond_the_union_of_tubes():
    """The junctions' blend lies inside the sharp union of tubes (phi <= the sharp max everywhere:
    the wall the contacts see never lies beyond the wall the clearance is measured against; the
    smooth maximum of the previous release lay up to k/4 beyond it), equals it where no other tube
    is within k, blunts a tie by exactly k/8 and never by more than 0.1765 k; values and gradients
    are those of the formula computed here."""
    lumen = load_lumen(BRONCHI)
    rows = wall_segments(lumen)
    k = DEFAULT_FILLET_FRACTION * rows[:, 6:].min()
    q = _around_joints(lumen, 400, seed=3)
    blended, grad = _phi(rows, q, k, cached=False)
    sharp = _sharp_reference(rows, q)
    reference, reference_grad, pair = _blend_reference(rows, q, k)
    assert np.max(blended - sharp) <= 1e-15  # never beyond the sharp union (to rounding)
    inside = pair[:, 1] >= 0
    assert inside.mean() > 0.1  # the samples do reach into the blends
    np.testing.assert_allclose(blended[~inside], sharp[~inside], rtol=0, atol=1e-15)
    assert np.min(blended - sharp) >= -0.1765 * k - 1e-15
    np.testing.assert_allclose(blended, reference, rtol=0, atol=1e-15)
    np.testing.assert_allclose(grad, reference_grad, rtol=0, atol=1e-12)
    # |grad phi| = |(1 - u') grad a + u' grad b| with u' in [-0.34, 1/2]: at most 1.68
    assert np.max(np.linalg.norm(grad, axis=1)) < 1.68
    # on the bisecting plane of two straight daughters, at their shared start: a tie
    child = lumen.branches[1]
    sibling = next(b for b in lumen.branches[2:] if b.parent == child.parent)
    mid = 0.5 * (child.points[1] + sibling.points[1])
    tie = child.points[0] + 0.2 * (mid - child.points[0])
    value, _ = _phi(rows, tie[None], k, cached=False)
    assert value[0] - _sharp_reference(rows, tie[None])[0] == pytest.approx(-k / 8, rel=1e-6)  # a near tie


def test_filleted_gradient_is_the_derivative_of_the_distance():
    """Central differences of the plugin's own phi (step 1e-7 m) against its gradient, at points
    round the joints whose best pair of segments stays the same over the stencil and that lie at
    least 0.2 mm off every centreline (nearer, |d^3 phi| ~ 1/d^2 makes the difference's own error
    reach 1e-6)."""
    lumen = load_lumen(BRONCHI)
    rows = wall_segments(lumen)
    k = DEFAULT_FILLET_FRACTION * rows[:, 6:].min()
    q = _around_joints(lumen, 40, seed=4)
    _, grad = _phi(rows, q, k, cached=True)
    h = 1e-7
    pair = _blend_reference(rows, q, k)[2]
    keep = lumen.distance(q) > 2e-4
    fd = np.empty_like(grad)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        plus, minus = _phi(rows, q + step, k, cached=False)[0], _phi(rows, q - step, k, cached=False)[0]
        fd[:, axis] = (plus - minus) / (2 * h)
        for shifted in (q + step, q - step):
            keep &= (_blend_reference(rows, shifted, k)[2] == pair).all(axis=1)
    assert keep.sum() > 0.8 * len(q) and (pair[keep, 1] >= 0).sum() > 100
    np.testing.assert_allclose(fd[keep], grad[keep], rtol=0, atol=1e-6)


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
