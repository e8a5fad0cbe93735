"""The GLR statistic, the pre-whitening wrapper and the adaptive centre:
known answers, batch equal to update, and their use inside FaultDetector
(with ``calibrate_on``)."""

import copy
import pickle

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LinearRegression

from gmdh_sklearn import FaultDetector
from gmdh_sklearn.evaluation import CUSUM, EWMA, GLR, Instant, Whitened


def _blocks(n, size):
    return [slice(a, min(a + size, n)) for a in range(0, n, size)]


def _ar1(n, phi, seed=0, m=1):
    e = np.random.default_rng(seed).normal(size=(n, m))
    z = np.zeros((n, m))
    for k in range(1, n):
        z[k] = phi * z[k - 1] + e[k]
    return z, e


def _fitted_whitened(inner, order=2, m=3):
    z, _ = _ar1(3000, 0.7, seed=11, m=m)
    return Whitened(inner, order=order).fit(z)


def test_glr_of_a_known_shift():
    # a shift of delta from sample 10: after L samples the statistic is
    # delta sqrt(L) (the whole shift), capped by the window
    z = np.zeros((40, 1))
    z[10:] = 0.5
    g = GLR(window=16).evaluate(z).ravel()
    assert_array_equal(g[:10], 0.0)
    L = np.arange(1, 17)
    assert_allclose(g[10:26], 0.5 * np.sqrt(L), rtol=1e-14)
    assert_allclose(g[26:], 0.5 * np.sqrt(16), rtol=1e-14)
    # two-sided, and window 1 is the instant statistic
    assert_array_equal(GLR(window=16).evaluate(-z), g[:, None])
    w = np.random.default_rng(0).normal(size=(50, 2))
    assert_array_equal(GLR(window=1).evaluate(w), Instant().evaluate(w))


def test_glr_is_the_max_over_start_times_of_the_standardised_mean():
    z = np.random.default_rng(4).normal(size=(60, 1))
    g = GLR(window=9).evaluate(z).ravel()
    for k in (0, 5, 30, 59):
        brute = max(abs(z[k - L + 1:k + 1, 0].sum()) / np.sqrt(L)
                    for L in range(1, min(9, k + 1) + 1))
        assert g[k] == pytest.approx(brute, rel=1e-12)


def test_glr_under_white_noise_grows_with_the_window():
    z = np.random.default_rng(5).normal(size=(20000, 1))
    q = [np.quantile(GLR(window=w).evaluate(z), 0.99) for w in (1, 10, 100)]
    assert q[0] == pytest.approx(2.58, abs=0.1)  # |N(0, 1)|
    assert q[0] < q[1] < q[2] < 4.5


GLRS = [GLR(window=1), GLR(window=5), GLR(window=64)]


@pytest.mark.parametrize("stat", GLRS, ids=repr)
@pytest.mark.parametrize("size", [1, 7, 100, 1000])
def test_glr_update_in_blocks_equals_batch_exactly(stat, size):
    z = np.random.default_rng(0).normal(size=(1000, 3))
    batch = stat.evaluate(z)
    running = copy.deepcopy(stat)
    got = np.vstack([running.update(z[s]) for s in _blocks(1000, size)])
    assert_array_equal(got, batch)
    seg = np.repeat([0, 1], 500)
    both = stat.evaluate(z, seg)
    assert_array_equal(both[500:], stat.evaluate(z[500:]))
    running.reset()
    running.update(z[:123])
    resumed = pickle.loads(pickle.dumps(running))
    assert_array_equal(np.vstack([batch[:123], resumed.update(z[123:])]), batch)


def test_whitened_ar1_known_answer():
    z, _ = _ar1(40000, 0.8, seed=1)
    stat = Whitened(Instant(), order=1).fit(z)
    assert stat.coef_.shape == (1, 1)
    assert stat.coef_[0, 0] == pytest.approx(0.8, abs=0.01)
    assert stat.innovation_scale_[0] == pytest.approx(1.0, abs=0.02)
    g = stat.evaluate(z).ravel()
    a, s = stat.coef_[0, 0], stat.innovation_scale_[0]
    expected = np.abs(z[1:, 0] - a * z[:-1, 0]) / s
    assert_allclose(g[1:], expected, rtol=1e-12)
    # the whitened residual is white: its lag-1 autocorrelation ~ 0 (0.8 before)
    w = z[1:, 0] - stat.coef_[0, 0] * z[:-1, 0]
    assert abs(np.corrcoef(w[1:], w[:-1])[0, 1]) < 0.02
    assert np.corrcoef(z[1:, 0], z[:-1, 0])[0, 1] > 0.75


def test_whitened_turns_a_mean_shift_into_its_innovation_shift():
    z, _ = _ar1(20000, 0.5, seed=2)
    stat = Whitened(Instant(), order=2).fit(z)
    a, s = stat.coef_[0], stat.innovation_scale_[0]
    step = np.zeros((50, 1))
    step[10:] = 1.0
    g = stat.evaluate(step).ravel()
    # delta, then delta (1 - a1), then delta A(1) = delta (1 - a1 - a2), / s
    assert_allclose(g[10:13], np.abs([1.0, 1 - a[0], 1 - a.sum()]) / s, rtol=1e-12)
    assert_allclose(g[13:], abs(1 - a.sum()) / s, rtol=1e-12)


@pytest.mark.parametrize("inner", [CUSUM(allowance=0.3), GLR(window=12), EWMA(window=5),
                                   None], ids=repr)
@pytest.mark.parametrize("size", [1, 7, 100, 1000])
def test_whitened_update_in_blocks_equals_batch_exactly(inner, size):
    stat = _fitted_whitened(inner, order=3)
    z = np.random.default_rng(0).normal(size=(1000, 3)).cumsum(axis=0) * 0.1
    batch = stat.evaluate(z)
    running = copy.deepcopy(stat)
    got = np.vstack([running.update(z[s]) for s in _blocks(1000, size)])
    assert_array_equal(got, batch)
    one = copy.deepcopy(stat).reset()
    assert_array_equal(np.vstack([one.update(row) for row in z[:20]]), batch[:20])


def test_whitened_pickle_segments_reset_and_non_finite():
    stat = _fitted_whitened(CUSUM(allowance=0.5))
    z = np.random.default_rng(3).normal(size=(300, 3))
    running = copy.deepcopy(stat)
    first = running.update(z[:123])
    resumed = pickle.loads(pickle.dumps(running))
    assert_array_equal(np.vstack([first, resumed.update(z[123:])]), stat.evaluate(z))
    seg = np.repeat([0, 1], 150)
    batch = stat.evaluate(z, seg)
    assert_array_equal(batch[150:], stat.evaluate(z[150:]))
    assert_array_equal(resumed.reset().update(z[150:]), batch[150:])
    bad = z.copy()
    bad[20, 1] = np.nan
    g = stat.evaluate(bad)
    assert g[20, 1] == np.inf
    zero = z.copy()
    zero[20, 1] = 0.0
    ok = np.isfinite(bad)
    assert_array_equal(g[ok], stat.evaluate(zero)[ok])
    one = copy.deepcopy(stat).reset()
    assert_array_equal(np.vstack([one.update(r) for r in bad]), g)
    assert not np.shares_memory(stat.evaluate(z), z)
    before = z.copy()
    stat.evaluate(z)
    assert_array_equal(z, before)  # input not modified


def test_whitened_bad_use_is_a_clear_error():
    with pytest.raises(NotFittedError, match="fit"):
        Whitened(CUSUM()).evaluate(np.zeros((5, 1)))
    with pytest.raises(NotFittedError, match="fit"):
        Whitened(CUSUM()).update(np.zeros(1))
    stat = _fitted_whitened(CUSUM(), m=2)
    with pytest.raises(ValueError, match="fitted on 2 residual"):
        stat.evaluate(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="order"):
        Whitened(order=0).fit(np.zeros((50, 1)))
    with pytest.raises(ValueError, match="statistic"):
        Whitened(statistic="cusum").fit(np.zeros((50, 1)))
    with pytest.raises(ValueError, match="more than 6"):
        Whitened(order=3).fit(np.zeros((6, 1)))
    with pytest.raises(ValueError, match="window"):
        GLR(window=0).evaluate(np.zeros((3, 1)))


def _data(n=1500, seed=0, phi=0.9):
    """A static plant whose model error is slow (AR(1)): the case of whitening."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 2))
    slow = np.zeros(n)
    e = 0.05 * rng.normal(size=n)
    for k in range(1, n):
        slow[k] = phi * slow[k - 1] + e[k]
    y = u @ [1.0, -0.5] + slow + 0.02 * rng.normal(size=n)
    return np.column_stack([u, y])


def _monitor_a_shift(det):
    """``det.monitor`` of a record with a 0.6 shift of column 2 from row 800,
    checked equal to its pickled evaluator run in blocks of 64 rows."""
    X_test = _data(seed=1)
    X_test[800:, 2] += 0.6
    whole = det.monitor(X_test)
    ev = pickle.loads(pickle.dumps(det.evaluator()))
    parts = [ev.update(X_test[s], whole.residuals[s]) for s in _blocks(1500, 64)]
    for key in ("statistics", "bands", "residual_alarms", "alarms"):
        assert_array_equal(np.concatenate([p[key] for p in parts]), whole[key], key)
    assert whole.alarms[800:].mean() > 0.5
    return whole


@pytest.mark.parametrize("statistic", [
    "glr", Whitened(CUSUM(allowance=0.5), order=2), Whitened(GLR(window=30), order=1),
], ids=repr)
def test_detector_with_the_new_statistics_monitor_equals_evaluator(statistic):
    X = _data()
    extra = {"window": 40} if statistic == "glr" else {}
    det = FaultDetector(LinearRegression(), outputs={2: [0, 1]}, statistic=statistic,
                        **extra).fit(X)
    if isinstance(statistic, Whitened):
        assert det.statistic_.coef_.shape == (1, statistic.order)
        assert not hasattr(statistic, "coef_")  # the parameter is left untouched
        assert det.statistic_.coef_[0, 0] > 0.5  # the slow error is found
    else:
        assert isinstance(det.statistic_, GLR) and det.statistic_.window == 40
    whole = _monitor_a_shift(det)
    assert whole.alarms[:800].mean() < 0.1


def test_detector_statistic_shorthand_validation():
    X = _data(300)
    with pytest.raises(ValueError, match="statistic"):
        FaultDetector(LinearRegression(), outputs={2: [0, 1]}, statistic="glrx").fit(X)
    with pytest.raises(ValueError, match="GLR"):
        FaultDetector(LinearRegression(), outputs={2: [0, 1]},
                      statistic=GLR(), window=5).fit(X)


def _two_regimes(seed=0):
    """Six records: the even ones quiet (normal operation), the odd ones with
    a model error five times larger (identification experiments)."""
    rng = np.random.default_rng(seed)
    n = 400
    u = rng.normal(size=(6 * n, 2))
    groups = np.repeat(np.arange(6), n)
    noise = np.where(groups % 2 == 0, 0.05, 0.25) * rng.normal(size=6 * n)
    return np.column_stack([u, u @ [1.0, -0.5] + noise]), groups


def test_calibrate_on_sets_scales_and_thresholds_from_the_marked_rows():
    X, groups = _two_regimes()
    make = lambda: FaultDetector(LinearRegression(), outputs={2: [0, 1]},  # noqa: E731
                                 statistic="cusum", calibration="block_max",
                                 block_length=50, false_alarm_rate=0.05)
    every = make().fit(X, groups=groups)
    same = make().fit(X, groups=groups, calibrate_on=np.ones(len(X), dtype=bool))
    assert_array_equal(same.statistic_thresholds_, every.statistic_thresholds_)
    assert_array_equal(same.scales_, every.scales_)
    quiet = make().fit(X, groups=groups, calibrate_on=groups % 2 == 0)
    assert quiet.scales_[0] == pytest.approx(0.05, rel=0.15)
    assert every.scales_[0] > 1.5 * quiet.scales_[0]
    assert quiet.residual_bands_[0] < 0.5 * every.residual_bands_[0]
    assert quiet.calibration_["n_samples"] == 3 * 400
    # the models still learn on every fault-free row
    assert_allclose(quiet.estimators_["x2"].coef_, every.estimators_["x2"].coef_)


def test_calibrate_on_bad_input():
    X, groups = _two_regimes()
    det = FaultDetector(LinearRegression(), outputs={2: [0, 1]})
    with pytest.raises(ValueError, match="boolean array with one entry per row"):
        det.fit(X, groups=groups, calibrate_on=np.ones(10, dtype=bool))
    with pytest.raises(ValueError, match="boolean array"):
        det.fit(X, groups=groups, calibrate_on=(groups % 2).astype(float))
    with pytest.raises(ValueError, match="selects no out-of-fold sample"):
        det.fit(X, groups=groups, calibrate_on=np.zeros(len(X), dtype=bool))


def _systematic(n=3000, seed=0, bias=0.0):
    """A linear model misses a nonlinear term: a systematic, input-dependent
    error much larger than the noise."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 2)).cumsum(axis=0) * 0.05
    y = u @ [1.0, -0.5] + 0.3 * np.sin(3 * u[:, 0]) + 0.05 * rng.normal(size=n)
    X = np.column_stack([u, y])
    X[n // 2:, 2] += bias
    return X


def test_adaptive_center_known_answer_and_update():
    from gmdh_sklearn.evaluation import AdaptiveCenter

    rng = np.random.default_rng(0)
    U = rng.normal(size=(2000, 1))
    r = 0.5 * U[:, 0] + 0.1 * rng.normal(size=2000)
    seg = np.zeros(2000, dtype=int)
    for est in (LinearRegression(), None):
        center = AdaptiveCenter(est)
        F = center.features(U, np.zeros(2000), seg)
        offset = center.fit(F, r, seg, scale=0.5).local_center(F)
        assert np.std(r / 0.5 - offset) < 0.3  # the systematic part is gone
        if est is not None:
            assert center.estimator_.coef_[0] == pytest.approx(1.0, abs=0.02)
        got = np.concatenate([center.update(U[s], np.zeros(2000)[s])
                              for s in _blocks(2000, 77)])
        if est is None:
            assert_array_equal(got, offset)
        else:
            assert_allclose(got, offset, rtol=1e-12, atol=1e-12)
        bad = F.copy()
        bad[5] = np.nan
        assert center.local_center(bad)[5] == 0.0
    with pytest.raises(TypeError, match="local_center"):
        center.relative_scale(F)


@pytest.mark.parametrize("band", ["constant", "adaptive"])
def test_detector_adaptive_center_takes_the_systematic_error_off(band):
    groups = np.repeat(np.arange(5), 600)
    common = {"outputs": {2: [0, 1]}, "statistic": "cusum", "band": band}
    plain = FaultDetector(LinearRegression(), **common).fit(
        _systematic(), groups=groups)
    det = FaultDetector(LinearRegression(), center="adaptive", **common).fit(
        _systematic(), groups=groups)
    assert plain.center_models_ is None and len(det.center_models_) == 1
    X_test = _systematic(seed=1, bias=0.1)  # two noise sigmas of sensor bias
    whole = det.monitor(X_test)
    assert whole.alarms[1500:].mean() > 0.9
    assert whole.alarms[:1500].mean() < 0.05
    assert whole.alarms[1500:].mean() > plain.monitor(X_test).alarms[1500:].mean() + 0.2
    ev = pickle.loads(pickle.dumps(det.evaluator()))
    parts = [ev.update(X_test[s], whole.residuals[s]) for s in _blocks(3000, 37)]
    for key in ("statistics", "bands", "residual_alarms", "alarms"):
        assert_array_equal(np.concatenate([p[key] for p in parts]), whole[key], key)
    ev.reset()
    assert_array_equal(ev.update(X_test, whole.residuals).statistics, whole.statistics)
    with pytest.raises(ValueError, match="center"):
        FaultDetector(LinearRegression(), center="median", **common).fit(_systematic())


def test_maximum_known_answer_update_and_errors():
    from gmdh_sklearn.evaluation import Maximum

    z = np.random.default_rng(6).normal(size=(4000, 2))
    members = [CUSUM(allowance=0.5), GLR(window=50)]
    stat = Maximum(members).fit(z[:2000])
    for m, s in zip(members, stat.scales_, strict=True):
        assert_array_equal(s, m.evaluate(z[:2000]).max(axis=0))
    assert_array_equal(stat.evaluate(z[:2000]).max(axis=0), [1.0, 1.0])
    expected = np.maximum(members[0].evaluate(z) / stat.scales_[0],
                          members[1].evaluate(z) / stat.scales_[1])
    assert_array_equal(stat.evaluate(z), expected)
    for size in (1, 7, 1000):
        running = copy.deepcopy(stat)
        got = np.vstack([running.update(z[s]) for s in _blocks(4000, size)])
        assert_array_equal(got, expected)
    running = copy.deepcopy(stat)
    first = running.update(z[:123])
    resumed = pickle.loads(pickle.dumps(running))
    assert_array_equal(np.vstack([first, resumed.update(z[123:])]), expected)
    # a fittable member is fitted first; the parameter is not touched
    wm = Maximum([Whitened(CUSUM(), order=1), GLR(window=5)]).fit(z)
    assert hasattr(wm.statistics_[0], "coef_") and not hasattr(
        wm.statistics[0], "coef_")
    # a large shift: the GLR (fast) crosses first, a small one: the CUSUM
    step = np.zeros((400, 2))
    step[100:] = 3.0
    g = stat.evaluate(step)
    assert g[100:110].max() > 1
    with pytest.raises(NotFittedError, match="fit"):
        Maximum().evaluate(z)
    with pytest.raises(ValueError, match="non-empty list"):
        Maximum([]).fit(z)
    with pytest.raises(ValueError, match="fitted on 2 residual"):
        stat.evaluate(np.zeros((5, 3)))


def test_detector_with_maximum_monitor_equals_evaluator():
    from gmdh_sklearn.evaluation import Maximum

    X = _data()
    det = FaultDetector(LinearRegression(), outputs={2: [0, 1]},
                        statistic=Maximum([CUSUM(0.25), GLR(window=30)])).fit(X)
    assert det.statistic_.scales_.shape == (2, 1)
    _monitor_a_shift(det)


def test_variance_cusum_known_answer_update_and_power():
    from gmdh_sklearn.evaluation import VarianceCUSUM

    # S_k = max(0, S_{k-1} + z_k^2 - 1 - k): a known sequence
    got = VarianceCUSUM(allowance=0.5).evaluate([[2.0], [0.0], [-2.0], [0.0]])
    assert_array_equal(got.ravel(), [2.5, 1.0, 3.5, 2.0])
    # a mean-free widening (variance x3 from sample 2000) accumulates,
    # the mean tests do not see it
    rng = np.random.default_rng(7)
    z = rng.normal(size=(4000, 1))
    z[2000:] *= np.sqrt(3.0)
    stat = VarianceCUSUM(allowance=0.65)
    g = stat.evaluate(z).ravel()
    assert g[:2000].max() < 25 < g[2500:].min()
    for size in (1, 7, 1000):
        running = copy.deepcopy(stat)
        assert_array_equal(
            np.vstack([running.update(z[s]) for s in _blocks(4000, size)]).ravel(), g)
    seg = np.repeat([0, 1], 2000)
    assert_array_equal(stat.evaluate(z, seg)[2000:], stat.evaluate(z[2000:]))
    running = copy.deepcopy(stat)
    first = running.update(z[:123])
    resumed = pickle.loads(pickle.dumps(running))
    assert_array_equal(np.r_[first.ravel(), resumed.update(z[123:]).ravel()], g)
    with pytest.raises(ValueError, match="allowance"):
        VarianceCUSUM(allowance=-1.0).evaluate(z)
    bad = z.copy()
    bad[10] = np.nan
    assert np.isposinf(stat.evaluate(bad)[10, 0])
