"""What the CLI shows people: tables without numpy reprs or float noise, CSV headers with units,
every written file named, degrees where the command line takes degrees, `check` on design files,
singular and plural, plots with units and labels that do not overlap."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.cli import main
from tentacle_sim.commands.common import format_value, json_safe, plural, print_table, write_csv

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "models" / "designs"
SCENARIOS = ROOT / "models" / "scenarios"
NUMPY_REPR = re.compile(r"np\.(float|int|bool|str)|array\(")
UNIT = re.compile(r"\[[^\]]+\]$")
FLAGS = {"stable", "converged", "variable"}
"""CSV columns that are flags or labels, not quantities: the only ones without a unit."""

# Linearized Ecoflex 00-30 (materials.ELASTOMERS, Steck et al. 2019): mu = 2 C1, kappa, E = 9 kappa mu / (3 kappa + mu)
MU, KAPPA, RADIUS = 2 * 17e3, 300e3, 3e-3
E_ECO = 9 * KAPPA * MU / (3 * KAPPA + MU)
EI0 = E_ECO * math.pi * RADIUS**4 / 4
GJ0 = MU * math.pi * RADIUS**4 / 2


@pytest.fixture
def stiffness_cache(tmp_path, monkeypatch):
    """A copy of the shipped stiffness cache, so nothing is written into models/stiffness."""
    cache = tmp_path / "stiffness"
    shutil.copytree(ROOT / "models" / "stiffness", cache)
    monkeypatch.setenv("TENTACLE_SIM_STIFFNESS_CACHE", str(cache))
    return cache


def _run(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _plain_json(value, where="$"):
    """Assert `value` holds only JSON's own types (no numpy scalar, no NaN)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _plain_json(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _plain_json(v, f"{where}[{i}]")
    else:
        assert value is None or type(value) in (bool, int, float, str), (where, type(value))
        assert not (type(value) is float and not math.isfinite(value)), where


# ------------------------------------------------------------------------------ cell formatting


def test_cells_never_show_numpy_reprs_negative_zero_or_noise():
    assert format_value(np.float64(3141.5926535897934)) == "3142"
    assert format_value(np.float64(58.00000000000001)) == "58"
    assert format_value(-0.018000000000000002) == "-0.018"
    assert format_value(np.int64(7)) == "7"
    assert format_value(np.bool_(True)) == "yes" and format_value(False) == "no"
    assert format_value(None) == "-" and format_value(float("nan")) == "n/a"
    assert format_value(-1e-16, ".3f") == "0.000" and format_value(-0.0) == "0"
    assert plural(1, "keyframe") == "1 keyframe" and plural(2, "keyframe") == "2 keyframes"
    assert plural(0, "Newton iteration") == "0 Newton iterations"
    import io

    buf = io.StringIO()
    print_table(["y [mm]", "what"], [[5.0, "a"], [-2.235e-15, "b"]], file=buf)
    cells = [line.split() for line in buf.getvalue().splitlines()[2:]]
    assert cells == [["5", "a"], ["0", "b"]]  # 1e-15 of the column's 5 mm is rounding, not data
    buf = io.StringIO()
    print_table(["name", "pre-formatted [mm]"], [["a", "17.920"], ["long_name", "5.8"]], file=buf)
    lines = buf.getvalue().splitlines()
    assert lines[2].startswith("a ") and lines[3].endswith("   5.8")  # words left, numbers right


def test_json_safe_gives_plain_types():
    value = json_safe({"a": np.float64(1.5), "b": [np.int64(2), np.nan, np.bool_(False)],
                       "c": np.array([1.0, np.inf]), 3: (np.float32(0.25),)})
    assert value == {"a": 1.5, "b": [2, None, False], "c": [1.0, None], "3": [0.25]}
    _plain_json(value)


# ------------------------------------------------------------------------------ static and sweep


def test_static_table_has_no_noise_and_names_the_mjcf(tmp_path, capsys):
    mjcf = tmp_path / "model.xml"
    code, out, _ = _run(capsys, "static", str(DESIGNS / "single_segment_20mm.toml"), "--field", "0", "0", "-0.01",
                        "--critical", "--mjcf", str(mjcf))
    assert code == 0
    row = next(line.split() for line in out.splitlines() if line.startswith("magnet_1"))
    assert not NUMPY_REPR.search(out) and not any("e-" in cell for cell in row)  # no 1e-15 mm positions
    # B along -z bends the x-magnetized sample in the x-z plane: y and the twist are exactly 0
    assert row[2] == "0.00" and row[4] == "0.000"
    assert f"wrote MJCF model: {mjcf}" in out and mjcf.read_text().startswith("<mujoco")
    assert "stable up to |B| = 20 mT" in out  # 2|B| of the 10 mT field


def test_sweep_magnitudes_carry_no_float_noise():
    from tentacle_sim.commands.sweep import magnitudes

    values = magnitudes(-0.02, 0.02, 0.001)
    exact = [float(Decimal("-0.02") + k * Decimal("0.001")) for k in range(41)]
    assert list(values) == exact
    assert all(len(repr(float(v))) <= 6 for v in values)  # -0.007, not -0.007000000000000001


def test_sweep_csv_has_units_and_files_are_named(tmp_path, capsys):
    csv_path, png = tmp_path / "s.csv", tmp_path / "s.png"
    code, out, _ = _run(capsys, "sweep", "--from", "0", "--to", "0.002", "--step", "0.001",
                        "--csv", str(csv_path), "--plot", str(png))
    assert code == 0 and not NUMPY_REPR.search(out)
    assert f"wrote CSV: {csv_path}" in out and f"wrote plot: {png}" in out and png.stat().st_size > 0
    with open(csv_path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert all(UNIT.search(h) for h in header if h not in FLAGS), header
    assert header[0] == "B [T]" and [r[0] for r in rows[1:]] == ["0.0", "0.001", "0.002"]  # tesla, as its header says
    assert {r[header.index("stable")] for r in rows[1:]} == {"true"}
    assert "magnet_2.twist [deg]" in header


def test_sweep_json_names_the_files_and_stays_json(tmp_path, capsys):
    csv_path = tmp_path / "s.csv"
    code, out, err = _run(capsys, "sweep", "--from", "0", "--to", "0.001", "--step", "0.001", "--json",
                          "--csv", str(csv_path))
    data = json.loads(out)  # the file message went to stderr
    assert code == 0 and data["csv"] == str(csv_path) and data["plot"] is None
    assert f"wrote CSV: {csv_path}" in err
    _plain_json(data)


# ------------------------------------------------------------------------------ homogenize


def test_homogenize_json_gives_the_angle_in_degrees(stiffness_cache, capsys):
    args = ["homogenize", "--helices", "2", "--angle-deg", "85", "--fiber", "PLA", "--fiber-diameter", "4e-4"]
    code, out, _ = _run(capsys, *args, "--json")  # the prototype: in the shipped cache
    data = json.loads(out)
    assert code == 0 and data["from_cache"]
    assert data["inputs"]["angle_deg"] == pytest.approx(85.0, rel=1e-12) and "angle" not in data["inputs"]
    assert data["cache_file"] and Path(data["cache_file"]).parent == stiffness_cache
    _plain_json(data)
    code, out, _ = _run(capsys, *args)
    assert code == 0 and "theta_H = 85 deg" in out and "PLA fibre E_f = 2.4 GPa, d = 0.4 mm, beam fibres" in out
    assert f"cache file: {data['cache_file']}" in out and not NUMPY_REPR.search(out)


def test_homogenize_names_the_cache_file_it_wrote(tmp_path, capsys):
    code, out, _ = _run(capsys, "homogenize", "--mesh", "coarse", "--cache-dir", str(tmp_path))
    written = list(tmp_path.glob("unreinforced-*.json"))
    assert code == 0 and len(written) == 1 and f"wrote cache file: {written[0]}" in out
    code, out, _ = _run(capsys, "homogenize", "--mesh", "coarse", "--cache-dir", str(tmp_path), "--json")
    assert json.loads(out)["inputs"]["angle_deg"] is None  # no fibres, no angle


# ------------------------------------------------------------------------------ check


def test_check_validates_a_design_file(stiffness_cache, capsys):
    code, out, _ = _run(capsys, "check", str(DESIGNS / "two_segment_unreinforced.toml"))
    assert code == 0 and out.rstrip().endswith("valid") and "unknown key" not in out
    assert "segments     2" in out and "magnets      2" in out and "magnet_2 at 38 mm" in out
    assert out.count("stiffness from elastomer") == 2
    code, out, _ = _run(capsys, "check", str(DESIGNS / "two_segment_unreinforced.toml"), "--json")
    summary = json.loads(out)
    assert summary["kind"] == "design" and len(summary["segments"]) == 2
    for seg in summary["segments"]:  # the elastomer's own section: closed forms
        assert seg["EI"] == pytest.approx(EI0, rel=1e-9) and seg["GJ"] == pytest.approx(GJ0, rel=1e-9)
    code, out, _ = _run(capsys, "check", str(DESIGNS / "two_segment_reinforced.toml"))
    assert code == 0 and out.count("stiffness from homogenization") == 2 and "2 helices at 85 deg" in out


@pytest.mark.parametrize("text,key", [
    ('[tentacle]\nname = "x"\nlenght = 3\n[[segment]]\nlength = 0.02\ndiameter = 0.006\n', "tentacle.lenght"),
    ('[tentacle]\nname = "x"\n[[segment]]\nlength = -1.0\ndiameter = 0.006\n', "segment[0].length"),
    ('[[segment]]\nlength = 0.02\ndiameter = 0.006\n[[magnet]]\nposition = 0.5\ndirection = [1, 0, 0]\n',
     "magnet[0].position"),
])
def test_check_on_a_broken_design_exits_2_naming_the_key(tmp_path, capsys, text, key):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    code, out, err = _run(capsys, "check", str(path))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and str(path) in err and key in err and "Traceback" not in err


def test_check_says_one_keyframe(capsys):
    code, out, _ = _run(capsys, "check", str(SCENARIOS / "insertion.toml"))  # 1 field keyframe, 2 insertion
    assert code == 0
    assert "field        1 keyframe (" in out and "1 keyframes" not in out
    assert "insertion    2 keyframes" in out and "path         2 points" in out
    assert "no noise" in out  # noise 0 is not "noise 0 every 0.01 s"


# ------------------------------------------------------------------------------ design-sweep output


def _synthetic_sweep(vary="modulus"):
    """SweepPoints with numpy scalars, as the real grid makes them; ratios from a made-up curve."""
    from tentacle_sim.statics.design_sweep import DesignPoint, SweepPoint

    points = []
    for k, e in enumerate(np.logspace(7, 11, 7)):
        d = DesignPoint(vary, 2, math.radians(85), e, 200e-6)
        twist = np.float64(0.97 - 0.15 * (1 - math.exp(-k)))
        bend = np.float64(0.90 - 0.03 * (1 - math.exp(-k)))
        points.append(SweepPoint(d, np.float64(7e-6), np.float64(5e-6), 6.25e-6, 4.33e-6, 0.5, 0.7, bend, twist))
    return points


def test_design_sweep_findings_read_as_words():
    from tentacle_sim.commands.design_sweep import findings_text
    from tentacle_sim.statics.design_sweep import sweep_findings

    points = _synthetic_sweep()
    findings = json_safe(sweep_findings(points, "modulus"))
    _plain_json(findings)
    text = "\n".join(findings_text(findings, "modulus"))
    assert not NUMPY_REPR.search(text) and "None" not in text and "{" not in text
    best = min(points, key=lambda p: p.twist_ratio)
    assert f"twist ratio {best.twist_ratio:.4f}" in text
    assert "segment midpoint E_f [GPa]" in text
    # full precision in JSON: the first segment's midpoint is the geometric mean of 1e7 and 10^7.667
    assert findings["gradient_by_segment"][0][0] == pytest.approx(math.sqrt(1e7 * 10 ** (7 + 4 / 6)), rel=1e-12)


def test_design_sweep_csv_headers_carry_units(tmp_path):
    from tentacle_sim.commands.design_sweep import CSV_COLUMNS

    rows = [json_safe(p.as_row()) for p in _synthetic_sweep()]
    write_csv(tmp_path / "d.csv", rows, CSV_COLUMNS)
    with open(tmp_path / "d.csv", newline="") as f:
        header, first = list(csv.reader(f))[:2]
    assert all(UNIT.search(h) for h in header if h not in FLAGS), header
    assert float(first[header.index("fiber_modulus [Pa]")]) == pytest.approx(1e7)
    assert float(first[header.index("angle [deg]")]) == pytest.approx(85.0)


def _captured_figure(monkeypatch, draw):
    """The figure `draw()` builds and closes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = []
    real_close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))
    draw()
    monkeypatch.setattr(plt, "close", real_close)
    assert len(figures) == 1
    return figures[0]


def _assert_axes_have_units_and_labels_do_not_overlap(fig):
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert fig.get_layout_engine() is not None  # constrained layout: titles and labels do not collide
    for ax in fig.axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert re.search(r"\[[^\]]+\]", label), label
        boxes = [t.get_window_extent(renderer) for t in ax.texts]
        for i in range(len(boxes)):
            for j in range(i):
                assert not boxes[i].overlaps(boxes[j]), (ax.texts[i].get_text(), ax.texts[j].get_text())


@pytest.mark.parametrize("vary", ["modulus", "angle"])
def test_design_sweep_plot_has_units_and_no_overlapping_labels(tmp_path, monkeypatch, vary):
    from tentacle_sim.commands.design_sweep import plot

    points = _synthetic_sweep(vary)
    fig = _captured_figure(monkeypatch, lambda: plot(str(tmp_path / "d.png"), points, vary))
    _assert_axes_have_units_and_labels_do_not_overlap(fig)
    assert (tmp_path / "d.png").stat().st_size > 0
    assert any("GPa" in ax.get_xlabel() for ax in fig.axes) or vary != "modulus"
    assert 0 < len(fig.axes[0].texts) <= len(points)


def test_sweep_plot_has_units(tmp_path, monkeypatch):
    from tentacle_sim.commands.sweep import plot_sweep

    rows = [{"B": b, "stable": b < 0.01, "m.bend_deg": 10 * b, "m.twist_deg": -b} for b in (0.0, 0.01, 0.02)]
    fig = _captured_figure(monkeypatch, lambda: plot_sweep(str(tmp_path / "s.png"), rows, ["m"], "t", [1, 0, 0]))
    _assert_axes_have_units_and_labels_do_not_overlap(fig)
    assert "(1, 0, 0) [mT]" in fig.axes[0].get_xlabel()


@pytest.mark.slow
def test_design_sweep_end_to_end(stiffness_cache, tmp_path, capsys):
    """The modulus sweep from the shipped cache (13 designs, a few seconds)."""
    csv_path, png = tmp_path / "m.csv", tmp_path / "m.png"
    code, out, _ = _run(capsys, "design-sweep", "--vary", "modulus", "--processes", "1",
                        "--csv", str(csv_path), "--plot", str(png))
    assert code == 0 and not NUMPY_REPR.search(out) and "None" not in out
    assert f"wrote CSV: {csv_path}" in out and f"wrote plot: {png}" in out
    with open(csv_path, newline="") as f:
        header = next(csv.reader(f))
    assert all(UNIT.search(h) for h in header if h not in FLAGS)


# ------------------------------------------------------------------------------ MCAP /metrics


def test_replay_metrics_without_a_path_match_their_schema(tmp_path, capsys):
    from test_recorders import _assert_metrics_match_schema

    from tentacle_sim.recorders import read_mcap

    mcap = tmp_path / "fig7.mcap"
    code, _, _ = _run(capsys, "replay", str(SCENARIOS / "fig7_unreinforced.toml"), "--mcap", str(mcap), "--no-rrd",
                      "--quiet")
    assert code == 0
    _assert_metrics_match_schema(mcap)
    messages = [m for _, m in read_mcap(mcap).topics["/metrics"]]
    assert all("path.error" not in m and "ftl.error" not in m for m in messages)  # no [path]: undefined
    assert all("field.magnitude" in m for m in messages)
