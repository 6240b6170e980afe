"""Build step that compiles the native m x B MuJoCo plugin (tentacle_sim/native/magnetic_plugin.c) and
the energy-Hessian library beside it (energy_hessian.c, loaded with ctypes; named and loaded the same way).

Everything else about the package is in pyproject.toml. The plugin is a plain shared library that
MuJoCo loads (``mj_loadPluginLibrary``), compiled here with the system C compiler against the
headers and library of the mujoco wheel in the build environment, under a name that carries that
MuJoCo version. A failed compile never fails the install: the package then compiles the plugin on
first use (``tentacle_sim.native.build``), or works on the numpy path where no compiler exists.
"""

import hashlib
import os
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


def _mujoco():
    try:
        import mujoco
    except ImportError:
        return None
    return mujoco


_SOURCES = {"libtentacle_magnetic": "magnetic_plugin.c", "libtentacle_energy_hessian": "energy_hessian.c"}
"""Library -> its C file in tentacle_sim/native (the energy Hessian is a plain ctypes library, not a plugin)."""


class BuildMagneticPlugin(build_ext):
    def get_ext_filename(self, fullname):
        mujoco = _mujoco()
        version = mujoco.__version__ if mujoco else "unknown"
        # the source digest as in tentacle_sim.native.library.library_name (and energy_hessian_build.
        # hessian_library_name): a stale build is never loaded
        *package, name = fullname.split(".")
        digest = hashlib.sha256(Path(__file__).with_name("tentacle_sim").joinpath(
            "native", _SOURCES[name]).read_bytes()).hexdigest()[:12]
        return os.path.join(*package, f"{name}-mujoco{version}-{digest}.so")

    def build_extension(self, ext):
        mujoco = _mujoco()
        libs = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*")) if mujoco else []
        if not libs:
            print("tentacle_sim: no mujoco shared library in the build environment; the native m x B plugin "
                  "will be compiled on first use instead")
            return
        ext.include_dirs = [str(Path(mujoco.HEADERS_DIR).parent)]
        # the mujoco wheel sits beside this package in site-packages; the loaded engine is reused anyway
        ext.extra_link_args = [f"-L{libs[0].parent}", f"-l:{libs[0].name}", "-Wl,-rpath,$ORIGIN/../../mujoco"]
        try:
            super().build_extension(ext)
        except Exception as exc:  # a missing compiler must not fail the install
            print(f"tentacle_sim: the native m x B plugin was not compiled ({exc}); it will be compiled on "
                  "first use, or the numpy path is used")


setup(
    ext_modules=[Extension(f"tentacle_sim.native.{name}", sources=[f"tentacle_sim/native/{source}"],
                           extra_compile_args=["-O2", "-std=c11"], optional=True) for name, source in _SOURCES.items()],
    cmdclass={"build_ext": BuildMagneticPlugin},
)
