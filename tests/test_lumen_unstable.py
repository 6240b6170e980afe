"""A wall force beyond what the body can press (`chain.lumen_wall.contact_force_bound`) ends the
replay as diverged, with a message naming the time and both forces, instead of being reported as a
contact force (the kN spikes of a catheter wedged on a carina at a 5 ms step).

The replay is the bronchial catheter leaning on the curved tube's outer wall (forces of mN, far below
the bound of about 20 N); the bound is then lowered below the forces that replay produced, and the
same replay must stop at the first frame above it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from test_lumen_recording import SCENARIO

ROOT = Path(__file__).resolve().parents[1]


def _replay(tmp_path):
    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.reader import parse_scenario
    from tentacle_sim.tomlio import read_toml

    path = tmp_path / "lean.toml"
    path.write_text(SCENARIO)
    return run_replay(parse_scenario(read_toml(path), path, scenario_text=SCENARIO.encode()))


def test_sound_contact_stays_far_below_the_bound(tmp_path):
    from tentacle_sim.chain.lumen_wall import contact_force_bound
    from tentacle_sim.design.reader import load_design

    result = _replay(tmp_path)
    assert result.diverged is None
    force = result.metrics["lumen.contact_force"]
    assert force.max() > 0  # it does lean on the wall
    bound = contact_force_bound(load_design(ROOT / "models" / "designs" / "bronchial_80x2.toml"), 0.0)
    assert force.max() < 1e-3 * bound


def test_a_force_above_the_bound_is_a_divergence(tmp_path, monkeypatch):
    import tentacle_sim.chain.lumen_wall as lumen_wall

    sound = _replay(tmp_path)
    force = sound.metrics["lumen.contact_force"]
    limit = 0.5 * float(force.max())  # below the largest force the sound replay recorded
    first = float(sound.times[np.argmax(force > limit)])
    monkeypatch.setattr(lumen_wall, "contact_force_bound", lambda design, b_max, **kw: limit)
    result = _replay(tmp_path)
    assert result.diverged is not None and "wall contact became unstable" in result.diverged
    assert f"{limit:.4g} N" in result.diverged
    assert result.sim_seconds == pytest.approx(first, abs=0.05 + 1e-9)  # stopped at that frame
