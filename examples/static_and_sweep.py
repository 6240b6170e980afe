"""Static equilibrium and a quasi-static field sweep of the paper's two-segment tentacle.

Run from anywhere: ``python examples/static_and_sweep.py``. Prints the bend and twist of both
magnets at 20 mT along +x, for the unreinforced and the reinforced design, then the lower magnet's
twist as the field grows from 0 to 25 mT (the twisting instability shows as a jump).
"""

import numpy as np

import tentacle_sim as ts

B = np.array([0.020, 0.0, 0.0])  # [T], world frame

for name in ("two_segment_unreinforced", "two_segment_reinforced"):
    design = ts.load_design(ts.shipped_model("designs", name))
    result = ts.static_equilibrium(design, B)
    print(f"{name}: stable={result.equilibrium.stable}")
    for magnet in result.magnets:
        print(f"  {magnet.name}: bend {np.degrees(magnet.bend):6.1f} deg, "
              f"twist {np.degrees(magnet.twist):6.1f} deg")

design = ts.load_design(ts.shipped_model("designs", "two_segment_unreinforced"))
magnitudes = np.linspace(0.0, 0.025, 11)  # [T]
# a small out-of-plane error breaks the symmetry, as every real field does
results = ts.field_sweep(design, [1.0, 0.0, 0.0], magnitudes, error=ts.FieldError(relative=0.02, seed=1))
print("\n|B| [mT]  magnet_1 twist [deg]")
for b, r in zip(magnitudes, results):
    print(f"{1e3 * b:7.1f}  {np.degrees(r.magnets[0].twist):8.1f}")
