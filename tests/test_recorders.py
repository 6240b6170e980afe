"""Recorders: what a recording holds when read back (MCAP and Rerun)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim import __version__
from tentacle_sim.chain.obstacles import Obstacle
from tentacle_sim.recorders.base import Frame, MagnetInfo, RecordingInfo

NBODY = 8
BODY_LENGTH = 0.005  # [m]
RADIUS = 0.003  # [m]
METRICS = ("bend_magnet_1", "twist_magnet_1", "bend_magnet_2", "twist_magnet_2", "field_norm")
ATTACHMENTS = {"scenario.toml": b'name = "synthetic"\n[field]\nB = [0.0, 0.02, 0.0]\n', "design.toml": b"\x00\x01binary\xff"}


def make_info(*, attachments=ATTACHMENTS, desired_path=True) -> RecordingInfo:
    """A straight 8-body tentacle hanging from the origin along world -z, 2 magnets, 1 box."""
    return RecordingInfo(
        name="synthetic",
        body_names=tuple(f"link_{i}" for i in range(NBODY)),
        body_radii=np.full(NBODY, RADIUS),
        body_lengths=np.full(NBODY, BODY_LENGTH),
        magnets=(
            MagnetInfo("magnet_1", 3, 0.0032, 0.0032, np.array([0.0, 0.0, BODY_LENGTH / 2])),
            MagnetInfo("magnet_2", NBODY - 1, 0.0032, 0.0032, np.array([0.0, 0.0, BODY_LENGTH / 2])),
        ),
        obstacles=(Obstacle("box", np.array([0.02, 0.0, -0.03]), np.array([1.0, 0, 0, 0]), np.array([0.005, 0.01, 0.01]), "wall"),),
        desired_path=np.stack([np.zeros(5), np.zeros(5), -np.linspace(0, 0.04, 5)], axis=1) if desired_path else None,
        metric_names=METRICS,
        attachments=dict(attachments),
    )


def make_frame(k: int, n: int, dt: float = 0.01) -> Frame:
    """Frame k of n: a planar arc whose total bend grows linearly from 0 to 90 deg about world y."""
    bend = 0.5 * math.pi * k / max(n - 1, 1)
    kappa_len = bend / NBODY  # rotation per body
    positions, quats = [], []
    p = np.zeros(3)
    # Base pose: 180 deg about x, tangent = world -z. Bending rotates about world y.
    for i in range(NBODY):
        angle = i * kappa_len
        positions.append(p.copy())
        q_bend = np.array([math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0])
        w1, x1, y1, z1 = q_bend
        # q = q_bend * q_base, q_base = (0, 1, 0, 0)
        quats.append(np.array([-x1, w1, z1, -y1]))
        tangent = np.array([-math.sin(angle), 0.0, -math.cos(angle)])
        p = p + BODY_LENGTH * tangent
    positions = np.array(positions)
    centreline = np.vstack([positions, p])
    mpos = positions[[3, NBODY - 1]] + 0.5 * BODY_LENGTH * np.array([[-math.sin(3 * kappa_len), 0, -math.cos(3 * kappa_len)], [-math.sin((NBODY - 1) * kappa_len), 0, -math.cos((NBODY - 1) * kappa_len)]])
    moments = np.array([[0.0298, 0.0, 0.0], [0.0, 0.0, -0.0298]])
    field = np.array([0.0, 0.0, -0.02 * k / max(n - 1, 1)])
    metrics = np.array([3 * kappa_len, 0.01 * k, bend, -0.02 * k, np.linalg.norm(field)])
    return Frame(k * dt, positions, np.array(quats), centreline, mpos, moments, field, metrics)


def _quat_rotate(q, v):
    """Rotate v by the unit quaternion q = (w, x, y, z) (independent of the recorders' helpers)."""
    w, x, y, z = q
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return R @ np.asarray(v, dtype=float)


def _record(recorder, n: int, info: RecordingInfo | None = None) -> list[Frame]:
    frames = [make_frame(k, n) for k in range(n)]
    recorder.open(info or make_info())
    try:
        for f in frames:
            recorder.write(f)
    finally:
        recorder.close()
    return frames


# ---------------------------------------------------------------------------------------- MCAP


N = 25


@pytest.fixture(scope="module")
def mcap_run(tmp_path_factory):
    from tentacle_sim.recorders import McapRecorder, read_mcap

    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    frames = _record(McapRecorder(path), N)
    return path, frames, read_mcap(path)


def test_mcap_topics_schemas_and_log_times(mcap_run):
    _, frames, contents = mcap_run
    assert contents.schemas == {
        "/tf": "foxglove.FrameTransforms",
        "/scene": "foxglove.SceneUpdate",
        "/metrics": "tentacle_sim.Metrics",
    }
    expected_ns = [int(round(f.time * 1e9)) for f in frames]
    for topic in ("/tf", "/scene", "/metrics"):
        assert len(contents.topics[topic]) == N
        assert [t for t, _ in contents.topics[topic]] == expected_ns
    assert expected_ns[1] == 10_000_000  # 0.01 s, epoch 0


def test_mcap_metrics_last_values(mcap_run):
    _, frames, contents = mcap_run
    _, last = contents.topics["/metrics"][-1]
    assert last["time"] == frames[-1].time
    for name, value in zip(METRICS, frames[-1].metrics):
        assert last[name] == value
    assert last["field"]["z"] == pytest.approx(-0.02)
    assert last["field"]["magnitude"] == pytest.approx(0.02)


def test_mcap_attachments_and_metadata(mcap_run):
    _, _, contents = mcap_run
    assert {name: data for name, (_, data) in contents.attachments.items()} == ATTACHMENTS
    assert contents.attachments["scenario.toml"][0] == "application/toml"
    meta = contents.metadata["tentacle_sim"]
    assert meta["scenario"] == "synthetic"
    assert meta["tentacle_sim_version"] == __version__


def test_mcap_scene_entities(mcap_run):
    _, frames, contents = mcap_run
    _, scene = contents.topics["/scene"][-1]
    ids = [e.id for e in scene.entities]
    assert sorted(ids) == sorted(
        ["tentacle", "magnet_1", "magnet_1/moment", "magnet_2", "magnet_2/moment", "field", "obstacle/wall", "desired_path"]
    )
    by_id = {e.id: e for e in scene.entities}
    line = by_id["tentacle"].lines[0]
    assert line.thickness == pytest.approx(2 * RADIUS)
    points = np.array([[p.x, p.y, p.z] for p in line.points])
    np.testing.assert_allclose(points, frames[-1].centreline)
    cube = by_id["obstacle/wall"].cubes[0]
    assert (cube.size.x, cube.size.y, cube.size.z) == pytest.approx((0.01, 0.02, 0.02))
    assert len(by_id["desired_path"].lines[0].points) == 5
    # Arrows point along their pose's +x: moment 1 is +x, moment 2 is -z, the last field is -z.
    for entity_id, direction in (("magnet_1/moment", [1, 0, 0]), ("magnet_2/moment", [0, 0, -1]), ("field", [0, 0, -1])):
        o = by_id[entity_id].arrows[0].pose.orientation
        np.testing.assert_allclose(_quat_rotate([o.w, o.x, o.y, o.z], [1, 0, 0]), direction, atol=1e-12)
    cyl = by_id["magnet_2"].cylinders[0]
    np.testing.assert_allclose([cyl.pose.position.x, cyl.pose.position.y, cyl.pose.position.z], frames[-1].magnet_positions[1])


def test_mcap_draws_with_the_style_table(mcap_run):
    """Every colour and size MCAP writes comes from `style.STYLE` (the canonical values)."""
    from tentacle_sim.recorders.style import STYLE

    _, _, contents = mcap_run
    _, scene = contents.topics["/scene"][-1]
    by_id = {e.id: e for e in scene.entities}

    def rgba(c):
        return (c.r, c.g, c.b, c.a)

    thickness = 2 * RADIUS
    assert rgba(by_id["tentacle"].lines[0].color) == STYLE.tentacle.rgba == (0.85, 0.55, 0.35, 1.0)
    assert rgba(by_id["magnet_1"].cylinders[0].color) == STYLE.magnet.rgba == (0.6, 0.6, 0.65, 1.0)
    assert rgba(by_id["obstacle/wall"].cubes[0].color) == STYLE.obstacle.rgba == (0.5, 0.8, 0.5, 0.5)
    path = by_id["desired_path"].lines[0]
    assert rgba(path.color) == STYLE.path.rgba and path.thickness == pytest.approx(STYLE.path.width * thickness)
    for entity_id, style in (("magnet_1/moment", STYLE.moment), ("field", STYLE.field)):
        arrow = by_id[entity_id].arrows[0]
        assert rgba(arrow.color) == style.rgba
        assert arrow.shaft_diameter == pytest.approx(style.shaft_diameter * thickness)
        assert arrow.head_diameter == pytest.approx(style.head_diameter * thickness)
    moment = by_id["magnet_1/moment"].arrows[0]
    length = NBODY * BODY_LENGTH
    assert moment.shaft_length + moment.head_length == pytest.approx(STYLE.moment_length * length)


def test_style_table():
    import dataclasses

    from tentacle_sim.recorders.style import PALETTE, STYLE, drawn_scales, rgba8

    with pytest.raises(dataclasses.FrozenInstanceError):
        STYLE.magnet = STYLE.moment  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        PALETTE.magnet = (0.0, 0.0, 0.0, 1.0)  # type: ignore[misc]
    assert rgba8((0.1, 0.5, 0.9, 1.0)) == (26, 128, 230, 255)  # halves round up
    assert rgba8(STYLE.magnet.rgba) == (153, 153, 166, 255)
    # a lumen wall and its contacts (drawn with a lumen), external magnets as boxes (a coming feature)
    assert STYLE.lumen_wall.rgba == (0.85, 0.55, 0.55, 0.25)
    assert STYLE.contact.rgba[0] > 0.9 and STYLE.contact.diameter > 0
    assert STYLE.contact_force_scale.per_unit(0.05) == pytest.approx(2.5)  # [m/N]: 10 mN, half of 50 mm
    assert len(STYLE.epm.size) == 3 and len(STYLE.epm.rgba) == 4
    for colour in vars(PALETTE).values():
        assert len(colour) == 4 and all(0.0 <= c <= 1.0 for c in colour)
    info = make_info()
    length = NBODY * BODY_LENGTH
    scales = drawn_scales(info)
    assert scales.thickness == pytest.approx(2 * RADIUS)
    assert scales.moment_length == pytest.approx(0.25 * length)
    assert scales.external_moment_length == pytest.approx(0.5 * length)
    assert scales.field_scale == pytest.approx(0.5 * length / 0.02)  # half a length per 20 mT
    np.testing.assert_allclose(scales.field_anchor, [0.4 * length, 0.0, 0.0])
    given = drawn_scales(info, moment_arrow_length=0.01, field_arrow_scale=2.0, field_anchor=[0.0, 1.0, 0.0])
    assert (given.moment_length, given.external_moment_length, given.field_scale) == (0.01, 0.02, 2.0)
    np.testing.assert_array_equal(given.field_anchor, [0.0, 1.0, 0.0])


def test_recorders_write_no_colour_of_their_own():
    """Colours are written once, in style.py: no other recorder module spells out an RGB(A) literal."""
    import re

    from tentacle_sim import recorders

    folder = Path(recorders.__file__).parent
    number = r"\s*\d*\.?\d+\s*"
    literal = re.compile(
        rf"(COLOU?R|RGBA?)\w*\s*=\s*[(\[]{number},"  # a named colour constant
        rf"|Color\(\s*r\s*=\s*\d"  # a Foxglove colour
        rf"|(fill|colou?rs?|rgba)\s*=\s*\[?[(\[]{number},"  # a colour argument
        r"|rgb\d?=\"[\d. ]+\"",  # MJCF
        re.IGNORECASE)
    found = {path.name: [m.group(0) for m in literal.finditer(path.read_text())]
             for path in folder.glob("*.py") if path.name != "style.py"}
    assert {name: hits for name, hits in found.items() if hits} == {}


def test_mcap_transforms_straight_tentacle(mcap_run):
    """Frame 0 is straight along the base's +z: body i sits at (0, 0, i*L) in the base frame."""
    _, _, contents = mcap_run
    _, tf = contents.topics["/tf"][0]
    assert tf.transforms[0].parent_frame_id == "world" and tf.transforms[0].child_frame_id == "base"
    bodies = tf.transforms[1:]
    assert [t.child_frame_id for t in bodies] == [f"link_{i}" for i in range(NBODY)]
    for i, t in enumerate(bodies):
        assert t.parent_frame_id == "base"
        np.testing.assert_allclose([t.translation.x, t.translation.y, t.translation.z], [0, 0, i * BODY_LENGTH], atol=1e-15)
        np.testing.assert_allclose(abs(t.rotation.w), 1.0)


def test_mcap_summary_has_no_empty_groups(mcap_run):
    from mcap.records import SummaryOffset
    from mcap.stream_reader import StreamReader

    path, _, _ = mcap_run
    with open(path, "rb") as f:
        offsets = [r for r in StreamReader(f).records if isinstance(r, SummaryOffset)]
    assert offsets and all(o.group_length > 0 for o in offsets)


def test_mcap_identical_inputs_identical_bytes(tmp_path):
    from tentacle_sim.recorders import McapRecorder

    _record(McapRecorder(tmp_path / "a.mcap"), 10)
    _record(McapRecorder(tmp_path / "b.mcap"), 10)
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_mcap_valid_after_exception_mid_run(tmp_path):
    from tentacle_sim.recorders import McapRecorder, read_mcap

    path = tmp_path / "crash.mcap"
    recorder = McapRecorder(path, chunk_size=4096)
    with pytest.raises(RuntimeError, match="diverged"):
        recorder.open(make_info())
        try:
            for k in range(30):
                if k == 17:
                    raise RuntimeError("diverged")
                recorder.write(make_frame(k, 30))
        finally:
            recorder.close()
    recorder.close()  # idempotent
    contents = read_mcap(path)
    assert all(len(contents.topics[t]) == 17 for t in ("/tf", "/scene", "/metrics"))
    assert contents.topics["/metrics"][-1][0] == int(round(16 * 0.01 * 1e9))


def test_mcap_zero_frames_and_no_attachments(tmp_path):
    from tentacle_sim.recorders import McapRecorder, read_mcap

    path = tmp_path / "empty.mcap"
    recorder = McapRecorder(path)
    recorder.open(make_info(attachments={}, desired_path=False))
    recorder.close()
    contents = read_mcap(path)
    assert contents.topics == {} and contents.attachments == {}
    assert contents.metadata["tentacle_sim"]["scenario"] == "synthetic"


def test_mcap_bad_input_names_the_field(tmp_path):
    from tentacle_sim.recorders import McapRecorder

    recorder = McapRecorder(tmp_path / "bad.mcap")
    with pytest.raises(RuntimeError, match="open"):
        recorder.write(make_frame(0, 2))
    recorder.open(make_info())
    good = make_frame(0, 2)
    bad = Frame(good.time, good.body_positions[:-1], good.body_quaternions, good.centreline,
                good.magnet_positions, good.magnet_moments, good.field, good.metrics)
    with pytest.raises(ValueError, match=r"frame.body_positions must have shape \(8, 3\), found \(7, 3\)"):
        recorder.write(bad)
    recorder.close()
    with pytest.raises(ValueError, match="compression"):
        McapRecorder(tmp_path / "x.mcap", compression="gzip")


_CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_recorders import make_frame, make_info
    from tentacle_sim.recorders import McapRecorder
    {setup}

    recorder = McapRecorder({path!r}, chunk_size=2048)
    written = 0
    try:
        recorder.open(make_info())
        while True:
            recorder.write(make_frame(written, 1000))
            written += 1
            if written == 40:
                print("ready", flush=True)
            {tail}
    except KeyboardInterrupt:
        pass
    finally:
        {close}
        print("written", recorder.frame_count, flush=True)
    """
)


def _child_env():
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _child_code(path, *, tail="pass", close="recorder.close()", setup="") -> str:
    return _CHILD.format(tests=str(Path(__file__).parent), path=str(path), tail=tail, close=close, setup=setup)


def _interrupt_child(code: str, signum: int) -> str:
    """Run `code`, send `signum` once it prints "ready", return the rest of its stdout."""
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=_child_env())
    try:
        assert child.stdout.readline().strip() == "ready"
        child.send_signal(signum)
        out, _ = child.communicate(timeout=20)
    finally:
        if child.poll() is None:
            child.kill()
    return out


@pytest.mark.parametrize("signum,setup", [
    (signal.SIGINT, ""),
    (signal.SIGTERM, "import signal; from tentacle_sim.runs.signals import stop_on; "
                     "routed = stop_on([signal.SIGTERM]); routed.__enter__()"),
], ids=["SIGINT", "SIGTERM"])
def test_mcap_readable_after_sigint(tmp_path, signum, setup):
    from tentacle_sim.recorders import read_mcap

    path = tmp_path / "sigint.mcap"
    # No pause between frames: the interrupt usually lands inside write(), the worst case.
    out = _interrupt_child(_child_code(path, setup=setup), signum)
    written = int(out.split()[-1])
    assert written >= 40
    contents = read_mcap(path)
    assert len(contents.topics["/metrics"]) == written
    assert contents.topics["/metrics"][-1][0] == int(round((written - 1) * 0.01 * 1e9))


def test_mcap_closed_at_exit_when_caller_forgets(tmp_path):
    from tentacle_sim.recorders import read_mcap

    path = tmp_path / "atexit.mcap"
    code = _child_code(path, tail="if written == 60: break", close="pass")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=20, env=_child_env())
    assert len(read_mcap(path).topics["/scene"]) == 60


def test_mcap_passes_rerun_mcap_check(mcap_run):
    rerun_cli = Path(sys.executable).with_name("rerun")
    if not rerun_cli.exists():
        pytest.skip("rerun CLI not installed")
    path, _, _ = mcap_run
    result = subprocess.run([str(rerun_cli), "mcap", "check", str(path)], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stdout + result.stderr


# ---------------------------------------------------------------------------------------- Rerun


@pytest.fixture(scope="module")
def rrd_run(tmp_path_factory):
    from tentacle_sim.recorders import RerunRecorder, read_rrd

    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    frames = _record(RerunRecorder(path), N)
    return path, frames, read_rrd(path)


def test_rrd_entities_and_rows(rrd_run):
    _, _, contents = rrd_run
    assert contents.application_id == "tentacle_sim"
    assert contents.blueprint_count == 1
    temporal = ["/world/tentacle/bodies", "/world/tentacle/centreline", "/world/magnets", "/world/magnets/moments",
                "/world/field", "/field/magnitude", "/field/x", "/field/y", "/field/z"]
    temporal += [f"/metrics/{m}" for m in METRICS]
    for entity in temporal:
        assert contents.entity_rows[entity] == N, entity
        assert contents.timelines[entity] == ["sim_time"], entity
    for entity in ("/world/obstacles/wall", "/world/desired_path", "/world"):
        assert entity in contents.static_entities
    assert "Capsules3D:translations" in contents.entity_components["/world/tentacle/bodies"]
    # coloured from the style table (the bodies were left to Rerun's own colours before)
    assert "Capsules3D:colors" in contents.entity_components["/world/tentacle/bodies"]
    assert "LineStrips3D:colors" in contents.entity_components["/world/tentacle/centreline"]
    assert "Arrows3D:vectors" in contents.entity_components["/world/magnets/moments"]
    assert "Boxes3D:half_sizes" in contents.entity_components["/world/obstacles/wall"]


def test_rrd_scalar_values(rrd_run):
    _, frames, contents = rrd_run
    for j, name in enumerate(METRICS):
        values = contents.scalars[f"/metrics/{name}"]
        np.testing.assert_array_equal(values, [f.metrics[j] for f in frames])
    assert contents.scalars["/field/magnitude"][-1] == pytest.approx(0.02)


def test_rrd_verify(rrd_run):
    rerun_cli = Path(sys.executable).with_name("rerun")
    if not rerun_cli.exists():
        pytest.skip("rerun CLI not installed")
    path, _, _ = rrd_run
    result = subprocess.run([str(rerun_cli), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stdout + result.stderr


def test_rrd_valid_after_exception_mid_run(tmp_path):
    from tentacle_sim.recorders import RerunRecorder, read_rrd

    path = tmp_path / "crash.rrd"
    recorder = RerunRecorder(path)
    with pytest.raises(RuntimeError, match="diverged"):
        recorder.open(make_info())
        try:
            for k in range(30):
                if k == 12:
                    raise RuntimeError("diverged")
                recorder.write(make_frame(k, 30))
        finally:
            recorder.close()
    recorder.close()
    contents = read_rrd(path)
    assert contents.entity_rows["/world/tentacle/bodies"] == 12
    assert contents.entity_rows["/metrics/bend_magnet_2"] == 12


def _assert_metrics_match_schema(path) -> None:
    """Every /metrics message of `path` against its JSON schema: an object whose keys the schema
    names, each a number where the schema says number (no null, no NaN), nested ``field`` too."""
    import json

    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        schemas = {c.topic: reader.get_summary().schemas[c.schema_id]
                   for c in reader.get_summary().channels.values()}
        schema = json.loads(schemas["/metrics"].data)
        messages = [json.loads(m.data) for _, c, m in reader.iter_messages() if c.topic == "/metrics"]
    assert messages

    def check(value, spec, where):
        if spec["type"] == "object":
            assert isinstance(value, dict), where
            assert set(value) <= set(spec["properties"]), (where, set(value) - set(spec["properties"]))
            assert set(spec.get("required", ())) <= set(value), where
            for key, v in value.items():
                check(v, spec["properties"][key], f"{where}.{key}")
        else:
            assert spec["type"] == "number", where
            assert isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value), \
                (where, value)

    for message in messages:
        check(message, schema, "/metrics")


def test_capsule_and_plane_obstacles_and_non_finite_metric(tmp_path):
    from tentacle_sim.recorders import McapRecorder, RerunRecorder, read_mcap, read_rrd

    base = make_info()
    obstacles = (
        Obstacle("capsule", np.array([0.0, 0.02, -0.02]), np.array([1.0, 0, 0, 0]), np.array([0.002, 0.01]), "post"),
        Obstacle("plane", np.array([0.0, 0.0, -0.05]), np.array([1.0, 0, 0, 0]), np.array([0.05, 0.05]), "floor"),
    )
    info = RecordingInfo(**{**base.__dict__, "obstacles": obstacles})
    frame = make_frame(3, 5)
    frame = Frame(**{**frame.__dict__, "metrics": np.array([np.nan, 0.0, np.inf, 1.0, 2.0])})
    for recorder in (McapRecorder(tmp_path / "o.mcap"), RerunRecorder(tmp_path / "o.rrd")):
        recorder.open(info)
        try:
            recorder.write(frame)
        finally:
            recorder.close()
    _, scene = read_mcap(tmp_path / "o.mcap").topics["/scene"][0]
    by_id = {e.id: e for e in scene.entities}
    post = by_id["obstacle/post"]
    assert post.cylinders[0].size.z == pytest.approx(0.02) and len(post.spheres) == 2
    assert sorted(s.pose.position.z for s in post.spheres) == pytest.approx([-0.03, -0.01])
    assert by_id["obstacle/floor"].cubes[0].size.x == pytest.approx(0.1)
    _, metrics = read_mcap(tmp_path / "o.mcap").topics["/metrics"][0]
    # undefined metrics are left out of the frame (the schema says number, never null)
    assert "bend_magnet_1" not in metrics and "bend_magnet_2" not in metrics
    assert metrics["twist_magnet_1"] == 0.0 and metrics["field_norm"] == 2.0
    _assert_metrics_match_schema(tmp_path / "o.mcap")
    rrd = read_rrd(tmp_path / "o.rrd")
    assert {"/world/obstacles/post", "/world/obstacles/floor"} <= rrd.static_entities
    assert "Capsules3D:lengths" in rrd.entity_components["/world/obstacles/post"]


def test_rrd_closed_at_exit_when_caller_forgets(tmp_path):
    from tentacle_sim.recorders import read_rrd

    path = tmp_path / "atexit.rrd"
    code = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_recorders import make_frame, make_info
        from tentacle_sim.recorders import RerunRecorder

        recorder = RerunRecorder({str(path)!r})
        recorder.open(make_info())
        for k in range(15):
            recorder.write(make_frame(k, 15))
        """
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=30, env=_child_env())
    assert read_rrd(path).entity_rows["/world/tentacle/centreline"] == 15


# ------------------------------------------------------------------ partial files, signals, threads


def _recorders(tmp_path, **rerun_kw):
    from tentacle_sim.recorders import McapRecorder, RerunRecorder

    return [McapRecorder(tmp_path / "run.mcap", chunk_size=2048), RerunRecorder(tmp_path / "run.rrd", **rerun_kw)]


def _wait_for(condition, timeout: float = 20.0):
    import time

    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def test_recording_replaces_the_earlier_one_only_when_closed(tmp_path):
    from tentacle_sim.recorders import mcap_log_times, partial_path, read_mcap, read_rrd

    for recorder in _recorders(tmp_path):
        recorder.path.write_bytes(b"earlier recording")
        recorder.open(make_info())
        for k in range(30):
            recorder.write(make_frame(k, 30))
        assert recorder.path.read_bytes() == b"earlier recording"
        assert partial_path(recorder.path).exists()
        recorder.close()
        assert not partial_path(recorder.path).exists()
    assert len(read_mcap(tmp_path / "run.mcap").topics["/metrics"]) == 30
    assert len(mcap_log_times(tmp_path / "run.mcap")["/metrics"]) == 30
    assert read_rrd(tmp_path / "run.rrd").entity_rows["/world/field"] == 30
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap", "run.rrd"]


def test_refused_open_creates_no_file(tmp_path):
    from tentacle_sim.recorders import partial_path

    bad = RecordingInfo(**{**make_info().__dict__, "obstacles": (
        Obstacle("cone", np.zeros(3), np.array([1.0, 0, 0, 0]), np.ones(3), "bad"),)})
    for recorder in _recorders(tmp_path):
        with pytest.raises(ValueError, match="kind"):
            recorder.open(bad)
        recorder.close()
        assert not recorder.path.exists() and not partial_path(recorder.path).exists()


def test_rrd_is_streamed_in_batches(tmp_path):
    from tentacle_sim.recorders import RerunRecorder, partial_path, read_rrd

    recorder = RerunRecorder(tmp_path / "run.rrd", batch_frames=10, batch_seconds=1e6)
    recorder.open(make_info())
    for k in range(25):
        recorder.write(make_frame(k, 25))

    def rows():
        try:
            return read_rrd(partial_path(recorder.path)).entity_rows.get("/metrics/bend_magnet_1", 0)
        except Exception:  # noqa: BLE001  (the file may be mid-write)
            return -1

    with pytest.warns(Warning, match="footer"):
        _wait_for(lambda: rows() == 20)  # two batches on disk, the third still buffered
    recorder.close()
    assert read_rrd(recorder.path).entity_rows["/metrics/bend_magnet_1"] == 25
    with pytest.raises(ValueError, match="batch_frames"):
        RerunRecorder(tmp_path / "x.rrd", batch_frames=0)


def test_rrd_batches_do_not_change_the_values(tmp_path):
    import dataclasses

    from tentacle_sim.recorders import RerunRecorder, read_rrd

    frames = [dataclasses.replace(make_frame(k, 40), wall_time=0.003 * k + 0.0001 * k * k) for k in range(40)]
    contents = []
    for name, batch in (("one.rrd", 1000), ("many.rrd", 3)):
        recorder = RerunRecorder(tmp_path / name, batch_frames=batch)
        recorder.open(make_info())
        for f in frames:
            recorder.write(f)
        recorder.close()
        contents.append(read_rrd(tmp_path / name))
    one, many = contents
    assert one.entity_rows == many.entity_rows
    assert one.scalars.keys() == many.scalars.keys()
    for entity, values in one.scalars.items():
        np.testing.assert_allclose(many.scalars[entity], values, rtol=1e-12, err_msg=entity)
    assert len(one.scalars["/perf/real_time_factor"]) == 40


# ---------------------------------------------------------------------------------------- lumen


def box_mesh(lo=(-0.01, -0.01, -0.05), hi=(0.01, 0.01, 0.005)):
    """A closed box round the synthetic tentacle, outward triangles: (vertices (8, 3), faces (12, 3))."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return corners, faces


def lumen_info() -> RecordingInfo:
    import dataclasses

    from tentacle_sim.recorders import LumenMesh

    return dataclasses.replace(make_info(), lumen_wall=LumenMesh(*box_mesh()))


def contact_frame(k: int, n: int) -> Frame:
    """`make_frame` with k % 3 wall contacts on the centreline: forces (k + 1) mN, then 0 (a contact
    within the margin + gap that carries nothing), then 2 (k + 1) mN."""
    import dataclasses

    frame = make_frame(k, n)
    count = k % 3
    forces = np.array([1e-3 * (k + 1), 0.0, 2e-3 * (k + 1)])[:count]
    normals = np.tile([[0.6, 0.0, 0.8]], (count, 1))
    return dataclasses.replace(frame, contact_points=frame.centreline[1:1 + count].copy(), contact_normals=normals,
                               contact_forces=forces)


def test_lumen_mesh_checks_its_arrays_and_has_outward_normals():
    from tentacle_sim.recorders import LumenMesh

    vertices, faces = box_mesh()
    mesh = LumenMesh(vertices, faces)
    normals = mesh.vertex_normals()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    centre = vertices.mean(axis=0)
    assert np.all(np.sum(normals * (vertices - centre), axis=1) > 0)  # outward at every corner
    with pytest.raises(ValueError, match="vertices"):
        LumenMesh(vertices[:, :2], faces)
    with pytest.raises(ValueError, match="faces"):
        LumenMesh(vertices, faces + 1)  # index 8 of 8 vertices


def test_frames_carry_no_contact_by_default_and_their_shapes_are_checked():
    import dataclasses

    from tentacle_sim.recorders.base import check_frame

    frame = make_frame(0, 2)
    assert frame.contact_points.shape == (0, 3) and frame.contact_forces.shape == (0,)
    assert make_info().lumen_wall is None
    check_frame(lumen_info(), contact_frame(2, 5))
    bad = dataclasses.replace(contact_frame(2, 5), contact_normals=np.zeros((1, 3)))
    with pytest.raises(ValueError, match=r"frame.contact_normals must have shape \(2, 3\), found \(1, 3\)"):
        check_frame(make_info(), bad)


def test_mcap_draws_the_lumen_once_and_the_loaded_contacts_every_frame(tmp_path):
    from tentacle_sim.recorders import McapRecorder, read_mcap
    from tentacle_sim.recorders.base import loaded_contacts
    from tentacle_sim.recorders.style import STYLE, drawn_scales

    n = 7
    frames = [contact_frame(k, n) for k in range(n)]
    info = lumen_info()
    recorder = McapRecorder(tmp_path / "lumen.mcap")
    recorder.open(info)
    for f in frames:
        recorder.write(f)
    recorder.close()
    contents = read_mcap(tmp_path / "lumen.mcap")
    assert contents.schemas["/lumen"] == contents.schemas["/contacts"] == "foxglove.SceneUpdate"
    [(t_ns, message)] = contents.topics["/lumen"]
    assert t_ns == 0
    [triangles] = message.entities[0].triangles
    vertices, faces = box_mesh()
    np.testing.assert_array_equal([[p.x, p.y, p.z] for p in triangles.points], vertices)
    assert list(triangles.indices) == faces.ravel().tolist()
    assert (triangles.color.r, triangles.color.g, triangles.color.b, triangles.color.a) == pytest.approx(
        STYLE.lumen_wall.rgba)
    scales = drawn_scales(info)
    per_newton = STYLE.contact_force_scale.per_unit(scales.length)
    assert [t for t, _ in contents.topics["/contacts"]] == [round(f.time * 1e9) for f in frames]
    for (_, message), frame in zip(contents.topics["/contacts"], frames):
        [entity] = message.entities
        points, normals, forces = loaded_contacts(frame)
        meta = {kv.key: kv.value for kv in entity.metadata}
        assert json.loads(meta["normal_forces_N"]) == forces.tolist()  # to the last bit
        assert float(meta["total_N"]) == float(np.sum(frame.contact_forces))
        assert len(entity.spheres) == len(entity.arrows) == len(forces)  # the unloaded contact is not drawn
        for sphere, arrow, p, u, f in zip(entity.spheres, entity.arrows, points, normals, forces):
            assert [sphere.pose.position.x, sphere.pose.position.y, sphere.pose.position.z] == pytest.approx(p)
            assert sphere.size.x == pytest.approx(STYLE.contact.diameter * scales.thickness)
            q = arrow.pose.orientation
            direction = _quat_rotate([q.w, q.x, q.y, q.z], [1.0, 0.0, 0.0])
            length = arrow.shaft_length + arrow.head_length
            tail = np.array([arrow.pose.position.x, arrow.pose.position.y, arrow.pose.position.z])
            np.testing.assert_allclose(direction, u, atol=1e-12)
            assert length == pytest.approx(per_newton * f, rel=1e-12)
            np.testing.assert_allclose(tail + length * direction, p, atol=1e-12)  # the arrow ends at the contact


def test_contacts_are_not_recorded_without_a_lumen(tmp_path):
    from tentacle_sim.recorders import McapRecorder, RerunRecorder, read_mcap, read_rrd

    for recorder in (McapRecorder(tmp_path / "free.mcap"), RerunRecorder(tmp_path / "free.rrd")):
        recorder.open(make_info())
        for k in range(4):
            recorder.write(contact_frame(k, 4))
        recorder.close()
    assert set(read_mcap(tmp_path / "free.mcap").schemas) == {"/tf", "/scene", "/metrics"}
    entities = read_rrd(tmp_path / "free.rrd").entity_rows
    assert not [e for e in entities if "lumen" in e or "contacts" in e]


def test_rrd_draws_the_lumen_and_the_contacts_of_every_batch(tmp_path):
    import dataclasses

    from tentacle_sim.recorders import RerunRecorder, read_rrd, read_rrd_entity
    from tentacle_sim.recorders.base import loaded_contacts
    from tentacle_sim.recorders.style import STYLE, rgba8

    n = 7
    frames = [contact_frame(k, n) for k in range(n)]
    frames = [frames[0], frames[3]] + frames[1:3] + frames[4:]  # a first batch without any contact
    frames = [dataclasses.replace(f, time=0.01 * k) for k, f in enumerate(frames)]
    path = tmp_path / "lumen.rrd"
    recorder = RerunRecorder(path, batch_frames=2, batch_seconds=1e6)
    recorder.open(lumen_info())
    for f in frames:
        recorder.write(f)
    recorder.close()
    contents = read_rrd(path)
    assert "/world/lumen" in contents.static_entities
    lumen = read_rrd_entity(path, "world/lumen")
    vertices, faces = box_mesh()
    np.testing.assert_allclose(lumen["Mesh3D:vertex_positions"][0], vertices, rtol=1e-6)
    assert lumen["Mesh3D:triangle_indices"][0] == faces.tolist()
    r, g, b, a = rgba8(STYLE.lumen_wall.rgba)
    assert lumen["Mesh3D:albedo_factor"] == [[(r << 24) | (g << 16) | (b << 8) | a]] and a < 255
    points = read_rrd_entity(path, "world/contacts")
    arrows = read_rrd_entity(path, "world/contacts/forces")
    assert len(points["normal_force_N"]) == len(arrows["Arrows3D:vectors"]) == n
    for k, frame in enumerate(frames):
        p, _, forces = loaded_contacts(frame)
        assert points["normal_force_N"][k] == forces.tolist()
        np.testing.assert_allclose(np.reshape(points["Points3D:positions"][k], (-1, 3)), p, atol=1e-7)
        origins = np.reshape(arrows["Arrows3D:origins"][k], (-1, 3))
        vectors = np.reshape(arrows["Arrows3D:vectors"][k], (-1, 3))
        np.testing.assert_allclose(origins + vectors, p, atol=1e-6)  # the arrows end at the contacts
        np.testing.assert_allclose(np.linalg.norm(vectors, axis=1),
                                   STYLE.contact_force_scale.per_unit(NBODY * BODY_LENGTH) * forces, rtol=1e-6)


_KILLED_CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {tests!r})
    from test_recorders import make_frame, make_info
    from tentacle_sim.recorders import McapRecorder, RerunRecorder

    recorders = [McapRecorder({mcap!r}, chunk_size=2048), RerunRecorder({rrd!r}, batch_frames=20, batch_seconds=1e6)]
    for r in recorders:
        r.open(make_info())
    for k in range(60):
        for r in recorders:
            r.write(make_frame(k, 1000))
    print("ready", flush=True)
    time.sleep(60)
    """
)


def test_hard_kill_keeps_the_earlier_recording_and_a_readable_partial_file(tmp_path):
    from tentacle_sim.recorders import mcap_log_times, partial_path, read_rrd

    mcap, rrd = tmp_path / "run.mcap", tmp_path / "run.rrd"
    mcap.write_bytes(b"earlier mcap")
    rrd.write_bytes(b"earlier rrd")
    code = _KILLED_CHILD.format(tests=str(Path(__file__).parent), mcap=str(mcap), rrd=str(rrd))
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=_child_env())
    try:
        assert child.stdout.readline().strip() == "ready"

        def rrd_rows():
            try:
                return read_rrd(partial_path(rrd)).entity_rows.get("/world/field", 0)
            except Exception:  # noqa: BLE001  (mid-write)
                return -1

        with pytest.warns(Warning, match="footer"):
            _wait_for(lambda: rrd_rows() == 60)  # three batches flushed
        child.kill()  # SIGKILL: no handler, no close
        child.wait(timeout=20)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == -signal.SIGKILL
    assert mcap.read_bytes() == b"earlier mcap" and rrd.read_bytes() == b"earlier rrd"
    times = mcap_log_times(partial_path(mcap))["/metrics"]
    assert 0 < len(times) < 60 and times == [int(round(k * 0.01 * 1e9)) for k in range(len(times))]
    with pytest.warns(Warning, match="footer"):
        assert read_rrd(partial_path(rrd)).entity_rows["/world/field"] == 60
    rerun_cli = Path(sys.executable).with_name("rerun")
    if rerun_cli.exists():
        result = subprocess.run([str(rerun_cli), "rrd", "verify", "--check-footers", "false", str(partial_path(rrd))],
                                capture_output=True, text=True, timeout=30)
        assert result.returncode == 0, result.stdout + result.stderr


def test_stop_on_routes_sigterm_and_deferred_holds_it_back():
    from tentacle_sim.runs.signals import SignalInterrupt, deferred, signal_of, stop_on

    before = signal.getsignal(signal.SIGTERM)
    done = []
    with pytest.raises(SignalInterrupt) as caught:
        with stop_on([signal.SIGTERM]):
            assert signal.getsignal(signal.SIGTERM) is not before
            with deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                done.append("block finished")
    assert done == ["block finished"] and signal_of(caught.value) == signal.SIGTERM
    assert isinstance(caught.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGTERM) is before
    with deferred():  # SIGTERM not routed: left alone
        assert signal.getsignal(signal.SIGTERM) is before


def _os_threads() -> int:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("Threads:"))


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_rerun_recorder_releases_its_threads(tmp_path):
    import threading

    from tentacle_sim.recorders import RerunRecorder

    import rerun as rr

    user = rr.RecordingStream("someone_else")  # a caller's global recording survives the clean-up
    previous = rr.set_global_data_recording(user)
    try:
        _record(RerunRecorder(tmp_path / "warm.rrd"), 3)  # the SDK's own pool starts once per process
        start_os, start_py = _os_threads(), threading.active_count()
        for i in range(10):
            _record(RerunRecorder(tmp_path / f"{i}.rrd"), 5)
        assert _os_threads() <= start_os + 2
        assert threading.active_count() <= start_py + 2
        assert rr.get_global_data_recording().get_recording_id() == user.get_recording_id()
    finally:
        rr.set_global_data_recording(previous)


def test_parsing_and_replay_import_no_recorder_library():
    code = ("import sys, tentacle_sim.scenario.model, tentacle_sim.runs.replay; "
            "print([m for m in ('mcap', 'rerun', 'google.protobuf') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=_child_env(),
                         check=True).stdout
    assert out.strip() == "[]"
    import tentacle_sim.recorders as recorders

    assert {"McapRecorder", "RerunRecorder", "read_mcap", "read_rrd"} <= set(dir(recorders))
    with pytest.raises(AttributeError):
        recorders.Obstacle  # noqa: B018  (lives in tentacle_sim.chain.obstacles)
