"""The parallel parts run unchanged on a dask.distributed cluster.

Every parallel loop of the package is a ``joblib.Parallel``, so
``joblib.parallel_config(backend="dask")`` inside a ``distributed.Client``
sends it to the cluster: the candidate chunks of the GMDH synthesis, the
scenario simulations of the DAMADICS simulator, the folds of the fault
detector, and so everything ``run_benchmark`` / ``gmdh-damadics --dask``
runs. Results must be identical to a local run.
"""

import numpy as np
import pandas as pd
import pytest
from joblib import parallel_config
from sklearn.datasets import make_friedman1

from gmdh_sklearn import DynamicGMDHRegressor, FaultDetector, GMDHRegressor
from gmdh_sklearn.damadics import Scenario, fault_free_record, run_scenarios

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow  # a cluster of worker processes per module


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client


def on_dask(client, fn):
    """``fn()`` with joblib on the cluster; returns its value and the task keys."""
    with distributed.get_task_stream(client) as stream, parallel_config(backend="dask"):
        value = fn()
    return value, [str(task["key"]) for task in stream.data]


def test_fit_on_dask_cluster_equals_sequential_fit(client):
    X, y = make_friedman1(n_samples=400, n_features=32, noise=1.0, random_state=0)
    # 32 inputs, p=3 -> 4960 candidates in layer 1: two chunks, i.e. two dask
    # tasks in two worker processes (kinds and kernels travel by pickle).
    params = {"p": 3, "max_layers": 3, "n_select": 6, "random_state": 0}
    reg = GMDHRegressor(**params)
    sequential = reg.fit(X, y).predict(X)
    on_cluster, keys = on_dask(client, lambda: GMDHRegressor(**params).fit(X, y))
    assert reg.network_.history[0]["n_candidates"] > 4096  # > one chunk
    assert sum("_score_chunk" in k for k in keys) >= 4  # chunks ran as dask tasks
    np.testing.assert_array_equal(on_cluster.predict(X), sequential)
    for a, b in zip(on_cluster.network_.layers, reg.network_.layers, strict=True):
        np.testing.assert_array_equal(a.sources, b.sources)
        np.testing.assert_array_equal(a.params, b.params)


def test_scenario_simulations_on_dask_equal_local(client):
    zones = {"t_on": 50.0, "t_from": 100.0, "duration": 300}
    scenarios = [Scenario(1, "big", **zones), Scenario(18, "small", **zones)]
    kw = {"n_jobs": 2, "random_state": 5, "independent_noise": True}
    local = run_scenarios(scenarios, **kw)
    remote, keys = on_dask(client, lambda: run_scenarios(scenarios, **kw))
    assert sum("_dgen_chunk" in k for k in keys) == 2  # one lane group per worker
    for a, b in zip(local, remote, strict=True):
        pd.testing.assert_frame_equal(a, b)


def test_detector_folds_on_dask_equal_local(client):
    records = [fault_free_record(500, random_state=s) for s in (1, 2)]
    X = pd.concat(records, ignore_index=True)
    groups = np.repeat([0, 1], 500)

    def fit():
        det = FaultDetector(
            DynamicGMDHRegressor(neuron="narx", n_select=3, max_layers=2),
            outputs={"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]},
            cv=2,
            n_jobs=2,
        )
        return det.fit(X, groups=groups)

    local = fit()
    remote, keys = on_dask(client, fit)
    assert any("_fit_fold" in k for k in keys)  # folds x outputs ran as tasks
    pd.testing.assert_series_equal(
        pd.Series(local.residual_bands_), pd.Series(remote.residual_bands_)
    )
    np.testing.assert_array_equal(
        local.decision_function(X), remote.decision_function(X)
    )


def test_cli_dask_option_routes_joblib_to_the_cluster(client):
    import contextlib

    from joblib.parallel import get_active_backend

    from gmdh_sklearn.damadics._cli import _use_dask, build_parser, config_from_args

    address = client.scheduler.address
    cfg = config_from_args(build_parser().parse_args(["--quick", "--dask", address]))
    assert cfg.n_jobs == -1  # all workers, unless --n-jobs says otherwise
    given = ["--quick", "--dask", address, "--n-jobs", "3"]
    assert config_from_args(build_parser().parse_args(given)).n_jobs == 3
    with contextlib.ExitStack() as stack:
        remote = _use_dask(stack, address)
        assert type(get_active_backend()[0]).__name__ == "DaskDistributedBackend"
        assert remote.scheduler_info()["id"] == client.scheduler_info()["id"]
    assert type(get_active_backend()[0]).__name__ != "DaskDistributedBackend"
    args = build_parser().parse_args(["--dask", "tcp://10.0.0.5:8786"])
    assert args.dask == "tcp://10.0.0.5:8786"
