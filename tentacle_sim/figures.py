"""Writing matplotlib figures safely (shared by every command that plots)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["save_figure_atomically"]


def save_figure_atomically(fig, path, dpi: int = 120) -> None:
    """Save `fig` as PNG to `path` through a temporary file, so a half-written PNG never replaces an
    old one, and close it."""
    import matplotlib.pyplot as plt

    target = Path(path)
    tmp = target.with_name(f".{target.name}.tmp")
    try:
        fig.savefig(tmp, dpi=dpi, format="png")
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
