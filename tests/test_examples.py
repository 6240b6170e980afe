"""The scripts in examples/ run from an empty folder and produce what their docstrings promise; every
script in scripts/ is filed by kind, listed in scripts/README.md and answers --help."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = EXAMPLES.parent / "scripts"
SCRIPT_KINDS = ("benchmarks", "studies", "checks", "maintenance")
NO_HELP: dict[str, str] = {}
"""Scripts that do not answer --help yet, and why (not run: running them does the work)."""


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
    from tentacle_sim.scenario.reader import load_scenario

    result = run_replay(load_scenario(tmp_path / "plan.toml"))
    assert result.passed, [e.message for e in result.expectations if not e.passed]


# -- scripts/ ----------------------------------------------------------------------------------------

def _scripts() -> list[str]:
    return sorted(p.relative_to(SCRIPTS).as_posix() for p in SCRIPTS.rglob("*.py"))


def test_scripts_are_filed_by_kind_and_listed_in_their_readme():
    readme = (SCRIPTS / "README.md").read_text()
    assert all(s.split("/")[0] in SCRIPT_KINDS and s.count("/") == 1 for s in _scripts()), _scripts()
    assert [s for s in _scripts() if not re.search(rf"`{re.escape(s)}[ `]", readme)] == []


@pytest.mark.parametrize("script", [pytest.param(s, marks=pytest.mark.xfail(reason=NO_HELP[s], run=False))
                                    if s in NO_HELP else s for s in _scripts()])
def test_every_script_answers_help_from_the_repository_root(script):
    proc = subprocess.run([sys.executable, str(SCRIPTS / script), "--help"], cwd=SCRIPTS.parent,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("usage:"), proc.stdout[:500]
