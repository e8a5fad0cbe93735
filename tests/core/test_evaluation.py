"""The evaluation parts: statistics and band models, batch equal to update."""

import functools
import pickle

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from sklearn.base import clone
from sklearn.linear_model import LinearRegression

from gmdh_sklearn.evaluation import CUSUM, EWMA, AdaptiveBand, ConstantBand, Instant
from gmdh_sklearn.evaluation.bands import scale_features

STATISTICS = [Instant(), EWMA(window=7), EWMA(window=1), CUSUM(allowance=0.3),
              CUSUM(allowance=[0.0, 0.5, 1.0])]


def _blocks(n, size):
    return [slice(a, min(a + size, n)) for a in range(0, n, size)]


@pytest.mark.parametrize("stat", STATISTICS, ids=repr)
@pytest.mark.parametrize("size", [1, 7, 100, 1000])
def test_statistic_update_in_blocks_equals_batch_exactly(stat, size):
    z = np.random.default_rng(0).normal(size=(1000, 3))
    batch = stat.evaluate(z)
    running = clone(stat)
    got = np.vstack([running.update(z[s]) for s in _blocks(1000, size)])
    assert_array_equal(got, batch)
    # one sample as a 1-D row
    one = clone(stat)
    assert_array_equal(np.vstack([one.update(row) for row in z[:20]]), batch[:20])


@pytest.mark.parametrize("stat", STATISTICS, ids=repr)
def test_statistic_pickled_mid_record_resumes(stat):
    z = np.random.default_rng(1).normal(size=(300, 3))
    running = clone(stat)
    first = running.update(z[:123])
    resumed = pickle.loads(pickle.dumps(running))
    assert_array_equal(np.vstack([first, resumed.update(z[123:])]), stat.evaluate(z))


@pytest.mark.parametrize("stat", STATISTICS, ids=repr)
def test_statistic_restarts_at_segments_and_reset(stat):
    z = np.random.default_rng(2).normal(size=(200, 3))
    seg = np.repeat([0, 1], 100)
    batch = stat.evaluate(z, seg)
    assert_array_equal(batch[100:], stat.evaluate(z[100:]))
    running = clone(stat)
    running.update(z[:100])
    assert_array_equal(running.reset().update(z[100:]), batch[100:])


@pytest.mark.parametrize("stat", STATISTICS, ids=repr)
def test_non_finite_residual_is_an_alarm_and_skipped(stat):
    z = np.random.default_rng(3).normal(size=(50, 3))
    bad = z.copy()
    bad[20, 1] = np.nan
    bad[30, 0] = np.inf
    g = stat.evaluate(bad)
    assert g[20, 1] == np.inf and g[30, 0] == np.inf
    # the recursion skips it: the sample enters as 0
    zero = z.copy()
    zero[20, 1] = 0.0
    zero[30, 0] = 0.0
    ok = np.isfinite(bad)
    assert_array_equal(g[ok], stat.evaluate(zero)[ok])
    running = clone(stat)
    assert_array_equal(np.vstack([running.update(r) for r in bad]), g)


def test_statistic_parameters_are_validated():
    with pytest.raises(ValueError, match="window"):
        EWMA(window=0).evaluate(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="allowance"):
        CUSUM(allowance=-1.0).evaluate(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="allowance"):
        CUSUM(allowance=[0.5, -0.1]).evaluate(np.zeros((3, 2)))


def _band_data(n=600, seed=0):
    rng = np.random.default_rng(seed)
    U = rng.normal(size=(n, 2)).cumsum(axis=0) * 0.1
    pred = np.tanh(U[:, 0])
    r = rng.normal(size=n) * (1 + 2 * (U[:, 1] > 0))
    return U, pred, r


@pytest.mark.parametrize("band", [AdaptiveBand(), AdaptiveBand(LinearRegression())],
                         ids=repr)
@pytest.mark.parametrize("size", [1, 7, 100, 600])
def test_band_update_in_blocks_equals_batch_exactly(band, size):
    U, pred, r = _band_data()
    seg = np.zeros(600, dtype=int)
    F = band.features(U, pred, seg)
    fitted = clone(band).fit(F, r, seg, scale=1.0)
    batch = fitted.relative_scale(F)
    # one-row blocks over the first rows (a tree predict per call), then one
    n = 120 if size == 1 else 600
    blocks = [*_blocks(n, size), slice(n, 600)]
    got = np.concatenate([fitted.update(U[s], pred[s]) for s in blocks])
    if band.estimator is None:  # trees predict row by row: exactly
        assert_array_equal(got, batch)
    else:  # a BLAS product of 1 row or of 600 rounds differently
        assert_allclose(got, batch, rtol=1e-13)
    fitted.reset()
    feats = [fitted._update_features(U[s], pred[s]) for s in blocks]
    assert_array_equal(np.vstack(feats), F)  # the carried state: exactly
    # pickled mid-record, resumed
    fitted.reset()
    first = fitted.update(U[:250], pred[:250])
    resumed = pickle.loads(pickle.dumps(fitted))
    assert_allclose(np.r_[first, resumed.update(U[250:], pred[250:])], batch,
                    rtol=0 if band.estimator is None else 1e-13)


def test_adaptive_band_widens_where_the_residual_does():
    U, pred, r = _band_data(3000)
    seg = np.zeros(3000, dtype=int)
    band = AdaptiveBand()
    F = band.features(U, pred, seg)
    local = band.fit(F, r, seg, scale=1.0).relative_scale(F)
    wide = U[:, 1] > 0
    assert np.median(local[wide]) > 2 * np.median(local[~wide])
    assert local.min() >= 0.2  # the floor
    assert_array_equal(F, scale_features(U, pred, seg))


def test_constant_band_is_one():
    band = ConstantBand()
    assert_array_equal(band.fit(None, None, None, 1.0).relative_scale(np.zeros((4, 0))),
                       np.ones(4))
    assert_array_equal(band.update(np.zeros((3, 2)), np.zeros(3)), np.ones(3))


@pytest.mark.parametrize("min_duration", [1, 4])
@pytest.mark.parametrize("hold", [1, 9])
@pytest.mark.parametrize("size", [1, 7, 100, 10_000])
def test_alarm_filter_update_equals_batch(min_duration, hold, size):
    from gmdh_sklearn.evaluation.filters import AlarmFilter

    g = np.abs(np.random.default_rng(5).normal(size=(500, 2)))
    g[100:110] = np.inf
    f = AlarmFilter(min_duration, hold)
    batch = f.evaluate(g)
    got = np.vstack([f.update(g[s]) for s in _blocks(500, size)])
    assert_array_equal(got, batch)


@pytest.mark.parametrize("name", ["instant_constant", "cusum_adaptive",
                                  "ewma_filters_block", "candidates_groups"])
@pytest.mark.parametrize("size", [1, 7, 100, 600])
@pytest.mark.slow
def test_detector_evaluator_in_blocks_equals_monitor(name, size):
    _check_evaluator(name, size)


@functools.cache
def _fitted(name):
    from _detector_reference import data, make

    X, X_test, _ = data()
    det, _ = make(name)
    return det.fit(X), X_test


def _check_evaluator(name, size):
    det, X_test = _fitted(name)
    whole = det.monitor(X_test)
    ev = pickle.loads(pickle.dumps(det.evaluator()))  # a restarted process
    blocks = [slice(0, 0), *_blocks(600, size), slice(600, 600)]  # empty ones too
    parts = [ev.update(X_test[s], whole.residuals[s]) for s in blocks]
    for key in ("statistics", "bands", "residual_alarms", "alarms"):
        assert_array_equal(np.concatenate([p[key] for p in parts]), whole[key], key)
    # a residual that cannot be evaluated alarms, then the record goes on
    resid = whole.residuals.copy()
    resid[250:260, 0] = np.nan
    out = ev.reset().update(X_test, resid)
    assert np.isposinf(out.statistics[250:260, 0]).all()
    assert out.alarms[250:260].all()
    assert_array_equal(out.statistics[:250], whole.statistics[:250])


def _band_by_estimator(band, features):
    """What the band gave before the compiled trees: its estimator's predict."""
    return np.maximum(np.exp(band.estimator_.predict(features)), 0.2)


def _detector_band_inputs(det, X):
    whole = det.monitor(X)
    segment = np.zeros(X.shape[0], dtype=int)
    for j, (o, ins) in enumerate(det.generator_.columns_.values()):
        yield det.band_models_[j], X[:, ins], X[:, o] - whole.residuals[:, j], segment


@pytest.mark.parametrize("size", [None, 1, 7])
@pytest.mark.slow
def test_adaptive_band_compiled_trees_equal_estimator_predict_bitwise(size):
    from gmdh_sklearn.evaluation.bands import _compiled_or_none

    det, X_test = _fitted("cusum_adaptive")
    for band, U, pred, segment in _detector_band_inputs(det, X_test):
        assert _compiled_or_none(band.estimator_) is not None  # the default HGB
        expected = _band_by_estimator(band, band.features(U, pred, segment))
        if size is None:
            got = band.relative_scale(band.features(U, pred, segment))
        else:
            running = pickle.loads(pickle.dumps(band)).reset()
            got = np.concatenate([running.update(U[s], pred[s])
                                  for s in _blocks(len(pred), size)])
        assert_array_equal(got, expected)


def test_fitted_detector_pickles_with_the_compiled_band():
    import io

    import joblib

    det, X_test = _fitted("cusum_adaptive")
    whole = det.monitor(X_test)
    buf = io.BytesIO()
    joblib.dump(det, buf)
    buf.seek(0)
    loaded = joblib.load(buf)
    # a band pickled before the compiled form existed rebuilds it lazily
    del loaded.band_models_[1]._compiled
    again = loaded.monitor(X_test)
    for key in ("residuals", "statistics", "bands", "residual_alarms", "alarms"):
        assert_array_equal(again[key], whole[key], key)
    assert loaded.band_models_[1]._compiled[0] is loaded.band_models_[1].estimator_


@pytest.mark.parametrize("estimator", [
    LinearRegression(),
    # a pipeline around the trees is called through its own predict
    "pipeline",
], ids=["linear", "pipeline"])
@pytest.mark.slow
def test_adaptive_band_with_another_estimator_uses_its_predict(estimator):
    from _detector_reference import data, make
    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    if estimator == "pipeline":
        estimator = make_pipeline(
            StandardScaler(), HistGradientBoostingRegressor(max_iter=10))
    X, X_test, _ = data()
    det, _ = make("cusum_adaptive")
    det.set_params(band=AdaptiveBand(estimator)).fit(X)
    for band, U, pred, segment in _detector_band_inputs(det, X_test):
        assert band._compiled[1] is None
        F = band.features(U, pred, segment)
        assert_array_equal(band.relative_scale(F), _band_by_estimator(band, F))
        running = pickle.loads(pickle.dumps(band)).reset()
        got = np.concatenate([running.update(U[s], pred[s])
                              for s in _blocks(len(pred), 7)])
        # a matrix product on blocks rounds differently from one on all rows
        assert_allclose(got, _band_by_estimator(band, F), rtol=1e-12)


def _numpy_scale_features(U, pred, seg):
    """The features by numpy and scipy calls: |diff| zeroed at segment starts,
    the causal EWMAs through lfilter (the formulation the compiled pass
    replaced)."""
    from gmdh_sklearn.evaluation.statistics import causal_ewma

    start = np.r_[True, seg[1:] != seg[:-1]]

    def change(x):
        d = np.zeros_like(x)
        d[1:] = np.abs(np.diff(x, axis=0))
        d[start] = 0.0
        return d

    dU, dp = change(U), change(pred)
    return np.column_stack([
        U, dU, pred, causal_ewma(dU, seg, 10), causal_ewma(dU, seg, 60), dp,
        causal_ewma(dp, seg, 10), causal_ewma(pred, seg, 30) - pred,
    ])


@pytest.mark.parametrize("cuts", [[], [1], [137, 138, 500]])
def test_scale_features_equal_the_numpy_operations(cuts):
    rng = np.random.default_rng(len(cuts))
    U = rng.normal(size=(700, 3)) * [1.0, 10.0, 0.01]
    pred = np.cumsum(rng.normal(size=700))
    seg = np.searchsorted(np.asarray(cuts), np.arange(700), side="right")
    U0, p0 = U.copy(), pred.copy()
    F = scale_features(U, pred, seg)
    assert_array_equal(F, _numpy_scale_features(U, pred, seg))
    assert_array_equal(U, U0)  # inputs unchanged
    assert_array_equal(pred, p0)
