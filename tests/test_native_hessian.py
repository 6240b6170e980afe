"""The energy Hessian in C (`chain.native_hessian`, ``native/energy_hessian.c``) against the numpy
reference (`energy.hessian(..., native=False)`), on the shipped scenarios' chains, and the
stability sign test in C against numpy's and against matrices of known eigenvalues."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.chain import metrics as metrics_module
from tentacle_sim.chain import native_hessian
from tentacle_sim.chain.builder import CLAMP, build_chain
from tentacle_sim.chain.energy import ChainState, gradient, hessian
from tentacle_sim.chain.insertion import Introducer, place_carriage
from tentacle_sim.design.reader import parse_design
from tentacle_sim.magnetics.external import DipoleSet
from tentacle_sim.runs.replay import build_scenario_chain, run_replay
from tentacle_sim.scenario.reader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "models" / "scenarios"
TOLERANCE = 1e-14
"""C against numpy, relative to max|h|: the two round differently; at most 4e-16 measured on every case here."""

pytestmark = pytest.mark.skipif(not native_hessian.available(), reason="no C compiler: the numpy Hessian only")


def _relative_difference(state: ChainState, q: np.ndarray, b: np.ndarray) -> float:
    reference = hessian(state, q, b, native=False)
    native = hessian(state, q, b, native=True)
    assert native.shape == reference.shape and np.array_equal(native, native.T)
    return float(np.abs(native - reference).max() / np.abs(reference).max())


def _bent_states(nv: int, seed: int = 0, count: int = 4):
    """Hinge angles [rad] from small to large (a twisted, strongly bent chain) and fields [T]."""
    rng = np.random.default_rng(seed)
    for scale in np.geomspace(0.01, 0.6, count):
        yield rng.normal(scale=scale, size=nv), rng.normal(scale=0.02, size=3)


@pytest.mark.parametrize("name", ["fig7_unreinforced", "fig7_reinforced", "fig9_twist_vs_field", "epm_pull_and_steer",
                                  "insertion", "rotating_field", "ftl_j_curve"])
@pytest.mark.parametrize("gravity", [True, False])
def test_c_hessian_is_the_numpy_hessian_on_shipped_scenarios(name, gravity):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    chain = build_scenario_chain(scenario)
    state = ChainState.create(chain)
    if not gravity:
        state.gravity = np.zeros(3)
    elif not np.any(state.gravity):
        state.gravity = np.array([0.0, 0.0, -9.81])  # the scenario switched it off: on for the check
    introducer = Introducer(chain, scenario.insertion) if scenario.insertion is not None else None
    duration = scenario.simulation.duration
    for k, (q, b) in enumerate(_bent_states(len(chain.stiffness), seed=len(name))):
        t = duration * (k + 1) / 5
        state.external = scenario.external.at(t)
        if introducer is not None:  # the carriage part-way out: some hinges still inside
            place_carriage(chain, state.data, scenario.insertion.exposed_length(t))
        assert _relative_difference(state, q, b) < TOLERANCE
    if name == "fig7_unreinforced":
        assert state.interacting is not None  # the interaction is on
    if name == "epm_pull_and_steer":
        assert len(state.external) == 1


def _magnets_everywhere(link_length: float = 2e-3):
    """A 20 mm magnetized elastomer segment carrying a magnet flush with the clamp, one mid-way and
    one at the tip: field points of several kinds per body, pairs with a fixed magnet."""
    return parse_design({
        "tentacle": {"name": "magnets_everywhere", "link_length": link_length},
        "segment": [{"length": 0.02, "diameter": 0.006,
                     "magnetization": {"remanence": 0.1, "direction": [0.0, 1.0, 1.0]}}],
        "magnet": [{"position": 0.0016, "direction": [1.0, 0.0, 0.0], "grade": "N52"},
                   {"position": 0.010, "direction": [0.0, 1.0, 0.0], "grade": "N52"},
                   {"position": 0.0184, "direction": [1.0, 0.0, 1.0], "grade": "N52"}],
    }, "test")


def test_c_hessian_with_interaction_external_dipoles_and_a_clamp_magnet():
    chain = build_chain(_magnets_everywhere())
    assert chain.layout.magnet_bodies[0] == CLAMP and len(set(chain.layout.magnet_bodies)) == 3
    dipoles = DipoleSet(np.array([[0.03, 0.01, -0.02], [-0.02, 0.04, -0.01]]),
                        np.array([[0.5, 0.0, 0.2], [0.0, -0.3, 0.4]]))
    state = ChainState.create(chain, dipoles)
    assert state.interacting is not None and len(state.interacting.pairs) == 3
    points = state.field_points
    assert len(points) > len(chain.layout.bodies)  # magnets and elastomer moments, some on one body
    for q, b in _bent_states(len(chain.stiffness), count=5):
        assert _relative_difference(state, q, b) < TOLERANCE


def test_c_hessian_is_the_derivative_of_the_gradient():
    """An independent check of the C path: central differences of the exact gradient."""
    chain = build_chain(_magnets_everywhere(link_length=4e-3))
    state = ChainState.create(chain, DipoleSet(np.array([[0.03, 0.0, -0.015]]), np.array([[0.5, 0.1, 0.0]])))
    q, b = next(_bent_states(len(chain.stiffness), seed=3, count=1))
    q = q * 30  # about 0.3 rad
    h = hessian(state, q, b, native=True)
    eps = 1e-6
    fd = np.empty_like(h)
    for j in range(len(q)):
        dq = np.zeros_like(q)
        dq[j] = eps
        fd[:, j] = (gradient(state, q + dq, b) - gradient(state, q - dq, b)) / (2 * eps)
    assert np.abs(fd - h).max() < 1e-7 * np.abs(h).max()


def test_numpy_is_the_default_and_is_kept_on_request(monkeypatch):
    chain = build_scenario_chain(load_scenario(SCENARIOS / "fig7_unreinforced.toml"))
    state = ChainState.create(chain)
    q, b = next(_bent_states(len(chain.stiffness)))
    reference = hessian(state, q, b, native=False)
    assert np.array_equal(hessian(state, q, b), reference)  # the solvers' default
    assert not np.array_equal(hessian(state, q, b, native=True), reference)  # two paths: they round differently
    monkeypatch.setenv(native_hessian.NUMPY_HESSIAN_ENV, "1")
    assert not native_hessian.available() and "TENTACLE_SIM_NUMPY_HESSIAN" in native_hessian.unavailable_reason()
    assert np.array_equal(hessian(state, q, b, native=True), reference)


def test_without_the_library_the_numpy_path_runs(monkeypatch):
    monkeypatch.setattr(native_hessian, "_LIB", {"error": "the native energy Hessian is unavailable: no compiler"})
    assert native_hessian.unavailable_reason().endswith("no compiler")
    chain = build_scenario_chain(load_scenario(SCENARIOS / "fig7_unreinforced.toml"))
    state = ChainState.create(chain)
    q, b = np.zeros(len(chain.stiffness)), np.zeros(3)
    h = hessian(state, q, b, native=True)
    assert np.array_equal(h, hessian(state, q, b, native=False))
    assert native_hessian.definite_sign(h) == 1  # hanging straight, no field: stable
    with pytest.raises(OSError, match="no compiler"):
        native_hessian.hessian(state, b)


def _known_spectrum(n: int, smallest: float, seed: int) -> np.ndarray:
    """A dense symmetric matrix with eigenvalues smallest, 1, ..., n - 1 (so max|h| <= n)."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return (q * np.concatenate([[smallest], np.arange(1.0, n)])) @ q.T


@pytest.mark.parametrize("ratio, expected", [(5.0, 1), (-5.0, -1), (0.3, 0), (-0.3, 0), (1e3, 1), (-1e3, -1)])
def test_sign_test_against_known_eigenvalues(ratio, expected, monkeypatch):
    """delta = 1e-9 max|h|: an eigenvalue at `ratio` x delta is clearly signed beyond 1, in the band below."""
    n = 40
    h = _known_spectrum(n, 0.0, seed=1)
    delta = 1e-9 * np.abs(_known_spectrum(n, ratio * 1e-9 * np.abs(h).max(), seed=1)).max()
    h = _known_spectrum(n, ratio * delta, seed=1)
    assert 1e-9 * np.abs(h).max() == pytest.approx(delta, rel=1e-9)
    assert native_hessian.definite_sign(h) == expected
    monkeypatch.setenv(native_hessian.NUMPY_HESSIAN_ENV, "1")
    assert native_hessian.definite_sign(h) == expected


@pytest.mark.parametrize("n", [1, 7, 480])
def test_cholesky_solve_solves_the_system(n, monkeypatch):
    # the static solver's Newton step: x of h x = g from numpy's Cholesky factor, against numpy's LU
    # solve; eigenvalues 1e-3 ... n - 1 (a condition number of up to 5e5)
    h = _known_spectrum(n, 1e-3, seed=3)
    g = np.random.default_rng(4).normal(size=n)
    x = native_hessian.cholesky_solve(np.linalg.cholesky(h), g, h)
    reference = np.linalg.solve(h, g)
    np.testing.assert_allclose(x, reference, rtol=0, atol=1e-10 * np.abs(reference).max())  # ~ condition x eps
    assert np.abs(h @ x - g).max() <= 1e-13 * n * np.abs(g).max()  # achieved: 1.6e-11 at n = 480
    monkeypatch.setenv(native_hessian.NUMPY_HESSIAN_ENV, "1")
    assert np.array_equal(native_hessian.cholesky_solve(np.linalg.cholesky(h), g, h), reference)


def test_sign_test_on_a_submatrix():
    n = 30
    free = np.ones(n, dtype=bool)
    free[[0, 3, 7]] = False
    h = _known_spectrum(n, 2.0, seed=2)
    h[3, 3] = -50.0  # a negative direction, but only in a frozen hinge
    assert native_hessian.definite_sign(h) == -1
    assert native_hessian.definite_sign(h, free) == 1
    assert native_hessian.definite_sign(h, np.zeros(n, dtype=bool)) == 1  # nothing free: nothing can move


@pytest.mark.parametrize("name, decisions", [("fig7_unreinforced", {1, -1}), ("fig9_twist_vs_field", {1}),
                                             ("insertion", {1, -1})])
def test_stability_decisions_on_a_whole_replay_are_numpys(name, decisions, monkeypatch):
    """Every stability check of the replay, computed both ways: the same Hessian to TOLERANCE and the
    same decision. Fig. 7's fast ramp and the insertion (its frozen hinges left out) pass unstable
    states, so the Cholesky tests settle both signs; every check of Fig. 9's slow ramp finds a stable state."""
    differences, signs = [], []

    def both_hessians(state, q, b, native):
        assert native  # the check asks for C
        native, reference = hessian(state, q, b, native=True), hessian(state, q, b, native=False)
        differences.append(np.abs(native - reference).max() / np.abs(reference).max())
        return native

    def both_signs(h, free=None):
        native = native_hessian.definite_sign(h, free)
        with monkeypatch.context() as numpy_only:
            numpy_only.setenv(native_hessian.NUMPY_HESSIAN_ENV, "1")
            reference = native_hessian.definite_sign(h, free)
        signs.append((native, reference))
        return native

    monkeypatch.setattr(metrics_module, "hessian", both_hessians)
    monkeypatch.setattr(metrics_module, "definite_sign", both_signs)
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    result = run_replay(scenario)
    assert result.diverged is None and len(differences) >= 20
    assert max(differences) < TOLERANCE
    assert all(n == r for n, r in signs)
    assert {n for n, _ in signs} == decisions
    monkeypatch.undo()
    monkeypatch.setenv(native_hessian.NUMPY_HESSIAN_ENV, "1")
    assert np.array_equal(run_replay(scenario).metrics["stable"], result.metrics["stable"])


def test_setup_py_names_the_library_as_the_loader_looks_for_it(monkeypatch):
    import runpy

    import setuptools
    from setuptools import Distribution

    from tentacle_sim.native.energy_hessian_build import packaged_hessian_library

    monkeypatch.setattr(setuptools, "setup", lambda **kwargs: None)
    command = runpy.run_path(str(ROOT / "setup.py"))["BuildMagneticPlugin"](Distribution())
    built = command.get_ext_filename("tentacle_sim.native.libtentacle_energy_hessian")
    assert built == f"tentacle_sim/native/{packaged_hessian_library().name}"


def test_the_library_is_rebuilt_for_an_edited_source(tmp_path, monkeypatch):
    from tentacle_sim.native import energy_hessian_build as build

    name = build.hessian_library_name("4.2.0")
    edited = tmp_path / "energy_hessian.c"
    edited.write_bytes(build.HESSIAN_SOURCE.read_bytes() + b"\n/* an edit */\n")
    monkeypatch.setattr(build, "HESSIAN_SOURCE", edited)
    assert build.hessian_library_name("4.2.0") != name and "mujoco4.2.0" in name


def test_dataclass_copies_of_a_state_get_their_own_arguments():
    """`epm_codesign` copies a state's fields into a new ChainState: the copy builds its own C structs."""
    chain = build_scenario_chain(load_scenario(SCENARIOS / "fig7_unreinforced.toml"))
    state = ChainState.create(chain)
    q, b = next(_bent_states(len(chain.stiffness)))
    h = hessian(state, q, b, native=True)
    copy = ChainState(*(getattr(state, f.name) for f in dataclasses.fields(state)))
    assert np.array_equal(hessian(copy, q, b, native=True), h)
    state.redirect_magnets(dataclasses.replace(chain.design, magnets=tuple(
        dataclasses.replace(m, direction=np.array([0.0, 1.0, 0.0])) for m in chain.design.magnets)))
    assert _relative_difference(state, q, b) < TOLERANCE  # new interacting points: new structs


def test_in_place_rewrites_of_the_chain_are_seen():
    """The planner's magnetization co-design rewrites `chain.moments_local` in place between solves."""
    chain = build_scenario_chain(load_scenario(SCENARIOS / "fig7_unreinforced.toml"))
    state = ChainState.create(chain)
    q, b = next(_bent_states(len(chain.stiffness)))
    before = hessian(state, q, b, native=True)
    saved = chain.moments_local.copy()
    try:
        chain.moments_local[:] = saved[:, [1, 2, 0]]
        assert np.abs(hessian(state, q, b, native=True) - before).max() > 1e-3 * np.abs(before).max()
        assert _relative_difference(state, q, b) < TOLERANCE
    finally:
        chain.moments_local[:] = saved


def test_a_field_source_the_c_code_does_not_know_stays_on_numpy():
    class Scaled(DipoleSet):
        """Point dipoles whose field is doubled: not what the C code computes."""

        def field_at(self, points):
            return 2 * super().field_at(points)

        def gradient_at(self, points):
            return 2 * super().gradient_at(points)

        def hessian_at(self, points):
            return 2 * super().hessian_at(points)

    chain = build_chain(_magnets_everywhere(link_length=4e-3))
    state = ChainState.create(chain, Scaled(np.array([[0.03, 0.0, -0.015]]), np.array([[0.5, 0.1, 0.0]])))
    q, b = next(_bent_states(len(chain.stiffness)))
    assert np.array_equal(hessian(state, q, b, native=True), hessian(state, q, b, native=False))
