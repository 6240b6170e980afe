"""Ensembles on mujoco.rollout: only the frames a result reads, the same at any thread count, the
replay's numbers, through the introducer too."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tentacle_sim.runs.ensemble import replay_batch, run_ensemble, sample_scenario
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.runs.rollout import needed_frames, rollout_replays, stability_checks
from tentacle_sim.scenario.expectations import Expectation, evaluate_all
from tentacle_sim.scenario.reader import load_scenario
from test_replay import ROOT, shipped_text


@pytest.fixture(autouse=True)
def _plugin():
    from tentacle_sim.native.build import plugin_unavailable_reason

    if plugin_unavailable_reason():
        pytest.skip(plugin_unavailable_reason())


def _short(name, duration):
    scenario = load_scenario(ROOT / "models" / "scenarios" / f"{name}.toml")
    return dataclasses.replace(scenario, simulation=dataclasses.replace(scenario.simulation, duration=duration))


def test_expectations_on_the_needed_frames_are_those_on_every_frame():
    rng = np.random.default_rng(5)
    times = np.round(np.arange(0, 76) * 0.04, 9)
    series = {"a": rng.standard_normal(76), "b": rng.standard_normal(76)}
    series["b"][40] = np.nan  # a NaN next to an interpolated time
    exps = [Expectation("a", at=1.5, max=0.5), Expectation("a", at=3.0, min=-1.0), Expectation("b", at=1.61, max=9.0),
            Expectation("b", interval=(0.5, 0.9), abs_max=1.0), Expectation("a", interval=(2.9, 4.0), max=2.0),
            Expectation("a", at=0.0, max=5.0)]
    full = evaluate_all(exps, times, series)
    frames, checks = needed_frames(exps[1:3], times, 0.1)  # neither reads the first frame
    assert frames[0] > 0 and frames[-1] == 75
    keep = np.concatenate(([0], frames))  # the span's start, its values unread (NaN)
    part = evaluate_all(exps[1:3], times[keep], {k: np.concatenate(([np.nan], v[frames])) for k, v in series.items()})
    for f, p in zip(full[1:3], part):
        assert (f.passed, f.time, f.message) == (p.passed, p.time, p.message)
        assert f.value == p.value or (np.isnan(f.value) and np.isnan(p.value))
    frames, checks = needed_frames(exps, times, 0.1)
    assert frames[0] == 0 and frames[-1] == 75 and len(frames) < 40
    part = evaluate_all(exps, times[frames], {k: v[frames] for k, v in series.items()})
    for f, p in zip(full, part):
        assert (f.passed, f.time, f.message) == (p.passed, p.time, p.message)
        assert f.value == p.value or (np.isnan(f.value) and np.isnan(p.value))
    # every needed frame reads the latest stability check at or before it, and that check is computed
    all_checks = stability_checks(times, 0.1)
    assert all_checks.tolist() == list(range(0, 76, 3))  # 0.12 s apart at 0.04 s frames
    for f in frames:
        assert all_checks[all_checks <= f].max() in frames[checks]
    whole = needed_frames([Expectation("a", max=1.0)], times, 0.1)[0]
    assert whole.tolist() == list(range(76))


@pytest.mark.parametrize("name, duration", [("fig7_unreinforced", 1.5), ("insertion", 2.0)])
def test_each_sample_is_its_replay_at_the_computed_frames(name, duration):
    scenario = _short(name, duration)
    samples = [sample_scenario(scenario, k)[0] for k in range(3)]
    samples = [dataclasses.replace(s, design=samples[0].design) for s in samples]
    results = rollout_replays(samples, threads=2)
    for s, r in zip(samples, results):
        direct = run_replay(s)
        index = [int(np.flatnonzero(np.isclose(direct.times, t, atol=1e-12))[0]) for t in r.times]
        for key, values in r.metrics.items():
            if key == "contact.force":  # the frame's own contacts, not the step's before it
                continue
            # the first frame starts the span; its values are computed only when an expectation reads them
            assert np.isnan(values[0]) or values[0] == pytest.approx(direct.metrics[key][0], rel=1e-9, abs=1e-12)
            np.testing.assert_allclose(values[1:], direct.metrics[key][index][1:], rtol=1e-9, atol=1e-12, err_msg=key)
        assert [e.passed for e in r.expectations] == [e.passed for e in direct.expectations]


@pytest.mark.parametrize("name", ["fig7_unreinforced", "insertion"])
def test_failure_probabilities_are_identical_at_one_and_two_threads(name, tmp_path):
    edits = {"fig7_unreinforced": [("duration = 3.0", "duration = 1.5"), ("at = 3.0", "at = 1.5")],
             "insertion": [("duration = 5.0", "duration = 2.5"), ("at = 5.0", "at = 2.5")]}[name]
    text = shipped_text(name, *edits) + '\n[[expect]]\nmetric = "magnet_2.twist_deg"\nat = 1.0\nmin = 0.0\n'
    path = tmp_path / "short.toml"
    path.write_text(text)
    one = run_ensemble(path, 12, threads=1)
    two = run_ensemble(path, 12, threads=2)
    default = run_ensemble(path, 12)
    assert one.engine == two.engine == default.engine == "rollout"
    assert one.summary()["expectations"] == two.summary()["expectations"] == default.summary()["expectations"]
    for a, b in zip(one.samples, two.samples):
        np.testing.assert_array_equal(list(a.end_metrics.values()), list(b.end_metrics.values()))
    sign = [e for d, e in one.summary()["expectations"].items() if "twist_deg at t=1 s" in d][0]
    if name == "fig7_unreinforced":  # the seeds split: the check can tell the thread counts apart
        assert 0 < sign["failures"] < 12
    # a cluster's unit of work (one batch, one thread) gives the same samples
    batch = replay_batch(load_scenario(path), range(4, 8))
    for a, b in zip(batch, one.samples[4:8]):
        assert a.index == b.index and a.expectations == b.expectations
        np.testing.assert_array_equal(list(a.end_metrics.values()), list(b.end_metrics.values()))


def test_numpy_ensemble_is_the_check_of_the_native_one(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(shipped_text("fig7_unreinforced", ("duration = 3.0", "duration = 1.0"), ("at = 3.0", "at = 1.0")))
    native = run_ensemble(path, 3, threads=1)
    numpy = run_ensemble(path, 3, native=False, workers=1)
    assert numpy.engine == "processes"
    for a, b in zip(native.samples, numpy.samples):
        assert a.expectations == b.expectations
        for key in a.end_metrics:
            assert a.end_metrics[key] == pytest.approx(b.end_metrics[key], rel=1e-9, abs=1e-9, nan_ok=True)


def test_cli_ensemble_runs_on_mujoco_threads_by_default(tmp_path, capsys):
    import json

    from tentacle_sim.cli import main

    path = tmp_path / "short.toml"
    path.write_text(shipped_text("fig7_unreinforced", ("duration = 3.0", "duration = 0.5"), ("at = 3.0", "at = 0.5")))
    engines = {}
    for option in ([], ["--numpy", "--workers", "1"], ["--threads", "1"]):
        assert main(["ensemble", str(path), "--seeds", "2", "--json", "--quiet", *option]) == 0
        engines[" ".join(option)] = json.loads(capsys.readouterr().out)["engine"]
    assert engines == {"": "rollout", "--numpy --workers 1": "processes", "--threads 1": "rollout"}
    assert main(["ensemble", str(path), "--seeds", "2", "--numpy", "--threads", "2"]) == 2
    assert "--numpy" in capsys.readouterr().err


def test_perturbed_designs_through_the_introducer_match_their_replays(tmp_path):
    from tentacle_sim.runs.ensemble import Variation

    path = tmp_path / "short.toml"
    path.write_text(shipped_text("insertion", ("duration = 5.0", "duration = 2.5"), ("at = 5.0", "at = 2.5")))
    vary = [Variation("GJ", 0.1), Variation("EI", 0.05)]
    one = run_ensemble(path, 3, threads=1, variations=vary)  # one model and one introducer per sample
    two = run_ensemble(path, 3, threads=2, variations=vary)
    per_step = run_ensemble(path, 3, workers=1, variations=vary)
    for a, b, c in zip(one.samples, two.samples, per_step.samples):
        np.testing.assert_array_equal(list(a.end_metrics.values()), list(b.end_metrics.values()))
        assert a.drawn == c.drawn and a.expectations == c.expectations
        for name in ("magnet_2.twist_deg", "magnet_1.bend_deg", "tip.x", "tip.z"):
            assert a.end_metrics[name] == pytest.approx(c.end_metrics[name], rel=1e-9, abs=1e-12)


def test_an_external_magnet_ensemble_runs_on_mujoco_threads_as_its_replays(tmp_path):
    from tentacle_sim.runs.ensemble import Variation

    path = ROOT / "models" / "scenarios" / "epm_pull_and_steer.toml"  # a whole-run expectation: every frame
    vary = [Variation("GJ", 0.05)]
    one = run_ensemble(path, 3, threads=1, variations=vary)
    two = run_ensemble(path, 3, threads=2, variations=vary)
    per_step = run_ensemble(path, 3, workers=1, variations=vary)
    assert one.engine == two.engine == "rollout"  # the magnet's poses are inputs, its reach read after blocks
    for a, b, c in zip(one.samples, two.samples, per_step.samples):
        np.testing.assert_array_equal(list(a.end_metrics.values()), list(b.end_metrics.values()))
        assert a.expectations == c.expectations and a.diverged == c.diverged
        for name in ("magnet_1.twist_deg", "magnet_1.bend_deg", "tip.x", "tip.y", "tip.z"):
            assert a.end_metrics[name] == pytest.approx(c.end_metrics[name], rel=1e-9, abs=1e-12)


def test_a_sample_whose_magnet_enters_the_body_stops_with_the_replays_message(tmp_path):
    from tentacle_sim.runs.ensemble import Variation
    from tentacle_sim.shipped import DESIGNS_DIR

    path = tmp_path / "s.toml"  # 4.5 mm beside the tip magnet: the tip bends onto it and the state blows up
    path.write_text(f"[scenario]\ndesign = '{DESIGNS_DIR / 'single_segment_20mm.toml'}'\n[simulation]\n"
                    "duration = 0.2\ngravity = false\n[[field.dipole]]\nname = 'epm'\n"
                    "keyframes = [[0.0, 0.0045, 0.0, -0.018, 0.05, 0.0, 0.0]]\n")
    vary = [Variation("GJ", 0.05)]
    ensemble = run_ensemble(path, 2, threads=1, variations=vary)
    replays = run_ensemble(path, 2, workers=1, variations=vary)
    assert ensemble.engine == "rollout"
    for a, b in zip(ensemble.samples, replays.samples):
        assert b.diverged and "'epm'" in b.diverged and "section radius" in b.diverged
        assert a.diverged == b.diverged
