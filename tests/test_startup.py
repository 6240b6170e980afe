"""A replay's start-up loads only what stepping needs: no recorder library, SciPy, matplotlib or trimesh.

Each check runs in a fresh interpreter (this test process has imported everything already) and
reads `sys.modules` there. The seconds themselves are measured by
``scripts/benchmarks/bench_speed.py`` (``python -X importtime -m tentacle_sim replay ...``), not here.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("scipy", "matplotlib", "mcap", "mcap_protobuf", "foxglove_schemas_protobuf", "rerun", "trimesh",
         "manifold3d", "av", "skfem", "dask", "tqdm")
"""Third-party packages a replay with its recorders off never needs before its first step."""


def _loaded_after(code: str, env: dict | None = None) -> set[str]:
    """Top-level package names in `sys.modules` after running `code` in a fresh interpreter."""
    script = code + "\nimport json, sys\nprint(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize("module", ["tentacle_sim.runs.replay", "tentacle_sim.commands.replay", "tentacle_sim.cli",
                                    "tentacle_sim.scenario.reader", "tentacle_sim.chain.metrics"])
def test_replay_modules_import_no_heavy_package(module):
    loaded = _loaded_after(f"import {module}")
    assert not loaded & set(HEAVY), f"import {module} loaded {sorted(loaded & set(HEAVY))}"


def test_a_whole_replay_with_its_recorders_off_imports_no_heavy_package():
    # read the scenario, build the chain and the metrics, step, evaluate: what comes before the
    # first step is a part of this, so none of it loads a recorder library, SciPy or matplotlib either
    code = """
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.shipped import shipped_model
result = run_replay(load_scenario(shipped_model("scenarios", "fig7_unreinforced")))
assert result.sim_seconds > 0 and len(result.times) > 10
"""
    loaded = _loaded_after(code)
    assert "mujoco" in loaded
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


def test_the_command_line_keeps_mujoco_from_loading_glfw():
    import os

    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    loaded = _loaded_after("from tentacle_sim.cli import main\nfrom tentacle_sim.shipped import shipped_model\n"
                           "main(['check', str(shipped_model('designs', 'two_segment_unreinforced'))])", env=env)
    assert "mujoco" in loaded and "glfw" not in loaded


def test_a_static_solve_imports_no_heavy_package():
    code = ("import contextlib, io\nfrom tentacle_sim.cli import main\nfrom tentacle_sim.shipped import shipped_model\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    main(['static', str(shipped_model('designs', 'single_segment_20mm')), '--json'])")
    import os

    loaded = _loaded_after(code, env={k: v for k, v in os.environ.items() if k != "MUJOCO_GL"})
    assert "mujoco" in loaded
    assert not loaded & set(HEAVY + ("glfw",)), sorted(loaded & set(HEAVY + ("glfw",)))


def test_a_replay_without_a_lumen_imports_no_anatomy_nor_threadpoolctl():
    # the scenario model names Lumen in an annotation only; BLAS is single-threaded from
    # numpy's load (tentacle_sim sets it first), so threadpoolctl has nothing to limit
    import os

    code = """
import json, sys
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.shipped import shipped_model
run_replay(load_scenario(shipped_model("scenarios", "fig7_unreinforced")))
print(json.dumps(sorted(sys.modules)))
"""
    blas = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    env = {k: v for k, v in os.environ.items() if k not in blas}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert "tentacle_sim.runs.replay" in loaded
    for module in ("tentacle_sim.anatomy.lumen", "threadpoolctl"):
        assert module not in loaded, module
