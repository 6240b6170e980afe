"""Replay a shipped scenario in Python and get its metrics back as numpy arrays.

``python examples/replay_metrics.py``: replays the Fig. 7 scenario (unreinforced tentacle, 20 mT
field with a seeded error) without writing recordings, then prints the final and peak twist of each
magnet and whether the scenario's expectations hold.
"""

import numpy as np

import tentacle_sim as ts

scenario = ts.load_scenario(ts.shipped_model("scenarios", "fig7_unreinforced"))
result = ts.run_replay(scenario)  # pass recorders=[ts.McapRecorder("run.mcap")] to record

times = result.times  # [s], shape (n,)
print(f"{scenario.name}: {times.size} frames over {times[-1]:.2f} s, "
      f"{result.real_time_factor:.0f}x real time")
for magnet in scenario.design.magnets:
    twist = result.metrics[f"{magnet.name}.twist_deg"]  # numpy array, one value per frame
    print(f"  {magnet.name}: final twist {twist[-1]:6.1f} deg, peak |twist| {np.abs(twist).max():6.1f} deg")
print("metrics:", ", ".join(sorted(result.metrics)))
for e in result.expectations:
    print(f"  {'pass' if e.passed else 'FAIL'}: {e.expectation.describe()}")
