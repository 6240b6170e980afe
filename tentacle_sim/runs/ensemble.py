"""Ensembles: one scenario replayed under many seeded field errors and manufacturing tolerances.

The twist instability is decided by small field errors (another seed can flip the sign of the
twist), so one replay is a sample, not an answer. An ensemble replays sample k = 0 ... N-1 of a
scenario with

- the scenario's field-error model (``[field.error]``, or `field_error` given here) with seed k:
  the constant out-of-plane error keeps its size, relative * |B|, and points along a direction
  drawn from the seed;
- optional relative perturbations (`Variation`), drawn from a generator seeded with (k, 2), so a
  sample is the same whichever worker runs it and however many run: results are identical at any
  worker count.

Each sample's result is its metrics at the end of the run and the pass/fail of each expectation;
`EnsembleResult.summary` gives the distribution of each end metric and the failure probability of
each expectation with its Wilson 95 % interval. Runs on MuJoCo's own threads by default:
`mujoco.rollout` with the native plugin (`tentacle_sim.runs.rollout`), batches of `ROLLOUT_BATCH`
samples on one thread pool, only the frames a result reads computed. Where the plugin does not
load or cannot model the scenario, or when asked (`workers`, ``native=False``), worker processes
replay sample by sample (`replay.run_replay`). docs/ensembles.md says what each costs.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from typing import TYPE_CHECKING

from tentacle_sim.errors import InputError, NotAvailableError

if TYPE_CHECKING:
    from tentacle_sim.design.model import Design
    from tentacle_sim.scenario.model import Scenario

__all__ = ["VARIABLES", "Variation", "parse_variation", "perturb_design", "sample_scenario", "Sample",
           "EnsembleResult", "run_ensemble", "replay_batch", "check_ensemble_input", "wilson_interval",
           "MAX_SAMPLES", "rollout_engine_unavailable"]

VARIABLES = {
    "EI": "bending stiffness of every segment, one factor 1 + rel * z per segment",
    "GJ": "torsional stiffness of every segment, one factor 1 + rel * z per segment",
    "remanence": "remanence of every magnet and magnetized segment, one factor each",
    "direction": "magnetization direction of every magnet and magnetized segment: the unit vector plus "
                 "rel * (a standard normal 3-vector), renormalized (a tilt of about rel radians)",
}
"""What `--vary KEY=REL` can perturb, and how."""

MAX_SAMPLES = 100_000
TRUNCATION = 3.0
"""Draws z are standard normal truncated to +-3 (a factor 1 + rel * z stays positive for rel < 1/3)."""


@dataclass(frozen=True)
class Variation:
    """A relative perturbation of one design quantity.

    Attributes:
        variable: One of `VARIABLES`.
        relative: Standard deviation of the factor (or the tilt, for ``direction``) [-], > 0.
    """

    variable: str
    relative: float


def parse_variation(text: str, source: str = "--vary") -> Variation:
    """``"EI=0.1"`` -> Variation("EI", 0.1); bad text raises InputError naming `source`."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or key not in VARIABLES:
        raise InputError(source, text, f"KEY=REL with KEY one of {', '.join(VARIABLES)}", text)
    try:
        rel = float(value)
    except ValueError:
        raise InputError(source, key, "a relative standard deviation (a number)", value) from None
    limit = 1.0 if key == "direction" else 1.0 / TRUNCATION
    if not (0.0 < rel < limit):
        raise InputError(source, key, f"a relative standard deviation in (0, {limit:.3g})"
                         + ("" if key == "direction" else " (so every factor stays positive)"), value)
    return Variation(key, rel)


def _draw(rng: np.random.Generator, size=None) -> np.ndarray:
    return np.clip(rng.standard_normal(size), -TRUNCATION, TRUNCATION)


def _tilted(direction: np.ndarray, relative: float, rng: np.random.Generator) -> np.ndarray:
    v = np.asarray(direction, float) + relative * _draw(rng, 3)
    return v / np.linalg.norm(v)


def perturb_design(design: Design, variations: Sequence[Variation], rng: np.random.Generator):
    """`design` with each variation applied; draws in a fixed order (segments, then magnets).

    Returns:
        (perturbed design, {name: factor or tilt [rad]} of what was drawn, for the record).
    """
    from tentacle_sim.design.stiffness import segment_stiffness

    drawn: dict[str, float] = {}
    by_name = {v.variable: v.relative for v in variations}
    segments = list(design.segments)
    for i, seg in enumerate(segments):
        stiffness = seg.stiffness or segment_stiffness(seg, design.source)
        changes = {}
        if "EI" in by_name:
            f = 1.0 + by_name["EI"] * float(_draw(rng))
            drawn[f"segment_{i}.EI_factor"] = f
            changes.update(EI=stiffness.EI * f, EI2=None if stiffness.EI2 is None else stiffness.EI2 * f)
        if "GJ" in by_name:
            f = 1.0 + by_name["GJ"] * float(_draw(rng))
            drawn[f"segment_{i}.GJ_factor"] = f
            changes.update(GJ=stiffness.GJ * f)
        if changes:
            seg = dataclasses.replace(seg, stiffness=dataclasses.replace(stiffness, **changes))
        if seg.magnetization is not None:
            seg = dataclasses.replace(seg, magnetization=_perturb_magnetic(seg.magnetization, f"segment_{i}",
                                                                           by_name, rng, drawn))
        segments[i] = seg
    magnets = list(design.magnets)
    for i, m in enumerate(magnets):
        magnets[i] = _perturb_magnetic(m, m.name, by_name, rng, drawn)
    return dataclasses.replace(design, segments=tuple(segments), magnets=tuple(magnets)), drawn


def _perturb_magnetic(item, label: str, by_name: dict, rng: np.random.Generator, drawn: dict):
    """A magnet or a segment's magnetization (both have ``remanence`` and ``direction``), perturbed."""
    if "remanence" in by_name:
        f = 1.0 + by_name["remanence"] * float(_draw(rng))
        drawn[f"{label}.remanence_factor"] = f
        item = dataclasses.replace(item, remanence=item.remanence * f)
    if "direction" in by_name:
        d = _tilted(item.direction, by_name["direction"], rng)
        drawn[f"{label}.direction_tilt_deg"] = _angle_deg(item.direction, d)
        item = dataclasses.replace(item, direction=d)
    return item


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, float) / np.linalg.norm(a)
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b)))))


def sample_scenario(scenario: Scenario, index: int, variations: Sequence[Variation] = (), field_error=None):
    """Sample `index` of an ensemble: seed `index` for the field error, perturbations from (index, 2).

    Args:
        scenario: The nominal `Scenario`.
        index: Sample number k >= 0.
        variations: Design perturbations.
        field_error: A `FieldError` replacing the scenario's (its seed is replaced by k), or None.

    Returns:
        (scenario of sample k, {quantity: drawn factor or tilt}).
    """
    error = field_error if field_error is not None else scenario.field_error
    error = dataclasses.replace(error, seed=int(index))
    design, drawn = perturb_design(scenario.design, variations, np.random.default_rng([int(index), 2]))
    return dataclasses.replace(scenario, design=design, field_error=error), drawn


@dataclass(frozen=True)
class Sample:
    """What one replay of the ensemble gave.

    Attributes:
        index: Sample number (the field error's seed).
        end_metrics: Metric name -> value at the last recorded frame (NaN when undefined).
        expectations: Expectation description -> passed.
        drawn: Perturbation factors / tilts of this sample.
        diverged: The divergence message, or None.
    """

    index: int
    end_metrics: dict[str, float]
    expectations: dict[str, bool]
    drawn: dict[str, float]
    diverged: str | None


def _replay_sample(scenario: Scenario, index: int, variations, field_error, native: bool | None = None) -> Sample:
    from tentacle_sim.runs.replay import run_replay

    from tentacle_sim.chain import model_cache

    sample, drawn = sample_scenario(scenario, index, variations, field_error)
    # a perturbed design is built once: no model file for it
    with model_cache.bypassed() if variations else contextlib.nullcontext():
        return _sample_of(index, run_replay(sample, native=native), drawn)


def _sample_of(index: int, result, drawn: dict) -> Sample:
    """A `Sample` from a replay result (or a `native.rollout.RolloutReplay`)."""
    end = {name: float(values[-1]) if len(values) else math.nan for name, values in result.metrics.items()}
    checks = {}
    for i, e in enumerate(result.expectations):
        name = e.expectation.describe()
        checks[name if name not in checks else f"{name} (#{i + 1})"] = bool(e.passed) and result.diverged is None
    return Sample(index, end, checks, drawn, result.diverged)


def replay_batch(scenario: Scenario, indices: Sequence[int], variations=(), field_error=None,
                 native: bool | None = None) -> list[Sample]:
    """Samples `indices` of `scenario` (a unit of work for a cluster): on `mujoco.rollout` (one
    thread) where the native plugin loads and models the scenario and `native` is not False, else
    replay by replay; the samples are the same either way as in `run_ensemble`."""
    indices = [int(k) for k in indices]
    if native is not False and rollout_engine_unavailable(scenario) is None:
        try:
            samples = []
            for start in range(0, len(indices), ROLLOUT_BATCH):
                samples += _rollout_indices(scenario, indices[start:start + ROLLOUT_BATCH], tuple(variations),
                                            field_error, 1, None)
            return samples
        except NotAvailableError:  # inputs the plan does not know (runs.blocks): replay by replay
            pass
    return [_replay_sample(scenario, k, tuple(variations), field_error, native) for k in indices]


def rollout_engine_unavailable(scenario: Scenario) -> str | None:
    """Why `scenario`'s samples cannot run on MuJoCo's threads (one line: the plugin does not load
    or does not model it), or None."""
    from tentacle_sim.native.build import plugin_unavailable_reason
    from tentacle_sim.runs.rollout import rollout_unsupported

    return rollout_unsupported(scenario) or plugin_unavailable_reason()


# worker processes load the scenario once (the initializer), then replay samples by index
_WORKER: dict = {}


def _init_worker(path: str, variations, field_error, native=None) -> None:
    from tentacle_sim.scenario.reader import load_scenario

    _WORKER.update(scenario=load_scenario(path), variations=variations, field_error=field_error, native=native)


def _worker_sample(index: int) -> Sample:
    return _replay_sample(_WORKER["scenario"], index, _WORKER["variations"], _WORKER["field_error"],
                          _WORKER["native"])


def wilson_interval(failures: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default) [-]."""
    if n == 0:
        return (0.0, 1.0)
    p = failures / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class EnsembleResult:
    """An ensemble's samples, in index order.

    Attributes:
        scenario: Scenario name.
        samples: One per index 0 ... N-1.
        variations: The design perturbations.
        field_error_relative: Relative size of the constant field error [-].
        workers: Worker processes (or MuJoCo threads, with `engine` "rollout") used.
        engine: "processes" (per-step replays) or "rollout" (MuJoCo's threads).
        wall_seconds: Wall time of all replays [s].
    """

    scenario: str
    samples: tuple[Sample, ...]
    variations: tuple[Variation, ...]
    field_error_relative: float
    workers: int
    wall_seconds: float
    engine: str = "processes"

    def values(self, metric: str) -> np.ndarray:
        """End values of `metric` over the samples that did not diverge, in index order."""
        return np.array([s.end_metrics[metric] for s in self.samples if s.diverged is None], float)

    def summary(self) -> dict:
        """Distribution of each end metric and failure probability of each expectation (JSON-ready).

        Per metric: median, p05, p95 (linear-interpolated percentiles over the finite values),
        worst (the value farthest from the median), count of finite values. Per expectation: the
        fraction of samples where it failed (a diverged sample fails every expectation), with its
        Wilson 95 % interval.
        """
        metrics = {}
        names = self.samples[0].end_metrics.keys() if self.samples else ()
        for name in names:
            v = self.values(name)
            v = v[np.isfinite(v)]
            if v.size == 0:
                metrics[name] = {"median": None, "p05": None, "p95": None, "worst": None, "count": 0}
                continue
            median = float(np.median(v))
            metrics[name] = {"median": median, "p05": float(np.percentile(v, 5)),
                             "p95": float(np.percentile(v, 95)),
                             "worst": float(v[np.argmax(np.abs(v - median))]), "count": int(v.size)}
        expectations = {}
        n = len(self.samples)
        for desc in (self.samples[0].expectations if self.samples else ()):
            failures = sum(1 for s in self.samples if not s.expectations.get(desc, False))
            lo, hi = wilson_interval(failures, n)
            expectations[desc] = {"fail_probability": failures / n, "failures": failures,
                                  "fail_probability_95": [lo, hi]}
        return {"scenario": self.scenario, "seeds": n, "workers": self.workers, "engine": self.engine,
                "wall_seconds": self.wall_seconds,
                "field_error_relative": self.field_error_relative,
                "variations": {v.variable: v.relative for v in self.variations},
                "diverged": sum(1 for s in self.samples if s.diverged is not None),
                "metrics": metrics, "expectations": expectations}


def check_ensemble_input(scenario: Scenario, seeds: int, variations, field_error):
    """The field-error model of the ensemble; InputError for a bad count or identical samples."""
    if not (isinstance(seeds, int) and 1 <= seeds <= MAX_SAMPLES):
        raise InputError("--seeds", "seeds", f"a whole number of samples in [1, {MAX_SAMPLES}]", seeds)
    error = field_error if field_error is not None else scenario.field_error
    if error.relative == 0.0 and error.noise == 0.0 and not variations:
        raise InputError(str(scenario.path), "field.error",
                         "a field error (relative or noise > 0) or a --vary perturbation: without either, "
                         "every seed replays the same run", "no error and no perturbation")
    return error


ROLLOUT_BATCH = 256
"""Most samples handed to `mujoco.rollout` at a time (bounds the memory of inputs and states)."""
MIN_ROLLOUT_BATCH = 32
"""Fewest samples in a batch (of a large enough ensemble): each batch compiles its model once."""


def _rollout_indices(scenario: Scenario, indices: Sequence[int], variations, field_error, threads: int,
                     pool) -> list[Sample]:
    """Samples `indices` in one `mujoco.rollout` batch."""
    from tentacle_sim.runs.rollout import rollout_replays

    batch = [sample_scenario(scenario, k, variations, field_error) for k in indices]
    if not variations:  # one model for the batch: the designs are the same object
        batch = [(dataclasses.replace(s, design=batch[0][0].design), d) for s, d in batch]
    results = rollout_replays([s for s, _ in batch], threads=threads, pool=pool)
    return [_sample_of(k, result, drawn) for k, (_, drawn), result in zip(indices, batch, results)]


class _SerializedPool:
    """One `mujoco.rollout.Rollout` shared by two Python threads, one call at a time: never more
    than its threads step at once, while the other thread runs its batch's Python (metrics)."""

    def __init__(self, pool):
        import threading

        self.pool, self.lock = pool, threading.Lock()

    def rollout(self, *args, **kwargs):
        with self.lock:
            return self.pool.rollout(*args, **kwargs)


def _rollout_samples(scenario: Scenario, seeds: int, variations, field_error, threads: int, progress) -> list[Sample]:
    """All samples on `mujoco.rollout`, two batches in flight on one thread pool: while one batch
    steps on MuJoCo's threads (which release the GIL), the other's metrics run in Python."""
    from concurrent.futures import ThreadPoolExecutor

    from mujoco import rollout

    from tentacle_sim.native.build import load_plugin

    load_plugin()  # registered once, here, before two threads compile models
    size = min(ROLLOUT_BATCH, max(MIN_ROLLOUT_BATCH, -(-seeds // 4)))  # a few batches, so they overlap
    samples: list[Sample] = []
    with rollout.Rollout(nthread=threads if threads > 1 else 0) as pool:
        shared = _SerializedPool(pool)

        def batch(start: int) -> list[Sample]:
            return _rollout_indices(scenario, range(start, min(seeds, start + size)), variations, field_error,
                                    threads, shared)

        executor = ThreadPoolExecutor(max_workers=2)
        try:
            for result in executor.map(batch, range(0, seeds, size)):  # in seed order
                samples += result
                if progress:
                    progress(len(samples))
        finally:  # on Ctrl-C: no new batch starts; the running ones end before the pool closes
            executor.shutdown(wait=True, cancel_futures=True)
    return samples


def run_ensemble(scenario_path: str | Path, seeds: int, *, variations: Sequence[Variation] = (),
                 field_error=None, workers: int | None = None, threads: int | None = None,
                 progress: Callable[[int], None] | None = None, native: bool | None = None) -> EnsembleResult:
    """Replay samples 0 ... seeds-1 of the scenario file (see the module docstring).

    Which engine: `threads` given, MuJoCo's threads (`mujoco.rollout` with the native plugin; see
    `tentacle_sim.runs.rollout`); `workers` given (and no `threads`), or `native` False, worker
    processes replaying sample by sample; neither, MuJoCo's threads (one per CPU core) wherever
    the plugin loads and models the scenario, else worker processes.

    Args:
        scenario_path: Scenario file.
        seeds: Number of samples N, 1 <= N <= `MAX_SAMPLES`.
        variations: Design perturbations.
        field_error: A `FieldError` replacing the scenario's (seeded per sample), or None.
        workers: Worker processes (default: the CPU count, at most N); 1 runs in this process.
        threads: MuJoCo threads (NotAvailableError / OSError when the plugin cannot model the
            scenario or does not load; worker processes when the model needs per-step inputs the
            rollout plan does not know, `runs.blocks.replay_inputs`: `engine` says which ran).
        progress: Called with the number of samples done.
        native: False: the numpy m x B path in every replay (worker processes; a check). None or
            True: the native plugin wherever it loads (see `replay.run_replay`).

    Raises:
        InputError: a bad count, or an ensemble whose samples would all be the same run.
    """
    from tentacle_sim.scenario.reader import load_scenario

    scenario = load_scenario(scenario_path)
    error = check_ensemble_input(scenario, seeds, variations, field_error)
    variations = tuple(variations)
    chosen = threads is None and workers is None and native is not False
    if chosen and rollout_engine_unavailable(scenario) is None:
        threads = os.cpu_count() or 1
    if native is False:
        threads = None
    workers = max(1, min(workers or os.cpu_count() or 1, seeds))
    tic = time.perf_counter()
    samples = []
    if threads is not None:
        try:
            samples = _rollout_samples(scenario, seeds, variations, field_error, threads, progress)
        except NotAvailableError:  # per-step inputs the plan does not know (runs.blocks): replay by replay
            threads, samples = None, []
        else:
            workers = threads
    if threads is None and workers == 1:
        for k in range(seeds):
            samples.append(_replay_sample(scenario, k, variations, field_error, native))
            if progress:
                progress(k + 1)
    elif threads is None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")  # no inherited MuJoCo or BLAS state
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                 initargs=(str(scenario_path), variations, field_error, native)) as pool:
            chunk = max(1, seeds // (8 * workers))
            for k, sample in enumerate(pool.map(_worker_sample, range(seeds), chunksize=chunk)):
                samples.append(sample)
                if progress:
                    progress(k + 1)
    return EnsembleResult(scenario.name, tuple(samples), variations, error.relative, workers,
                          time.perf_counter() - tic, "rollout" if threads is not None else "processes")
