"""A picture of a lumen's centreline tree and a route through it (matplotlib, two views)."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_route"]


def plot_route(lumen, route, path) -> None:
    """Save a PNG with the lumen's branches (line width ~ radius) and `route`, front (x-z) and side
    (y-z) views [mm]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tentacle_sim.figures import save_figure_atomically

    fig, axes = plt.subplots(1, 2, figsize=(10, 6))
    for ax, (i, j, title) in zip(axes, ((0, 2, "front (x-z)"), (1, 2, "side (y-z)"))):
        for b in lumen.branches:
            p = b.points * 1e3
            ax.plot(p[:, i], p[:, j], color=(0.85, 0.55, 0.55), lw=max(1.0, 2.0 * float(np.mean(b.radii)) * 1e3),
                    alpha=0.4, solid_capstyle="round")
        q = route.points * 1e3
        ax.plot(q[:, i], q[:, j], color="C0", lw=1.5, label="route")
        ax.plot(q[0, i], q[0, j], "ko", ms=4, label="exit")
        ax.plot(q[-1, i], q[-1, j], "C3*", ms=10, label="end")
        ax.set_aspect("equal")
        ax.set_xlabel(f"{'xyz'[i]} [mm]")
        ax.set_ylabel(f"{'xyz'[j]} [mm]")
        ax.set_title(title)
    axes[0].legend(loc="best")
    fig.suptitle(f"{lumen.name}: {' > '.join(route.branches)}, {route.length * 1e3:.1f} mm")
    save_figure_atomically(fig, path)
