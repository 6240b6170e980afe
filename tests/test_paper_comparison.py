"""The paper's Fig. 7 pair compared with each other, and the dynamic replay against the
quasi-static equilibrium it must settle to (two independent computations of one state)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.statics.field_response import static_equilibrium
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.runs.replay import build_scenario_chain, run_replay
from tentacle_sim.scenario.reader import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "models" / "scenarios"


@pytest.fixture(scope="module")
def fig7():
    out = {}
    for kind in ("unreinforced", "reinforced"):
        scenario = load_scenario(SCENARIOS / f"fig7_{kind}.toml")
        result = run_replay(scenario)
        b = scenario.applied_field.field(scenario.simulation.duration)
        static = static_equilibrium(build_scenario_chain(scenario), b, error=FieldError())  # b already has the error
        out[kind] = (result, static)
    return out


def test_reinforcement_trades_twist_for_bend(fig7):
    (plain, _), (reinforced, _) = fig7["unreinforced"], fig7["reinforced"]
    assert abs(reinforced.metrics["magnet_2.twist_deg"][-1]) < abs(plain.metrics["magnet_2.twist_deg"][-1]) - 10
    assert reinforced.metrics["magnet_2.bend_deg"][-1] > plain.metrics["magnet_2.bend_deg"][-1]


@pytest.mark.parametrize("kind", ["unreinforced", "reinforced"])
def test_replay_settles_to_the_quasi_static_equilibrium(fig7, kind):
    """The field is held from 1 s to 3 s: the replay's end state is the equilibrium the
    quasi-static solver finds under the same (erroneous) field, reached by ramping up."""
    result, static = fig7[kind]
    lower = static.magnets[-1]
    assert result.metrics["magnet_2.twist_deg"][-1] == pytest.approx(math.degrees(lower.twist), abs=0.5)
    assert result.metrics["magnet_2.bend_deg"][-1] == pytest.approx(math.degrees(lower.bend), abs=0.5)
    assert np.all(result.metrics["stable"][-5:] == 1.0)
