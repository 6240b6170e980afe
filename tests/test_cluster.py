"""Ensembles and homogenization on a Dask cluster that the test starts itself (the [cluster] extra)."""

import json

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason='the [cluster] extra (pip install "tentacle_sim[cluster]")')

from tentacle_sim.cli import main  # noqa: E402
from tentacle_sim.runs.cluster import connect, ensemble_on_cluster  # noqa: E402
from tentacle_sim.runs.ensemble import Variation, run_ensemble  # noqa: E402
from tentacle_sim.errors import InputError  # noqa: E402
from test_ensemble import short_fig7  # noqa: E402,F401  (the fixture)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


def test_cluster_ensemble_equals_the_local_one(cluster, short_fig7):  # noqa: F811
    with distributed.Client(cluster) as client:
        remote = ensemble_on_cluster(client, short_fig7, 5, variations=[Variation("EI", 0.05)], batch=2)
    local = run_ensemble(short_fig7, 5, workers=1, variations=[Variation("EI", 0.05)])
    assert remote.engine == "dask" and remote.workers == 2
    assert [s.index for s in remote.samples] == list(range(5))
    for a, b in zip(local.samples, remote.samples):
        assert a.drawn == b.drawn and a.expectations == b.expectations
        np.testing.assert_array_equal(list(a.end_metrics.values()), list(b.end_metrics.values()))


def test_cli_shards_over_a_running_scheduler(cluster, short_fig7, capsys):  # noqa: F811
    assert main(["ensemble", str(short_fig7), "--seeds", "4", "--scheduler", cluster.scheduler_address,
                 "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["engine"] == "dask" and out["seeds"] == 4


def test_homogenize_many_on_the_cluster_equals_local(cluster):
    from tentacle_sim.homogenization import homogenize_many

    designs = [dict(helices=2, angle=np.radians(85), fiber_diameter=400e-6, fiber="PLA"),
               dict(helices=0)]
    with distributed.Client(cluster) as client:
        remote = homogenize_many(designs, client=client, progress=False)
    local = homogenize_many(designs, processes=1, progress=False)
    assert [r.GJ for r in remote] == [r.GJ for r in local] and [r.EI1 for r in remote] == [r.EI1 for r in local]


@pytest.mark.parametrize("address", ["local:0", "local:x"])
def test_bad_addresses(address):
    with pytest.raises(InputError, match="--scheduler"):
        connect(address)
