"""Shared test helpers: small designs and scenarios built in code."""

from __future__ import annotations

from tentacle_sim.testing.reference import magnetized_rod_design, n52_moment, tip_magnet_design  # noqa: F401

DESIGNS = __import__("pathlib").Path(__file__).resolve().parents[1] / "models" / "designs"


def magnet_pulled_in(tmp_path):
    """A scenario whose external magnet 'epm' moves onto a 20 mm tentacle's tip within 0.5 s: the
    point-dipole model's reach check stops it between 0.3 and 0.5 s."""
    path = tmp_path / "close.toml"
    path.write_text(f'''[scenario]
name = "close"
design = "{DESIGNS / 'single_segment_20mm.toml'}"
[simulation]
duration = 1.0
timestep = 0.001
record_interval = 0.01
gravity = false
[[field.dipole]]
name = "epm"
keyframes = [[0.0, 0.030, 0.0, -0.018, 0.5, 0.0, 0.0], [0.5, 0.004, 0.0, -0.018, 0.5, 0.0, 0.0]]
''')
    from tentacle_sim.scenario.reader import load_scenario

    return load_scenario(path)
