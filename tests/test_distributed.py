"""The joblib path runs unchanged on a dask.distributed cluster."""

import numpy as np
import pytest
from joblib import parallel_config
from sklearn.datasets import make_friedman1

from gmdh_sklearn import GMDHRegressor

distributed = pytest.importorskip("distributed")


def test_fit_on_dask_cluster_equals_sequential_fit():
    X, y = make_friedman1(n_samples=400, n_features=32, noise=1.0, random_state=0)
    # 32 inputs, p=3 -> 4960 candidates in layer 1: two chunks, i.e. two dask
    # tasks in two worker processes (kinds and kernels travel by pickle).
    params = {"p": 3, "max_layers": 3, "n_select": 6, "random_state": 0}
    reg = GMDHRegressor(**params)
    sequential = reg.fit(X, y).predict(X)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
        distributed.get_task_stream(client) as stream,
        parallel_config(backend="dask"),
    ):
        on_dask = GMDHRegressor(**params).fit(X, y)
    assert reg.network_.history[0]["n_candidates"] > 4096  # > one chunk
    assert len(stream.data) >= 4  # candidate chunks really ran as dask tasks
    np.testing.assert_array_equal(on_dask.predict(X), sequential)
    for a, b in zip(on_dask.network_.layers, reg.network_.layers, strict=True):
        np.testing.assert_array_equal(a.sources, b.sources)
        np.testing.assert_array_equal(a.params, b.params)
