"""Kill replays at random moments and check what their recordings leave behind.

    python scripts/checks/kill_check.py [--runs 20] [--seed 0] [--duration 120]

Each run replays fig7_unreinforced stretched to `--duration` simulated seconds (several wall
seconds) with `tentacle-sim replay`, writing an MCAP and an RRD to targets that already hold an
earlier complete recording, and is killed with SIGINT, SIGTERM or SIGKILL (mixed, seeded) at a
random moment after its recordings start. Then:

- SIGINT / SIGTERM: exit 130 / 143; the targets hold the new recordings, finished (the MCAP reads
  to its summary, ``rerun rrd verify`` passes with footers checked) and holding the same frames.
- SIGKILL: the targets still hold the earlier recordings, byte for byte; the ``.partial`` files are
  readable up to their last complete chunk (MCAP read front to back, RRD read without a footer
  and ``rerun rrd verify --check-footers false``).

Prints one row per run and a summary line; exits 1 when a check fails.
"""

from __future__ import annotations

import argparse
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from tentacle_sim.shipped import DESIGNS_DIR, SCENARIOS_DIR
from tentacle_sim.recorders.base import partial_path
from tentacle_sim.recorders.readback import mcap_log_times, read_mcap, read_rrd

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
RERUN = Path(sys.executable).with_name("rerun")


def scenario_text(duration: float) -> str:
    """fig7_unreinforced with an absolute design path and `duration` [s]."""
    text = (SCENARIOS_DIR / "fig7_unreinforced.toml").read_text()
    text = text.replace('design = "../designs/', f'design = "{DESIGNS_DIR}/')
    return text.replace("duration = 3.0 ", f"duration = {duration:g} ")


def replay(scenario: Path, mcap: Path, rrd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tentacle_sim.cli", "replay", str(scenario), "--quiet",
                             "--mcap", str(mcap), "--rrd", str(rrd)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def rrd_verified(path: Path, *, footers: bool) -> bool:
    """`rerun rrd verify` passes (True when the CLI is missing: the readback still checks)."""
    if not RERUN.exists():
        return True
    args = [str(RERUN), "rrd", "verify", str(path)] + ([] if footers else ["--check-footers", "false"])
    return subprocess.run(args, capture_output=True, timeout=60).returncode == 0


def rrd_frames(path: Path) -> int:
    """Frames in an .rrd (rows of ``/world/field``), footer or not."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a partial file has no footer; Rerun says so
        return read_rrd(path).entity_rows.get("/world/field", 0)


def check_finished(mcap: Path, rrd: Path) -> tuple[int, int, bool, bool]:
    """(MCAP frames, RRD frames, MCAP readable, RRD readable) of finished recordings."""
    try:
        n_mcap = len(read_mcap(mcap).topics.get("/metrics", []))
        mcap_ok = True
    except Exception:  # noqa: BLE001  (any failure to read is what we count)
        n_mcap, mcap_ok = -1, False
    try:
        n_rrd = rrd_frames(rrd)
        rrd_ok = rrd_verified(rrd, footers=True)
    except Exception:  # noqa: BLE001
        n_rrd, rrd_ok = -1, False
    return n_mcap, n_rrd, mcap_ok, rrd_ok


def check_partial(mcap: Path, rrd: Path) -> tuple[int, int, bool, bool]:
    """(MCAP frames, RRD frames, MCAP readable, RRD readable) of the partial files a kill left."""
    try:
        times = mcap_log_times(partial_path(mcap)).get("/metrics", [])
        mcap_ok = times == sorted(times)
        n_mcap = len(times)
    except Exception:  # noqa: BLE001
        n_mcap, mcap_ok = -1, False
    try:
        n_rrd = rrd_frames(partial_path(rrd))
        rrd_ok = rrd_verified(partial_path(rrd), footers=False)
    except Exception:  # noqa: BLE001
        n_rrd, rrd_ok = -1, False
    return n_mcap, n_rrd, mcap_ok, rrd_ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds per run [s]")
    ap.add_argument("--max-delay", type=float, default=3.0, help="latest kill after the recordings start [s]")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    failures = destroyed = 0
    n_mcap_ok = n_rrd_ok = 0
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scenario = tmp / "long.toml"
        scenario.write_text(scenario_text(args.duration))
        earlier = tmp / "earlier"  # one complete recording, copied to every target before each run
        earlier.mkdir()
        short = tmp / "short.toml"
        short.write_text(scenario_text(3.0))
        subprocess.run([sys.executable, "-m", "tentacle_sim.cli", "replay", str(short), "--quiet",
                        "--mcap", str(earlier / "run.mcap"), "--rrd", str(earlier / "run.rrd")], check=True)
        print(f"{'run':>3} {'signal':>7} {'after [s]':>9} {'exit':>5} {'MCAP frames':>11} {'RRD frames':>10} "
              f"{'MCAP':>6} {'RRD':>6} {'earlier kept':>12}")
        for run in range(args.runs):
            signum = rng.choice(SIGNALS)
            delay = rng.uniform(0.2, args.max_delay)
            folder = tmp / f"run{run}"
            folder.mkdir()
            mcap, rrd = folder / "run.mcap", folder / "run.rrd"
            shutil.copy(earlier / "run.mcap", mcap)
            shutil.copy(earlier / "run.rrd", rrd)
            proc = replay(scenario, mcap, rrd)
            deadline = time.monotonic() + 60
            while not (partial_path(mcap).exists() and partial_path(rrd).exists()) and proc.poll() is None:
                if time.monotonic() > deadline:
                    break
                time.sleep(0.005)
            time.sleep(delay)
            proc.send_signal(signum)
            _, err = proc.communicate(timeout=120)
            if signum == signal.SIGKILL:
                kept = all((folder / n).read_bytes() == (earlier / n).read_bytes() for n in ("run.mcap", "run.rrd"))
                n_mcap, n_rrd, mcap_ok, rrd_ok = check_partial(mcap, rrd)
                code_ok = proc.returncode == -signal.SIGKILL
            else:
                kept = None  # replaced by the finished recording, as it should be
                n_mcap, n_rrd, mcap_ok, rrd_ok = check_finished(mcap, rrd)
                code_ok = proc.returncode == 128 + signum and b"Traceback" not in err
                rrd_ok = rrd_ok and n_rrd == n_mcap  # both closed with every frame of the run
                mcap_ok = mcap_ok and not partial_path(mcap).exists()
            destroyed += kept is False
            n_mcap_ok += mcap_ok
            n_rrd_ok += rrd_ok
            failures += not (code_ok and mcap_ok and rrd_ok and kept is not False)
            exit_code = proc.returncode if proc.returncode >= 0 else f"-{signal.Signals(-proc.returncode).name[3:]}"
            print(f"{run:>3} {signal.Signals(signum).name:>7} {delay:>9.2f} {exit_code!s:>5} {n_mcap:>11} "
                  f"{n_rrd:>10} {'ok' if mcap_ok else 'BAD':>6} {'ok' if rrd_ok else 'BAD':>6} "
                  f"{'-' if kept is None else ('yes' if kept else 'NO'):>12}")
            if not code_ok:
                print(f"    stderr: {err.decode(errors='replace').strip()[-2000:]}")
    print(f"{args.runs} kills: {n_mcap_ok} MCAP readable, {n_rrd_ok} RRD readable, "
          f"{destroyed} earlier recordings destroyed ({time.perf_counter() - started:.0f} s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
