"""Recompute a stiffness cache's stale entries at today's ``METHOD_VERSION``, from their stored inputs.

Run (``scripts/maintenance/recompute_stiffness_cache.py``) after a METHOD_VERSION bump: the numbers a
given input produces changed, so every entry of another version is dead weight. Each file's
physical inputs are kept; the fibre model and the mesh level become today's defaults
(``DEFAULT_FIBER_MODEL``, mesh ``"default"``), the fibre Poisson ratio the named fibre's (else
``DEFAULT_FIBER_POISSON``). Each new result is written under its new key before the stale file is
removed, so an interrupted run loses nothing: a rerun removes the stale files whose new entry is
already there and recomputes the rest. A file that is not a cache entry (not JSON, no valid
inputs) is named and left alone, never deleted.

Cells above `BIG_DOFS` unknowns (about 10 GiB of factorization each) run ``max_big`` at a time, so
two of them never share a 24 GiB machine.

Public API:
    recompute(cache_dir, *, workers, max_big, log, warn) -> RecomputeReport
    entry_design(inputs) -> HelixDesign      (today's design for a stored entry's inputs)
    cell_dofs(design, mesh) -> int
    recompute_entry(path, cache_dir) -> (path, new file name, GJ/GJ0, runtime [s])
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

__all__ = ["BIG_DOFS", "RecomputeReport", "entry_design", "cell_dofs", "recompute_entry", "recompute"]

BIG_DOFS = 120_000
"""Cells with more unknowns than this run at most ``max_big`` at a time (memory)."""


@dataclass
class RecomputeReport:
    """What `recompute` did to one cache folder."""

    folder: Path
    recomputed: list[tuple[str, str]] = field(default_factory=list)
    """(stale file name, new file name), in the order they finished."""
    already_done: int = 0
    """Stale files removed because their new entry was already there (an interrupted run's)."""
    skipped: list[tuple[str, str]] = field(default_factory=list)
    """(file name, why): files that are not cache entries, left alone."""


def entry_design(inputs: Mapping):
    """Today's `HelixDesign` for a cache entry's stored ``inputs``: the fibre model becomes today's
    default, the fibre Poisson ratio the named fibre's (else the default).

    Raises:
        KeyError, TypeError, ValueError: when ``inputs`` are not those of a `HelixDesign`.
    """
    from tentacle_sim.homogenization.section import DEFAULT_FIBER_POISSON, HelixDesign
    from tentacle_sim.materials import FIBERS

    kept = {k: v for k, v in inputs.items() if k not in ("fiber_model", "fiber_poisson")}
    fiber = FIBERS.get(kept.get("fiber", ""))
    nu_f = fiber.poisson_ratio if fiber is not None else DEFAULT_FIBER_POISSON
    return HelixDesign(**kept, fiber_poisson=nu_f)


def cell_dofs(design, mesh="default") -> int:
    """3 per node of the design's triquadratic cell mesh at ``mesh`` (periodic faces not merged:
    the measure `BIG_DOFS` was set in)."""
    from tentacle_sim.homogenization.cell import mesh_for

    cell, _ = mesh_for(design, mesh)
    return 3 * int(cell.mesh.doflocs.shape[1])


def recompute_entry(path: str | Path, cache_dir: str | Path) -> tuple[str, str, float, float]:
    """Homogenize the entry at ``path`` under today's method and store it in ``cache_dir``.

    Leaves ``path`` in place (`recompute` removes it once this returns). A worker function:
    picklable by name, its arguments plain strings or paths.

    Returns:
        ``(str(path), new file name, GJ / GJ0, runtime [s])``.
    """
    from tentacle_sim.homogenization.cache import store_result
    from tentacle_sim.homogenization.section import homogenize_design

    design = entry_design(json.loads(Path(path).read_text())["inputs"])
    res = homogenize_design(design)
    new = store_result(design, "default", res, cache_dir)
    return str(path), new.name, res.GJ / res.GJ0, res.runtime_s


def _stdout(line: str) -> None:
    print(line, flush=True)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def recompute(cache_dir: str | Path, *, workers: int = 2, max_big: int = 1,
              log: Callable[[str], None] = _stdout,
              warn: Callable[[str], None] = _stderr) -> RecomputeReport:
    """Recompute every entry of ``cache_dir`` whose method version is not today's.

    Args:
        cache_dir: A stiffness cache folder (e.g. the shipped ``models/stiffness``).
        workers: Worker processes (each solves one cell at a time).
        max_big: Cells above `BIG_DOFS` unknowns solved at once, at most.
        log: Called with each progress line (the count to do, one line per entry finished, the
            total).
        warn: Called with one line per file left alone.

    Raises:
        NotADirectoryError: ``cache_dir`` is not a folder (nothing is done).
        ValueError: ``workers`` or ``max_big`` below 1.
    """
    from tentacle_sim.homogenization.cache import cache_path
    from tentacle_sim.homogenization.section import METHOD_VERSION

    if workers < 1 or max_big < 1:
        raise ValueError(f"workers and max_big: expected integers >= 1, found {workers} and {max_big}")
    folder = Path(cache_dir)
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder}: not a folder (expected a stiffness cache folder)")
    report = RecomputeReport(folder)
    stale = []
    for path in sorted(folder.glob("*.json")):
        try:
            data = json.loads(path.read_text())
            design = entry_design(data["inputs"])
        except (OSError, ValueError, KeyError, TypeError) as err:  # left as it is, never deleted
            reason = (f"expected a stiffness-cache entry with valid inputs, found "
                      f"{type(err).__name__}: {err}")
            report.skipped.append((path.name, reason))
            warn(f"skip {path.name}: {reason}")
            continue
        if data.get("method_version") == METHOD_VERSION:
            continue
        if cache_path(design, "default", folder).exists():  # done by an earlier, interrupted run
            path.unlink()
            report.already_done += 1
            continue
        first = design.fiber != ""  # named fibres: the shipped designs'
        stale.append((path, cell_dofs(design), first))
    log(f"{folder}: {len(stale)} entries to recompute ({report.already_done} already done)")
    # the shipped designs' entries first, then big cells first (the other worker takes small ones)
    stale.sort(key=lambda e: (not e[2], -e[1]))
    big = [str(p) for p, n, _ in stale if n > BIG_DOFS]
    small = [str(p) for p, n, _ in stale if n <= BIG_DOFS]
    total = len(stale)
    tic = time.perf_counter()
    if total:
        with ProcessPoolExecutor(workers) as pool:
            running = {}
            n_big = 0
            while big or small or running:
                while len(running) < workers and (big or small):
                    if big and n_big < max_big:
                        p, is_big = big.pop(0), True
                    elif small:
                        p, is_big = small.pop(0), False
                    else:
                        break
                    running[pool.submit(recompute_entry, p, str(folder))] = is_big
                    n_big += is_big
                fut = next(as_completed(running))
                n_big -= running.pop(fut)
                old, new, ratio, secs = fut.result()
                Path(old).unlink()
                report.recomputed.append((Path(old).name, new))
                log(f"[{len(report.recomputed)}/{total}] {Path(old).name} -> {new}: GJ/GJ0 {ratio:.4f} "
                    f"({secs:.0f} s; {time.perf_counter() - tic:.0f} s elapsed)")
    log(f"done: {total} recomputed in {time.perf_counter() - tic:.0f} s")
    return report
