"""homogenization.recompute (scripts/maintenance/recompute_stiffness_cache.py): a stale (older
METHOD_VERSION) entry is recomputed from its stored inputs under today's key and then removed, and
the result reproduces the shipped entry for the same inputs (the shipped cache was made this way). A
rerun after an interruption, with the new file already there, only removes the stale one."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from tentacle_sim.homogenization import make_design
from tentacle_sim.homogenization.cache import cache_path
from tentacle_sim.homogenization.recompute import recompute
from tentacle_sim.homogenization.section import METHOD_VERSION
from tentacle_sim.materials import ELASTOMERS
from tentacle_sim.shipped import SHIPPED_STIFFNESS_DIR as SHIPPED_CACHE_DIR

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "maintenance" / "recompute_stiffness_cache.py"
ECO = ELASTOMERS["ecoflex-00-30"]
# the cheapest shipped cell (N = 8 at 85 deg: 28k unknowns, a few seconds)
SMALL = dict(helices=8, angle=math.radians(85), fiber_diameter=200e-6, fiber_modulus=1e9)


def _stale_entry(folder: Path) -> Path:
    """A version-2 file of SMALL as version 2 wrote it (no fiber_model: a truss)."""
    inputs = {k: v for k, v in make_design(ECO, **SMALL).to_dict().items()
              if k not in ("fiber_model", "fiber_poisson")}
    path = folder / "N8-0000000000000000old0.json"
    path.write_text(json.dumps({"key": "0000000000000000old0", "method_version": METHOD_VERSION - 1,
                                "inputs": inputs, "mesh_level": "default",
                                "result": {"GJ": 1.0}}))
    return path


def test_a_stale_entry_is_recomputed_under_todays_key_and_removed(tmp_path, capsys):
    stale = _stale_entry(tmp_path)
    report = recompute(tmp_path, workers=1)
    assert not stale.exists()
    design = make_design(ECO, **SMALL)
    assert design.fiber_model == "beam"
    written = json.loads(cache_path(design, "default", tmp_path).read_text())  # this folder's file
    shipped = json.loads(cache_path(design, "default", SHIPPED_CACHE_DIR).read_text())
    assert written["method_version"] == METHOD_VERSION and written["key"] == shipped["key"]
    for q in ("EI1", "EI2", "GJ", "EA"):  # same inputs, same code: equal to the solver's round-off
        assert written["result"][q] == pytest.approx(shipped["result"][q], rel=1e-9), q
    assert report.recomputed == [(stale.name, cache_path(design, "default", tmp_path).name)]
    assert "1 entries to recompute" in capsys.readouterr().out


def test_a_rerun_after_an_interruption_only_removes_the_stale_file(tmp_path, capsys):
    stale = _stale_entry(tmp_path)
    design = make_design(ECO, **SMALL)
    done = cache_path(design, "default", tmp_path)
    done.write_text(cache_path(design, "default", SHIPPED_CACHE_DIR).read_text())
    report = recompute(tmp_path, workers=1)
    assert not stale.exists() and done.exists()
    assert (report.recomputed, report.already_done) == ([], 1)
    assert "0 entries to recompute (1 already done)" in capsys.readouterr().out


def test_bad_files_are_named_and_left_alone(tmp_path, capsys):
    broken = tmp_path / "N2-broken.json"
    broken.write_text("{not json")
    foreign = tmp_path / "N2-foreign.json"
    foreign.write_text(json.dumps({"inputs": {"colour": "red"}}))
    report = recompute(tmp_path, workers=1)
    err = capsys.readouterr().err
    assert "skip N2-broken.json" in err and "skip N2-foreign.json" in err and "Traceback" not in err
    assert [name for name, _ in report.skipped] == ["N2-broken.json", "N2-foreign.json"]
    assert broken.read_text() == "{not json" and foreign.exists()


def test_the_script_refuses_a_missing_folder_with_exit_2(tmp_path):
    with pytest.raises(NotADirectoryError, match="nowhere: not a folder"):
        recompute(tmp_path / "nowhere")
    proc = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "nowhere")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "nowhere: not a folder" in proc.stderr
    assert "Traceback" not in proc.stderr
