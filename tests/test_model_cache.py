"""Compiled models kept on disk (`chain.model_cache`): a cached chain is the compiled one, byte for
byte; every build input changes the key; a bad file, a full or read-only folder, or the cache turned
off never changes a model, only how long it takes."""

import os
import subprocess
import sys
import tempfile

import mujoco
import numpy as np
import pytest

from tentacle_sim.chain import model_cache
from tentacle_sim.chain.builder import build_chain, build_spec
from tentacle_sim.statics.field_response import static_equilibrium
from tentacle_sim.testing.reference import ELASTIC_LENGTH, tip_magnet_design

LONG = ELASTIC_LENGTH / 80  # 80 links, 246 dofs: above model_cache.MIN_DOFS
TIP_FIELD = np.array([0.0, 0.005, 0.01])


@pytest.fixture
def folder(tmp_path, monkeypatch):
    path = tmp_path / "models"
    monkeypatch.setenv(model_cache.MODEL_CACHE_ENV, str(path))
    return path


def _bytes(model) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "m.mjb")
        mujoco.mj_saveModel(model, path)
        with open(path, "rb") as f:
            return f.read()


def _files(folder):
    return sorted(folder.glob("*.mjb")) if folder.exists() else []


def test_a_cached_chain_is_the_compiled_chain_byte_for_byte(folder):
    design = tip_magnet_design(link_length=LONG)
    first = build_chain(design, gravity=False)
    assert len(_files(folder)) == 1
    second = build_chain(design, gravity=False)  # from the file
    fresh = build_spec(design, gravity=False).compile()  # independent of the cache
    assert _bytes(second.model) == _bytes(fresh) == _bytes(first.model)
    for name in ("body_ids", "dof_body", "hinge_dofs", "hinge_qpos", "stiffness", "moments_local"):
        np.testing.assert_array_equal(getattr(second, name), getattr(first, name))
    a = static_equilibrium(first, TIP_FIELD)
    b = static_equilibrium(second, TIP_FIELD)
    np.testing.assert_array_equal(a.equilibrium.q, b.equilibrium.q)


def test_the_load_is_read_from_the_file_not_compiled(folder, monkeypatch):
    design = tip_magnet_design(link_length=LONG)
    build_chain(design)
    calls = []
    real = model_cache.load
    monkeypatch.setattr(model_cache, "load", lambda *a: calls.append(real(*a)) or calls[-1])
    build_chain(design)
    assert len(calls) == 1 and calls[0] is not None


@pytest.mark.parametrize("change", [
    dict(gravity=False), dict(timestep=5e-4), dict(insertion=True), dict(links_per_twist=2),
    dict(stiffness={"EI": 2e-5, "GJ": 1e-5}), dict(direction=(0.0, 1.0, 0.0)),
])
def test_every_build_input_names_another_model(folder, change):
    design_args = {k: change.pop(k) for k in ("stiffness", "direction") if k in change}
    base = build_chain(tip_magnet_design(link_length=LONG))
    other = build_chain(tip_magnet_design(link_length=LONG, **design_args), **change)
    assert len(_files(folder)) == 2
    fresh = build_spec(tip_magnet_design(link_length=LONG, **design_args), **change).compile()
    assert _bytes(other.model) == _bytes(fresh)
    if "direction" in design_args:  # the moment lives in the Chain (moments_local), not in the model
        assert not np.array_equal(other.moments_local, base.moments_local)
    else:
        assert _bytes(other.model) != _bytes(base.model)


def test_the_key_is_the_same_in_every_process(folder):
    code = ("from tentacle_sim.chain import builder, model_cache as mc;"
            "from tentacle_sim.testing.reference import tip_magnet_design as t;"
            f"d = t(link_length={LONG!r}); print(mc.model_key(d, builder.chain_layout(d), (1,), b'src'))")
    keys = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout.strip() for seed in ("1", "2")}
    assert len(keys) == 1 and len(keys.pop()) == 64


def test_a_short_chain_or_spec_edits_are_compiled_every_time(folder):
    build_chain(tip_magnet_design(link_length=1e-3))  # 16 links
    build_chain(tip_magnet_design(link_length=LONG), spec_edits=[lambda spec: None])
    assert _files(folder) == []


@pytest.mark.parametrize("junk", [b"", b"not a model", None])
def test_a_bad_or_foreign_file_is_replaced_by_a_compile(folder, junk):
    design = tip_magnet_design(link_length=LONG)
    good = _bytes(build_chain(design).model)
    (path,) = _files(folder)
    if junk is None:  # a valid model of another chain under this key
        mujoco.mj_saveModel(build_spec(tip_magnet_design(link_length=1e-3)).compile(), str(path))
    else:
        path.write_bytes(junk)
    assert _bytes(build_chain(design).model) == good
    assert _bytes(build_chain(design).model) == good  # and the file is good again
    assert model_cache.load(path.stem, *(lambda m: (m.nbody, m.nv))(build_chain(design).model)) is not None


def test_turned_off_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.setenv(model_cache.MODEL_CACHE_ENV, "off")
    assert model_cache.cache_dir() is None
    build_chain(tip_magnet_design(link_length=LONG))
    assert list(tmp_path.iterdir()) == []


def test_a_folder_that_cannot_be_written_means_no_cache(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    monkeypatch.setenv(model_cache.MODEL_CACHE_ENV, str(blocker / "models"))  # under a file: mkdir fails
    design = tip_magnet_design(link_length=LONG)
    assert _bytes(build_chain(design).model) == _bytes(build_spec(design).compile())
    assert blocker.read_text() == "x"


def test_the_least_recently_used_models_go_when_the_folder_is_full(folder, monkeypatch):
    sizes = []
    for i, k in enumerate((1.0, 1.5, 2.0)):
        build_chain(tip_magnet_design(link_length=LONG, stiffness={"EI": k * 1e-5, "GJ": 1e-5}))
        newest = max(_files(folder), key=lambda p: p.stat().st_mtime_ns)
        os.utime(newest, (1000.0 + i, 1000.0 + i))  # distinct ages, oldest first
        sizes.append(newest.stat().st_size)
    oldest = min(_files(folder), key=lambda p: p.stat().st_mtime)
    monkeypatch.setattr(model_cache, "MAX_BYTES", sum(sizes))  # room for three
    build_chain(tip_magnet_design(link_length=LONG, stiffness={"EI": 3e-5, "GJ": 1e-5}))
    left = _files(folder)
    assert len(left) == 3 and oldest not in left


def test_a_full_folder_never_removes_files_that_are_not_its_own(folder, monkeypatch):
    folder.mkdir(parents=True)
    mine = folder / "my_robot.mjb"
    mine.write_bytes(b"x" * 4096)
    os.utime(mine, (1.0, 1.0))  # the oldest file there
    monkeypatch.setattr(model_cache, "MAX_BYTES", 1)  # every file is one too many
    build_chain(tip_magnet_design(link_length=LONG))
    assert mine.read_bytes() == b"x" * 4096
    assert len(_files(folder)) == 2  # the user's file and the model just stored


def test_an_ensemble_of_perturbed_designs_leaves_no_files(folder):
    with model_cache.bypassed():
        assert model_cache.cache_dir() is None
        build_chain(tip_magnet_design(link_length=LONG))
    assert _files(folder) == [] and model_cache.cache_dir() == folder
    build_chain(tip_magnet_design(link_length=LONG))
    assert len(_files(folder)) == 1


def test_the_bypass_is_this_threads_only(folder):
    import threading

    seen = []
    with model_cache.bypassed():
        t = threading.Thread(target=lambda: seen.append(model_cache.cache_dir()))
        t.start()
        t.join()
    assert seen == [folder]
