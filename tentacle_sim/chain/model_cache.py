"""Compiled chain models kept on disk as MuJoCo binaries (MJB), so a long chain compiles once.

Why: MuJoCo's compile of a serial chain grows as n_dof^3. `mj_setConst` solves the dense mass
matrix once for every body's and every dof's inverse weight: about 0.2 s of the compile at 160
links (492 dofs), while loading the same model from its MJB file takes about 4 ms
(``scripts/benchmarks/bench_speed.py`` prints both). Chains of `MIN_DOFS` dofs or more that
`build_chain` compiles without spec edits are kept in ``$TENTACLE_SIM_MODEL_CACHE`` (else the user
cache folder, ``~/.cache/tentacle_sim/models`` on Linux); ``TENTACLE_SIM_MODEL_CACHE=off`` compiles
every time.

The key is a SHA-256 of everything `build_spec` reads: the design (without its file name), its
layout, the build options, the builder's own source, and MuJoCo's version. A file that does not load,
or loads as another model, is removed and the chain compiled again; a folder that cannot be written
only means no cache. The folder keeps at most `MAX_BYTES` of its own files (named by their keys; any other file there is
never touched), least recently used first.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import os
import pickle
import re
import tempfile
import threading
from pathlib import Path

import mujoco

__all__ = ["MODEL_CACHE_ENV", "MIN_DOFS", "MAX_BYTES", "bypassed", "cache_dir", "source_of", "model_key", "load", "store"]

MODEL_CACHE_ENV = "TENTACLE_SIM_MODEL_CACHE"
"""Environment variable: the cache folder, or ``off`` (also ``0``, ``no``, ``false``) for none."""

MIN_DOFS = 180
"""Smallest chain (hinge dofs) worth a file: about 60 links, whose compile (~15 ms) is several
times its MJB load; smaller chains compile faster than their key is hashed and the file read."""

MAX_BYTES = 256 * 1024 * 1024
"""Most the folder holds [bytes]; a 160-link model is about 4 MB (its size grows as n_dof^2)."""

FORMAT_VERSION = 1
"""Part of every key: raise it when what is stored (not the builder) changes."""

_OFF = ("off", "0", "no", "false", "disable", "disabled")
_KEY_NAME = re.compile(r"[0-9a-f]{64}\.mjb")


_LOCAL = threading.local()


@contextlib.contextmanager
def bypassed():
    """Within this block, on this thread, chains compile without the cache (neither read nor
    written): for models built once and never again, such as an ensemble's perturbed designs,
    whose files would only push the reused ones out."""
    _LOCAL.depth = getattr(_LOCAL, "depth", 0) + 1
    try:
        yield
    finally:
        _LOCAL.depth -= 1


def cache_dir() -> Path | None:
    """The folder models are kept in, or None when ``$TENTACLE_SIM_MODEL_CACHE`` turns the cache off
    (or within `bypassed`)."""
    if getattr(_LOCAL, "depth", 0):
        return None
    env = os.environ.get(MODEL_CACHE_ENV, "").strip()
    if env.lower() in _OFF:
        return None
    if env:
        return Path(env)
    import platformdirs

    return platformdirs.user_cache_path("tentacle_sim", appauthor=False) / "models"


@functools.lru_cache(maxsize=4)
def source_of(path: str) -> bytes:
    """The bytes of a source file (read once per process)."""
    return Path(path).read_bytes()


def model_key(design, layout, options: tuple, builder_source: bytes) -> str:
    """SHA-256 (hex) naming the compiled model of `design` with `layout` and the build `options`
    (every other value `build_spec` reads, constants included, in a tuple of plain values), built
    by the code `builder_source` (so an edited builder never loads an old model)."""
    payload = pickle.dumps((FORMAT_VERSION, mujoco.__version__, dataclasses.replace(design, source=""),
                            layout, options), protocol=4)
    h = hashlib.sha256(payload)
    h.update(builder_source)
    return h.hexdigest()


def _path(key: str) -> Path | None:
    folder = cache_dir()
    return None if folder is None else folder / f"{key}.mjb"


def load(key: str, nbody: int, nv: int) -> mujoco.MjModel | None:
    """The model stored under `key`, or None: none is, or the file does not hold a model with
    `nbody` bodies and `nv` dofs (then it is removed)."""
    path = _path(key)
    if path is None or not path.is_file():
        return None
    try:
        model = mujoco.MjModel.from_binary_path(str(path))
        if model.nbody != nbody or model.nv != nv:
            raise ValueError(f"{model.nbody} bodies and {model.nv} dofs, not {nbody} and {nv}")
    except Exception:  # noqa: BLE001 - truncated, foreign or stale: compile again
        _remove(path)
        return None
    try:
        os.utime(path)  # least recently used goes first
    except OSError:
        pass
    return model


def store(key: str, model: mujoco.MjModel) -> None:
    """Keep `model` under `key` (atomically; silently nothing where the folder cannot be written)."""
    path = _path(key)
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".mjb.part")  # not a *.mjb to `_evict`
        os.close(fd)
        try:
            mujoco.mj_saveModel(model, tmp)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        _evict(path.parent, keep=path)
    except (OSError, ValueError, RuntimeError):  # a read-only or full disk: no cache, same model
        pass


def _evict(folder: Path, keep: Path) -> None:
    """Remove the least recently used models until the folder holds at most `MAX_BYTES`."""
    files = []
    for p in folder.glob("*.mjb"):
        if not _KEY_NAME.fullmatch(p.name):  # not one of ours: a user's own model in that folder stays
            continue
        try:
            st = p.stat()
        except OSError:
            continue
        files.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in files)
    for _, size, p in sorted(files, key=lambda f: f[0]):
        if total <= MAX_BYTES:
            break
        if p != keep:
            _remove(p)
            total -= size


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass
