"""Where the shipped models live and where outputs go.

The shipped designs, scenarios, desired paths and stiffness cache are package data: in an installed
wheel they sit in ``tentacle_sim/models/``; in a source checkout (and an editable install) they are
the repository's top-level ``models/``. Outputs never go next to either: commands write under
``logs/`` in the current working directory.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE_DIR", "MODELS_DIR", "DESIGNS_DIR", "SCENARIOS_DIR", "PATHS_DIR",
           "SHIPPED_STIFFNESS_DIR", "LOGS_DIR", "DEFAULT_DESIGN", "shipped_model"]

PACKAGE_DIR = Path(__file__).resolve().parent


def _models_dir() -> Path:
    packaged = PACKAGE_DIR / "models"  # a built wheel carries the models inside the package
    if packaged.is_dir():
        return packaged
    return PACKAGE_DIR.parent / "models"  # source checkout: the repository's models/


MODELS_DIR = _models_dir()
DESIGNS_DIR = MODELS_DIR / "designs"
SCENARIOS_DIR = MODELS_DIR / "scenarios"
PATHS_DIR = MODELS_DIR / "paths"
SHIPPED_STIFFNESS_DIR = MODELS_DIR / "stiffness"
"""Homogenization results shipped with the package (read-only; new results go to the user cache)."""

LOGS_DIR = Path("logs")
"""Default output folder, relative to the current working directory."""

DEFAULT_DESIGN = DESIGNS_DIR / "two_segment_unreinforced.toml"


def shipped_model(kind: str, name: str) -> Path:
    """Path of a shipped model file, e.g. ``shipped_model("scenarios", "fig7_unreinforced")``.

    Args:
        kind: ``"designs"``, ``"scenarios"`` or ``"paths"``.
        name: File name with or without ``.toml``.
    """
    folder = {"designs": DESIGNS_DIR, "scenarios": SCENARIOS_DIR, "paths": PATHS_DIR}[kind]
    return folder / (name if name.endswith(".toml") else f"{name}.toml")
