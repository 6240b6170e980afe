"""The product's speed against MuJoCo's own, in one run: replays, ensembles, static solves, start-up.

    python scripts/benchmarks/bench_speed.py [--seeds 200 1000] [--loops 10] [--links 1 40 160]
                                             [--plan PATH] [--repeats N] [--quick] [--markdown]
                                             [--only replays frames ensembles statics start-up]

Per replay (recorders off, the default engine `run_replay` picks): the stepping loop's cost per
step and real-time factor, against a bare ``mj_step`` of the same compiled model (the native plugin
loaded and its controls set, where it loads), and their ratio; the replay and the bare steps are
timed in turn, at least 5 times each (``--repeats``), and the best of each is taken. The replays: the Fig. 7
scenario; the planned J-curve through the introducer (the README's main job: `tentacle-sim plan`,
then `replay logs/j_curve_plan.toml`; planned here into a temporary folder unless ``--plan`` names a
plan); a replay with an external magnet (``epm_pull_and_steer``).

Frames: `FrameMetrics.values` per recorded frame (its stability check, every 0.1 s of simulated
time, amortized over the frames it spans) against the bare steps between two frames.

Ensembles of Fig. 7 (`run_ensemble`, its default engine): wall time, per seed, against N bare
rollouts (N x steps x the bare ``mj_step``) and against N single replay loops (``--loops``
`run_replay` calls, extrapolated to N) and against ``mujoco.rollout`` alone on 2 threads (the
nominal inputs in the ensemble's batches and blocks, no metrics: the engine's floor); the four timed
in turn, ``--repeats`` rounds (at least 5 for up to 200 seeds, a second or two each), the best of each.

Static solves: a tip-couple cantilever (the paper's 20 mm segment and tip magnet, gravity off) at
1, 40 and 160 links: the whole ``tentacle-sim static`` process, first with an empty model cache
(it compiles the chain, in kinematic trees: `builder.build_static_chain`) and then with the model
that run stored (`tentacle_sim.chain.model_cache`; chains under its ``MIN_DOFS`` always compile),
and, in this process, the compile of the serial chain a replay steps and of the static chain's
trees, the cached load, the adaptive ramp and the fixed 20-step ramp it replaced (each the best of
``--repeats``).

Start-up: ``python -X importtime -m tentacle_sim replay fig7_unreinforced.toml --no-mcap --no-rrd
--quiet``, the top-level imports summed, next to ``python -X importtime -c "import numpy, mujoco"``
with ``MUJOCO_GL=disable``, as the command line imports MuJoCo (the floor; the best of
``--repeats``, interleaved).

Ratios are measured within this one run, so a loaded machine shifts them less than the absolute
numbers. ``--markdown`` prints the tables as Markdown (docs/performance.md has them).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "models" / "scenarios"


def _bare_stepper(scenario, steps: int):
    """(a function timing ``min(steps, 1000)`` bare ``mj_step`` calls [s per step], which model): the
    native model with the field and external magnets of mid-run held in its controls where the
    plugin loads, else the numpy path's model (no load: the engine's floor); settled first."""
    from tentacle_sim.runs.replay import build_scenario_chain

    try:
        chain = build_scenario_chain(scenario, native=True)
        label = "native plugin"
    except Exception as exc:  # the plugin does not load or model this scenario
        chain, label = build_scenario_chain(scenario), f"no plugin ({type(exc).__name__})"
    data = mujoco.MjData(chain.model)
    mid = 0.5 * scenario.simulation.duration
    try:
        from tentacle_sim.chain.native_wrench import control_sequence

        if chain.model.nu:
            data.ctrl[:] = control_sequence(chain.model, scenario.applied_field, scenario.external, [mid])[0]
    except Exception:  # noqa: BLE001 - the controls' layout changed: zero controls cost the same step
        pass
    if chain.carriage_mocap >= 0:  # the carriage half-way out: the deployed shape of mid-run
        from tentacle_sim.geometry.rotations import quat_to_matrix

        design = chain.design
        axis = quat_to_matrix(design.base_quaternion)[:, 2]
        exposed = scenario.insertion.exposed_length(mid)
        data.mocap_pos[chain.carriage_mocap] = np.asarray(design.base_position) + (exposed - design.total_length) * axis
    for _ in range(min(steps, 200)):  # settle: a bare step from rest costs what a running one does
        mujoco.mj_step(chain.model, data)
    n = min(steps, 1000)

    def seconds_per_step() -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(chain.model, data)
        return (time.perf_counter() - t0) / n

    return seconds_per_step, label


def _bare_step(scenario, steps: int, repeats: int) -> tuple[float, str]:
    """(seconds per bare ``mj_step``, the best of several, which model): see `_bare_stepper`."""
    timer, label = _bare_stepper(scenario, steps)
    return min(timer() for _ in range(max(5, repeats))), label  # the engine's cost, not the machine's load


def _replay_row(label: str, scenario, repeats: int) -> dict:
    """The replay's loop against the bare step, timed in turn (replay, bare, replay, ...) so both
    see the same load; the best of each."""
    from tentacle_sim.runs.replay import run_replay

    run_replay(scenario)  # warm: the plugin, caches, first-use imports
    sim = scenario.simulation
    steps = int(round(sim.duration / sim.timestep))
    timer, model = _bare_stepper(scenario, steps)
    walls, bares = [], []
    for _ in range(max(5, repeats)):
        walls.append(run_replay(scenario).wall_seconds)
        bares.append(timer())
    wall, bare = min(walls), min(bares)  # both the engine's cost, not the load's
    return {"case": label, "steps": steps, "timestep": sim.timestep, "per_step": wall / steps, "bare": bare,
            "ratio": wall / steps / bare, "rtf": sim.duration / wall, "bare_rtf": sim.timestep / bare,
            "model": model}


def _plan(path: str | None, tmp: Path) -> Path:
    """The README's main job's plan: `path`, logs/j_curve_plan.toml, or `tentacle-sim plan` now."""
    if path:
        return Path(path)
    out = tmp / "j_curve_plan.toml"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "tentacle_sim", "plan", "--out", str(out), "--quiet"],
                          capture_output=True, text=True, cwd=tmp)
    if not out.is_file():
        raise RuntimeError(f"tentacle-sim plan: exit {proc.returncode}: {proc.stderr[-300:]}")
    print(f"(planned the J-curve in {time.perf_counter() - t0:.1f} s with `tentacle-sim plan`, exit {proc.returncode})")
    return out


def _ensemble_rows(seeds: list[int], loops: int, repeats: int) -> list[dict]:
    """Each ensemble size against single replay loops and bare rollouts, the three timed in turn
    (`repeats` rounds, so all see the same load) and the best of each taken."""
    from tentacle_sim.runs.ensemble import run_ensemble
    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.reader import load_scenario

    path = SCENARIOS / "fig7_unreinforced.toml"
    scenario = load_scenario(path)
    sim = scenario.simulation
    steps = int(round(sim.duration / sim.timestep))
    timer, _ = _bare_stepper(scenario, steps)
    run_replay(load_scenario(path))

    def per_loop() -> float:
        t0 = time.perf_counter()
        for _ in range(loops):  # a user's loop: read, build, replay, one seed at a time
            run_replay(load_scenario(path))
        return (time.perf_counter() - t0) / loops

    rows = []
    for n in seeds:
        run_ensemble(path, min(n, 8))  # warm the engine (plugin, pool) outside the timing
        walls, loop_s, bares, floors = [], [], [], []
        for _ in range(max(5, repeats) if n <= 200 else repeats):  # a short ensemble: more rounds, same for all four
            t0 = time.perf_counter()
            result = run_ensemble(path, n)
            walls.append(time.perf_counter() - t0)
            loop_s.append(per_loop())
            bares.append(timer())
            floors.append(_rollout_floor(scenario, n, steps))
        wall, loop, bare = min(walls), min(loop_s), min(bares)
        rows.append({"case": f"ensemble, {n} seeds", "seeds": n, "wall": wall, "per_seed": wall / n,
                     "floor": min(floors), "bare_seed": steps * bare, "ratio": wall / n / (steps * bare), "loops": loop * n,
                     "speedup": loop * n / wall, "engine": getattr(result, "engine", "?"),
                     "workers": getattr(result, "workers", "?")})
    return rows


def _rollout_floor(scenario, seeds: int, steps: int) -> float:
    """Seconds `mujoco.rollout` alone takes for `seeds` copies of the scenario's nominal inputs on 2
    threads, in the ensemble's batches and blocks (`ROLLOUT_BATCH` seeds, `ROLLOUT_STEPS` steps),
    its output buffers reused: the engine's floor for the ensemble, without metrics or field errors."""
    from mujoco import rollout

    from tentacle_sim.runs.blocks import INPUT_SPEC, replay_inputs
    from tentacle_sim.runs.ensemble import ROLLOUT_BATCH
    from tentacle_sim.runs.replay import build_scenario_chain
    from tentacle_sim.runs.rollout import ROLLOUT_STEPS

    chain = build_scenario_chain(scenario, native=True)
    m = chain.model
    rows = np.ascontiguousarray(replay_inputs(chain, scenario.applied_field, steps).rows)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.empty(mujoco.mj_stateSize(m, full))
    mujoco.mj_getState(m, mujoco.MjData(m), start, full)
    batch = min(ROLLOUT_BATCH, seeds)
    controls = np.ascontiguousarray(np.broadcast_to(rows, (batch,) + rows.shape))
    out = np.empty((batch, ROLLOUT_STEPS, start.size))
    sensors = np.empty((batch, ROLLOUT_STEPS, m.nsensordata))
    with rollout.Rollout(nthread=2) as pool:
        datas = [mujoco.MjData(m) for _ in range(2)]
        t0 = time.perf_counter()
        for first in range(0, seeds, batch):
            k = min(batch, seeds - first)
            state = np.tile(start, (k, 1))
            for s in range(0, steps, ROLLOUT_STEPS):
                n = min(ROLLOUT_STEPS, steps - s)
                o = out[:k, :n] if (k, n) == out.shape[:2] else np.empty((k, n, start.size))
                z = sensors[:k, :n] if (k, n) == sensors.shape[:2] else np.empty((k, n, m.nsensordata))
                pool.rollout([m], datas, state, np.ascontiguousarray(controls[:k, s:s + n]),
                             control_spec=int(INPUT_SPEC), state=o, sensordata=z)
                state = o[:, -1].copy()
        return time.perf_counter() - t0


def _frame_rows(names: list[str], repeats: int) -> list[dict]:
    """Per recorded frame: `FrameMetrics.values` (its stability check amortized over the frames it
    spans) against the bare steps between two frames, at a mid-run state of each scenario."""
    from tentacle_sim.chain.metrics import FrameMetrics
    from tentacle_sim.runs.replay import build_scenario_chain
    from tentacle_sim.scenario.reader import load_scenario

    rows = []
    for name in names:
        scenario = load_scenario(SCENARIOS / f"{name}.toml")
        sim = scenario.simulation
        chain = build_scenario_chain(scenario)
        data = mujoco.MjData(chain.model)
        for _ in range(int(0.5 * sim.duration / sim.timestep)):  # to mid-run, with the field held at zero
            mujoco.mj_step(chain.model, data)
        mujoco.mj_forward(chain.model, data)
        t = 0.5 * sim.duration
        field = np.asarray(scenario.applied_field.field(t), dtype=float)
        interval = 0.1  # run_replay's stability interval [s]
        metrics = FrameMetrics(scenario.metric_names, chain, None, interval, path=scenario.desired_path,
                               lumen=scenario.lumen, deployed_length=scenario.deployed_length)
        metrics.state.external = scenario.external.at(t)

        def timed(check: bool, n: int) -> float:
            best = np.inf
            for _ in range(max(3, repeats)):
                t0 = time.perf_counter()
                for _ in range(n):
                    metrics.last_check = -np.inf if check else np.inf
                    metrics.values(data, t, field)
                best = min(best, (time.perf_counter() - t0) / n)
            return best

        plain, checked = timed(False, 200), timed(True, 50)
        per_check = min(1.0, sim.record_interval / interval)
        frame = plain + (checked - plain) * per_check
        steps = max(1, int(round(sim.record_interval / sim.timestep)))
        bare, _ = _bare_step(scenario, 1000, repeats)
        rows.append({"case": name, "frame": frame, "plain": plain, "check": checked - plain, "per_check": per_check,
                     "steps": steps, "between": steps * bare, "ratio": frame / (steps * bare)})
    return rows


TIP_DESIGN = """[tentacle]
name = "tip_couple_{n}"
link_length = {h!r}

[[segment]]
length = 0.020
diameter = 0.006

[[magnet]]
position = 0.018
direction = [1.0, 0.0, 0.0]
grade = "N52"
"""
TIP_FIELD = (0.0, 0.005, 0.01)
"""The tip couple [T]: normal to the moment, bending and twisting the cantilever."""


def _static_rows(links: list[int], repeats: int, tmp: Path) -> list[dict]:
    """Each link count's ``tentacle-sim static`` process, first with an empty model cache (it
    compiles) and then with the model it left (`chain.model_cache`); in this process, the compile,
    the cached load and the two ramps."""
    import os

    from tentacle_sim.chain import model_cache
    from tentacle_sim.chain.builder import build_chain, build_static_chain
    from tentacle_sim.design.reader import load_design
    from tentacle_sim.statics.field_response import static_equilibrium
    from tentacle_sim.testing.reference import ELASTIC_LENGTH

    rows = []
    for n in links:
        path = tmp / f"tip_couple_{n}.toml"
        path.write_text(TIP_DESIGN.format(n=n, h=ELASTIC_LENGTH / n))
        cmd = [sys.executable, "-m", "tentacle_sim", "static", str(path), "--no-gravity", "--json",
               "--field", *map(str, TIP_FIELD)]

        def process(cache: Path) -> float:
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp,
                                  env={**os.environ, model_cache.MODEL_CACHE_ENV: str(cache)})
            if proc.returncode != 0:
                raise RuntimeError(f"static at {n} links: exit {proc.returncode}: {proc.stderr[-300:]}")
            return time.perf_counter() - t0

        cold, warm = [], []
        for k in range(max(5, repeats)):  # a process's time is noisy: the best of at least 5
            cache = tmp / f"models_{n}_{k}"  # empty: the process compiles and stores the model
            cold.append(process(cache))
            warm.append(process(cache))  # the model it stored (none below MIN_DOFS: compiled again)
        design = load_design(path)
        compile_s, trees_s, cached, adaptive, fixed = [], [], [], [], []
        old = os.environ.get(model_cache.MODEL_CACHE_ENV)
        try:
            for k in range(repeats):
                os.environ[model_cache.MODEL_CACHE_ENV] = "off"
                t0 = time.perf_counter()
                chain = build_chain(design, gravity=False)  # the one serial tree a replay steps
                compile_s.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                build_static_chain(design, gravity=False)  # what `static` builds: kinematic trees
                trees_s.append(time.perf_counter() - t0)
                os.environ[model_cache.MODEL_CACHE_ENV] = str(tmp / f"models_{n}_0")
                t0 = time.perf_counter()
                build_static_chain(design, gravity=False)
                cached.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                static_equilibrium(chain, np.array(TIP_FIELD))
                adaptive.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                static_equilibrium(chain, np.array(TIP_FIELD), ramp_steps=20)
                fixed.append(time.perf_counter() - t0)
        finally:
            if old is None:
                os.environ.pop(model_cache.MODEL_CACHE_ENV, None)
            else:
                os.environ[model_cache.MODEL_CACHE_ENV] = old
        rows.append({"links": n, "process": min(cold), "cached_process": min(warm), "build": min(compile_s),
                     "trees": min(trees_s),
                     "cached_build": min(cached), "adaptive": min(adaptive), "fixed": min(fixed)})
    for key in ("process", "cached_process"):
        for r in rows:
            r[f"extra_{key}"] = r[key] - rows[0][key]
    return rows


def _import_seconds(args: list[str], **env: str) -> float:
    proc = subprocess.run([sys.executable, "-X", "importtime", *args], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1", **env})
    total = 0
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \| (\S.*)$", line)  # one space: a top-level import
        if m:
            total += int(m.group(1))
    return total / 1e6


def _startup_row(repeats: int) -> dict:
    replay = ["-m", "tentacle_sim", "replay", str(SCENARIOS / "fig7_unreinforced.toml"), "--no-mcap", "--no-rrd",
              "--quiet"]
    floor = ["-c", "import numpy, mujoco"]
    ours, base = [], []
    for _ in range(max(5, repeats)):  # interleaved: both see the same load; the best of at least 5
        ours.append(_import_seconds(replay))
        base.append(_import_seconds(floor, MUJOCO_GL="disable"))  # as the CLI imports it: no GLFW
    return {"replay": min(ours), "floor": min(base)}


def _table(headers: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([fmt.format(*headers), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r) for r in rows])


def _section(title: str, fn, markdown: bool):
    """Run one part; a part that fails prints why and the others still run."""
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
        print(f"\n{title}: not measured ({type(exc).__name__}: {exc})")
        return None


PARTS = ("replays", "frames", "ensembles", "statics", "start-up")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[200, 1000], help="ensemble sizes (default: 200 1000)")
    ap.add_argument("--loops", type=int, default=10, help="single replay loops timed for the ensemble comparison")
    ap.add_argument("--links", type=int, nargs="+", default=[1, 40, 160], help="static solve link counts")
    ap.add_argument("--plan", help="a planned J-curve scenario to replay (default: plan it now)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="repeats of each timing (the best is shown: the machine's cost, not its load)")
    ap.add_argument("--quick", action="store_true", help="a smoke run: 20 and 40 seeds, 2 loops, 1 repeat")
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    ap.add_argument("--only", nargs="+", choices=PARTS, help="run these parts only (default: all)")
    args = ap.parse_args()
    if args.quick:
        args.seeds, args.loops, args.repeats = [20, 40], 2, 1
    from tentacle_sim.scenario.reader import load_scenario

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cpu = " ".join(x for x in (platform.machine(), platform.processor()) if x)
    print(f"machine: {cpu}, {os.cpu_count()} cores, load average {load:.2f} at the start; "
          f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}")
    if sys.dont_write_bytecode:  # every process then compiles every module: start-up and processes cost more
        print("note: PYTHONDONTWRITEBYTECODE is set, so no bytecode cache: the start-up and process times include "
              "compiling tentacle_sim's sources (unset it for what an installed package costs)")
    md = args.markdown
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        def replays():
            cases = [("Fig. 7 replay", SCENARIOS / "fig7_unreinforced.toml")]
            plan = _section("planned J-curve", lambda: _plan(args.plan, tmp), md)
            if plan is not None:
                cases.append(("planned J-curve through the introducer", plan))
            cases.append(("external magnet (epm_pull_and_steer)", SCENARIOS / "epm_pull_and_steer.toml"))
            rows = [r for label, path in cases
                    if (r := _section(label, lambda: _replay_row(label, load_scenario(path), args.repeats), md))]
            print("\nreplays, recorders off (per step: the loop's wall time / steps; bare: mj_step of the same model; "
                  "both the best of the repeats)")
            print(_table(["case", "steps", "per step [us]", "bare mj_step [us]", "ratio", "real time x", "bare real time x",
                          "bare model"],
                         [[r["case"], str(r["steps"]), f"{r['per_step'] * 1e6:.1f}", f"{r['bare'] * 1e6:.1f}",
                           f"{r['ratio']:.2f}", f"{r['rtf']:.0f}", f"{r['bare_rtf']:.0f}", r["model"]] for r in rows], md))

        def ensembles():
            rows = _ensemble_rows(args.seeds, args.loops, args.repeats)
            print(f"\nensembles of Fig. 7 (run_ensemble, default engine; loops: {args.loops} run_replay calls, scaled)")
            print(_table(["case", "wall [s]", "per seed [ms]", "rollout alone, 2 threads [s]", "wall / rollout alone",
                          "bare rollout per seed [ms]", "ratio", "single loops [s]", "faster than loops", "engine"],
                         [[r["case"], f"{r['wall']:.2f}", f"{r['per_seed'] * 1e3:.1f}", f"{r['floor']:.2f}",
                           f"{r['wall'] / r['floor']:.2f}", f"{r['bare_seed'] * 1e3:.1f}",
                           f"{r['ratio']:.1f}", f"{r['loops']:.1f}", f"{r['speedup']:.1f}x",
                           f"{r['engine']} x{r['workers']}"] for r in rows], md))

        def frames():
            rows = _frame_rows(["fig7_unreinforced", "ftl_j_curve", "epm_pull_and_steer", "insertion"], args.repeats)
            print("\nmetrics per recorded frame (FrameMetrics.values at mid-run; the stability check every 0.1 s, "
                  "amortized) against the bare steps between two frames")
            print(_table(["scenario", "metrics per frame [us]", "without the check [us]", "one check [us]",
                          "checks per frame", "steps between frames", "their bare cost [us]", "ratio"],
                         [[r["case"], f"{r['frame'] * 1e6:.0f}", f"{r['plain'] * 1e6:.0f}", f"{r['check'] * 1e6:.0f}",
                           f"{r['per_check']:.2f}", str(r["steps"]), f"{r['between'] * 1e6:.0f}", f"{r['ratio']:.2f}"]
                          for r in rows], md))

        def statics():
            rows = _static_rows(args.links, args.repeats, tmp)
            print(f"\nstatic solve, tip-couple cantilever, field {list(TIP_FIELD)} T, gravity off (process: "
                  "`tentacle-sim static --json`)")
            print(_table(["links", "process, compiling [ms]", "more than 1 link [ms]", "process, model cached [ms]",
                          "more than 1 link [ms]", "serial chain's compile [ms]", "kinematic trees' compile [ms]",
                          "cached load [ms]", "adaptive ramp [ms]", "fixed 20-step ramp [ms]"],
                         [[str(r["links"]), f"{r['process'] * 1e3:.0f}", f"{r['extra_process'] * 1e3:+.0f}",
                           f"{r['cached_process'] * 1e3:.0f}", f"{r['extra_cached_process'] * 1e3:+.0f}",
                           f"{r['build'] * 1e3:.1f}", f"{r['trees'] * 1e3:.1f}", f"{r['cached_build'] * 1e3:.1f}",
                           f"{r['adaptive'] * 1e3:.1f}",
                           f"{r['fixed'] * 1e3:.1f}"]
                          for r in rows], md))

        def startup():
            r = _startup_row(args.repeats)
            print("\nstart-up: imports before the first step (python -X importtime, top-level imports summed)")
            print(_table(["command", "imports [s]"],
                         [["tentacle-sim replay fig7_unreinforced.toml --no-mcap --no-rrd --quiet", f"{r['replay']:.3f}"],
                          ["MUJOCO_GL=disable python -c 'import numpy, mujoco' (the floor)", f"{r['floor']:.3f}"],
                          ["tentacle_sim's own share", f"{r['replay'] - r['floor']:.3f}"]], md))

        parts = dict(zip(PARTS, (replays, frames, ensembles, statics, startup)))
        for name in args.only or PARTS:
            _section(name, parts[name], md)


if __name__ == "__main__":
    main()
