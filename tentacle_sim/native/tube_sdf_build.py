"""Compiling and loading the tube-tree SDF plugin (``tube_sdf.c``, MuJoCo name ``tentacle_sim.tube_sdf``).

Compiled on first use into the user cache (``<user cache>/native/<source digest>/``), under a name
carrying the MuJoCo version (a plugin must match the engine's structs), with the system C compiler
(``$CC``, else ``cc``/``gcc``) against the headers and library of the mujoco wheel: about a second,
once. `load_tube_sdf_plugin` registers it with MuJoCo once per process.
"""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

import mujoco

__all__ = ["TUBE_SDF_PLUGIN", "TUBE_SDF_SOURCE", "compile_tube_sdf", "library_path", "load_tube_sdf_plugin"]

TUBE_SDF_PLUGIN = "tentacle_sim.tube_sdf"
TUBE_SDF_SOURCE = Path(__file__).with_name("tube_sdf.c")
_LOADED: dict = {}


def library_path() -> Path:
    """Where the library for this source and this MuJoCo lives (it may not exist yet)."""
    import platformdirs

    digest = hashlib.sha256(TUBE_SDF_SOURCE.read_bytes()).hexdigest()[:12]  # a changed source is a new build
    return (platformdirs.user_cache_path("tentacle_sim", appauthor=False) / "native" / digest
            / f"libtentacle_tube_sdf-mujoco{mujoco.__version__}.so")


def compile_tube_sdf(target: Path, *, compiler: str | None = None) -> Path:
    """Compile ``tube_sdf.c`` into the shared library `target` (atomically).

    Raises:
        OSError: no compiler, or the compilation failed (its message in the exception).
    """
    from tentacle_sim.native.build import compile_shared_library

    return compile_shared_library(TUBE_SDF_SOURCE, target, compiler=compiler, libraries=("-lm",))


def load_tube_sdf_plugin() -> Path:
    """Register ``tentacle_sim.tube_sdf`` with MuJoCo (once per process), compiling it if needed.

    Raises:
        OSError: the library could not be compiled or loaded (the first reason, on every call).
    """
    if "path" not in _LOADED:
        if "error" in _LOADED:
            raise OSError(_LOADED["error"])
        try:
            path = library_path()
            if not path.is_file():
                compile_tube_sdf(path)
            mujoco.mj_loadPluginLibrary(str(path))
        except (OSError, mujoco.FatalError, subprocess.SubprocessError) as exc:
            _LOADED["error"] = f"the tube SDF plugin is unavailable: {exc}"
            raise OSError(_LOADED["error"]) from None
        _LOADED["path"] = path
    return _LOADED["path"]
