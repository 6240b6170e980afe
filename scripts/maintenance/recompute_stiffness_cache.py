"""Recompute every entry of a stiffness cache at today's METHOD_VERSION, from its stored inputs.

    python scripts/recompute_stiffness_cache.py [CACHE_DIR] [--workers W] [--max-big 1]

Run after a METHOD_VERSION bump (the numbers a given input produces changed). Each file's
physical inputs are kept; the fibre model and the mesh level become today's defaults
(``DEFAULT_FIBER_MODEL``, mesh "default"), the fibre Poisson ratio the named fibre's (else the
default). Each new result is written under its new key before the stale file is removed, so an
interrupted run loses nothing: run it again and it skips what is done. Cells above
``BIG_DOFS`` unknowns (about 10 GiB of factorization each) run ``--max-big`` at a time, so two
of them never share a 24 GiB machine. Default CACHE_DIR: the shipped ``models/stiffness``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

BIG_DOFS = 120_000


def _design(inputs: dict):
    from tentacle_sim.homogenization.section import DEFAULT_FIBER_POISSON, HelixDesign
    from tentacle_sim.materials import FIBERS

    kept = {k: v for k, v in inputs.items() if k not in ("fiber_model", "fiber_poisson")}
    fiber = FIBERS.get(kept.get("fiber", ""))
    nu_f = fiber.poisson_ratio if fiber is not None else DEFAULT_FIBER_POISSON
    return HelixDesign(**kept, fiber_poisson=nu_f)


def _dofs(design) -> int:
    """Unknowns of the cell at the default mesh (3 per node of the triquadratic mesh)."""
    from tentacle_sim.homogenization.section import _mesh_for

    cell, _ = _mesh_for(design, "default")
    return 3 * int(cell.mesh.doflocs.shape[1])


def _solve(path: str, cache_dir: str) -> tuple[str, str, float, float]:
    from tentacle_sim.homogenization.cache import _store
    from tentacle_sim.homogenization.section import homogenize_design

    design = _design(json.loads(Path(path).read_text())["inputs"])
    res = homogenize_design(design)
    new = _store(design, "default", res, cache_dir)
    return path, new.name, res.GJ / res.GJ0, res.runtime_s


def main() -> int:
    from tentacle_sim.homogenization.cache import cache_path
    from tentacle_sim.homogenization.section import METHOD_VERSION
    from tentacle_sim.shipped import SHIPPED_STIFFNESS_DIR

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache_dir", nargs="?", default=str(SHIPPED_STIFFNESS_DIR))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-big", type=int, default=1)
    args = ap.parse_args()
    folder = Path(args.cache_dir)
    if not folder.is_dir():
        print(f"{folder}: not a folder (expected a stiffness cache folder)", file=sys.stderr)
        return 2
    stale, done = [], 0
    for path in sorted(folder.glob("*.json")):
        try:
            data = json.loads(path.read_text())
            design = _design(data["inputs"])
        except (OSError, ValueError, KeyError, TypeError) as err:  # left as it is, never deleted
            print(f"skip {path.name}: expected a stiffness-cache entry with valid inputs, found "
                  f"{type(err).__name__}: {err}", file=sys.stderr)
            continue
        if data.get("method_version") == METHOD_VERSION:
            continue
        target = cache_path(design, "default", folder)
        if target.exists():  # done by an earlier, interrupted run
            path.unlink()
            done += 1
            continue
        first = design.fiber != ""  # named fibres: the shipped designs'
        stale.append((path, _dofs(design), first))
    print(f"{folder}: {len(stale)} entries to recompute ({done} already done)", flush=True)
    # the shipped designs' entries first, then big cells first (the other worker takes small ones)
    stale.sort(key=lambda e: (not e[2], -e[1]))
    big = [str(p) for p, n, _ in stale if n > BIG_DOFS]
    small = [str(p) for p, n, _ in stale if n <= BIG_DOFS]
    tic = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        running = {}
        n_big = 0
        total = len(stale)
        finished = 0
        while big or small or running:
            while len(running) < args.workers and (big or small):
                if big and n_big < args.max_big:
                    p, is_big = big.pop(0), True
                elif small:
                    p, is_big = small.pop(0), False
                else:
                    break
                running[pool.submit(_solve, p, str(folder))] = is_big
                n_big += is_big
            fut = next(as_completed(running))
            n_big -= running.pop(fut)
            old, new, ratio, secs = fut.result()
            Path(old).unlink()
            finished += 1
            print(f"[{finished}/{total}] {Path(old).name} -> {new}: GJ/GJ0 {ratio:.4f} "
                  f"({secs:.0f} s; {time.perf_counter() - tic:.0f} s elapsed)", flush=True)
    print(f"done: {total} recomputed in {time.perf_counter() - tic:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
