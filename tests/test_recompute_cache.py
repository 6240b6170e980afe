"""scripts/recompute_stiffness_cache.py: a stale (older METHOD_VERSION) entry is recomputed from its
stored inputs under today's key and then removed, and the result reproduces the shipped entry for
the same inputs (the shipped cache was made by this script). A rerun after an interruption, with the
new file already there, only removes the stale one."""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

import pytest

from tentacle_sim.homogenization import make_design
from tentacle_sim.homogenization.cache import cache_path
from tentacle_sim.homogenization.section import METHOD_VERSION
from tentacle_sim.materials import ELASTOMERS
from tentacle_sim.shipped import SHIPPED_STIFFNESS_DIR as SHIPPED_CACHE_DIR

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "recompute_stiffness_cache.py"
ECO = ELASTOMERS["ecoflex-00-30"]
# the cheapest shipped cell (N = 8 at 85 deg: 28k unknowns, a few seconds)
SMALL = dict(helices=8, angle=math.radians(85), fiber_diameter=200e-6, fiber_modulus=1e9)


def _script(monkeypatch):
    """The script as an importable module (its worker function is pickled by module name)."""
    monkeypatch.syspath_prepend(str(SCRIPT.parent))
    return importlib.import_module(SCRIPT.stem)


def _stale_entry(folder: Path) -> Path:
    """A version-2 file of SMALL as version 2 wrote it (no fiber_model: a truss)."""
    inputs = {k: v for k, v in make_design(ECO, **SMALL).to_dict().items()
              if k not in ("fiber_model", "fiber_poisson")}
    path = folder / "N8-0000000000000000old0.json"
    path.write_text(json.dumps({"key": "0000000000000000old0", "method_version": METHOD_VERSION - 1,
                                "inputs": inputs, "mesh_level": "default",
                                "result": {"GJ": 1.0}}))
    return path


def test_a_stale_entry_is_recomputed_under_todays_key_and_removed(tmp_path, monkeypatch, capsys):
    stale = _stale_entry(tmp_path)
    monkeypatch.setattr("sys.argv", ["recompute", str(tmp_path), "--workers", "1"])
    _script(monkeypatch).main()
    assert not stale.exists()
    design = make_design(ECO, **SMALL)
    assert design.fiber_model == "beam"
    written = json.loads(cache_path(design, "default", tmp_path).read_text())  # this folder's file
    shipped = json.loads(cache_path(design, "default", SHIPPED_CACHE_DIR).read_text())
    assert written["method_version"] == METHOD_VERSION and written["key"] == shipped["key"]
    for q in ("EI1", "EI2", "GJ", "EA"):  # same inputs, same code: equal to the solver's round-off
        assert written["result"][q] == pytest.approx(shipped["result"][q], rel=1e-9), q
    assert "1 entries to recompute" in capsys.readouterr().out


def test_a_rerun_after_an_interruption_only_removes_the_stale_file(tmp_path, monkeypatch, capsys):
    stale = _stale_entry(tmp_path)
    design = make_design(ECO, **SMALL)
    done = cache_path(design, "default", tmp_path)
    done.write_text(cache_path(design, "default", SHIPPED_CACHE_DIR).read_text())
    monkeypatch.setattr("sys.argv", ["recompute", str(tmp_path), "--workers", "1"])
    _script(monkeypatch).main()
    assert not stale.exists() and done.exists()
    assert "0 entries to recompute (1 already done)" in capsys.readouterr().out


def test_bad_files_are_named_and_left_alone_and_a_missing_folder_is_refused(tmp_path, monkeypatch, capsys):
    broken = tmp_path / "N2-broken.json"
    broken.write_text("{not json")
    foreign = tmp_path / "N2-foreign.json"
    foreign.write_text(json.dumps({"inputs": {"colour": "red"}}))
    monkeypatch.setattr("sys.argv", ["recompute", str(tmp_path), "--workers", "1"])
    assert _script(monkeypatch).main() == 0
    err = capsys.readouterr().err
    assert "skip N2-broken.json" in err and "skip N2-foreign.json" in err and "Traceback" not in err
    assert broken.read_text() == "{not json" and foreign.exists()
    monkeypatch.setattr("sys.argv", ["recompute", str(tmp_path / "nowhere")])
    assert _script(monkeypatch).main() == 2
    assert "nowhere: not a folder" in capsys.readouterr().err
