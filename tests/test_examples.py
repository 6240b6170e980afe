"""The scripts in examples/ run from an empty folder and produce what their docstrings promise."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name: str, cwd: Path, *args: str) -> str:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    return proc.stdout


def test_every_example_is_tested():
    tested = {"static_and_sweep.py", "replay_metrics.py", "read_recording.py", "compare_designs.py",
              "plan_navigation.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_static_and_sweep(tmp_path):
    out = _run("static_and_sweep.py", tmp_path)
    assert out.count("stable=True") == 2
    rows = [line.split() for line in out.splitlines()[-11:]]
    assert [float(r[0]) for r in rows] == pytest.approx([2.5 * i for i in range(11)])
    assert float(rows[0][1]) == 0.0  # no field, no twist


def test_replay_metrics(tmp_path):
    out = _run("replay_metrics.py", tmp_path)
    assert "FAIL" not in out and out.count("pass:") == 3
    assert list(tmp_path.iterdir()) == []  # no recordings asked for, none written


def test_read_recording(tmp_path):
    out = _run("read_recording.py", tmp_path, "run.mcap")
    assert (tmp_path / "run.mcap").is_file()
    assert "foxglove.SceneUpdate" in out and "design.toml" in out


def test_compare_designs_plot(tmp_path):
    _run("compare_designs.py", tmp_path, "cmp.png")
    from PIL import Image

    with Image.open(tmp_path / "cmp.png") as im:
        assert im.size == (1200, 480)  # 10 x 4 in at 120 dpi


def test_plan_navigation_writes_a_replayable_scenario(tmp_path):
    out = _run("plan_navigation.py", tmp_path, "plan.toml")
    assert out.count("stable True") == 10
    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.model import load_scenario

    result = run_replay(load_scenario(tmp_path / "plan.toml"))
    assert result.passed, [e.message for e in result.expectations if not e.passed]
