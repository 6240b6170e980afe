"""Real-time factor of a replay with both recorders on and both off, in one run.

    python scripts/benchmarks/bench_replay.py [SCENARIO] [--repeats N]

Prints the real-time factor (simulated / wall seconds of the simulation loop) for each mode, the
recording overhead as a ratio of wall times (on / off), and the file sizes per simulated second.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from tentacle_sim.shipped import SCENARIOS_DIR
from tentacle_sim.recorders import McapRecorder, RerunRecorder
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenario", nargs="?", default=str(SCENARIOS_DIR / "fig7_unreinforced.toml"))
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    run_replay(scenario)  # warm up imports and caches
    off, on, total_on = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        mcap, rrd = Path(tmp) / "run.mcap", Path(tmp) / "run.rrd"
        for _ in range(args.repeats):  # interleaved, so both modes see the same machine load
            off.append(run_replay(scenario).wall_seconds)
            t0 = time.perf_counter()
            r = run_replay(scenario, [McapRecorder(str(mcap)), RerunRecorder(str(rrd))])
            total_on.append(time.perf_counter() - t0)
            on.append(r.wall_seconds)
        sizes = {p.suffix: p.stat().st_size for p in (mcap, rrd)}
    sim = r.sim_seconds
    chain_links = len(__import__("tentacle_sim.runs.replay", fromlist=["x"]).build_scenario_chain(scenario).layout.bodies)
    print(f"{scenario.name}: {sim:g} s simulated, {chain_links} links, timestep "
          f"{scenario.simulation.timestep:g} s, {len(r.times)} frames; median of {args.repeats}")
    print(f"  recorders off: {np.median(off):.3f} s wall -> {sim / np.median(off):6.1f}x real time")
    print(f"  MCAP + Rerun : {np.median(on):.3f} s wall -> {sim / np.median(on):6.1f}x real time "
          f"(including opening and closing the files: {sim / np.median(total_on):.1f}x)")
    print(f"  recording overhead (on / off wall time): {np.median(on) / np.median(off):.2f}")
    for ext, size in sizes.items():
        print(f"  {ext[1:]:>4}: {size / 1e3:8.1f} kB = {size / sim / 1e3:6.1f} kB per simulated second")


if __name__ == "__main__":
    main()
