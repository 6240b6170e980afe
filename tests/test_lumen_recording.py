"""A replay inside a lumen draws the wall and its contacts: MCAP, Rerun and a PNG snapshot, read back.

One short replay (the bronchial tentacle pushed 35 -> 50 mm out into the curved tube phantom, no
field: it leans on the tube's outer wall from about t = 0.3 s) feeds all three recorders; the tests
read the files back. The snapshot needs a headless OpenGL backend and Pillow, and is skipped, with
the reason, where either is missing.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = f"""
[scenario]
name = "lumen_recording"
design = "{ROOT / 'models' / 'designs' / 'bronchial_80x2.toml'}"

[simulation]
timestep = 5e-3
duration = 1.0
record_interval = 0.05

[field]
keyframes = [[0.0, 0.0, 0.0, 0.0]]

[insertion]
keyframes = [[0.0, 0.035], [1.0, 0.050]]

[lumen]
file = "{ROOT / 'models' / 'anatomy' / 'curved_tube.toml'}"
"""


def _gl_reason() -> str | None:
    """Why no snapshot can be rendered here, or None."""
    import importlib.util

    from tentacle_sim.errors import NotAvailableError
    from tentacle_sim.recorders.offscreen import open_gl_context

    if importlib.util.find_spec("PIL") is None:
        return "Pillow is not installed"
    try:
        _, context = open_gl_context(16, 16)
    except NotAvailableError as exc:
        return str(exc)
    context.free()
    return None


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The replay's result, scenario and files (the PNG only where OpenGL works)."""
    from tentacle_sim.recorders import McapRecorder, RerunRecorder, SnapshotRecorder
    from tentacle_sim.runs.replay import run_replay
    from tentacle_sim.scenario.reader import load_scenario

    folder = tmp_path_factory.mktemp("lumen")
    path = folder / "lumen.toml"
    path.write_text(SCENARIO)
    scenario = load_scenario(path)
    files = {"mcap": folder / "run.mcap", "rrd": folder / "run.rrd", "png": folder / "run.png"}
    recorders = [McapRecorder(files["mcap"]), RerunRecorder(files["rrd"])]
    no_gl = _gl_reason()
    if no_gl is None:
        recorders.append(SnapshotRecorder(files["png"], size=(320, 240)))
    result = run_replay(scenario, recorders)
    assert result.diverged is None and not result.interrupted
    return {"result": result, "scenario": scenario, "files": files, "no_gl": no_gl}


def test_the_run_touches_the_wall(run):
    force = run["result"].metrics["lumen.contact_force"]
    assert np.count_nonzero(force > 0) >= 5 and force[0] == 0.0
    assert 1e-5 < force.max() < 0.05  # [N]: leaning, not crushing


def test_mcap_has_the_translucent_lumen_once(run):
    from tentacle_sim.chain.lumen_wall import wall_mesh
    from tentacle_sim.recorders import STYLE, read_mcap

    contents = read_mcap(run["files"]["mcap"])
    assert contents.schemas["/lumen"] == "foxglove.SceneUpdate"
    assert contents.schemas["/contacts"] == "foxglove.SceneUpdate"
    [(t_ns, message)] = contents.topics["/lumen"]  # one message, at the first frame
    assert t_ns == contents.topics["/scene"][0][0]
    [entity] = message.entities
    [triangles] = entity.triangles
    mesh = wall_mesh(run["scenario"].lumen)
    assert entity.id == "lumen" and entity.frame_id == "world"
    assert len(triangles.points) == len(mesh.vertices)
    assert list(triangles.indices) == np.asarray(mesh.faces).ravel().tolist()
    np.testing.assert_allclose([[p.x, p.y, p.z] for p in triangles.points], mesh.vertices, rtol=0, atol=0)
    assert triangles.color.a < 1.0
    assert triangles.color.a == pytest.approx(STYLE.lumen_wall.rgba[3])


def test_mcap_contact_forces_are_the_metric(run):
    from tentacle_sim.recorders import STYLE, read_mcap

    result = run["result"]
    contents = read_mcap(run["files"]["mcap"])
    contacts = contents.topics["/contacts"]
    assert [t for t, _ in contacts] == [round(t * 1e9) for t in result.times]
    per_newton = []  # drawn length per newton of each arrow [m/N]
    drawn = 0
    for (_, message), expected in zip(contacts, result.metrics["lumen.contact_force"]):
        [entity] = message.entities
        assert entity.id == "contacts"
        meta = {kv.key: kv.value for kv in entity.metadata}
        forces = np.array(json.loads(meta["normal_forces_N"]))
        assert len(entity.spheres) == len(entity.arrows) == len(forces)
        assert np.all(forces > 0)  # only contacts that carry a force are drawn
        assert float(meta["total_N"]) == pytest.approx(expected, rel=1e-9, abs=0.0)
        assert float(np.sum(forces)) == pytest.approx(expected, rel=1e-9, abs=0.0)
        per_newton += [(arrow.shaft_length + arrow.head_length) / f for arrow, f in zip(entity.arrows, forces)]
        drawn += len(forces)
    assert drawn > 0
    # one scale for all: half the tentacle's length (its bodies', about 80 mm) per 10 mN
    np.testing.assert_allclose(per_newton, per_newton[0], rtol=1e-9)
    assert per_newton[0] == pytest.approx(STYLE.contact_force_scale.per_unit(0.08), rel=0.03)


def test_rrd_has_the_translucent_lumen_and_the_contacts(run):
    from tentacle_sim.chain.lumen_wall import wall_mesh
    from tentacle_sim.recorders import read_rrd, read_rrd_entity

    path = run["files"]["rrd"]
    contents = read_rrd(path)
    assert "/world/lumen" in contents.static_entities
    lumen = read_rrd_entity(path, "world/lumen")
    mesh = wall_mesh(run["scenario"].lumen)
    assert len(lumen["Mesh3D:vertex_positions"][0]) == len(mesh.vertices)
    assert len(lumen["Mesh3D:triangle_indices"][0]) == len(mesh.faces)
    [[albedo]] = lumen["Mesh3D:albedo_factor"]  # 0xRRGGBBAA
    assert (albedo & 0xFF) < 255

    result = run["result"]
    n = len(result.times)
    assert contents.entity_rows["/world/contacts"] == n
    assert contents.entity_rows["/world/contacts/forces"] == n
    points = read_rrd_entity(path, "world/contacts")
    forces = points["normal_force_N"]
    assert len(forces) == len(points["Points3D:positions"]) == n
    for row, positions, expected in zip(forces, points["Points3D:positions"], result.metrics["lumen.contact_force"]):
        assert len(row) == len(positions)
        assert float(np.sum(row)) == pytest.approx(expected, rel=1e-9, abs=0.0)
    arrows = read_rrd_entity(path, "world/contacts/forces")["Arrows3D:vectors"]
    assert [len(a) for a in arrows] == [len(r) for r in forces]


def test_snapshot_shows_the_lumen(run):
    if run["no_gl"] is not None:
        pytest.skip(run["no_gl"])
    from PIL import Image

    from tentacle_sim.recorders import STYLE

    image = np.asarray(Image.open(run["files"]["png"]).convert("RGB")).astype(int)
    assert image.shape == (240, 320, 3)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    # the translucent wall tints the grey floor towards its pink (green = blue < red); the orange
    # tentacle has green well above blue, the grey floor and the sky red at most blue
    wall = STYLE.lumen_wall.rgba
    assert wall[0] > wall[1] == wall[2]
    pink = (r - g > 10) & (r - g < 50) & (np.abs(g - b) < 8)
    assert pink.sum() > 300
