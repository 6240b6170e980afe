"""Compare the unreinforced and the fibre-reinforced tentacle: twist and bend against field.

``python examples/compare_designs.py [OUT.png]`` (default ``compare_designs.png`` in the current
folder). Sweeps |B| from 0 to 25 mT along +x for both shipped two-segment designs and plots each
magnet's twist and bend, the paper's Fig. 9 comparison.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import tentacle_sim as ts

out = sys.argv[1] if len(sys.argv) > 1 else "compare_designs.png"
magnitudes = np.linspace(0.0, 0.025, 26)  # [T]
error = ts.FieldError(relative=0.02, seed=1)  # the same small field error for both

fig, (ax_twist, ax_bend) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
for name, style in (("two_segment_unreinforced", "-"), ("two_segment_reinforced", "--")):
    design = ts.load_design(ts.shipped_model("designs", name))
    results = ts.field_sweep(design, [1.0, 0.0, 0.0], magnitudes, error=error)
    for i, magnet in enumerate(design.magnets):
        twist = [np.degrees(r.magnets[i].twist) for r in results]
        bend = [np.degrees(r.magnets[i].bend) for r in results]
        label = f"{name.removeprefix('two_segment_')}, {magnet.name}"
        ax_twist.plot(1e3 * magnitudes, twist, style, label=label)
        ax_bend.plot(1e3 * magnitudes, bend, style, label=label)
ax_twist.set(xlabel="|B| [mT]", ylabel="twist ψ [deg]", title="twist")
ax_bend.set(xlabel="|B| [mT]", ylabel="bend θ [deg]", title="bend")
ax_twist.legend(fontsize=8)
fig.savefig(out, dpi=120)
print(f"wrote {out}")
