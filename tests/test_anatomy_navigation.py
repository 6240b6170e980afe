"""A contact-aware plan replayed in the lumen it was planned for (the issue's acceptance case).

On the shipped curved tube (radius 4 mm) the 6 mm two-segment tentacle has a contact-free
follow-the-leader shape: the plan made with `--lumen`, replayed with wall contact, touches the wall
in at most 10 % of its frames, ends within 1.5 mm of its target, and touches no more than the
free-space plan replayed in the same lumen.
"""

from __future__ import annotations

import json

import pytest

from tentacle_sim.cli import main
from tentacle_sim.runs.replay import lumen_summary, run_replay
from tentacle_sim.scenario.reader import load_scenario
from tentacle_sim.shipped import DESIGNS_DIR, MODELS_DIR

LUMEN = MODELS_DIR / "anatomy" / "curved_tube.toml"
DESIGN = DESIGNS_DIR / "two_segment_unreinforced.toml"


def _replay_in_lumen(scenario_path, lumen_line=None):
    if lumen_line is not None:  # a free-space plan, replayed in the lumen
        text = scenario_path.read_text() + f'\n[lumen]\nfile = "{LUMEN}"\n'
        scenario_path.write_text(text)
    result = run_replay(load_scenario(scenario_path))
    return lumen_summary(result), float(result.metrics["target.error"][-1])


@pytest.mark.slow
def test_contact_aware_plan_replays_off_the_wall(tmp_path, capsys):
    route = tmp_path / "route.toml"
    assert main(["route", str(LUMEN), "--design", str(DESIGN), "--out", str(route)]) == 0
    capsys.readouterr()
    aware, free = tmp_path / "aware.toml", tmp_path / "free.toml"
    assert main(["plan", str(DESIGN), str(route), "--lumen", str(LUMEN), "--steps", "12", "--out", str(aware),
                 "--quiet", "--json"]) == 0
    planned = json.loads(capsys.readouterr().out)
    assert planned["contact_free"] is True
    assert main(["plan", str(DESIGN), str(route), "--steps", "12", "--out", str(free), "--quiet"]) == 0
    wall, target = _replay_in_lumen(aware)
    wall_free, _ = _replay_in_lumen(free, lumen_line=True)
    assert wall["contact_fraction"] <= 0.10
    assert target <= 1.5e-3
    assert wall["contact_fraction"] <= wall_free["contact_fraction"]
