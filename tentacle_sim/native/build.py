"""Finding, compiling and loading the native m x B plugin (``magnetic_plugin.c``).

The library is looked for, in order, beside this file (compiled by ``pip install``, see setup.py)
and in the user cache (``<user cache>/native``), under a name that carries the MuJoCo version it
was compiled against (a plugin must match the engine's structs). When neither exists it is
compiled into the user cache with the system C compiler (``$CC``, else ``cc``) against the headers
and the library in the mujoco wheel: about a second, once. Without a compiler the package works on
the numpy path (`tentacle_sim.magnetics.MagneticWrench`); `plugin_unavailable_reason` says why.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import mujoco

__all__ = ["PLUGIN_NAME", "SOURCE", "library_name", "compile_plugin", "find_or_build_plugin", "load_plugin",
           "plugin_unavailable_reason", "register_with_mujoco"]

PLUGIN_NAME = "tentacle_sim.magnetic"
SOURCE = Path(__file__).with_name("magnetic_plugin.c")
_LOADED: dict = {}


def library_name(mujoco_version: str | None = None) -> str:
    """File name of the plugin built against `mujoco_version` (default: the running one)."""
    return f"libtentacle_magnetic-mujoco{mujoco_version or mujoco.__version__}.so"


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
    cc = compiler or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise OSError("no C compiler found (set CC, or install gcc or clang)")
    lib = _mujoco_library()
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".so", dir=target.parent)
    os.close(fd)
    cmd = [cc, "-O2", "-shared", "-fPIC", "-std=c11", "-I", mujoco.HEADERS_DIR.removesuffix("/mujoco"),
           str(SOURCE), "-o", tmp, f"-L{lib.parent}", f"-l:{lib.name}", f"-Wl,-rpath,{lib.parent}"]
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


def _user_dir() -> Path:
    import platformdirs

    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:12]  # a changed source is a new build
    return platformdirs.user_cache_path("tentacle_sim", appauthor=False) / "native" / digest


def find_or_build_plugin() -> Path:
    """Path of a plugin library for the running MuJoCo, compiling it into the user cache if needed.

    Raises:
        OSError: none is installed and none could be compiled.
    """
    name = library_name()
    packaged = Path(__file__).with_name(name)
    if packaged.is_file():
        return packaged
    cached = _user_dir() / name
    if cached.is_file():
        return cached
    return compile_plugin(cached)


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


def register_with_mujoco() -> None:
    """The ``mujoco.plugins`` entry point: MuJoCo calls it when it is imported, so that any program
    using MuJoCo in this environment (its viewer: ``python -m mujoco.viewer --mjcf=FILE``) knows the
    plugin. Loads an already compiled library only; never compiles, never raises."""
    name = library_name()
    for path in (Path(__file__).with_name(name), _user_dir() / name):
        if path.is_file() and "path" not in _LOADED:
            try:
                mujoco.mj_loadPluginLibrary(str(path))
                _LOADED["path"] = path
            except Exception:  # noqa: BLE001 - an entry point must not break `import mujoco`
                pass
            return
