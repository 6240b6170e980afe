"""Many designs over processes, with a progress bar (for design-space sweeps)."""

from __future__ import annotations

import os
import sys
from typing import Mapping, Sequence

__all__ = ["homogenize_many"]


def _one(job):
    kwargs, elastomer_name, cache_dir, use_cache = job
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from tentacle_sim.homogenization.cache import cached_homogenize
    from tentacle_sim.materials import ELASTOMERS

    kw = dict(kwargs)
    elastomer = kw.pop("elastomer", None) or ELASTOMERS[elastomer_name]
    return cached_homogenize(elastomer, cache_dir=cache_dir, use_cache=use_cache, **kw)


def homogenize_many(designs: Sequence[Mapping], *, processes: int = 2, progress: bool | None = None,
                    elastomer: str = "ecoflex-00-30", cache_dir=None, use_cache: bool = True, client=None):
    """Homogenize many designs, in parallel over processes, through the cache.

    Args:
        designs: One mapping per design with ``cached_homogenize`` keyword arguments
            (``helices, angle [rad], fiber_diameter [m], fiber_modulus [Pa] or fiber, helix_radius,
            diameter, mesh``; optionally ``elastomer`` as an ``Elastomer``).
        processes: Worker processes (1 = in this process).
        progress: tqdm bar on stderr; default: when stderr is a terminal.
        elastomer: Elastomer name used when a design gives none.
        cache_dir: Cache folder (default: the user cache, then the shipped results; see cache.py).
        use_cache: Read cached results (results are always stored).
        client: A ``distributed.Client``: solve on its Dask cluster instead of local processes (each
            worker reads and writes its own cache).

    Returns:
        List of ``HomogenizationResult`` in the order of ``designs``.

    Raises:
        InputError: from the first invalid design (all are validated before any solve).
    """
    from tqdm import tqdm

    from tentacle_sim.homogenization.cell import check_mesh
    from tentacle_sim.homogenization.section import make_design
    from tentacle_sim.materials import ELASTOMERS

    for i, kw in enumerate(designs):  # validate everything up front
        kw = dict(kw)
        el = kw.pop("elastomer", None) or ELASTOMERS[elastomer]
        mesh = kw.pop("mesh", "default")
        kw.pop("source", None)
        make_design(el, source=f"designs[{i}]", **kw)
        check_mesh(mesh, f"designs[{i}]", None)
    if progress is None:
        progress = sys.stderr.isatty()
    jobs = [(dict(kw), elastomer, cache_dir, use_cache) for kw in designs]
    bar = tqdm(total=len(jobs), desc="homogenize", unit="design", file=sys.stderr,
               disable=not progress)
    results = [None] * len(jobs)
    try:
        if client is not None:
            from distributed import as_completed as dask_completed

            futs = {client.submit(_one, job, pure=False): i for i, job in enumerate(jobs)}
            for fut in dask_completed(futs):
                results[futs[fut]] = fut.result()
                bar.update(1)
        elif processes <= 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                results[i] = _one(job)
                bar.update(1)
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(max_workers=processes, mp_context=ctx) as pool:
                futs = {pool.submit(_one, job): i for i, job in enumerate(jobs)}
                for fut in as_completed(futs):
                    results[futs[fut]] = fut.result()
                    bar.update(1)
    finally:
        bar.close()
    return results
