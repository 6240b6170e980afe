"""Record a replay to MCAP and read it back: topics, schemas and the metric time series.

``python examples/read_recording.py [OUT.mcap]`` (default ``fig7_unreinforced.mcap`` in the current
folder). The same file opens in Foxglove without configuration.
"""

import sys

import tentacle_sim as ts

out = sys.argv[1] if len(sys.argv) > 1 else "fig7_unreinforced.mcap"
scenario = ts.load_scenario(ts.shipped_model("scenarios", "fig7_unreinforced"))
ts.run_replay(scenario, recorders=[ts.McapRecorder(out)])

mcap = ts.read_mcap(out)
for topic, messages in sorted(mcap.topics.items()):
    print(f"{topic:10s} {mcap.schemas[topic]:28s} {len(messages)} messages")
print("attachments:", ", ".join(sorted(mcap.attachments)))

# /metrics is JSON: one dict per frame, log time in nanoseconds of simulation time
metrics = mcap.topics["/metrics"]
t_end, last = metrics[-1]
print(f"at t = {t_end * 1e-9:.2f} s: magnet_2 twist {last['magnet_2.twist_deg']:.1f} deg, "
      f"|B| {1e3 * last['field.magnitude']:.1f} mT")
