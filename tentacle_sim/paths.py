"""Where the shipped models live and where outputs go."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
MODELS_DIR = REPO_ROOT / "models"
DESIGNS_DIR = MODELS_DIR / "designs"
SCENARIOS_DIR = MODELS_DIR / "scenarios"
LOGS_DIR = REPO_ROOT / "logs"

DEFAULT_DESIGN = DESIGNS_DIR / "two_segment_unreinforced.toml"
PATHS_DIR = MODELS_DIR / "paths"
