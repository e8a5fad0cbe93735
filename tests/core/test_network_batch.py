"""predict of a network of compiled NARX neurons (one compiled call) gives the
fit's evaluation (a GEMM per neuron) bit for bit on BLAS's full tiles (and the
online simulator on every row: tests/test_online.py)."""

import numpy as np
import pytest

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._dynamic import _unscale_target
from gmdh_sklearn._network_batch import _PLANS
from gmdh_sklearn._synthesis import predict_network


def _plant(n, seed):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, (n // 40 + 1, 2)), 40, axis=0)[:n]
    u = u + 0.01 * rng.normal(size=(n, 2))
    y = np.zeros(n)
    for k in range(1, n):
        y[k] = 0.8 * y[k - 1] + 0.2 * np.tanh(u[k, 0] - 0.5 * u[k, 1] ** 2)
    return u, y + 0.005 * rng.normal(size=n)


def _fit(neuron):
    u, y = _plant(1200, 0)
    return DynamicGMDHRegressor(neuron=neuron, max_layers=3, n_select=3,
                                random_state=0).fit(u, y)


@pytest.fixture(scope="module", params=["narx_auto", "narx_linear", "narx_rational"])
def model(request):
    est = _fit(request.param)
    if not all(net is not None for net in est.simulator()._compiled):
        pytest.skip("BLAS sums a tile's row in another order on this machine: "
                    "the networks run their GEMM path")
    return est


def _gemm_predict(est, u, segments):
    """predict as it was before the compiled batch: the fit's evaluation of
    every network (a GEMM per neuron), the output map, the unscaling."""
    Xs = est._scale_X(u)
    out = np.column_stack([predict_network(net, est.kind_, Xs, segments)
                           for net in est.networks_])
    out = out * est.output_map_[:, 0] + est.output_map_[:, 1]
    return _unscale_target(out, est.y_min_, est.y_max_, *est.output_range_)[:, 0]


def test_predict_runs_the_compiled_batch_and_equals_the_gemm_path(model):
    u, _ = _plant(1203, 1)  # the last 1203 % 4 rows: past BLAS's last full tile
    groups = np.repeat([0, 1], [501, 702])
    got = model.predict(u, groups=groups)
    assert all(plan is not None for plan in _PLANS[model][1])
    ref = _gemm_predict(model, u, np.array([0, 501, 1203]))
    assert np.array_equal(got[:1200], ref[:1200])
    np.testing.assert_allclose(got[1200:], ref[1200:], rtol=1e-13, atol=1e-15)


def test_batch_networks_equal_the_gemm_path_bitwise_on_full_tiles(model):
    from gmdh_sklearn._network_batch import network_outputs

    u, _ = _plant(1203, 2)
    segments = np.array([0, 501, 1203])
    Xs = model._scale_X(u)
    batch = network_outputs(model, Xs, segments)[:, 0]
    gemm = predict_network(model.networks_[0], model.kind_, Xs, segments)
    assert np.array_equal(batch[:1200], gemm[:1200])
    np.testing.assert_allclose(batch[1200:], gemm[1200:], rtol=1e-14, atol=1e-15)


def test_refit_rebuilds_the_compiled_networks(model):
    from sklearn.base import clone

    u, y = _plant(1200, 4)
    est = clone(model).fit(u, y)
    first = est.predict(u)
    est.fit(u[:900], 2.0 * y[:900])
    again = est.predict(u)
    assert _PLANS[est][0] is est.networks_
    assert not np.allclose(again, first)
    assert np.array_equal(again, _gemm_predict(est, u, np.array([0, 1200])))


def test_a_network_the_kernels_do_not_run_keeps_the_gemm_path():
    # the increment kind's input part has its own kernel (no fused step)
    est = _fit("narx_auto_increment")
    u, _ = _plant(1203, 5)
    got = est.predict(u)
    assert _PLANS[est][1] == [None]
    assert np.array_equal(got, _gemm_predict(est, u, np.array([0, 1203])))


def test_an_unhashable_subclass_predicts_without_the_cache():
    class Unhashable(DynamicGMDHRegressor):
        __hash__ = None

    u, y = _plant(400, 6)
    est = Unhashable(neuron="narx_linear", max_layers=1, random_state=0).fit(u, y)
    ref = DynamicGMDHRegressor(neuron="narx_linear", max_layers=1,
                               random_state=0).fit(u, y)
    assert np.array_equal(est.predict(u), ref.predict(u))
