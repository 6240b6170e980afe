"""Finding and compiling the energy-Hessian library (``energy_hessian.c``, loaded with ctypes).

A plain shared library, not a MuJoCo plugin: `tentacle_sim.chain.native_hessian` calls it on the
kinematics MuJoCo left in an MjData. Looked for beside this file (compiled by ``pip install``, see
setup.py), then in the user cache (``<user cache>/native/<source digest>/``), under a name that
carries the MuJoCo version it was linked against and the source digest (a changed source is a new
library); compiled into the user cache with the system C compiler on first use otherwise, about
a second, once. Without a compiler the numpy Hessian stays (`find_or_build_library` raises OSError).
"""

from __future__ import annotations

from pathlib import Path

from tentacle_sim.native.library import user_cache_library, versioned_library_name

__all__ = ["HESSIAN_SOURCE", "hessian_library_name", "packaged_hessian_library", "user_hessian_library",
           "find_or_build_library"]

HESSIAN_SOURCE = Path(__file__).with_name("energy_hessian.c")
_STEM = "libtentacle_energy_hessian"


def hessian_library_name(mujoco_version: str | None = None) -> str:
    """``libtentacle_energy_hessian-mujoco<version>-<source digest>.so`` (setup.py names it the same way)."""
    return versioned_library_name(_STEM, HESSIAN_SOURCE, mujoco_version)


def packaged_hessian_library() -> Path:
    """Where ``pip install`` puts it (beside this file)."""
    return Path(__file__).with_name(hessian_library_name())


def user_hessian_library() -> Path:
    """Where it is compiled on first use: the user cache, one folder per source version."""
    return user_cache_library(_STEM, HESSIAN_SOURCE)


def find_or_build_library(*, compiler: str | None = None) -> Path:
    """Path of the library for this source, compiling it into the user cache if needed.

    Raises:
        OSError: none is installed and none could be compiled (the reason in the message).
    """
    for path in (packaged_hessian_library(), user_hessian_library()):
        if path.is_file():
            return path
    from tentacle_sim.native.build import compile_shared_library

    return compile_shared_library(HESSIAN_SOURCE, user_hessian_library(), compiler=compiler, libraries=("-lm",))
