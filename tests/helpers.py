"""Shared test helpers: small designs built in code."""

from __future__ import annotations

from tentacle_sim.testing.reference import magnetized_rod_design, n52_moment, tip_magnet_design  # noqa: F401

DESIGNS = __import__("pathlib").Path(__file__).resolve().parents[1] / "models" / "designs"


