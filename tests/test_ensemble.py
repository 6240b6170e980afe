"""Ensembles: each sample is the replay of its own seed and draws, at any worker count."""

import dataclasses
import json
import math

import numpy as np
import pytest

from tentacle_sim.chain.builder import build_chain
from tentacle_sim.cli import main
from tentacle_sim.design.reader import load_design
from tentacle_sim.runs.ensemble import Variation, parse_variation, perturb_design, run_ensemble, wilson_interval
from tentacle_sim.errors import InputError
from tentacle_sim.runs.replay import run_replay
from tentacle_sim.scenario.reader import load_scenario
from test_replay import ROOT, shipped_text

# 1.5 s of the Fig. 7 run: the twist has chosen its sign by then; the expectation asks for a positive one
SHORT = ("duration = 3.0", "duration = 1.5"), ("at = 3.0", "at = 1.5")  # every "at"


@pytest.fixture
def short_fig7(tmp_path):
    text = shipped_text("fig7_unreinforced", *SHORT)
    text += '\n[[expect]]\nmetric = "magnet_2.twist_deg"\nat = 1.5\nmin = 0.0\n'
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def test_each_sample_is_the_replay_with_its_seed_at_any_worker_count(short_fig7):
    one = run_ensemble(short_fig7, 4, workers=1)
    two = run_ensemble(short_fig7, 4, workers=2)
    for a, b in zip(one.samples, two.samples):  # bit-identical (NaN where a metric is undefined)
        assert a.end_metrics.keys() == b.end_metrics.keys()
        np.testing.assert_array_equal(list(a.end_metrics.values()), list(b.end_metrics.values()))
    scenario = load_scenario(short_fig7)
    for k in (0, 3):  # independent: the plain replay with the error's seed set to k
        direct = run_replay(dataclasses.replace(scenario, field_error=dataclasses.replace(scenario.field_error, seed=k)))
        assert one.samples[k].end_metrics["magnet_2.twist_deg"] == direct.metrics["magnet_2.twist_deg"][-1]
    # the sign-of-twist expectation fails exactly on the samples whose end twist is negative
    negative = sum(1 for s in one.samples if s.end_metrics["magnet_2.twist_deg"] < 0)
    summary = one.summary()
    (sign,) = [e for d, e in summary["expectations"].items() if "twist_deg at t=1.5 s: min 0" in d]
    assert sign["failures"] == negative and sign["fail_probability"] == negative / 4
    twist = sorted(s.end_metrics["magnet_2.abs_twist_deg"] for s in one.samples)
    assert summary["metrics"]["magnet_2.abs_twist_deg"]["median"] == pytest.approx(0.5 * (twist[1] + twist[2]), rel=1e-15)


def test_stiffness_perturbation_scales_the_chain_hinges_by_the_drawn_factors():
    design = load_design(ROOT / "models" / "designs" / "two_segment_unreinforced.toml")
    perturbed, drawn = perturb_design(design, [Variation("EI", 0.1), Variation("GJ", 0.2)], np.random.default_rng(7))
    base, new = build_chain(design), build_chain(perturbed)
    ratio = new.stiffness / base.stiffness
    seg_of_hinge = [design.segment_at(base.layout.bodies[int(b)].start).index for b in base.dof_body]
    for i, (r, seg) in enumerate(zip(ratio, seg_of_hinge)):
        kind = "GJ" if i % 3 == 2 else "EI"
        assert r == pytest.approx(drawn[f"segment_{seg}.{kind}_factor"], rel=1e-12)
    assert len({round(f, 12) for f in drawn.values()}) == 4  # two segments, two quantities, four draws


def test_direction_tilt_is_a_unit_vector_at_the_recorded_angle():
    design = load_design(ROOT / "models" / "designs" / "two_segment_unreinforced.toml")
    perturbed, drawn = perturb_design(design, [Variation("direction", 0.05)], np.random.default_rng(3))
    for old, new in zip(design.magnets, perturbed.magnets):
        assert np.linalg.norm(new.direction) == pytest.approx(1.0, abs=1e-15)
        cos = float(new.direction @ old.direction / np.linalg.norm(old.direction))
        assert math.degrees(math.acos(min(1.0, cos))) == pytest.approx(drawn[f"{old.name}.direction_tilt_deg"], abs=1e-9)
        assert 0 < drawn[f"{old.name}.direction_tilt_deg"] < 3 * math.degrees(0.05) * math.sqrt(3)


def test_wilson_interval_closed_forms():
    z = 1.959963984540054
    assert wilson_interval(0, 40) == pytest.approx((0.0, z * z / (40 + z * z)), abs=1e-15)
    lo, hi = wilson_interval(7, 20)
    assert wilson_interval(13, 20) == pytest.approx((1 - hi, 1 - lo), abs=1e-15)  # symmetric in p <-> 1-p
    assert lo < 7 / 20 < hi


@pytest.mark.parametrize("text", ["EI", "EI=abc", "stiffness=0.1", "EI=0", "EI=0.5", "direction=2", "GJ=nan"])
def test_bad_variations_are_refused(text):
    with pytest.raises(InputError, match="--vary"):
        parse_variation(text)


def test_cli_json_keys_and_refusals(short_fig7, tmp_path, capsys):
    assert main(["ensemble", str(short_fig7), "--seeds", "3", "--workers", "1", "--json", "--vary", "GJ=0.05",
                 "--csv", str(tmp_path / "s.csv")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"seeds", "wall_seconds", "metrics", "expectations"} <= set(out) and out["seeds"] == 3
    assert {"median", "p05", "p95", "worst"} <= set(out["metrics"]["magnet_2.twist_deg"])
    assert all("fail_probability" in e for e in out["expectations"].values())
    header = (tmp_path / "s.csv").read_text().splitlines()[0]
    assert header.startswith("scenario,seed,diverged,segment_0.GJ_factor") and len((tmp_path / "s.csv").read_text().splitlines()) == 4
    # no error and no perturbation: every seed is the same run
    assert main(["ensemble", str(short_fig7), "--seeds", "3", "--field-error", "0"]) == 2
    assert "every seed replays the same run" in capsys.readouterr().err
    assert main(["ensemble", str(short_fig7), "--csv", str(short_fig7)]) == 2  # output is the input
    assert "not an input" in capsys.readouterr().err
    assert short_fig7.read_text().startswith("#")
    assert main(["ensemble", str(short_fig7), "--seeds", "0"]) == 2


def test_rollout_on_mujoco_threads_matches_the_per_step_path(short_fig7):
    from tentacle_sim.native.build import plugin_unavailable_reason

    if plugin_unavailable_reason():
        pytest.skip(plugin_unavailable_reason())
    per_step = run_ensemble(short_fig7, 3, workers=1, variations=[Variation("GJ", 0.1)])
    one = run_ensemble(short_fig7, 3, threads=1, variations=[Variation("GJ", 0.1)])
    two = run_ensemble(short_fig7, 3, threads=2, variations=[Variation("GJ", 0.1)])
    assert one.engine == "rollout" and per_step.engine == "processes"
    for a, b, c in zip(per_step.samples, one.samples, two.samples):
        np.testing.assert_array_equal(list(b.end_metrics.values()), list(c.end_metrics.values()))  # any thread count
        assert b.drawn == a.drawn and b.expectations == a.expectations
        for name in ("magnet_2.twist_deg", "magnet_1.bend_deg", "tip.z"):
            assert b.end_metrics[name] == pytest.approx(a.end_metrics[name], rel=1e-9, abs=1e-12)


def test_rollout_refuses_only_what_the_plugin_cannot_model():
    from tentacle_sim.chain.native_wrench import unsupported_by_plugin
    from tentacle_sim.runs.rollout import rollout_unsupported

    for name in ("insertion", "fig7_unreinforced", "epm_pull_and_steer"):  # the introducer runs as inputs now
        scenario = load_scenario(ROOT / "models" / "scenarios" / f"{name}.toml")
        assert rollout_unsupported(scenario) == unsupported_by_plugin(scenario)
    assert rollout_unsupported(load_scenario(ROOT / "models" / "scenarios" / "insertion.toml")) is None


def test_unknown_plot_metric_is_refused_before_any_replay(short_fig7, capsys, monkeypatch):
    import tentacle_sim.runs.ensemble as ensemble

    def no_replays(*a, **k):
        raise AssertionError("replayed before checking --metric")

    monkeypatch.setattr(ensemble, "run_ensemble", no_replays)
    assert main(["ensemble", str(short_fig7), "--seeds", "2", "--metric", "nope"]) == 2
    assert "--metric" in capsys.readouterr().err
