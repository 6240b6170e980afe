"""The energy Hessian and the stability check in C against numpy, and what a default replay costs with it.

    python scripts/benchmarks/bench_hessian.py [SCENARIO ...] [--calls 2000] [--repeats 5] [--no-replay]

Per scenario (default: Fig. 7, the external-magnet pull, the insertion): one `energy.hessian(..., native=True)`
call (kinematics included) in C and in numpy, one stability sign test (`native_hessian.definite_sign`,
two Cholesky factorizations) in C and in numpy, at a bent state of its chain; then the default
replay (recorders off) per step with the stability check every 0.1 s in C, the same in numpy
(``TENTACLE_SIM_NUMPY_HESSIAN=1``), with no check, and a bare ``mj_step`` of the same model
(bench_speed's). Each time is the best of ``--repeats``, the alternatives interleaved, so the
ratios hold on a loaded machine; issue 21 asks for a default replay within 1.5x the bare step.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "models" / "scenarios"
DEFAULT = ["fig7_unreinforced.toml", "epm_pull_and_steer.toml", "insertion.toml"]


def _best(alternatives, calls: int, repeats: int) -> list[float]:
    """Seconds per call of each (numpy only?, callable) alternative, best of `repeats`, interleaved."""
    best = [np.inf] * len(alternatives)
    for _ in range(repeats):
        for i, (numpy, f) in enumerate(alternatives):
            _numpy_env(numpy)
            t0 = time.perf_counter()
            for _ in range(calls):
                f()
            best[i] = min(best[i], (time.perf_counter() - t0) / calls)
    _numpy_env(False)
    return best


def _numpy_env(on: bool) -> None:
    from tentacle_sim.chain.native_hessian import NUMPY_HESSIAN_ENV

    if on:
        os.environ[NUMPY_HESSIAN_ENV] = "1"
    else:
        os.environ.pop(NUMPY_HESSIAN_ENV, None)


def _calls_row(path: Path, calls: int, repeats: int) -> dict:
    from tentacle_sim.chain import native_hessian
    from tentacle_sim.chain.energy import ChainState, hessian
    from tentacle_sim.runs.replay import build_scenario_chain
    from tentacle_sim.scenario.reader import load_scenario

    scenario = load_scenario(path)
    chain = build_scenario_chain(scenario)
    state = ChainState.create(chain, scenario.external.at(0.5 * scenario.simulation.duration))
    q = np.random.default_rng(0).normal(scale=0.1, size=len(chain.stiffness))
    b = np.array([0.02, 0.0, 0.0004])
    h = hessian(state, q, b, native=True)

    def call():  # numpy where the environment says so
        hessian(state, q, b, native=True)

    c, n = _best([(False, call), (True, call)], calls, repeats)

    def sign():
        native_hessian.definite_sign(h)

    sc, sn = _best([(False, sign), (True, sign)], calls, repeats)
    return {"case": path.stem, "nv": len(chain.stiffness), "c": c, "numpy": n, "sign_c": sc, "sign_numpy": sn,
            "terms": ", ".join(t for t, on in (("interaction", state.interacting is not None),
                                               ("external", len(state.external) > 0)) if on) or "-"}


def _replay_row(path: Path, repeats: int) -> dict:
    from bench_speed import _bare_step

    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.reader import load_scenario

    scenario = load_scenario(path)
    steps = int(round(scenario.simulation.duration / scenario.simulation.timestep))
    run_replay(scenario)  # warm: the plugin, the library, first-use imports

    walls = [np.inf] * 3  # the stepping loop's wall time (`wall_seconds`: no model build), best of the repeats
    for _ in range(repeats):
        for i, (numpy, interval) in enumerate([(False, 0.1), (True, 0.1), (False, 1e9)]):
            _numpy_env(numpy)
            walls[i] = min(walls[i], run_replay(scenario, stability_interval=interval).wall_seconds)
    _numpy_env(False)
    bare, _ = _bare_step(scenario, steps, repeats)
    return {"case": path.stem, "c": walls[0] / steps, "numpy": walls[1] / steps, "none": walls[2] / steps,
            "bare": bare}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenarios", nargs="*", type=Path, help=f"scenario files (default: {', '.join(DEFAULT)})")
    parser.add_argument("--calls", type=int, default=2000, help="Hessian calls per timing (default 2000)")
    parser.add_argument("--repeats", type=int, default=5, help="timings per alternative, best kept (default 5)")
    parser.add_argument("--no-replay", action="store_true", help="time the calls only")
    args = parser.parse_args()
    if args.calls < 1 or args.repeats < 1:
        parser.error("--calls and --repeats must be at least 1")
    paths = args.scenarios or [SCENARIOS / name for name in DEFAULT]
    for p in paths:
        if not p.is_file():
            parser.error(f"{p}: no such scenario file")
    sys.path.insert(0, str(Path(__file__).parent))  # bench_speed's bare step
    from tentacle_sim.chain.native_hessian import unavailable_reason

    reason = unavailable_reason()
    if reason:
        print(f"{reason}: both columns are numpy")
    print("one call [us] (kinematics included; best of --repeats)")
    print(f"{'case':<22} {'hinges':>6} {'terms':<12} {'numpy':>8} {'C':>8} {'ratio':>6}   "
          f"{'sign numpy':>10} {'sign C':>8} {'ratio':>6}")
    for p in paths:
        r = _calls_row(p, args.calls, args.repeats)
        print(f"{r['case']:<22} {r['nv']:>6} {r['terms']:<12} {r['numpy'] * 1e6:>8.1f} {r['c'] * 1e6:>8.1f} "
              f"{r['numpy'] / r['c']:>6.1f}   {r['sign_numpy'] * 1e6:>10.1f} {r['sign_c'] * 1e6:>8.1f} "
              f"{r['sign_numpy'] / r['sign_c']:>6.1f}", flush=True)
    if args.no_replay:
        return
    print("\ndefault replay per step [us] (recorders off; stability check every 0.1 s; bare: mj_step of the same model)")
    print(f"{'case':<22} {'check C':>8} {'check numpy':>11} {'no check':>8} {'bare':>6} "
          f"{'C/bare':>7} {'numpy/bare':>10} {'none/bare':>9}")
    for p in paths:
        r = _replay_row(p, args.repeats)
        print(f"{r['case']:<22} {r['c'] * 1e6:>8.1f} {r['numpy'] * 1e6:>11.1f} {r['none'] * 1e6:>8.1f} "
              f"{r['bare'] * 1e6:>6.1f} {r['c'] / r['bare']:>7.2f} {r['numpy'] / r['bare']:>10.2f} "
              f"{r['none'] / r['bare']:>9.2f}", flush=True)


if __name__ == "__main__":
    main()
