"""`Lumen.ball_clearance`: the least clearance over a ball (a body's cross-section), against closed
forms in a tube and at a carina's ridge, and against a dense search computed here round the shipped
bronchial tree's joints.

The axis-point estimate `clearance(c) - r` that the replay's lumen metric used is exact in one tube
but too small in front of a ridge: a 1 mm ball merely touching the apex of a 35 deg carina reads
-0.43 mm (r (1 - sin 35 deg)) where no point of it lies beyond the wall.
"""

from __future__ import annotations

import numpy as np
import pytest

from tentacle_sim.anatomy.lumen import Branch, Lumen
from tentacle_sim.anatomy.reader import load_lumen
from tentacle_sim.shipped import MODELS_DIR

ANGLE = np.radians(35.0)
TRUNK, DAUGHTER, LENGTH = 2.5e-3, 2e-3, 0.02
APEX = -DAUGHTER / np.sin(ANGLE)  # the carina's apex on the trunk's axis [m]
RADIUS = 1e-3
SEARCH_TOLERANCE = 3e-6  # [m]: measured up to 2.4 um above the dense search at the shipped carinas,
                         # 0.012 um at the Y's apex (the search never goes deeper than the ball)


def _y() -> Lumen:
    ends = [np.array([s * np.sin(ANGLE), 0.0, -np.cos(ANGLE)]) * LENGTH for s in (1, -1)]
    return Lumen("y", (Branch("trunk", None, [[0, 0, LENGTH], [0, 0, 0]], [TRUNK, TRUNK]),
                       Branch("a", "trunk", [[0, 0, 0], ends[0]], [DAUGHTER, DAUGHTER]),
                       Branch("b", "trunk", [[0, 0, 0], ends[1]], [DAUGHTER, DAUGHTER])))


def _fibonacci(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    t = np.pi * (1 + 5 ** 0.5) * k
    return np.column_stack([np.sqrt(1 - z * z) * np.cos(t), np.sqrt(1 - z * z) * np.sin(t), z])


def _dense_min(lumen: Lumen, c: np.ndarray, r: float) -> float:
    """The ball's least clearance by brute force: 20,000 directions on 4 shells, then Nelder-Mead in
    spherical angles from the best sample (SciPy), an upper estimate within about 0.01 um."""
    from scipy.optimize import minimize

    shells = np.array([1.0, 0.75, 0.5, 0.25])
    d = _fibonacci(20_000)
    pts = c + (r * shells)[:, None, None] * d[None]
    phi = lumen.clearance(pts.reshape(-1, 3))
    j = int(np.argmin(phi))
    rho, u = r * shells[j // len(d)], d[j % len(d)]

    def value(angles):
        th, ph = angles
        return float(lumen.clearance((c + rho * np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph),
                                                          np.cos(th)]))[None])[0])

    start = np.array([np.arccos(np.clip(u[2], -1, 1)), np.arctan2(u[1], u[0])])
    res = minimize(value, start, method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 4000})
    return min(float(phi[j]), float(res.fun))


def test_in_one_tube_it_is_the_axis_estimate():
    """Inside a single straight tube the farthest ball point from the axis is the least: r_t - d - r,
    for balls well inside, touching and crossing the wall."""
    lumen = Lumen("tube", (Branch("t", None, [[0, 0, 0.01], [0, 0, -0.05]], [4e-3, 4e-3]),))
    rng = np.random.default_rng(0)
    c = np.column_stack([rng.uniform(-3.5e-3, 3.5e-3, (200, 2)), rng.uniform(-0.04, 0.0, 200)])
    r = rng.uniform(2e-4, 2e-3, 200)
    expected = 4e-3 - np.linalg.norm(c[:, :2], axis=1) - r
    np.testing.assert_allclose(lumen.ball_clearance(c, r), expected, rtol=0, atol=1e-15)
    assert lumen.least_ball_clearance(c, r) == pytest.approx(expected.min(), abs=1e-15)


@pytest.mark.parametrize("gap", [0.5e-3, 0.8e-3, 1e-3])
def test_in_front_of_a_carina_it_is_the_depth_of_the_ball(gap):
    """A ball on the trunk's axis, its centre `gap` above the apex: in the bifurcation's plane the
    wall is a wedge of half-angle 35 deg, whose deepest ball point lies (r - gap) sin 35 deg inside
    it (a point of the ball, so the least clearance is at most minus that; the grids come within
    0.012 um of it, measured, and of the dense search); touching (gap = r) it is 0 where the axis
    estimate says -0.43 mm."""
    lumen = _y()
    c = np.array([[0.0, 0.0, APEX + gap]])
    value = lumen.ball_clearance(c, RADIUS)[0]
    wedge = -(RADIUS - gap) * np.sin(ANGLE)
    assert value <= wedge + 5e-8
    assert value == pytest.approx(_dense_min(lumen, c[0], RADIUS), abs=5e-8)
    assert lumen.clearance(c)[0] - RADIUS == pytest.approx(gap * np.sin(ANGLE) - RADIUS, abs=1e-15)
    assert value > lumen.clearance(c)[0] - RADIUS + 0.2e-3  # the axis estimate is far too deep


def test_at_the_shipped_carinas_it_is_the_least_clearance_of_the_ball():
    """Balls of the study's catheter (radius 1 mm) in front of the bronchial tree's first carinas
    (on the two daughters' bisector, 0.5-1.2 radii before where their walls meet, up to 0.5 mm
    aside): never below the axis estimate, and the dense search's value within the grids' error."""
    lumen = load_lumen(MODELS_DIR / "anatomy" / "bronchial_tree.toml")
    rng = np.random.default_rng(1)
    balls = []
    for parent in lumen.branches[:7]:
        kids = lumen.children(parent.name)
        if len(kids) != 2:
            continue
        u = [(k.points[1] - k.points[0]) / np.linalg.norm(k.points[1] - k.points[0]) for k in kids]
        w = (u[0] + u[1]) / np.linalg.norm(u[0] + u[1])
        half = 0.5 * np.arccos(np.clip(u[0] @ u[1], -1, 1))
        apex = kids[0].points[0] + w * min(k.radii[0] for k in kids) / np.sin(half)
        for _ in range(4):
            balls.append(apex - w * RADIUS * rng.uniform(0.5, 1.2) + rng.uniform(-5e-4, 5e-4, 3))
    c = np.array(balls)
    values = lumen.ball_clearance(c, RADIUS)
    lower = lumen.clearance(c) - RADIUS
    assert np.all(values >= lower)
    assert np.sum(values > lower + 1e-4) >= 12  # they do straddle ridges
    reference = np.array([_dense_min(lumen, p, RADIUS) for p in c])
    np.testing.assert_allclose(values, reference, rtol=0, atol=SEARCH_TOLERANCE)
    assert lumen.least_ball_clearance(c, RADIUS) == pytest.approx(values.min(), abs=1e-15)
