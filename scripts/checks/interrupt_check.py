"""Interrupt a replay with SIGINT (or SIGTERM) mid-run and read its MCAP back to the last message.

    python scripts/checks/interrupt_check.py [--after SECONDS] [--signal INT|TERM]

Runs `tentacle-sim replay` on a 400 s version of fig9_twist_vs_field (several wall seconds),
sends the signal the given delay after the recording starts (its ``.partial`` file appears),
then reads the MCAP with the `mcap` reader and prints how many frames it holds and the last
one's log time. See scripts/checks/kill_check.py for SIGKILL and repeated, random kills.
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tentacle_sim.shipped import DESIGNS_DIR, SCENARIOS_DIR
from tentacle_sim.recorders.base import partial_path
from tentacle_sim.recorders.readback import read_mcap


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--after", type=float, default=1.0, help="seconds after the file appears")
    ap.add_argument("--signal", choices=("INT", "TERM"), default="INT", help="signal to send (default INT)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        text = (SCENARIOS_DIR / "fig9_twist_vs_field.toml").read_text()
        text = text.replace('design = "../designs/', f'design = "{DESIGNS_DIR}/').replace(
            "duration = 20.0", "duration = 400.0")
        scenario = Path(tmp) / "long.toml"
        scenario.write_text(text)
        mcap = Path(tmp) / "interrupted.mcap"
        proc = subprocess.Popen([sys.executable, "-m", "tentacle_sim.cli", "replay", str(scenario), "--quiet",
                                 "--mcap", str(mcap), "--no-rrd"], stderr=subprocess.PIPE, text=True)
        while not partial_path(mcap).exists():
            time.sleep(0.01)
        time.sleep(args.after)
        proc.send_signal(signal.Signals[f"SIG{args.signal}"])
        _, err = proc.communicate()
        content = read_mcap(mcap)
        frames = content.topics["/metrics"]
        print(f"exit code {proc.returncode}; stderr: {err.strip()}")
        print(f"MCAP read to the end: {len(frames)} of 4001 frames on /metrics, "
              f"{len(content.topics['/scene'])} on /scene, {len(content.topics['/tf'])} on /tf; "
              f"last log time {frames[-1][0] / 1e9:.2f} s; attachments {sorted(content.attachments)}")


if __name__ == "__main__":
    main()
