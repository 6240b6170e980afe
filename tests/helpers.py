"""Shared test helpers: small designs built in code."""

from __future__ import annotations

import math

from tentacle_sim.design.reader import parse_design

DESIGNS = __import__("pathlib").Path(__file__).resolve().parents[1] / "models" / "designs"


def tip_magnet_design(link_length=1e-3, direction=(1.0, 0.0, 0.0), stiffness=None):
    """The paper's 20 mm single segment with its N52 tip magnet, built in code."""
    seg = {"length": 0.020, "diameter": 0.006}
    if stiffness:
        seg["stiffness"] = stiffness
    return parse_design({
        "tentacle": {"name": "tip_magnet", "link_length": link_length},
        "segment": [seg],
        "magnet": [{"position": 0.018, "direction": list(direction), "grade": "N52"}],
    }, "test")


def magnetized_rod_design(remanence, link_length=1e-3, length=0.020, diameter=0.006):
    """A hard-magnetic elastomer rod magnetized along its axis (Wang et al. 2020)."""
    return parse_design({
        "tentacle": {"name": "rod", "link_length": link_length},
        "segment": [{"length": length, "diameter": diameter,
                     "magnetization": {"remanence": remanence, "direction": [0.0, 0.0, 1.0]}}],
    }, "test")


def n52_moment(diameter=3.2e-3, length=3.2e-3):
    """|m| = Br/mu0 * V of an N52 cylinder [A m^2]."""
    return 1.455 / (4e-7 * math.pi) * math.pi * diameter**2 / 4 * length
