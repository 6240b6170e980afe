"""One rollout over many frames against one rollout per frame, in one run (issue 21).

    python scripts/benchmarks/bench_lookahead.py [SCENARIO ...] [--repeats N]

For each scenario (default: Fig. 7, Fig. 2 and the FTL J-curve, chains that cannot collide) the
replay loop (`run_replay`, recorders off, native) with `runs.replay.LOOKAHEAD_STEPS` = 0 (a
``mujoco.rollout`` call per recorded frame) and with its default (one call over many frames, each
frame set from the stored states), alternated, the best of ``--repeats``: the loop's time per step
and their ratio, and whether every metric series is the same bit for bit.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ["fig7_unreinforced", "fig2_unreinforced", "ftl_j_curve"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=DEFAULT, help="shipped scenario names or files")
    ap.add_argument("--repeats", type=int, default=5, help="replays of each variant (best taken)")
    args = ap.parse_args(argv)

    import tentacle_sim.runs.replay as replay
    from tentacle_sim.scenario.reader import load_scenario

    default = replay.LOOKAHEAD_STEPS
    print("| scenario | steps | a call per frame [us/step] | one call over many frames [us/step] | ratio | same metrics |")
    print("|---|---|---|---|---|---|")
    for name in args.scenarios:
        path = Path(name) if name.endswith(".toml") else ROOT / "models" / "scenarios" / f"{name}.toml"
        scenario = load_scenario(path)
        steps = round(scenario.simulation.duration / scenario.simulation.timestep)
        replay.run_replay(scenario)  # warm
        best, last = {0: np.inf, default: np.inf}, {}
        try:
            for _ in range(args.repeats):
                for ahead in (0, default):
                    replay.LOOKAHEAD_STEPS = ahead
                    result = replay.run_replay(scenario)
                    best[ahead] = min(best[ahead], result.wall_seconds)
                    last[ahead] = result
        finally:
            replay.LOOKAHEAD_STEPS = default
        same = all(np.array_equal(last[0].metrics[k], last[default].metrics[k], equal_nan=True) for k in last[0].metrics)
        a, b = best[0] / steps * 1e6, best[default] / steps * 1e6
        print(f"| {path.stem} | {steps} | {a:.1f} | {b:.1f} | {b / a:.2f} | {same} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
