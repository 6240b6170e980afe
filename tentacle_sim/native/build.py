"""Finding, compiling and loading the native m x B plugin (``magnetic_plugin.c``).

The library is looked for, in order, beside this file (compiled by ``pip install``, see setup.py)
and in the user cache (``<user cache>/native``), under a name that carries the MuJoCo version it
was compiled against (a plugin must match the engine's structs). When neither exists it is
compiled into the user cache with the system C compiler (``$CC``, else ``cc``) against the headers
and the library in the mujoco wheel: about a second, once. Without a compiler the package works on
the numpy path (`tentacle_sim.chain.wrench.MagneticWrench`); `plugin_unavailable_reason` says why.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import mujoco

from tentacle_sim.native.library import LOADED, SOURCE, library_name, packaged_library, user_library

__all__ = ["PLUGIN_NAME", "SOURCE", "library_name", "compile_plugin", "compile_shared_library", "find_or_build_plugin", "load_plugin",
           "plugin_unavailable_reason"]

PLUGIN_NAME = "tentacle_sim.magnetic"
_LOADED = LOADED  # shared with the entry point, so a library is registered once per process


def _mujoco_library() -> Path:
    folder = Path(mujoco.__file__).parent
    found = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not found:
        raise OSError(f"no libmujoco in {folder}")
    return found[0]


def compile_plugin(target: Path, *, compiler: str | None = None) -> Path:
    """Compile ``magnetic_plugin.c`` into the shared library `target` (atomically).

    Raises:
        OSError: no compiler, or the compilation failed (its message in the exception).
    """
    return compile_shared_library(SOURCE, target, compiler=compiler)


def compile_shared_library(source: Path, target: Path, *, compiler: str | None = None,
                           libraries: tuple[str, ...] = ()) -> Path:
    """Compile the engine plugin `source` (C11) against the running mujoco wheel into the shared
    library `target`, through a temporary file so that a failed build never leaves a half library.

    Args:
        source: The plugin's C file.
        target: The library to write.
        compiler: The C compiler (default: $CC, then cc, then gcc).
        libraries: Extra linker flags, after MuJoCo's (``"-lm"``).

    Raises:
        OSError: no compiler, or the compilation failed (its message in the exception).
    """
    cc = compiler or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise OSError("no C compiler found (set CC, or install gcc or clang)")
    lib = _mujoco_library()
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".so", dir=target.parent)
    os.close(fd)
    cmd = [cc, "-O2", "-shared", "-fPIC", "-std=c11", "-I", mujoco.HEADERS_DIR.removesuffix("/mujoco"),
           str(source), "-o", tmp, f"-L{lib.parent}", f"-l:{lib.name}", f"-Wl,-rpath,{lib.parent}", *libraries]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if proc.returncode != 0:
            raise OSError(f"{cc} failed: {proc.stderr.strip()[-500:]}")
        os.chmod(tmp, 0o755)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def find_or_build_plugin() -> Path:
    """Path of a plugin library for the running MuJoCo, compiling it into the user cache if needed.

    Raises:
        OSError: none is installed and none could be compiled.
    """
    if packaged_library().is_file():
        return packaged_library()
    if user_library().is_file():
        return user_library()
    return compile_plugin(user_library())


def load_plugin() -> Path:
    """Register the plugin with MuJoCo (once per process) and return its library path.

    Raises:
        OSError: the library is unavailable (see `find_or_build_plugin`).
    """
    if "path" not in _LOADED:
        if "error" in _LOADED:
            raise OSError(_LOADED["error"])
        try:
            path = find_or_build_plugin()
            mujoco.mj_loadPluginLibrary(str(path))
        except (OSError, mujoco.FatalError) as exc:
            _LOADED["error"] = f"the native m x B plugin is unavailable: {exc}"
            raise OSError(_LOADED["error"]) from None
        _LOADED["path"] = path
    return _LOADED["path"]


def plugin_unavailable_reason() -> str | None:
    """None when the plugin loads, else one line saying why not."""
    try:
        load_plugin()
    except OSError as exc:
        return str(exc)
    return None
