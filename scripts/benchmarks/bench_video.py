"""Time the video output: the cost of a rendered frame, by part, and of a whole replay with --video.

Usage: python scripts/benchmarks/bench_video.py [--scenario PATH] [--size WxH] [--repeat N] [--no-cli]

1. Replays the scenario (default: the default replay, fig7_unreinforced) without recorders and
   keeps its frames: the simulation's own wall time [s].
2. Renders those frames: per frame, the wall and CPU time [ms] of the main pass (scene and
   mjr_render + readPixels), the moments' x-ray pass, the caption (Pillow) and the H.264
   encoding; the best of `--repeat` sweeps (the machine may be shared).
3. Unless --no-cli: the wall time [s] of `tentacle-sim replay` in a fresh process, with MCAP and
   Rerun only, and with --video and --snapshot added.

CPU time includes Mesa's rendering threads (software OpenGL runs on the CPU).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (scripts/benchmarks/ is two below)


def clock(fn, items) -> tuple[float, float]:
    """(wall, cpu) seconds per item of `fn` over `items`."""
    wall, cpu = time.perf_counter(), time.process_time()
    for item in items:
        fn(item)
    n = max(len(items), 1)
    return (time.perf_counter() - wall) / n, (time.process_time() - cpu) / n


def frames_of(scenario_path: str):
    from tentacle_sim.recorders.base import Recorder
    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.reader import load_scenario

    class Keep(Recorder):
        def __init__(self):
            self.info, self.frames = None, []

        def open(self, info):
            self.info = info

        def write(self, frame):
            self.frames.append(frame)

        def close(self):
            pass

    keep = Keep()
    scenario = load_scenario(scenario_path)
    start = time.perf_counter()
    run_replay(scenario, [keep])
    return keep.info, keep.frames, time.perf_counter() - start


def bench_parts(info, frames, size, repeat: int) -> dict[str, tuple[float, float]]:
    import av

    from tentacle_sim.recorders.frame_render import FrameRenderer, caption_lines

    renderer = FrameRenderer(info, *size)
    print(f"OpenGL backend: {renderer.backend}")
    image = renderer.render(frames[0])  # warm up (shaders, textures)

    def main_pass(frame):
        scene = renderer._renderer.update_scene(renderer._camera)
        renderer._add_geoms(scene, frame)
        return renderer._renderer.render()

    container = av.open(str(Path(tempfile.mkdtemp()) / "bench.mp4"), "w", format="mp4")
    stream = container.add_stream("libx264" if "libx264" in av.codecs_available else "mpeg4", rate=25,
                                  options={"crf": "20", "preset": "veryfast"})
    stream.width, stream.height, stream.pix_fmt = size[0], size[1], "yuv420p"
    stream.codec_context.max_b_frames = 0

    def encode(_frame):
        picture = av.VideoFrame.from_ndarray(image, format="rgb24").reformat(format="yuv420p")
        for packet in stream.encode(picture):
            container.mux(packet)

    parts = {
        "main pass": main_pass,
        "x-ray pass": lambda f: renderer._xray_moments(image.copy(), f),
        "caption": lambda f: renderer._draw_caption(image.copy(), caption_lines(info, f)),
        "encode": encode,
        "whole frame (render + encode)": lambda f: (renderer.render(f), encode(f)),
    }
    best = {}
    for _ in range(repeat):
        for name, fn in parts.items():
            t = clock(fn, frames)
            best[name] = min(best.get(name, t), t)
    for packet in stream.encode(None):
        container.mux(packet)
    container.close()
    renderer.close()
    return best


def bench_cli(scenario: str, size: str) -> dict[str, float]:
    out = Path(tempfile.mkdtemp())
    base = [sys.executable, "-m", "tentacle_sim.cli", "replay", scenario, "--quiet",
            "--mcap", str(out / "x.mcap"), "--rrd", str(out / "x.rrd")]
    runs = {"replay (MCAP + Rerun)": base,
            "replay --video": base + ["--video", str(out / "x.mp4"), "--video-size", size],
            "replay --video --snapshot": base + ["--video", str(out / "x.mp4"), "--snapshot", str(out / "x.png"),
                                                 "--video-size", size]}
    times = {}
    for name, cmd in runs.items():
        start = time.perf_counter()
        subprocess.run(cmd, check=True, cwd=ROOT)
        times[name] = time.perf_counter() - start
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml"))
    parser.add_argument("--size", default="640x480", help="WxH [pixels]")
    parser.add_argument("--repeat", type=int, default=2, help="sweeps over the frames; the best is shown")
    parser.add_argument("--no-cli", action="store_true", help="skip the whole-command timings")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))

    info, frames, sim_wall = frames_of(args.scenario)
    print(f"{Path(args.scenario).name}: {len(frames)} frames, replay without recorders {sim_wall:.2f} s")
    for name, (wall, cpu) in bench_parts(info, frames, size, args.repeat).items():
        print(f"  {name:32s} {1e3 * wall:7.1f} ms wall  {1e3 * cpu:7.1f} ms CPU per frame")
    if not args.no_cli:
        for name, wall in bench_cli(args.scenario, args.size).items():
            print(f"  {name:32s} {wall:7.2f} s wall (whole command)")


if __name__ == "__main__":
    main()
