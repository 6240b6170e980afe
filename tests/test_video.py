"""Video and snapshot output: files that decode back, pictures that show the tentacle, bad input refused.

Rendering needs a headless OpenGL backend (EGL or OSMesa) and PyAV; tests that render skip, with
the reason, where either is missing.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.recorders.base import Frame, MagnetInfo, RecordingInfo, partial_path
from tentacle_sim.geometry.rotations import quat_multiply

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "models" / "scenarios"

NBODY = 10
BODY_LENGTH = 0.004  # [m]
RADIUS = 0.003  # [m]
DT = 0.04  # time between synthetic frames [s]
METRICS = ("magnet_1.twist_deg", "magnet_2.twist_deg", "tip.x")
W, H = 320, 240  # small pictures: fast tests


@pytest.fixture(scope="module")
def gl():
    """Skip unless PyAV is installed and a headless OpenGL context opens here."""
    pytest.importorskip("av", reason="PyAV is not installed (pip install \"tentacle_sim[video]\")")
    from tentacle_sim.errors import NotAvailableError
    from tentacle_sim.recorders.offscreen import open_gl_context

    try:
        _, context = open_gl_context(16, 16)
    except NotAvailableError as exc:
        pytest.skip(str(exc))
    context.free()


def make_info() -> RecordingInfo:
    """A 40 mm tentacle hanging from the origin along world -z (the default base pose), 2 magnets."""
    return RecordingInfo(
        name="synthetic",
        body_names=tuple(f"link_{i}" for i in range(NBODY)),
        body_radii=np.full(NBODY, RADIUS),
        body_lengths=np.full(NBODY, BODY_LENGTH),
        magnets=(MagnetInfo("magnet_1", 4, 0.0032, 0.0032, np.array([0.0, 0.0, BODY_LENGTH / 2])),
                 MagnetInfo("magnet_2", NBODY - 1, 0.0032, 0.0032, np.array([0.0, 0.0, BODY_LENGTH / 2]))),
        metric_names=METRICS,
    )


def make_frame(k: int, n: int, *, field: float | None = None) -> Frame:
    """Frame k of n: a planar arc bending towards world +x, its total bend growing from 0 to 90 deg.

    The field points along +x, growing from 0 to 20 mT (or `field` [T] throughout); magnet_1's
    moment lies along its tangent, magnet_2's along world +x.
    """
    bend = 0.5 * math.pi * k / max(n - 1, 1)
    positions, quats, tangents = [], [], []
    p = np.zeros(3)
    for i in range(NBODY):
        angle = i * bend / NBODY
        # the base pose (0, 1, 0, 0) (tangent world -z), then a turn by `angle` about world -y
        quats.append(quat_multiply([math.cos(angle / 2), 0.0, -math.sin(angle / 2), 0.0], [0.0, 1.0, 0.0, 0.0]))
        tangent = np.array([math.sin(angle), 0.0, -math.cos(angle)])
        positions.append(p.copy())
        tangents.append(tangent)
        p = p + BODY_LENGTH * tangent
    positions = np.array(positions)
    centres = np.array([positions[b] + 0.5 * BODY_LENGTH * tangents[b] for b in (4, NBODY - 1)])
    b = 0.02 * k / max(n - 1, 1) if field is None else field
    return Frame(
        time=round(k * DT, 9),
        body_positions=positions,
        body_quaternions=np.array(quats),
        centreline=np.concatenate([positions, [p]]),
        magnet_positions=centres,
        magnet_moments=np.array([0.03 * tangents[4], [0.03, 0.0, 0.0]]),
        field=np.array([b, 0.0, 0.0]),
        metrics=np.array([12.34, -150.0, float(p[0])]),
    )


def test_synthetic_frames_are_the_arc_they_claim():
    """The fixture's own geometry: each body's local z is the tangent that places the next body."""
    from tentacle_sim.geometry.rotations import quat_rotate

    frame = make_frame(5, 9)
    for i in range(NBODY - 1):
        axis = quat_rotate(frame.body_quaternions[i], [0.0, 0.0, 1.0])
        step = frame.body_positions[i + 1] - frame.body_positions[i]
        assert np.allclose(BODY_LENGTH * axis, step, atol=1e-12)


# -- colour classes of rendered pixels (the tentacle is orange, the field arrow blue, moments red) --

def orange(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r - b > 60) & (g - b > 20) & (r - g > 25)


def blue(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (b - r > 80) & (b - g > 40)


def red(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r - g > 90) & (r - b > 90)


def decode(path: Path):
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f for f in container.decode(stream)]
        rate = stream.average_rate
        codec = stream.codec_context.name
        pix_fmt = stream.codec_context.pix_fmt
    return frames, rate, codec, pix_fmt


def record(recorder, frames) -> None:
    recorder.open(make_info())
    try:
        for f in frames:
            recorder.write(f)
    finally:
        recorder.close()


# -- video -----------------------------------------------------------------------------------------

def test_video_decodes_back_one_frame_per_recorded_frame(gl, tmp_path):
    import av

    from tentacle_sim.recorders.video_recorder import VideoRecorder

    n = 9
    path = tmp_path / "run.mp4"
    video = VideoRecorder(path, size=(W, H))
    record(video, [make_frame(k, n) for k in range(n)])
    assert video.frame_count == n and not partial_path(path).exists()
    frames, rate, codec, pix_fmt = decode(path)
    assert len(frames) == n
    assert all((f.width, f.height) == (W, H) for f in frames)
    assert rate == 25  # 1 / DT: real time
    assert [f.pts * f.time_base for f in frames] == pytest.approx([k * DT for k in range(n)])
    assert codec == ("h264" if "libx264" in av.codecs_available else "mpeg4") and pix_fmt == "yuv420p"
    # the pictures follow the tentacle: bent towards +x, which the camera puts to the right
    first, last = (f.to_ndarray(format="rgb24") for f in (frames[0], frames[-1]))
    cols_first, cols_last = np.nonzero(orange(first))[1], np.nonzero(orange(last))[1]
    assert len(cols_first) > 200 and len(cols_last) > 200
    assert cols_last.max() > cols_first.max() + 0.08 * W  # the tip, 25 mm along +x at the end


def test_video_rate_given_and_a_run_of_one_frame(gl, tmp_path):
    from tentacle_sim.recorders.video_recorder import DEFAULT_FPS, VideoRecorder

    record(VideoRecorder(tmp_path / "ten.mp4", fps=10, size=(W, H)), [make_frame(k, 4) for k in range(4)])
    frames, rate, _, _ = decode(tmp_path / "ten.mp4")
    assert len(frames) == 4 and rate == 10
    record(VideoRecorder(tmp_path / "one.mp4", size=(W, H)), [make_frame(0, 4)])
    frames, rate, _, _ = decode(tmp_path / "one.mp4")
    assert len(frames) == 1 and rate == DEFAULT_FPS


def test_recorders_refuse_misuse(gl, tmp_path):
    from tentacle_sim.recorders.video_recorder import SnapshotRecorder, VideoRecorder

    for make in (lambda: VideoRecorder(tmp_path / "a.mp4", size=(W, H)),
                 lambda: SnapshotRecorder(tmp_path / "a.png", size=(W, H))):
        rec = make()
        with pytest.raises(RuntimeError, match="open"):
            rec.write(make_frame(0, 2))
        rec.open(make_info())
        with pytest.raises(RuntimeError, match="only once"):
            rec.open(make_info())
        bad = make_frame(0, 2)
        with pytest.raises(ValueError, match="frame.field must have shape"):
            rec.write(Frame(**{**vars(bad), "field": np.zeros(2)}))
        rec.close()
        rec.close()  # twice is safe
    video = VideoRecorder(tmp_path / "b.mp4", size=(W, H))
    video.open(make_info())
    video.write(make_frame(1, 3))
    with pytest.raises(ValueError, match="times must increase"):
        video.write(make_frame(1, 3))
    video.close()
    for bad in (dict(size=(641, 480)), dict(size=(8, 8)), dict(fps=0.0), dict(fps=float("nan"))):
        with pytest.raises(ValueError):
            VideoRecorder(tmp_path / "c.mp4", **bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.mp4"]  # no frame, no picture


# -- snapshot --------------------------------------------------------------------------------------

def snapshot(tmp_path, name: str, frames, time=None) -> tuple[np.ndarray, object]:
    from PIL import Image

    from tentacle_sim.recorders.video_recorder import SnapshotRecorder

    rec = SnapshotRecorder(tmp_path / name, time=time, size=(W, H))
    record(rec, frames)
    assert not partial_path(tmp_path / name).exists()
    with Image.open(tmp_path / name) as im:
        assert im.format == "PNG" and im.size == (W, H)
        return np.asarray(im.convert("RGB")), rec


def test_snapshot_shows_the_tentacle_and_the_arrows(gl, tmp_path):
    from tentacle_sim.recorders.frame_render import CAPTION_BAND, LEGEND_BAND

    image, _ = snapshot(tmp_path, "end.png", [make_frame(k, 5) for k in range(5)])
    tentacle = orange(image)
    assert tentacle.sum() > 300
    # the fixed camera frames the whole tentacle (bent 90 deg here) between caption and legend
    rows, cols = np.nonzero(tentacle)
    assert rows.min() > CAPTION_BAND * H and rows.max() < (1 - LEGEND_BAND) * H
    assert cols.min() > 0.05 * W and cols.max() < 0.95 * W
    assert rows.max() - rows.min() > 0.25 * H  # and is not lost in the distance
    legend = slice(round((1 - LEGEND_BAND) * H), H)
    assert blue(image[: legend.start]).sum() > 30  # the field arrow (20 mT)
    assert red(image[: legend.start]).sum() > 30  # the moment arrows
    # without field the blue arrow is gone: the blue pixels above were the arrow
    zero, _ = snapshot(tmp_path, "zero.png", [make_frame(4, 5, field=0.0)])
    assert blue(zero[: legend.start]).sum() == 0 and orange(zero).sum() > 300


def test_moments_inside_the_tentacle_show_through(gl, tmp_path, monkeypatch):
    """Both moments along a straight tentacle's axis, towards the clamp: inside it, so hidden but
    for the x-ray pass (above the legend, whose red swatch is not an arrow)."""
    from dataclasses import replace

    from tentacle_sim.recorders import frame_render

    straight = make_frame(0, 5, field=0.0)
    along = replace(straight, magnet_moments=np.array([[0.0, 0.0, 0.03], [0.0, 0.0, 0.03]]))
    above_legend = slice(0, round((1 - frame_render.LEGEND_BAND) * H))
    image, _ = snapshot(tmp_path, "xray.png", [along])
    assert red(image[above_legend]).sum() > 20
    monkeypatch.setattr(frame_render, "XRAY_WEIGHT", 0.0)
    hidden, _ = snapshot(tmp_path, "hidden.png", [along])
    assert red(hidden[above_legend]).sum() == 0


def magenta(image: np.ndarray) -> np.ndarray:
    """The contact-force arrows' colour (0.75, 0.1, 0.55)."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r - g > 80) & (b - g > 50)


def pink(image: np.ndarray) -> np.ndarray:
    """The translucent lumen wall over the floor and the sky: red above green = blue."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return (r - g > 10) & (r - g < 50) & (np.abs(g - b) < 8)


def test_lumen_wall_and_contacts_are_drawn(gl):
    """A translucent tube round the straight tentacle, and a 10 mN contact: a magenta arrow along
    its normal (a contact without force is not drawn); without a lumen, contacts draw nothing."""
    from dataclasses import replace

    import trimesh

    from tentacle_sim.recorders.base import LumenMesh
    from tentacle_sim.recorders.frame_render import LEGEND_BAND, FrameRenderer

    tube = trimesh.creation.cylinder(radius=0.006, segment=[[0.0, 0.0, 0.004], [0.0, 0.0, -0.045]], sections=32)
    info = make_info()
    with_lumen = replace(info, lumen_wall=LumenMesh(tube.vertices, tube.faces))
    straight = make_frame(0, 5, field=0.0)
    touching = replace(straight, contact_points=np.array([[RADIUS, 0.0, -0.03], [-RADIUS, 0.0, -0.01]]),
                       contact_normals=np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
                       contact_forces=np.array([0.01, 0.0]))
    unloaded = replace(touching, contact_forces=np.array([0.0, 0.0]))

    def render(recording, frame):
        renderer = FrameRenderer(recording, W, H)
        try:
            return renderer.render(frame)
        finally:
            renderer.close()

    above_legend = slice(0, round((1 - LEGEND_BAND) * H))
    plain = render(info, straight)
    wall = render(with_lumen, straight)
    assert pink(wall).sum() > pink(plain).sum() + 500
    assert orange(wall).sum() > 100  # the tentacle shows through the wall
    pushed = render(with_lumen, touching)
    assert magenta(pushed[above_legend]).sum() > 30 and magenta(wall[above_legend]).sum() == 0
    np.testing.assert_array_equal(render(with_lumen, unloaded), wall)
    np.testing.assert_array_equal(render(info, touching), plain)


def test_projection_matches_the_rendered_picture(gl):
    """`View.project` of the straight tentacle's two ends against where MuJoCo drew it."""
    from tentacle_sim.recorders.frame_render import FrameRenderer

    frame = make_frame(0, 5, field=0.0)
    renderer = FrameRenderer(make_info(), W, H)
    try:
        image = renderer.render(frame)
        base, tip = frame.centreline[0], frame.centreline[-1]
        cols, rows, depth = renderer.view.project(np.array([base, tip]), W, H)
    finally:
        renderer.close()
    assert np.all(depth > 0)
    r, c = np.nonzero(orange(image))
    radius_px = RADIUS / depth.min() * H / (2 * math.tan(math.radians(15.0)))  # how wide the tube is drawn
    assert r.max() == pytest.approx(rows[1] + radius_px, abs=0.5 * radius_px + 2)  # the tip's cap
    assert abs(np.median(c[r == r.max() - 2]) - cols[1]) < radius_px
    # the base is under the clamp block: the top of the orange is just below it
    assert rows[0] - 2 < r.min() < rows[0] + 2 * radius_px


def test_snapshot_keeps_the_frame_nearest_the_time(gl, tmp_path):
    frames = [make_frame(k, 5) for k in range(5)]  # t = 0, 0.04, ... 0.16 s
    _, rec = snapshot(tmp_path, "a.png", frames, time=0.09)
    assert rec.frame_time == pytest.approx(0.08)
    from dataclasses import replace

    exact = [replace(f, time=0.25 * k) for k, f in enumerate(frames)]  # times exact in binary
    _, rec = snapshot(tmp_path, "b.png", exact, time=0.375)  # halfway between two: the earlier
    assert rec.frame_time == 0.25
    _, rec = snapshot(tmp_path, "c.png", frames)
    assert rec.frame_time == pytest.approx(0.16)
    _, rec = snapshot(tmp_path, "d.png", frames, time=100.0)
    assert rec.frame_time == pytest.approx(0.16)


# -- what is drawn, without rendering ----------------------------------------------------------------

def test_pictures_draw_with_the_shared_style():
    """The video takes its colours from `style.STYLE`, the MCAP recorder's palette (magnets 0.6 grey,
    obstacles at opacity 0.5, the path (0.95, 0.8, 0.1)), and its sky and floor from `style.PALETTE`."""
    from tentacle_sim.recorders import frame_render
    from tentacle_sim.recorders.style import PALETTE, STYLE

    assert frame_render.TENTACLE_RGBA == STYLE.link.rgba == (0.85, 0.55, 0.35, 1.0)
    assert (frame_render.MOMENT_RGBA, frame_render.FIELD_RGBA) == (STYLE.moment.rgba, STYLE.field.rgba)
    assert STYLE.magnet.rgba == (0.6, 0.6, 0.65, 1.0) and STYLE.obstacle.rgba[3] == 0.5
    assert STYLE.path.rgba == (0.95, 0.8, 0.1, 1.0)
    xml = frame_render.scene_xml(W, H, np.zeros(3), -0.05, 0.04)
    assert 'rgb2="0.82 0.86 0.92"' in xml and PALETTE.sky_horizon[:3] == (0.82, 0.86, 0.92)


def test_caption_says_time_field_and_twist():
    from dataclasses import replace

    from tentacle_sim.recorders.frame_render import caption_lines

    frame = replace(make_frame(3, 5), time=0.12, field=np.array([0.012, 0.0, -0.016]))
    lines = caption_lines(make_info(), frame)
    assert "t =  0.120 s" in lines[0] and "|B| = 20.00 mT" in lines[0] and "synthetic" in lines[0]
    assert "magnet_1   +12.3\N{DEGREE SIGN}" in lines[1] and "magnet_2  -150.0\N{DEGREE SIGN}" in lines[1]
    frame = replace(frame, metrics=np.array([np.nan, 1.0, 0.0]))
    assert "magnet_1    n/a" in caption_lines(make_info(), frame)[1]
    no_twist = replace(make_info(), metric_names=("tip.x", "tip.y", "tip.z"))
    assert len(caption_lines(no_twist, frame)) == 1


def test_fitted_camera_sees_every_point_inside_the_window():
    """Pinhole projection computed here, from the camera's position and axes (MuJoCo's convention:
    azimuth about z from +x, elevation up from the horizontal)."""
    from tentacle_sim.recorders.framing import fit_view

    rng = np.random.default_rng(3)
    for aspect, top, bottom in ((4 / 3, 0.12, 0.06), (1.0, 0.0, 0.0), (16 / 9, 0.2, 0.0)):
        points = rng.normal(size=(50, 3)) * [0.02, 0.05, 0.03] + [0.1, -0.2, 0.3]
        view = fit_view(points, aspect, azimuth=125.0, elevation=-22.0, fovy_deg=30.0, fill=0.8,
                        top=top, bottom=bottom)
        az, el = math.radians(view.azimuth), math.radians(view.elevation)
        forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        right = np.array([math.sin(az), -math.cos(az), 0.0])
        up = np.cross(right, forward)
        rel = points - (view.lookat - view.distance * forward)
        depth = rel @ forward
        assert np.all(depth > 0)
        tan_half = math.tan(math.radians(15.0))
        x, y = rel @ right / depth / (aspect * tan_half), rel @ up / depth / tan_half  # in [-1, 1] on screen
        assert np.all(np.abs(x) <= 1) and np.all(y >= -1 + 2 * bottom) and np.all(y <= 1 - 2 * top)
        # tight: some point reaches most of the way to the window's edge
        half = 1 - top - bottom
        reach = max(np.max(np.abs(x)), np.max(np.abs(y - (bottom - top))) / half)
        assert 0.7 < reach < 0.9


# -- command line ------------------------------------------------------------------------------------

def shipped_text(name: str = "fig7_unreinforced", *edits: tuple[str, str]) -> str:
    """A shipped scenario's text with its design path made absolute (for copies in tmp_path)."""
    text = (SCENARIOS / f"{name}.toml").read_text()
    text = text.replace('design = "../designs/', f'design = "{ROOT}/models/designs/')
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    return text


def run_cli(*args, env=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "tentacle_sim.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=None if env is None else {**os.environ, **env})


@pytest.mark.parametrize("args,option,expected", [
    (["--video", "{tmp}/x.avi"], "--video", "ending in .mp4"),
    (["--snapshot", "{tmp}/x.jpg"], "--snapshot", "ending in .png"),
    (["--video", "{tmp}/s.mp4"], "--video", "not an input (the scenario file)"),  # a hard link of it
    (["--video", "{tmp}/a.mp4", "--mcap", "{tmp}/a.mp4"], "--video", "other than --mcap's"),
    (["--video", "{tmp}/missing/x.mp4"], "--video", "existing folder"),
    (["--snapshot", "{tmp}"], "--snapshot", "ending in .png"),
    (["--snapshot-time", "1"], "--snapshot-time", "with --snapshot"),
    (["--snapshot", "{tmp}/x.png", "--snapshot-time", "3.5"], "--snapshot-time", "[0, 3] s"),
    (["--snapshot", "{tmp}/x.png", "--snapshot-time", "nan"], "--snapshot-time", "[0, 3] s"),
    (["--video", "{tmp}/x.mp4", "--video-size", "641x480"], "--video-size", "even numbers"),
    (["--video", "{tmp}/x.mp4", "--video-size", "big"], "--video-size", "WIDTHxHEIGHT"),
    (["--snapshot", "{tmp}/x.png", "--video-size", "8000x8000"], "--video-size", "4096"),
])
def test_cli_refuses_bad_picture_options_before_running(tmp_path, capsys, args, option, expected):
    from tentacle_sim.cli import main

    scenario = tmp_path / "s.toml"
    scenario.write_text(shipped_text())
    (tmp_path / "s.mp4").hardlink_to(scenario)
    before = scenario.read_bytes()
    args = [a.format(tmp=tmp_path) for a in args]
    assert main(["replay", str(scenario), "--quiet", "--no-rrd", "--mcap", str(tmp_path / "out.mcap"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err and expected in err, err
    assert scenario.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.mp4", "s.toml"]  # nothing written


@pytest.mark.parametrize("edits,expected", [
    ((("duration = 3.0", "duration = 1000.0"),), "at most 20000 recorded frames for --video"),  # 25001 frames
    ((("timestep = 5e-3", "timestep = 5e-4"), ("record_interval = 0.04", "record_interval = 5e-4")),
     "at most 1000 frames per second"),  # 2000 per second
])
def test_cli_refuses_a_video_too_long_or_too_fast_before_running(tmp_path, capsys, edits, expected):
    from tentacle_sim.cli import main

    scenario = tmp_path / "s.toml"
    text = shipped_text("fig7_unreinforced", *edits)
    scenario.write_text(text[: text.index("[[expect]]")])
    assert main(["replay", str(scenario), "--quiet", "--no-mcap", "--no-rrd", "--video", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "simulation.record_interval" in err and expected in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_cli_without_pyav_says_how_to_install_it(tmp_path):
    code = ("import sys; sys.modules['av'] = None; from tentacle_sim.cli import main; "
            f"sys.exit(main(['replay', '--quiet', '--no-mcap', '--no-rrd', '--video', {str(tmp_path / 'x.mp4')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert 'pip install "tentacle_sim[video]"' in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_without_opengl_says_so_and_leaves_earlier_recordings(gl, tmp_path):
    """EGL told to find no driver (libglvnd's vendor list), OSMesa then not usable in the process."""
    old = tmp_path / "old.mcap"
    old.write_bytes(b"an earlier recording")
    proc = run_cli("replay", "--quiet", "--no-rrd", "--mcap", str(old), "--snapshot", str(tmp_path / "x.png"),
                   env={"MUJOCO_GL": "egl", "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "none.json")})
    if proc.returncode == 0:
        pytest.skip("this machine's EGL does not read libglvnd's vendor list: cannot make EGL fail")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "no headless OpenGL" in proc.stderr and "egl:" in proc.stderr and "Traceback" not in proc.stderr
    assert old.read_bytes() == b"an earlier recording"  # the picture failed before the MCAP was opened
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.mcap"]


def test_cli_short_replay_writes_a_video_and_a_snapshot(gl, tmp_path):
    from PIL import Image

    short = tmp_path / "short.toml"
    text = shipped_text("fig7_unreinforced", ("duration = 3.0", "duration = 0.2"))  # 6 frames
    short.write_text(text[: text.index("[[expect]]")])  # its expectations are about t = 3 s
    video, png = tmp_path / "short.mp4", tmp_path / "short.png"
    proc = run_cli("replay", str(short), "--quiet", "--no-mcap", "--no-rrd", "--video", str(video),
                   "--snapshot", str(png), "--snapshot-time", "0.1", "--video-size", "320x240")
    assert proc.returncode == 0, proc.stderr
    frames, rate, _, _ = decode(video)
    assert len(frames) == 6 and rate == 25 and (frames[0].width, frames[0].height) == (320, 240)
    with Image.open(png) as im:
        assert im.size == (320, 240) and orange(np.asarray(im.convert("RGB"))).sum() > 100


@pytest.mark.slow
def test_default_replay_video_and_snapshot(gl, tmp_path):
    """The issue's check: an MP4 of the default replay (fig7_unreinforced, 3 s) that decodes back, and a PNG."""
    from PIL import Image

    video, png = tmp_path / "default.mp4", tmp_path / "default.png"
    proc = run_cli("replay", "--quiet", "--no-mcap", "--no-rrd", "--video", str(video), "--snapshot", str(png))
    assert proc.returncode == 0, proc.stderr
    frames, rate, _, _ = decode(video)
    assert len(frames) == 76 and rate == 25  # 3 s at 0.04 s, both ends
    assert (frames[0].width, frames[0].height) == (640, 480)
    with Image.open(png) as im:
        image = np.asarray(im.convert("RGB"))
    assert image.shape == (480, 640, 3) and orange(image).sum() > 1000 and blue(image).sum() > 100


@pytest.mark.slow
@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_signal_mid_replay_leaves_a_readable_video(gl, tmp_path, signum, code):
    long_run = tmp_path / "long.toml"
    long_run.write_text(shipped_text("fig9_twist_vs_field", ("duration = 20.0", "duration = 400.0")))
    video = tmp_path / "interrupted.mp4"
    proc = subprocess.Popen([sys.executable, "-m", "tentacle_sim.cli", "replay", str(long_run), "--quiet",
                             "--no-mcap", "--no-rrd", "--video", str(video), "--video-size", "320x240"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not partial_path(video).exists():
        time.sleep(0.01)
    time.sleep(2.0)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert b"Traceback" not in err and not partial_path(video).exists()
    frames, rate, _, _ = decode(video)
    assert 0 < len(frames) < 4001 and rate == 10  # record_interval 0.1 s
    assert [f.pts * f.time_base for f in frames] == pytest.approx([0.1 * k for k in range(len(frames))])
