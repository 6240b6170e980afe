"""`tentacle_sim.planning.plot.plot_plan`: writes a valid PNG of the expected size; empty plan fails."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle_sim.geometry.path import parse_path
from tentacle_sim.statics.equilibrium import Status
from tentacle_sim.planning.plot import plot_plan
from tentacle_sim.planning.steps import StepResult

QUAT = np.array([0.0, 1.0, 0.0, 0.0])
SIZE = (int(round(4.5 * 120)), 13 * 120)     # (rows, cols) of a 13 x 4.5 in figure at dpi 120


def planar_path():
    return parse_path({"segment": [{"kind": "line", "length": 0.01},
                                   {"kind": "arc", "length": 0.03, "radius": 0.025}]},
                      "test", base_position=np.zeros(3), base_quaternion=QUAT)


def spatial_path():
    return parse_path({"segment": [{"kind": "line", "length": 0.005},
                                   {"kind": "arc", "length": 0.02, "radius": 0.02, "plane_deg": 0.0},
                                   {"kind": "arc", "length": 0.02, "radius": 0.015, "plane_deg": 90.0}]},
                      "test3d", base_position=np.array([0.0, 0.0, 0.05]), base_quaternion=QUAT)


def fake_steps(path, k=6, unstable=(3,), scale=1.0, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i, s in enumerate(np.linspace(path.length / k, path.length, k)):
        sigma = np.linspace(0.0, s, 25)
        offset = scale * 1e-4 * (i + 1) * (sigma / s)[:, None] * rng.normal(size=3)
        shape = path.points(sigma) + offset
        err = np.linalg.norm(shape - path.points(sigma), axis=1)
        out.append(StepResult(float(s), np.array([0.0, 0.0, 0.01]), np.array([0.0, 0.0, 0.01]),
                              np.zeros(4), float(err.max()), float(np.sqrt(np.mean(err ** 2))),
                              i not in unstable, 1e-3, 0.5 if i not in unstable else -0.1,
                              Status.CONVERGED, shape, sigma))
    return out


def check_png(png):
    import matplotlib.image as mpimg

    assert png.is_file()
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert mpimg.imread(png).shape[:2] == SIZE


def test_plot_plan_writes_png(tmp_path):
    path = planar_path()
    png = tmp_path / "plan.png"
    plot_plan(png, path, fake_steps(path), title="planar test",
              baselines={"straight": fake_steps(path, scale=5.0, unstable=(), seed=1)})
    check_png(png)


def test_plot_plan_log_axis_and_zero_errors(tmp_path):
    path = planar_path()
    steps = fake_steps(path, unstable=())
    steps[0] = StepResult(**{**steps[0].__dict__, "ftl_error_max": 0.0, "ftl_error_rms": 0.0})
    png = tmp_path / "zero.png"
    plot_plan(str(png), path, steps, baselines={"far": fake_steps(path, scale=100.0, seed=2)})
    check_png(png)


def test_plot_plan_single_step_and_exit_position(tmp_path):
    path = planar_path()
    png = tmp_path / "one.png"
    plot_plan(png, path, fake_steps(path, k=1, unstable=()), exit_position=np.zeros(3))
    check_png(png)


def test_plot_plan_3d_path(tmp_path):
    path = spatial_path()
    assert np.all(np.ptp(path.sample(1e-3), axis=0) > 1e-3)    # genuinely 3D
    png = tmp_path / "plan3d.png"
    plot_plan(png, path, fake_steps(path), title="3D test", baselines={"b": fake_steps(path, seed=3)})
    check_png(png)


def test_plot_plan_empty_raises(tmp_path):
    with pytest.raises(ValueError, match="no steps"):
        plot_plan(tmp_path / "x.png", planar_path(), [])
    assert not (tmp_path / "x.png").exists()
