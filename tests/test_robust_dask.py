"""The Monte Carlo on a Dask LocalCluster of 2 single-threaded worker processes gives the local run's numbers for the
same seed."""

import os

import numba
import numpy as np
import pytest

from maglab.robust import cluster
from maglab.robust.montecarlo import monte_carlo
from maglab.robust.uncertainty import run_uncertainty
from maglab.sim.scenario import load_scenario
from maglab.sim.setup import prepare


def test_local_cluster_equals_local_run():
    setup = prepare(load_scenario("default-1khz").replace(scenario={"duration_s": 0.5}))
    uncertainty = run_uncertainty(setup)
    local = monte_carlo(setup, uncertainty, 120, seed=11, linear_runs=0, chunk_runs=32)
    environ = {key: os.environ.get(key) for key in cluster.WORKER_ENV}
    client, local_cluster = cluster.connect("local", workers=2)
    try:
        # the workers' NUMBA_NUM_THREADS=1 does not stay in this process (numba would refuse it on its next compile)
        assert {key: os.environ.get(key) for key in cluster.WORKER_ENV} == environ
        runner = cluster.DaskRunner(client)
        assert "(2 workers)" in runner.where
        assert set(client.run(numba.get_num_threads).values()) == {1}   # 1 worker = 1 core
        remote = monte_carlo(setup, uncertainty, 120, seed=11, linear_runs=0, chunk_runs=32, runner=runner)
    finally:
        cluster.close(client, local_cluster)
    np.testing.assert_array_equal(local.metrics, remote.metrics)
    assert local.to_dict()["hold_fraction"] == remote.to_dict()["hold_fraction"]
    assert 0.0 < np.mean(np.isfinite(local.metrics[:, 2])) and np.ptp(np.nan_to_num(local.metrics[:, 6])) > 0.0


def test_unreachable_scheduler_is_one_message():
    with pytest.raises(cluster.ClusterError, match="names no reachable Dask scheduler"):
        cluster.connect("tcp://127.0.0.1:9", timeout_s=1.0)
