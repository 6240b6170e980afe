"""Where homogenization results are looked up and written: the user cache, then the shipped results
(read-only); an explicit cache_dir replaces both."""

import json

import pytest

from tentacle_sim.homogenization import cache
from tentacle_sim.homogenization.section import make_design
from tentacle_sim.materials import ELASTOMERS
from tentacle_sim.shipped import SHIPPED_STIFFNESS_DIR

ECO = ELASTOMERS["ecoflex-00-30"]
PROTOTYPE = dict(diameter=6e-3, helices=2, angle=1.4835298641951802, fiber_diameter=400e-6, fiber="PLA")


@pytest.fixture
def user_cache(tmp_path, monkeypatch):
    folder = tmp_path / "user"
    monkeypatch.setenv(cache.CACHE_ENV, str(folder))
    return folder


def test_user_cache_dir_follows_the_environment_then_the_platform(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "x"))
    assert cache.user_cache_dir() == tmp_path / "x"
    monkeypatch.delenv(cache.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.user_cache_dir() == tmp_path / "xdg" / "tentacle_sim" / "stiffness"


def test_shipped_result_is_found_when_the_user_cache_is_empty(user_cache):
    design = make_design(ECO, **PROTOTYPE)
    hit = cache.load_cached(design)
    assert hit is not None and hit.from_cache
    assert (SHIPPED_STIFFNESS_DIR / cache.cache_path(design).name).is_file()
    assert not user_cache.exists()


def test_new_results_go_to_the_user_cache_not_the_shipped_folder(user_cache, monkeypatch):
    shipped_before = sorted(p.name for p in SHIPPED_STIFFNESS_DIR.iterdir())
    known = cache.load_cached(make_design(ECO, **PROTOTYPE))
    solves = []

    def fake_solve(design, mesh, progress=None, **solver_and_notes):  # routing only: no FE here
        solves.append(design)
        return known

    monkeypatch.setattr(cache, "homogenize_design", fake_solve)
    new = {**PROTOTYPE, "angle": 1.2345}
    cache.cached_homogenize(ECO, **new)
    (written,) = user_cache.iterdir()
    assert json.loads(written.read_text())["key"] == cache.cache_key(make_design(ECO, **new))
    assert sorted(p.name for p in SHIPPED_STIFFNESS_DIR.iterdir()) == shipped_before
    # read back from the user cache: no second solve
    assert cache.cached_homogenize(ECO, **new).from_cache and len(solves) == 1


def test_user_cache_entry_wins_over_the_shipped_one(user_cache):
    design = make_design(ECO, **PROTOTYPE)
    shipped = json.loads((SHIPPED_STIFFNESS_DIR / cache.cache_path(design).name).read_text())
    shipped["result"]["GJ"] = 1.0  # a recomputed entry the user made
    user_cache.mkdir()
    (user_cache / cache.cache_path(design).name).write_text(json.dumps(shipped))
    assert cache.load_cached(design).GJ == 1.0


def test_explicit_cache_dir_replaces_both(tmp_path, user_cache):
    design = make_design(ECO, **PROTOTYPE)
    assert cache.load_cached(design, cache_dir=tmp_path / "empty") is None
    assert cache.cache_path(design, cache_dir=tmp_path).parent == tmp_path
