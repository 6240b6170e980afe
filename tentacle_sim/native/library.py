"""Where the plugin library lives, and MuJoCo's entry point that loads it.

No module-level import of mujoco: MuJoCo calls `register_with_mujoco` while it is itself being
imported (the ``mujoco.plugins`` entry point), and `tentacle_sim.native.build` imports mujoco.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["SOURCE", "LOADED", "digest_of", "versioned_library_name", "user_cache_library", "source_digest",
           "library_name", "packaged_library", "user_library", "register_with_mujoco"]

SOURCE = Path(__file__).with_name("magnetic_plugin.c")
LOADED: dict = {}
"""``path``: the library registered in this process; ``error``: why loading failed."""


def digest_of(source: Path) -> str:
    """First 12 hex digits of the SHA-256 of the C file `source`: a changed source is a new library
    (setup.py names the libraries it compiles the same way)."""
    return hashlib.sha256(Path(source).read_bytes()).hexdigest()[:12]


def versioned_library_name(stem: str, source: Path, mujoco_version: str | None = None) -> str:
    """``<stem>-mujoco<version>-<digest of source>.so`` for `mujoco_version` (default: the running
    one), so that neither a library of another MuJoCo nor one compiled from an older source (a stale
    in-place build) is ever loaded."""
    if mujoco_version is None:
        import mujoco

        mujoco_version = mujoco.__version__
    return f"{stem}-mujoco{mujoco_version}-{digest_of(source)}.so"


def user_cache_library(stem: str, source: Path) -> Path:
    """Where the library of `source` is compiled on first use: the user cache, one folder per source
    version."""
    import platformdirs

    return (platformdirs.user_cache_path("tentacle_sim", appauthor=False) / "native" / digest_of(source)
            / versioned_library_name(stem, source))


def source_digest() -> str:
    """`digest_of` ``magnetic_plugin.c``."""
    return digest_of(SOURCE)


def library_name(mujoco_version: str | None = None) -> str:
    """File name of the plugin built from this source against `mujoco_version` (default: the running
    one): ``libtentacle_magnetic-mujoco<version>-<source digest>.so`` (`versioned_library_name`)."""
    return versioned_library_name("libtentacle_magnetic", SOURCE, mujoco_version)


def packaged_library() -> Path:
    """Where ``pip install`` puts it (beside this file)."""
    return Path(__file__).with_name(library_name())


def user_library() -> Path:
    """Where it is compiled on first use: the user cache, one folder per source version."""
    return user_cache_library("libtentacle_magnetic", SOURCE)


def register_with_mujoco() -> None:
    """The ``mujoco.plugins`` entry point: MuJoCo calls it when it is imported, so that any program
    using MuJoCo in this environment (its viewer: ``python -m mujoco.viewer --mjcf=FILE``) knows the
    plugin. Loads an already compiled library only; never compiles, never raises."""
    if "path" in LOADED:
        return
    try:
        import mujoco

        for path in (packaged_library(), user_library()):
            if path.is_file():
                mujoco.mj_loadPluginLibrary(str(path))
                LOADED["path"] = path
                return
    except Exception:  # noqa: BLE001 - an entry point must never break `import mujoco`
        pass
