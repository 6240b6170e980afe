"""Regression ("golden") values of the README's headline results.

These numbers are the code's own output at the time they were recorded, kept so that a change to
them is noticed: they are NOT independent references (the physics tests are). Regenerate them
with `python scripts/studies/paper_two_segment.py` (twist, bend, critical field) and
`tentacle-sim homogenize --helices 2 --angle-deg 85 --fiber PLA --fiber-diameter 400e-6` (GJ/GJ0)
and update this file and the README together.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.statics.field_response import critical_field, static_equilibrium
from tentacle_sim.design.reader import load_design
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.materials import section_torsional_stiffness
from tentacle_sim.design.stiffness import segment_stiffness

DESIGNS = Path(__file__).resolve().parents[1] / "models" / "designs"
FIELD = np.array([0.02, 0.0, 0.0])

GOLDEN = {  # lower magnet at 20 mT, 2 % field error seed 1: twist [deg], bend [deg]; critical |B| [T]
    # with the magnet-magnet interaction (on by default); scripts/studies/interaction_table.py prints them
    # with it off too. The reinforced values are those of homogenization METHOD_VERSION 3 (beam
    # fibres, mesh level 12); version 2 (truss, level 10) gave (103.82357817236597,
    # 23.225529044031394, 0.011951236724853515) and GJ/GJ0 1.672
    "two_segment_unreinforced": (134.4920138628065, 20.895133505938645, 0.00646425247192383),
    "two_segment_reinforced": (69.07511042050987, 38.57006848369443, 0.017340602874755858),
}
GJ_RATIO_REINFORCED = 9.216600366314144e-06 / section_torsional_stiffness(34e3, 0.006)  # 2.131


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_two_segment_headline_numbers(name):
    design = load_design(DESIGNS / f"{name}.toml")
    twist, bend, critical = GOLDEN[name]
    result = static_equilibrium(design, FIELD, error=FieldError(0.02, seed=1))
    lower = result.magnets[-1]
    assert result.equilibrium.stable
    # the Newton solve converges to 1e-10 of the joint stiffness: angles to ~1e-8 rad
    assert math.degrees(lower.twist) == pytest.approx(twist, abs=1e-5)
    assert math.degrees(lower.bend) == pytest.approx(bend, abs=1e-5)
    found, _ = critical_field(design, FIELD, 0.05)
    assert found == pytest.approx(critical, abs=1e-7)  # bisection to 1e-6 of 50 mT


def test_reinforced_torsional_stiffness_ratio():
    design = load_design(DESIGNS / "two_segment_reinforced.toml")
    s = segment_stiffness(design.segments[0], design.source)
    assert s.GJ / section_torsional_stiffness(34e3, 0.006) == pytest.approx(GJ_RATIO_REINFORCED, rel=1e-12)
    assert round(GJ_RATIO_REINFORCED, 2) == 2.13  # the README's figure
