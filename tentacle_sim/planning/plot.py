"""Figure of a follow-the-leader plan: planned shapes against the desired path, and the FTL error.

`plot_plan` writes one PNG with three panels: two orthogonal views of the step shapes (chosen from
the path's extent: the plane of its two widest world axes, then the remaining axis against the
widest one), and the FTL error [mm] per insertion step for the plan and any baselines. Matplotlib
is imported inside the function (Agg canvas, no pyplot state) so that the CLI starts fast.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tentacle_sim.geometry.path import DesiredPath
from tentacle_sim.figures import save_figure_atomically
from tentacle_sim.planning.steps import StepResult

__all__ = ["plot_plan"]

_AXES = "xyz"
_FLOOR_MM = 1e-6        # log-axis clip for zero errors [mm]


def _view_axes(path: DesiredPath) -> tuple[tuple[int, int], tuple[int, int]]:
    """((h, v) of the first view, (h, v) of the second): widest two axes, then remaining vs widest."""
    spread = np.ptp(path.sample(path.length / 200.0), axis=0)
    a0, a1, a2 = (int(i) for i in np.argsort(-spread, kind="stable"))
    return (a0, a1), (a0, a2)


def plot_plan(path_png: str | Path, path: DesiredPath, steps: list[StepResult], *,
              baselines: dict[str, list[StepResult]] | None = None, title: str = "",
              exit_position=None, epm=None) -> None:
    """Write a PNG of the planned shapes and the FTL errors of `steps` (and of `baselines`).

    Args:
        path_png: Output file.
        path: The desired path (world frame).
        steps: Planned steps, in insertion order; must not be empty.
        baselines: Name -> steps of a comparison plan (their max FTL error is drawn).
        title: Figure title.
        exit_position: Exit point (3,) [m] to mark; default the path's first point.
        epm: Per step, the centres of the external permanent magnets [m], each (k, 3), or None: a
            fourth panel then draws their path beside the tentacle (first view's axes).
    """
    if not steps:
        raise ValueError("plot_plan: no steps to plot (the plan is empty)")
    from matplotlib import cm, colormaps, colors
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    baselines = baselines or {}
    fig = Figure(figsize=(13, 4.5) if epm is None else (17.5, 4.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3 if epm is None else 4)
    ins = np.array([s.insertion for s in steps]) * 1e3
    lo, hi = float(ins.min()), float(ins.max())
    norm = colors.Normalize(lo, hi if hi > lo else lo + 1.0)
    cmap = colormaps["viridis"]
    desired = path.sample(path.length / 200.0) * 1e3
    exit_mm = (desired[0] if exit_position is None
               else np.asarray(exit_position, float).reshape(3) * 1e3)

    for ax, (h, v) in zip(axes[:2], _view_axes(path)):
        ax.plot(desired[:, h], desired[:, v], ls="--", lw=4, color="0.6", zorder=1)
        for s, x in zip(steps, ins):
            p = np.asarray(s.shape, float) * 1e3
            c = cmap(norm(x)) if s.stable else "red"
            ax.plot(p[:, h], p[:, v], color=c, lw=1.5 if s.stable else 1.2,
                    ls="-" if s.stable else ":", zorder=2)
            ax.plot(p[-1, h], p[-1, v], "o", color=c, ms=4, zorder=3)
        ax.plot(exit_mm[h], exit_mm[v], "^", color="black", ms=8, zorder=4)
        ax.set_xlabel(f"{_AXES[h]} [mm]")
        ax.set_ylabel(f"{_AXES[v]} [mm]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], ls="--", lw=4, color="0.6", label="desired path"),
               Line2D([], [], ls="", marker="^", color="black", label="exit"),
               Line2D([], [], ls="", marker="o", color="0.3", ms=4, label="tip")]
    if not all(s.stable for s in steps):
        handles.append(Line2D([], [], ls=":", color="red", label="unstable"))
    axes[0].legend(handles=handles, fontsize=8, loc="best")
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axes[1], label="insertion [mm]", fraction=0.05, pad=0.02)

    ax = axes[2]
    series = [("plan max", ins, np.array([s.ftl_error_max for s in steps]) * 1e3,
               dict(color="C0", lw=2)),
              ("plan RMS", ins, np.array([s.ftl_error_rms for s in steps]) * 1e3,
               dict(color="C0", lw=1.5, ls="--"))]
    for k, (name, b) in enumerate(baselines.items()):
        if b:
            series.append((f"{name} max", np.array([s.insertion for s in b]) * 1e3,
                           np.array([s.ftl_error_max for s in b]) * 1e3,
                           dict(color=f"C{k + 1}", lw=1, marker=".", ms=6)))
    finite = np.concatenate([y[np.isfinite(y)] for _, _, y, _ in series])
    floor = np.clip(finite, _FLOOR_MM, None)
    log = finite.size > 0 and floor.max() / floor.min() > 100.0
    for name, x, y, style in series:
        ax.plot(x, np.clip(y, _FLOOR_MM, None) if log else y, label=name, **style)
    bad = [(x, s.ftl_error_max * 1e3) for s, x in zip(steps, ins) if not s.stable]
    if bad:
        bx, by = np.array(bad).T
        ax.plot(bx, np.clip(by, _FLOOR_MM, None) if log else by, "x", color="red", label="unstable")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("insertion [mm]")
    ax.set_ylabel("FTL error [mm]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)

    if epm is not None:
        _draw_epm(axes[3], np.asarray(epm, float) * 1e3, desired, steps, _view_axes(path)[0], norm, cmap)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure_atomically(fig, path_png)


def _draw_epm(ax, centres_mm: np.ndarray, desired_mm: np.ndarray, steps, view, norm, cmap) -> None:
    """The EPMs' centres per step (coloured by insertion, as the shapes), the path and the last shape."""
    h, v = view
    ax.plot(desired_mm[:, h], desired_mm[:, v], ls="--", lw=2, color="0.6")
    last = np.asarray(steps[-1].shape, float) * 1e3
    ax.plot(last[:, h], last[:, v], color="C0", lw=1.5)
    ins = np.array([s.insertion for s in steps]) * 1e3
    for e in range(centres_mm.shape[1]):
        ax.plot(centres_mm[:, e, h], centres_mm[:, e, v], color="0.4", lw=1)
        ax.scatter(centres_mm[:, e, h], centres_mm[:, e, v], c=[cmap(norm(x)) for x in ins], s=16, zorder=3)
        ax.annotate(f"EPM {e + 1}", centres_mm[-1, e, [h, v]], fontsize=8, xytext=(4, 4), textcoords="offset points")
    ax.set_xlabel(f"{_AXES[h]} [mm]")
    ax.set_ylabel(f"{_AXES[v]} [mm]")
    ax.set_title("EPM centres per step", fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
