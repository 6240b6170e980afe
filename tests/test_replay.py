"""Every shipped scenario replays with its expectations holding; recordings read back."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.recorders import McapRecorder, RerunRecorder, partial_path
from tentacle_sim.recorders.readback import mcap_log_times, read_mcap, read_rrd
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "models" / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_shipped_scenario_meets_its_expectations(path, tmp_path):
    scenario = load_scenario(path)
    assert scenario.expectations, "a shipped scenario states what must hold"
    mcap, rrd = tmp_path / "run.mcap", tmp_path / "run.rrd"
    result = run_replay(scenario, [McapRecorder(str(mcap)), RerunRecorder(str(rrd))])
    failed = [e.message for e in result.expectations if not e.passed]
    assert not failed, failed
    assert result.diverged is None
    n = len(result.times)
    assert n == int(round(scenario.simulation.duration / scenario.simulation.record_interval)) + 1

    content = read_mcap(mcap)
    metrics = content.topics["/metrics"]
    assert len(metrics) == n and len(content.topics["/scene"]) == n and len(content.topics["/tf"]) == n
    assert [t for t, _ in metrics] == [round(t * 1e9) for t in result.times]
    last = metrics[-1][1]
    for name in scenario.metric_names:
        want = result.metrics[name][-1]
        if np.isfinite(want):
            assert last[name] == pytest.approx(want, rel=1e-9, abs=1e-12)
    assert content.attachments["scenario.toml"][1] == path.read_bytes()

    rr = read_rrd(rrd)
    twist = f"{scenario.design.magnets[-1].name}.twist_deg"
    assert np.allclose(rr.scalars[f"/metrics/{twist}"], result.metrics[twist])
    assert rr.entity_rows["/world/tentacle/centreline"] == n
    rtf = np.array(rr.scalars["/perf/real_time_factor"])
    assert len(rtf) == n and np.all(rtf > 0)


def test_replay_is_deterministic(tmp_path):
    scenario = load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml")
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    ra = run_replay(scenario, [McapRecorder(str(a))])
    rb = run_replay(scenario, [McapRecorder(str(b))])
    assert a.read_bytes() == b.read_bytes()
    for name in ra.metrics:
        assert np.array_equal(ra.metrics[name], rb.metrics[name], equal_nan=True)


def test_magnet_inside_introducer_feels_no_bending():
    scenario = load_scenario(ROOT / "models" / "scenarios" / "insertion.toml")
    result = run_replay(scenario)
    # magnet_1 spans 16.4-19.6 mm; with e(t) = 4 + 9 t mm exposed, its proximal face leaves at
    # e = 40 - 16.4 = 23.6 mm, t = 2.18 s; until its distal face reaches the exit (t = 1.82 s) it is inside
    inside = result.times < 1.8
    assert np.abs(result.metrics["magnet_1.bend_deg"][inside]).max() < 0.05
    assert np.abs(result.metrics["magnet_2.bend_deg"][inside]).max() > 5.0  # magnet_2 is out and bends


def shipped_text(name: str = "fig7_unreinforced", *edits: tuple[str, str]) -> str:
    """A shipped scenario's text with its design path made absolute (for copies in tmp_path)."""
    text = (ROOT / "models" / "scenarios" / f"{name}.toml").read_text()
    text = text.replace('design = "../designs/', f'design = "{ROOT}/models/designs/')
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    return text


def run_cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "tentacle_sim.cli", *args], capture_output=True, text=True,
                          timeout=300, **kw)


def test_cli_replay_json_and_exit_codes(tmp_path):
    proc = run_cli("replay", str(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml"), "--json",
                   "--mcap", str(tmp_path / "x.mcap"), "--rrd", str(tmp_path / "x.rrd"))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["passed"] and out["real_time_factor"] > 0
    assert set(out["magnets"]) == {"magnet_1", "magnet_2"}
    # the same scenario with an expectation it cannot meet exits 1
    failing = tmp_path / "failing.toml"
    failing.write_text(shipped_text("fig7_unreinforced", ("min = 90.0", "min = 179.0")))
    proc = run_cli("replay", str(failing), "--no-mcap", "--no-rrd", "--quiet")
    assert proc.returncode == 1, proc.stderr


@pytest.mark.parametrize("edit,key", [
    (lambda s: s.replace("[simulation]", "[simulation]\ntimestpe = 1e-3"), "simulation.timestpe"),
    (lambda s: s.replace("[1.0, 0.02, 0.0, 0.0]", "[0.0, 0.02, 0.0, 0.0]"), "field.keyframes"),
    (lambda s: s.replace("[1.0, 0.02, 0.0, 0.0]", "[1.0, nan, 0.0, 0.0]"), "field.keyframes"),
    (lambda s: s.replace("two_segment_unreinforced.toml", "missing.toml"), "design"),
    (lambda s: s + "\n[insertion]\nkeyframes = [[0.0, 0.01], [1.0, 0.05]]\n", "insertion.keyframes"),
])
def test_cli_bad_scenario_exits_2(tmp_path, edit, key):
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(shipped_text()))
    for command in ("check", "replay"):
        proc = run_cli(command, str(bad), "--quiet") if command == "replay" else run_cli(command, str(bad))
        assert proc.returncode == 2, (command, proc.stdout, proc.stderr)
        assert "Traceback" not in proc.stderr and key in proc.stderr


def _replay_long_run_and_send(tmp_path, signum: int, after: float = 1.0, until=None):
    """Start a long replay (400 s simulated, several wall seconds) writing interrupted.mcap and
    interrupted.rrd, send `signum` `after` seconds after its recordings appear (and, if given,
    once ``until()`` is true: a loaded machine can be slower than any fixed wait); (process, stderr)."""
    long_run = tmp_path / "long.toml"
    long_run.write_text(shipped_text("fig9_twist_vs_field", ("duration = 20.0", "duration = 400.0")))
    mcap, rrd = tmp_path / "interrupted.mcap", tmp_path / "interrupted.rrd"
    proc = subprocess.Popen([sys.executable, "-m", "tentacle_sim.cli", "replay", str(long_run), "--quiet",
                             "--mcap", str(mcap), "--rrd", str(rrd)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and not (partial_path(mcap).exists() and partial_path(rrd).exists()):
        time.sleep(0.01)
    time.sleep(after)
    while until is not None and time.time() < deadline and not until():
        time.sleep(0.05)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    return proc, err


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_sigint_mid_replay_leaves_a_readable_mcap(tmp_path, signum, code):
    proc, err = _replay_long_run_and_send(tmp_path, signum)
    assert proc.returncode == code, err
    assert b"Traceback" not in err
    assert f"interrupted ({signal.Signals(signum).name}); recordings were closed".encode() in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["interrupted.mcap", "interrupted.rrd", "long.toml"]
    mcap = tmp_path / "interrupted.mcap"
    content = read_mcap(mcap)
    n = len(content.topics["/metrics"])
    assert 0 < n < 4001  # stopped before the end (4001 frames in the whole run)
    assert len(content.topics["/scene"]) == n and len(content.topics["/tf"]) == n
    times = [t for t, _ in content.topics["/metrics"]]
    assert times == sorted(times) and times[-1] == round((n - 1) * 0.1 * 1e9)
    assert read_rrd(tmp_path / "interrupted.rrd").entity_rows["/world/field"] == n  # every frame, footer


def test_sigkill_mid_replay_keeps_the_earlier_recordings(tmp_path):
    mcap, rrd = tmp_path / "interrupted.mcap", tmp_path / "interrupted.rrd"
    mcap.write_bytes(b"an earlier mcap")
    rrd.write_bytes(b"an earlier rrd")
    def a_chunk_reached_the_disk():
        try:
            return bool(mcap_log_times(partial_path(mcap)).get("/metrics"))
        except Exception:  # header not complete yet
            return False

    proc, _ = _replay_long_run_and_send(tmp_path, signal.SIGKILL, after=1.5, until=a_chunk_reached_the_disk)
    assert proc.returncode == -signal.SIGKILL
    assert mcap.read_bytes() == b"an earlier mcap" and rrd.read_bytes() == b"an earlier rrd"
    times = mcap_log_times(partial_path(mcap))  # what reached the disk, up to the last full chunk
    assert times["/metrics"] == [round(k * 0.1 * 1e9) for k in range(len(times["/metrics"]))]
    with pytest.warns(Warning, match="footer"):
        partial = read_rrd(partial_path(rrd))
    assert "/world" in partial.static_entities  # written at open, before the first batch
    assert partial.blueprint_count == 1 and partial.application_id == "tentacle_sim"


def test_run_replay_changes_signal_handlers_only_when_asked(tmp_path):
    scenario = load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml")  # 3 s, 76 frames
    before = signal.getsignal(signal.SIGTERM)
    seen = []
    result = run_replay(scenario, progress=lambda t: seen.append(signal.getsignal(signal.SIGTERM)))
    assert set(seen) == {before} and not result.interrupted and result.stop_signal is None

    def stop_at(t):
        if t >= 0.2:
            os.kill(os.getpid(), signal.SIGTERM)

    mcap = tmp_path / "stopped.mcap"
    result = run_replay(scenario, [McapRecorder(str(mcap))], progress=stop_at, stop_signals=(signal.SIGTERM,))
    assert result.interrupted and result.stop_signal == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before
    assert len(read_mcap(mcap).topics["/metrics"]) == len(result.times) == 6  # t = 0 ... 0.2 s


def test_frame_schedule_is_lazy():
    from tentacle_sim.runs.replay import frame_steps

    assert list(frame_steps(10, 3)) == [0, 3, 6, 9, 10] and list(frame_steps(9, 3)) == [0, 3, 6, 9]
    steps = frame_steps(10**15, 1)  # a list of this would not fit in memory
    assert iter(steps) is steps and next(steps) == 0 and next(steps) == 1


def test_last_frame_is_the_end_of_the_run_even_off_the_record_grid(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text(shipped_text("fig7_unreinforced", ("record_interval = 0.04", "record_interval = 0.07")))
    result = run_replay(load_scenario(path))
    assert result.times[-1] == pytest.approx(3.0) and result.times[-2] == pytest.approx(2.94)
    assert all(e.passed for e in result.expectations)


@pytest.mark.parametrize("args,option", [
    (["--mcap", "/nonexistent/dir/x.mcap", "--no-rrd"], "--mcap"),
    (["--mcap", "{tmp}", "--no-rrd"], "--mcap"),
    (["--mcap", "{tmp}/same", "--rrd", "{tmp}/same"], "--rrd"),
    (["--mcap", "{scenario}", "--no-rrd"], "--mcap"),
])
def test_cli_replay_refuses_bad_output_paths_before_running(tmp_path, args, option):
    scenario = tmp_path / "s.toml"
    scenario.write_text(shipped_text())
    before = scenario.read_bytes()
    args = [a.format(tmp=tmp_path, scenario=scenario) for a in args]
    proc = run_cli("replay", str(scenario), "--quiet", *args)
    assert proc.returncode == 2 and option in proc.stderr and "Traceback" not in proc.stderr
    assert scenario.read_bytes() == before  # the input is untouched


def test_scenario_name_cannot_steer_the_default_output_out_of_logs(tmp_path, monkeypatch):
    import re

    from tentacle_sim.commands import replay as replay_command

    path = tmp_path / "named.toml"
    path.write_text(shipped_text("fig7_unreinforced", ('name = "fig7_unreinforced"', 'name = "../../escaped"')))
    monkeypatch.setattr(replay_command, "LOGS_DIR", tmp_path / "logs")
    from tentacle_sim.cli import main

    assert main(["replay", str(path), "--quiet", "--no-rrd"]) == 2  # a name with slashes is refused
    assert not (tmp_path / "logs").exists() or not list((tmp_path / "logs").iterdir())
    assert not (tmp_path.parent / "escaped.mcap").exists()
    path.write_text(shipped_text("fig7_unreinforced", ('name = "fig7_unreinforced"', 'name = "a b:c*"')))
    assert main(["replay", str(path), "--quiet", "--no-rrd"]) == 0
    written = list((tmp_path / "logs").iterdir())
    assert len(written) == 1 and re.fullmatch(r"[A-Za-z0-9_.-]+\.mcap", written[0].name)


@pytest.mark.parametrize("old,new,key", [
    ("record_interval = 0.04", "record_interval = 0.0074", "simulation.record_interval"),
    ("duration = 3.0", "duration = 3.0021", "simulation.duration"),
    ("[1.0, 0.02, 0.0, 0.0]", "[1.0, 20.0, 0.0, 0.0]", "field.keyframes[1]"),
])
def test_check_rejects_off_grid_times_and_absurd_fields(tmp_path, old, new, key):
    path = tmp_path / "bad.toml"
    path.write_text(shipped_text("fig7_unreinforced", (old, new)))
    proc = run_cli("check", str(path))
    assert proc.returncode == 2 and key in proc.stderr, proc.stderr


def test_centreline_runs_from_the_proximal_end_through_the_introducer():
    from tentacle_sim.chain.metrics import centreline
    from tentacle_sim.runs.replay import build_scenario_chain
    from tentacle_sim.chain.insertion import Introducer
    from tentacle_sim.chain.simulator import Simulator

    scenario = load_scenario(ROOT / "models" / "scenarios" / "insertion.toml")
    chain = build_scenario_chain(scenario)
    sim = Simulator(chain, hooks=[Introducer(chain, scenario.insertion)])
    sim.step(1)
    import mujoco

    mujoco.mj_kinematics(chain.model, sim.data)
    line = centreline(chain, sim.data)
    # straight down the axis: z strictly decreasing from the proximal end (36 mm up inside) to the tip
    assert np.all(np.diff(line[:, 2]) < 0)
    assert line[0, 2] == pytest.approx(0.040 - 0.004, abs=1e-4)
    assert line[-1, 2] == pytest.approx(-0.004, abs=1e-4)


@pytest.mark.parametrize("name", ["fig7_unreinforced", "insertion"])
def test_frames_rebuilt_from_stored_states_equal_the_live_ones(name):
    """Recorders are fed after the stepping loop from stored states: the kinematics recomputed
    from a state (mocap carriage included) are bit-identical to those of the live MjData."""
    import mujoco

    from tentacle_sim.chain.insertion import Introducer
    from tentacle_sim.chain.wrench import MagneticWrench
    from tentacle_sim.chain.metrics import centreline, magnet_poses
    from tentacle_sim.runs.replay import StoredFrame, _state, build_scenario_chain, frame_from_state
    from tentacle_sim.chain.simulator import Simulator

    scenario = load_scenario(ROOT / "models" / "scenarios" / f"{name}.toml")
    chain = build_scenario_chain(scenario)
    hooks = [Introducer(chain, scenario.insertion)] if scenario.insertion is not None else []
    sim = Simulator(chain, [MagneticWrench(chain, scenario.applied_field)], hooks)
    sim.step(300)
    mujoco.mj_kinematics(chain.model, sim.data)
    live_poses = magnet_poses(chain, sim.data)
    stored = StoredFrame(1.5, _state(chain.model, sim.data), np.zeros(3), np.zeros(1), 0.0, np.zeros((0, 3)),
                         np.zeros((0, 3)))
    frame = frame_from_state(chain, mujoco.MjData(chain.model), stored)
    np.testing.assert_array_equal(frame.body_positions, sim.data.xpos[chain.body_ids])
    np.testing.assert_array_equal(frame.body_quaternions, sim.data.xquat[chain.body_ids])
    np.testing.assert_array_equal(frame.centreline, centreline(chain, sim.data))
    np.testing.assert_array_equal(frame.magnet_moments, np.array([p.moment for p in live_poses]))
    if scenario.insertion is not None:  # the carriage (mocap) is off its model position: the state carries it
        carriage = chain.model.body("carriage")
        assert np.abs(sim.data.mocap_pos[0] - chain.model.body_pos[carriage.id]).max() > 1e-3


def test_an_interrupt_while_stored_frames_are_written_writes_each_frame_once(tmp_path):
    """Ctrl-C arriving while a block of stored frames is being handed to the recorders: every frame
    reaches the files exactly once (the rest of the block, simulated already, is written on close)."""
    from tentacle_sim.recorders.base import Recorder

    class InterruptOnThirdFrame(Recorder):
        def open(self, info):
            self.n = 0

        def write(self, frame):
            self.n += 1
            if self.n == 3:
                os.kill(os.getpid(), signal.SIGINT)  # held back until this frame is written everywhere

        def close(self):
            pass

    scenario = load_scenario(ROOT / "models" / "scenarios" / "fig7_unreinforced.toml")
    mcap = tmp_path / "once.mcap"
    result = run_replay(scenario, [InterruptOnThirdFrame(), McapRecorder(str(mcap))], stop_signals=(signal.SIGINT,))
    assert result.interrupted
    times = [t for t, _ in read_mcap(mcap).topics["/metrics"]]
    assert times == sorted(set(times)) and len(times) >= 3
    assert times == [round(k * 0.04 * 1e9) for k in range(len(times))]
