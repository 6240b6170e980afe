"""Time the recorders: 1000 frames of a 40-body tentacle with 2 magnets and 1 obstacle.

Usage: python scripts/benchmarks/bench_recorders.py [--frames N] [--bodies N] [--out DIR]

Prints, per recorder, the wall time of open + write + close [s], the per-frame cost [ms], the
file size [bytes] and bytes per frame. Synthetic frames are built before the clock starts.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from tentacle_sim.chain.obstacles import Obstacle
from tentacle_sim.recorders import Frame, MagnetInfo, McapRecorder, RecordingInfo, RerunRecorder

METRICS = ("bend_magnet_1", "twist_magnet_1", "bend_magnet_2", "twist_magnet_2", "field_norm", "real_time_factor")


def make_case(nframes: int, nbody: int, length: float = 0.04, radius: float = 0.003):
    """A tentacle bending in a plane from straight to 90 deg over the run."""
    seg = length / nbody
    info = RecordingInfo(
        name="bench",
        body_names=tuple(f"link_{i}" for i in range(nbody)),
        body_radii=np.full(nbody, radius),
        body_lengths=np.full(nbody, seg),
        magnets=(
            MagnetInfo("magnet_1", nbody // 2 - 1, 0.0032, 0.0032, np.array([0, 0, seg / 2])),
            MagnetInfo("magnet_2", nbody - 1, 0.0032, 0.0032, np.array([0, 0, seg / 2])),
        ),
        obstacles=(Obstacle("box", np.array([0.02, 0, -0.03]), np.array([1.0, 0, 0, 0]), np.array([0.005, 0.01, 0.01]), "wall"),),
        desired_path=np.stack([np.zeros(20), np.zeros(20), -np.linspace(0, length, 20)], axis=1),
        metric_names=METRICS,
        attachments={"scenario.toml": b'name = "bench"\n'},
    )
    frames = []
    idx = np.arange(nbody)
    for k in range(nframes):
        bend = 0.5 * math.pi * k / max(nframes - 1, 1)
        angles = idx * bend / nbody
        tangents = np.stack([-np.sin(angles), np.zeros(nbody), -np.cos(angles)], axis=1)
        ends = np.cumsum(seg * tangents, axis=0)
        centreline = np.vstack([np.zeros(3), ends])
        pos = centreline[:-1]
        quats = np.stack([np.zeros(nbody), np.cos(angles / 2), np.zeros(nbody), -np.sin(angles / 2)], axis=1)
        mpos = pos[[nbody // 2 - 1, nbody - 1]]
        field = np.array([0.0, 0.0, -0.02 * k / nframes])
        frames.append(
            Frame(k * 1e-3, pos, quats, centreline, mpos, np.array([[0.0298, 0, 0], [0, 0, -0.0298]]), field,
                  np.array([bend / 2, 0.0, bend, 0.0, -field[2], 5.0]))
        )
    return info, frames


def bench(recorder, info, frames) -> float:
    t0 = time.perf_counter()
    recorder.open(info)
    try:
        for f in frames:
            recorder.write(f)
    finally:
        recorder.close()
    return time.perf_counter() - t0


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--bodies", type=int, default=40)
    parser.add_argument("--out", type=Path, default=None, help="keep the files in this folder")
    args = parser.parse_args(argv)
    import rerun  # noqa: F401  (import cost is not the recorder's per-run cost)

    info, frames = make_case(args.frames, args.bodies)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        print(f"{args.frames} frames, {args.bodies} bodies")
        print(f"{'recorder':<10} {'time [s]':>9} {'per frame [ms]':>15} {'bytes':>10} {'bytes/frame':>12}")
        for name, make, ext in (("mcap", McapRecorder, "mcap"), ("rerun", RerunRecorder, "rrd")):
            path = out / f"bench.{ext}"
            seconds = bench(make(path), info, frames)
            size = path.stat().st_size
            print(f"{name:<10} {seconds:>9.3f} {1e3 * seconds / args.frames:>15.3f} {size:>10d} {size / args.frames:>12.0f}")


if __name__ == "__main__":
    main()
