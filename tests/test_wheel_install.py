"""A built wheel, installed into a fresh venv outside the repository, runs the main commands from an
empty folder: outputs land there, nothing is written into site-packages or the user cache.

The wheel is installed without its dependencies; the fresh venv reads them from this test's own
environment through a path file (appended after its own site-packages, whose path files alone are
processed: the repository's editable install is not). Installing mujoco, scipy, rerun and the rest
again took over a minute of the suite and tests pip rather than the wheel; that the declared
dependencies install is what `.ci/run`'s own `pip install -e ".[test]"` checks."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow  # builds a wheel (compiles the plugins) and installs it (~20-40 s)


def _files(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under root (but bytecode caches) -> (size, mtime in ns)."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts}


def _run(cmd, **kw):
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, **kw)
    assert proc.returncode == 0, f"{cmd}: exit {proc.returncode}\n{proc.stdout[-1500:]}\n{proc.stderr[-3000:]}"
    return proc


def test_wheel_runs_from_an_empty_folder(tmp_path):
    wheels = tmp_path / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(REPO)])
    (wheel,) = wheels.glob("tentacle_sim-*.whl")
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)])
    _run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-deps", str(wheel)])
    site = Path(_run([str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=tmp_path).stdout.strip())
    import numpy  # noqa: PLC0415 - where this environment keeps the dependencies

    (site / "zz_test_dependencies.pth").write_text(str(Path(numpy.__file__).parents[1]) + "\n")
    where = _run([str(venv / "bin" / "python"), "-c", "import tentacle_sim; print(tentacle_sim.__file__)"],
                 cwd=tmp_path).stdout.strip()
    assert Path(where).is_relative_to(site), f"tentacle_sim imported from {where}, not from the wheel"
    before = _files(site)
    shipped_cache = _files(REPO / "models" / "stiffness")

    work = tmp_path / "work"
    work.mkdir()
    cache = tmp_path / "user-cache"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "TENTACLE_SIM_STIFFNESS_CACHE")}
    env["XDG_CACHE_HOME"] = str(cache)  # where platformdirs puts the user cache on Linux
    exe = venv / "bin" / "tentacle-sim"

    replay = _run([str(exe), "replay", "--quiet", "--json"], cwd=work, env=env)
    summary = json.loads(replay.stdout)
    assert summary["passed"]
    assert sorted(p.relative_to(work).as_posix() for p in work.rglob("*") if p.is_file()) == [
        "logs/fig7_unreinforced.mcap", "logs/fig7_unreinforced.rrd"]
    static = _run([str(exe), "static", "--json"], cwd=work, env=env)
    assert json.loads(static.stdout)["stable"] is True  # exit 0 means stable; the JSON agrees
    # a design with reinforcement: its stiffness comes from the shipped cache, not an FE solve
    design = _run([str(venv / "bin" / "python"), "-c",
                   "import tentacle_sim as ts; print(ts.shipped_model('designs', 'two_segment_reinforced'))"],
                  cwd=work, env=env).stdout.strip()
    reinforced = _run([str(exe), "static", design, "--json"], cwd=work, env=env)
    assert len(json.loads(reinforced.stdout)["magnets"]) == 2
    version = _run([str(exe), "--version"], cwd=work, env=env)
    assert version.stdout.startswith("tentacle-sim ")
    _run([str(venv / "bin" / "python"), "-m", "tentacle_sim", "--help"], cwd=work, env=env)

    assert _files(site) == before  # nothing written into the installed package
    assert not cache.exists() or not any(p.is_file() for p in cache.rglob("*"))  # nothing recomputed
    assert _files(REPO / "models" / "stiffness") == shipped_cache
