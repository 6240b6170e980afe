"""Paper Fig. 9: lower-magnet twist against |B| (0-20 mT), unreinforced and reinforced, as a PNG.

    python scripts/studies/fig9_twist_vs_field.py [--out logs/fig9_twist_vs_field.png]

Quasi-static continuation along B = |B| x (2 % out-of-plane error, seed 1) for both shipped
two-segment designs; the paper's values at 20 mT (FE and experiment) are marked for comparison.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from tentacle_sim.statics.field_response import critical_field, field_sweep
from tentacle_sim.design.reader import load_design
from tentacle_sim.magnetics.sources import FieldError
from tentacle_sim.shipped import DESIGNS_DIR, LOGS_DIR

PAPER_20MT = {  # lower-magnet twist at 20 mT [deg]: (FE, experiment mean, experiment sd)
    "two_segment_unreinforced": (161.0, 145.0, 12.0),
    "two_segment_reinforced": (0.0, 49.0, 5.0),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(LOGS_DIR / "fig9_twist_vs_field.png"))
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mags = np.linspace(0.0, 0.02, 41)
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for (name, (fe, ex, sd)), color in zip(PAPER_20MT.items(), ("tab:red", "tab:blue")):
        design = load_design(DESIGNS_DIR / f"{name}.toml")
        results = field_sweep(design, [1.0, 0.0, 0.0], mags, error=FieldError(0.02, seed=1))
        twist = np.abs([math.degrees(r.magnets[-1].twist) for r in results])
        bc, _ = critical_field(design, [1.0, 0.0, 0.0], 0.05)
        label = name.removeprefix("two_segment_")
        ax.plot(mags * 1e3, twist, color=color, marker=".", label=f"{label}, ours")
        if bc is not None and bc <= 0.02:
            ax.axvline(bc * 1e3, color=color, ls=":", lw=1)
            ax.annotate(f"untwisted branch unstable\nabove {bc * 1e3:.1f} mT", (bc * 1e3, 5 + (40 if color == "tab:blue" else 90)),
                        color=color, fontsize=7, xytext=(4, 0), textcoords="offset points")
        ax.plot([20], [fe], marker="s", color=color, ls="none", mfc="none", label=f"{label}, paper FE")
        ax.errorbar([20.3], [ex], yerr=[sd], marker="o", color=color, ls="none", capsize=3,
                    label=f"{label}, paper experiment")
        print(f"{name}: |twist| at 20 mT = {twist[-1]:.1f} deg (paper FE {fe:g}, experiment {ex:g} +- {sd:g}); "
              f"critical field {'none below 50 mT' if bc is None else f'{bc * 1e3:.2f} mT'}")
    ax.set_xlabel("|B| along world +x [mT]")
    ax.set_ylabel("|twist| of the lower magnet [deg]")
    ax.set_title("Two-segment tentacle: twist against field (paper Fig. 9)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    LOGS_DIR.mkdir(exist_ok=True)
    fig.savefig(args.out, dpi=130)
    print(f"plot: {args.out}")


if __name__ == "__main__":
    main()
