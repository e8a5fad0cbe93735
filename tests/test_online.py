"""Online monitoring: FaultDetector.stream() equals monitor() on the whole record."""

import pickle
import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from threadpoolctl import threadpool_limits

from gmdh_sklearn import (
    DynamicGMDHRegressor,
    FaultDetector,
    FaultIsolator,
    GMDHRegressor,
    OnlineMonitor,
)
from gmdh_sklearn.evaluation import CUSUM, GLR, Maximum, VarianceCUSUM, Whitened

FIELDS = ("residuals", "statistics", "bands", "residual_alarms", "alarms")
BLOCKS = (1, 7, 100, None)  # None: the whole record in one update


@pytest.fixture(autouse=True, scope="module")
def _one_openmp_thread():
    # the adaptive band's and the isolator's gradient boosting: one thread is
    # fast on small data, OpenMP spinning on a loaded machine is not
    with threadpool_limits(1, user_api="openmp"):
        yield


def _plant(n=1600, seed=0):
    """Inputs u1, u2 and a first-order nonlinear output y (a DataFrame)."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, (n // 40, 2)), 40, axis=0)
    u += 0.01 * rng.normal(size=(n, 2))
    y = np.zeros(n)
    for k in range(1, n):
        y[k] = 0.8 * y[k - 1] + 0.2 * np.tanh(u[k, 0] - 0.5 * u[k, 1] ** 2)
    y += 0.005 * rng.normal(size=n)
    return pd.DataFrame({"u1": u[:, 0], "u2": u[:, 1], "y": y})


def _faulty(X, at=0.6, bias=0.03):
    Xf = X.copy()
    Xf.loc[int(at * len(X)):, "y"] += bias
    return Xf


def _run(det, X, block, **kw):
    online = det.stream(**kw)
    block = len(X) if block is None else block
    parts = [online.update(X.iloc[a : a + block]) for a in range(0, len(X), block)]
    return {f: np.concatenate([p[f] for p in parts]) for f in parts[0]}


def _assert_equal(det, X, block):
    whole = det.monitor(X)
    got = _run(det, X, block)
    for f in FIELDS:
        assert np.array_equal(got[f], whole[f]), (f, block)
    return whole


DETECTORS = {
    "narx_auto-cusum-adaptive": (
        DynamicGMDHRegressor(neuron="narx_auto", max_layers=2, n_select=3,
                             random_state=0),
        {"statistic": "cusum", "band": "adaptive"},
    ),
    "iir-instant-hold": (
        DynamicGMDHRegressor(max_layers=2, n_select=3, random_state=0),
        {"min_alarm_duration": 3, "alarm_hold": 5},
    ),
    "narx_linear-ewma": (
        DynamicGMDHRegressor(neuron="narx_linear", max_layers=2, n_select=3,
                             random_state=0),
        {"statistic": "ewma"},
    ),
    "increment-cusum": (
        DynamicGMDHRegressor(neuron="narx_auto_increment", max_layers=2,
                             n_select=3, random_state=0),
        {"statistic": CUSUM(allowance=0.25)},
    ),
    "rational-adaptive": (
        DynamicGMDHRegressor(neuron="narx_rational", max_layers=1, n_select=3,
                             random_state=0),
        {"band": "adaptive"},
    ),
    "activation_feedback": (
        DynamicGMDHRegressor(neuron="activation_feedback", n_d=2, max_layers=2,
                             n_select=3, random_state=0),
        {"statistic": "ewma", "band": "adaptive"},
    ),
    "output_feedback": (
        DynamicGMDHRegressor(neuron="output_feedback", n_d=1, max_layers=1,
                             n_select=3, random_state=0),
        {},
    ),
    "gmdh-static": (GMDHRegressor(random_state=0), {"statistic": "cusum"}),
    # the plant-like evaluation: adaptive centre, the largest of three tests
    "narx_auto-plant-like": (
        DynamicGMDHRegressor(neuron="narx_auto", max_layers=2, n_select=3,
                             random_state=0),
        {"center": "adaptive", "band": "adaptive", "statistic": Maximum(
            [CUSUM(allowance=0.1), GLR(window=60), VarianceCUSUM(allowance=0.5)]
        )},
    ),
    # an adaptive centre under a statistic the compiled path runs
    "narx_auto-center-cusum": (
        DynamicGMDHRegressor(neuron="narx_auto", max_layers=2, n_select=3,
                             random_state=0),
        {"center": "adaptive", "band": "adaptive", "statistic": "cusum"},
    ),
    "narx_linear-whitened": (
        DynamicGMDHRegressor(neuron="narx_linear", max_layers=1, n_select=3,
                             random_state=0),
        {"statistic": Whitened(CUSUM(allowance=0.25), order=2)},
    ),
}


#: The quick loop streams two of them; the others are marked slow.
QUICK = ("narx_auto-cusum-adaptive", "gmdh-static")


@pytest.fixture(scope="module", params=[
    pytest.param(name, marks=() if name in QUICK else pytest.mark.slow)
    for name in sorted(DETECTORS)
])
def fitted(request):
    est, kw = DETECTORS[request.param]
    X = _plant()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        det = FaultDetector(est, outputs={"y": ["u1", "u2"]}, cv=3, **kw).fit(X)
    return det, _faulty(_plant(seed=1))


@pytest.mark.parametrize("block", BLOCKS)
def test_stream_equals_monitor_in_any_blocks(fitted, block):
    det, X = fitted
    whole = _assert_equal(det, X, block)
    # not a vacuous equality: the statistic moves
    assert np.ptp(whole.statistics[np.isfinite(whole.statistics)]) > 0


def test_stream_row_by_row_as_arrays_and_series(fitted):
    det, X = fitted
    whole = det.monitor(X[:200])
    online = det.stream()
    rows = [online.update(X.iloc[k]) if k % 2 else online.update(X.to_numpy()[k])
            for k in range(200)]
    assert np.array_equal(np.concatenate([r.statistics for r in rows]),
                          whole.statistics)


def test_reset_is_a_segment_boundary(fitted):
    det, X = fitted
    groups = np.repeat([0, 1, 2], [500, 700, 400])
    whole = det.monitor(X, groups=groups)
    online = det.stream()
    parts = []
    for g in range(3):
        if g:
            online.reset()
        seg = X[groups == g]
        parts += [online.update(seg.iloc[a : a + 64]) for a in range(0, len(seg), 64)]
    for f in FIELDS:
        assert np.array_equal(np.concatenate([p[f] for p in parts]), whole[f]), f


def test_pickled_monitor_resumes(fitted):
    det, X = fitted
    online = det.stream()
    first = online.update(X.iloc[:777])
    restored = pickle.loads(pickle.dumps(online))
    a = restored.update(X.iloc[777:])
    b = online.update(X.iloc[777:])
    for f in FIELDS:
        assert np.array_equal(a[f], b[f]), f
    assert np.array_equal(np.r_[first.alarms, a.alarms], det.monitor(X).alarms)


@pytest.mark.slow
def test_benchmark_quick_detector_online_equals_batch():
    from gmdh_sklearn.damadics import (
        BenchmarkConfig,
        benchmark_detector,
        identification_data,
        validation_data,
    )

    cfg = BenchmarkConfig().quick()
    X, groups = identification_data(cfg)
    det = benchmark_detector(cfg).fit(X, groups=groups)
    V = validation_data(cfg)[0].iloc[:800]
    for block in (1, 7, 100, None):
        _assert_equal(det, V, block)


def test_linear_regression_within_rounding():
    # LinearRegression.predict is a matrix-vector product (BLAS gemv),
    # whose batch result depends on how OpenBLAS splits the record's rows
    # among its threads: equal to rounding, not bitwise
    X = _plant()
    det = FaultDetector(LinearRegression(), outputs={"y": ["u1", "u2"]},
                        statistic="cusum").fit(X)
    Xf = _faulty(_plant(seed=1))
    whole = det.monitor(Xf)
    for block in (1, 7, None):
        got = _run(det, Xf, block)
        np.testing.assert_allclose(got["residuals"], whole.residuals, rtol=0,
                                   atol=1e-15)
        np.testing.assert_allclose(got["statistics"], whole.statistics,
                                   rtol=1e-12, atol=1e-12)
        assert np.array_equal(got["alarms"], whole.alarms)


def test_pipeline_is_streamed_row_wise():
    X = _plant()
    det = FaultDetector(
        make_pipeline(StandardScaler(), GMDHRegressor(random_state=0)),
        outputs={"y": ["u1", "u2"]},
    ).fit(X)
    _assert_equal(det, _faulty(_plant(seed=1)), 7)


def _iso_record(label, rng, n=300, onset=120):
    u = np.cumsum(rng.normal(size=(n, 2)), axis=0) * 0.05
    df = pd.DataFrame({"u1": u[:, 0], "u2": u[:, 1]})
    df["y1"] = df["u1"] + 0.05 * rng.normal(size=n)
    df["y2"] = df["u2"] + 0.05 * rng.normal(size=n)
    y = np.full(n, "OK", dtype=object)
    if label != "OK":
        df.loc[onset:, label] += 1.0
        y[onset:] = label
    return df, y


def _iso_data(labels, seed):
    rng = np.random.default_rng(seed)
    parts = [_iso_record(lab, rng) for lab in labels]
    X = pd.concat([p[0] for p in parts], ignore_index=True)
    groups = np.repeat(np.arange(len(parts)), [len(p[1]) for p in parts])
    return X, np.concatenate([p[1] for p in parts]), groups


def test_isolator_diagnosis_online_equals_diagnose():
    X, y, groups = _iso_data(["OK", "OK", "y1", "y2"] * 3, seed=0)
    det = FaultDetector(GMDHRegressor(random_state=0),
                        outputs={"y1": ["u1", "u2"], "y2": ["u1", "u2"]},
                        statistic="cusum")
    iso = FaultIsolator(
        det, classifier=HistGradientBoostingClassifier(max_iter=20, random_state=0),
        windows=(10, 30), smoothing=10, random_state=0,
    ).fit(X, y, groups=groups)
    test, _, test_groups = _iso_data(["y1", "OK", "y2"], seed=1)
    whole = iso.diagnose(test, groups=test_groups)
    online = iso.detector_.stream(isolator=iso)
    parts = []
    for g in np.unique(test_groups):
        if g:
            online.reset()
        seg = test[test_groups == g]
        parts += [online.update(seg.iloc[a : a + 13]) for a in range(0, len(seg), 13)]
    assert np.array_equal(np.concatenate([p.diagnosis for p in parts]),
                          whole.diagnosis)
    assert np.array_equal(np.concatenate([p.proba for p in parts]), whole.proba)
    assert set(whole.diagnosis) > {"OK"}


@pytest.fixture(scope="module")
def small():
    X = _plant(n=800)
    det = FaultDetector(GMDHRegressor(random_state=0), outputs={"y": ["u1", "u2"]})
    return det.fit(X), X


def test_update_checks_its_input(small):
    det, X = small
    online = det.stream()
    assert isinstance(online, OnlineMonitor)
    with pytest.raises(ValueError, match="columns"):
        online.update(X[["u2", "u1", "y"]].iloc[:3])
    with pytest.raises(ValueError, match="shape"):
        online.update(np.zeros((2, 4)))
    bad = X.iloc[:5].copy()
    bad.iloc[3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        online.update(bad)
    with pytest.raises(ValueError, match="NaN"):
        det.monitor(bad)  # as the batch monitor
    with pytest.raises(ValueError, match="numbers"):
        online.update(np.array([["a", "b", "c"]]))
    # the rejected rows left no trace
    assert online.n_seen_ == 0
    assert np.array_equal(online.update(X).alarms, det.monitor(X).alarms)


def test_unsupported_model_raises_at_stream():
    class Opaque(LinearRegression):
        pass

    Opaque.__module__ = "somewhere"
    X = _plant(n=400)
    det = FaultDetector(Opaque(), outputs={"y": ["u1", "u2"]}).fit(X)
    with pytest.raises(ValueError, match="Supported: DynamicGMDHRegressor"):
        det.stream()


def test_narx_mlp_peer_is_streamed():
    from sklearn.linear_model import Ridge

    from gmdh_sklearn.damadics import NARXMLP

    X = _plant(n=800)
    det = FaultDetector(NARXMLP(n_lag=2, estimator=Ridge(alpha=1e-3)),
                        outputs={"y": ["u1", "u2"]}, statistic="cusum").fit(X)
    _assert_equal(det, _faulty(_plant(n=800, seed=1)), 7)
    mlp = FaultDetector(NARXMLP(n_lag=1, random_state=0),
                        outputs={"y": ["u1", "u2"]}).fit(X)
    _assert_equal(mlp, _faulty(_plant(n=400, seed=1)), 1)


def test_state_does_not_grow_with_the_history(small):
    det, X = small
    online = det.stream()
    online.update(X.iloc[:100])
    size = len(pickle.dumps(online))
    online.update(X.iloc[100:])
    assert len(pickle.dumps(online)) <= size + 64
    empty = online.update(X.iloc[:0])
    assert all(empty[f].shape[0] == 0 for f in FIELDS)


@pytest.mark.parametrize("neuron", ["narx_auto", "iir"])
def test_simulator_with_input_lags_and_restarts(neuron):
    X = _plant(n=1200)
    u, y = X[["u1", "u2"]].to_numpy(), X["y"].to_numpy()
    model = DynamicGMDHRegressor(neuron=neuron, input_lags=2, max_layers=2,
                                 n_select=3, random_state=0).fit(u, y)
    groups = np.repeat([0, 1], [500, 700])
    whole = model.predict(u, groups=groups)
    for block in (1, 7, 100):
        assert np.array_equal(_simulated(model, u, groups, block), whole), block


def _simulated(model, u, groups, block):
    """``model.simulator()`` over ``u`` in blocks, reset at every group."""
    sim, parts = model.simulator(), []
    for g in np.unique(groups):
        seg = u[groups == g]
        if g != groups[0]:
            sim.reset()
        parts += [sim.update(seg[a : a + block]) for a in range(0, len(seg), block)]
    return np.concatenate(parts)


@pytest.mark.parametrize("neuron", ["narx_auto", "narx_rational"])
def test_compiled_predict_equals_the_simulator_on_every_row(neuron):
    # 1203 rows: the last 1203 % 4 rows are past BLAS's last full tile, where
    # the GEMM path rounds otherwise; the compiled batch network does not
    X = _plant(n=1240).iloc[:1203]
    u, y = X[["u1", "u2"]].to_numpy(), X["y"].to_numpy()
    model = DynamicGMDHRegressor(neuron=neuron, max_layers=2, n_select=3,
                                 random_state=0).fit(u, y)
    if not all(net is not None for net in model.simulator()._compiled):
        pytest.skip("BLAS sums a tile's row in another order on this machine: "
                    "predict runs the GEMM path (equal to rounding on the last rows)")
    groups = np.repeat([0, 1], [501, 702])
    whole = model.predict(u, groups=groups)
    for block in (1, 7, 100):
        assert np.array_equal(_simulated(model, u, groups, block), whole), block


@pytest.mark.parametrize("kw", [
    {"statistic": "cusum", "band": "adaptive"},
    {"statistic": "ewma", "band": "adaptive", "min_alarm_duration": 3,
     "alarm_hold": 5},
    {"statistic": "instant", "alarm_hold": 4},
])
def test_compiled_evaluation_equals_the_general_path(kw, monkeypatch):
    from gmdh_sklearn.evaluation._fast import FastPlan

    taken, run = [], FastPlan.run

    def counted(self, *args):
        out = run(self, *args)
        taken.append(out is not None)
        return out

    monkeypatch.setattr(FastPlan, "run", counted)
    # ResidualEvaluator's compiled pass of a running record against its
    # general path (the parts one by one), with residuals that are not
    # finite and a washout, in blocks of 1 row (the trees walked), 7 and 45
    # rows (their QuickScorer, on blocks of 7, 32 and 13 rows; the features
    # stay not finite after a residual that is not, so those come late for
    # 45)
    X = _plant(n=800)
    det = FaultDetector(LinearRegression(), outputs={"y": ["u1", "u2"]},
                        washout=20, **kw).fit(X)
    rec = _faulty(_plant(n=600, seed=1))
    A, clean = rec.to_numpy(), det.transform(rec)
    for block in (1, 7, 45):
        bad = [50, 51, 300] if block < 45 else [500, 501, 550]
        resid = clean.copy()
        resid[bad, 0] = [np.nan, np.inf, -np.inf]
        fast, general = det.evaluator(), det.evaluator()
        general._plan = None  # the general path only
        parts = []
        for a in range(0, 600, block):
            f = fast.update(A[a : a + block], resid[a : a + block])
            g = general.update(A[a : a + block], resid[a : a + block])
            for name in ("statistics", "bands", "residual_alarms", "alarms"):
                assert np.array_equal(f[name], g[name]), (name, a, block)
            parts.append(f.statistics[:, 0])
        assert fast._plan is not None and all(taken[1:])  # all but the first block
        taken.clear()
        assert np.isinf(np.concatenate(parts)[bad]).all()
        # the state the compiled pass left is the parts' own: a pickled copy
        # resumes through the general path with the same numbers
        resumed = pickle.loads(pickle.dumps(fast))
        resumed._plan = None
        a, b = resumed.update(A[:9], resid[:9]), general.update(A[:9], resid[:9])
        assert np.array_equal(a.statistics, b.statistics)
        assert np.array_equal(a.bands, b.bands)


def test_two_networks_and_bands_on_two_threads_give_the_serial_bits(monkeypatch):
    from gmdh_sklearn import _residuals

    def two_outputs(X):
        # a second output: a noisy scaled copy of the first
        noise = np.random.default_rng(len(X)).normal(size=len(X))
        return X.assign(y2=0.5 * X["y"] + 0.005 * noise)

    X = two_outputs(_plant(n=800))
    est = DynamicGMDHRegressor(neuron="narx_auto", max_layers=2, n_select=2,
                               random_state=0)
    # adaptive bands and centres: their features and trees run side by side too
    det = FaultDetector(est, outputs={"y": ["u1", "u2"], "y2": ["u1", "u2"]},
                        cv=2, band="adaptive", center="adaptive").fit(X)
    rec = two_outputs(_faulty(_plant(n=1200, seed=1)))
    groups = np.repeat([0, 1], [500, 700])
    monkeypatch.setattr(_residuals, "_THREAD_ROWS", 10**9)
    serial = det.monitor(rec, groups=groups)
    monkeypatch.setattr(_residuals, "_THREAD_ROWS", 1)
    calls = []
    pool = _residuals._thread_pool()
    monkeypatch.setattr(_residuals, "_thread_pool",
                        lambda: calls.append(1) or pool)
    threaded = det.monitor(rec, groups=groups)
    assert len(calls) == 3  # the networks, the centres, the bands
    for f in FIELDS:
        assert np.array_equal(threaded[f], serial[f]), f
