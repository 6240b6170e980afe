"""Ensembles and design sweeps sharded over a Dask cluster (the optional ``[cluster]`` extra).

The work is many independent replays (or homogenization solves), so it is cut into batches of
sample indices and submitted as Dask futures; results are put back in index order, so they are the
same as on one machine. The scenario travels with each batch (a few kB pickled), so the workers
need ``tentacle_sim`` installed, not the scenario's files. Connect to a running scheduler
(``dask scheduler`` and ``dask worker``, dask-jobqueue on SLURM/PBS, dask-kubernetes, ...) by its
address, or start a cluster on this machine with ``local:N``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Sequence

from tentacle_sim.errors import InputError, NotAvailableError

__all__ = ["connect", "disconnect", "ensemble_on_cluster", "CLUSTER_BATCH"]

CLUSTER_BATCH = 64
"""Samples per Dask task: large enough that scheduling (~1 ms a task) and a batch's start (one model
compile) are noise next to the replays (about 15 ms a Fig. 7 sample on `mujoco.rollout`)."""


def connect(address: str, *, source: str = "--scheduler"):
    """A ``distributed.Client`` for `address` (``tcp://host:port``), or a new local cluster of N
    single-threaded worker processes for ``local:N``.

    Raises:
        NotAvailableError: Dask is not installed.
        InputError: `address` is malformed or no scheduler answers there.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise NotAvailableError('a cluster needs Dask: pip install "tentacle_sim[cluster]"') from None
    if address.startswith("local:"):
        try:
            n = int(address.removeprefix("local:"))
        except ValueError:
            n = 0
        if n < 1:
            raise InputError("command line", source, "local:N with N >= 1 workers, or tcp://host:port", address)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
        return Client(cluster)
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("command line", source, "the address of a running Dask scheduler", f"{address} ({exc})") from None


def disconnect(client) -> None:
    """Close `client`, and the local cluster if `connect` started one."""
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()


def ensemble_on_cluster(client, scenario_path: str | Path, seeds: int, *, variations: Sequence = (),
                        field_error=None, batch: int = CLUSTER_BATCH,
                        progress: Callable[[int], None] | None = None, native: bool | None = None):
    """`ensemble.run_ensemble` with the samples replayed on the cluster of `client` (each batch on
    `mujoco.rollout` in its worker where the plugin loads there, see `ensemble.replay_batch`;
    ``native=False``: the numpy path, replay by replay).

    Returns:
        An `ensemble.EnsembleResult` (``engine = "dask"``, ``workers`` = the cluster's workers).
    """
    from distributed import as_completed

    from tentacle_sim.runs.ensemble import EnsembleResult, check_ensemble_input, replay_batch
    from tentacle_sim.scenario.reader import load_scenario

    scenario = load_scenario(scenario_path)
    error = check_ensemble_input(scenario, seeds, variations, field_error)
    variations = tuple(variations)
    tic = time.perf_counter()
    futures = {client.submit(replay_batch, scenario, range(start, min(seeds, start + batch)), variations,
                             field_error, native, pure=False): start
               for start in range(0, seeds, batch)}
    done: dict[int, list] = {}
    for future in as_completed(futures):
        done[futures[future]] = future.result()
        if progress:
            progress(sum(len(v) for v in done.values()))
    samples = tuple(s for start in sorted(done) for s in done[start])
    workers = len(client.scheduler_info().get("workers", {}))
    return EnsembleResult(scenario.name, samples, variations, error.relative, workers,
                          time.perf_counter() - tic, "dask")
