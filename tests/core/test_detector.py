"""Tests of FaultDetector (gmdh_sklearn._detector)."""

import pickle
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from scipy.signal import lfilter
from sklearn import config_context
from sklearn.base import BaseEstimator, RegressorMixin, clone
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import GridSearchCV, KFold, LeaveOneGroupOut
from sklearn.utils.validation import validate_data

from gmdh_sklearn import DynamicGMDHRegressor, FaultDetector
from gmdh_sklearn._segments import segment_ids
from gmdh_sklearn.evaluation import CUSUM, EWMA, AdaptiveBand, Instant
from gmdh_sklearn.metrics import detection_indices, make_detection_scorer


# ---------------------------------------------------------------------------
# a tiny dynamic stand-in: first-order output-error model simulated by lfilter
# ---------------------------------------------------------------------------
class FirstOrderOE(RegressorMixin, BaseEstimator):
    """y(k) = a y(k-1) + b0'u(k) + b1'u(k-1) + c, simulated in free run.

    Equation-error LS fit, free-run ``predict`` from a zero state at every
    sequence start (hence a cold-start transient and ``washout_``).
    """

    def __init__(self, washout=40):
        self.washout = washout

    def fit(self, X, y, groups=None):
        X, y = validate_data(self, X, y, y_numeric=True)
        seg = segment_ids(groups=groups, n_samples=X.shape[0])
        ok = np.r_[False, seg[1:] == seg[:-1]]  # rows with a predecessor
        phi = np.column_stack([y[:-1], X[1:], X[:-1], np.ones(len(y) - 1)])
        theta = np.linalg.lstsq(phi[ok[1:]], y[1:][ok[1:]], rcond=None)[0]
        p = X.shape[1]
        self.a_, self.b0_, self.b1_, self.c_ = (
            theta[0], theta[1 : 1 + p], theta[1 + p : 1 + 2 * p], theta[-1]
        )
        self.washout_ = self.washout
        return self

    def predict(self, X, groups=None):
        X = validate_data(self, X, reset=False)
        seg = segment_ids(groups=groups, n_samples=X.shape[0])
        out = np.empty(X.shape[0])
        for s in np.unique(seg):
            Xs = X[seg == s]
            drive = Xs @ self.b0_ + np.r_[0.0, Xs[:-1] @ self.b1_] + self.c_
            out[seg == s] = lfilter([1.0], [1.0, -self.a_], drive)
        return out


OUTPUTS = {"y1": ["u1", "u2"], "y2": ["u2"]}


def plant(n, seed, noise=0.02):
    """Two first-order outputs with steady state 1 (so a cold start is visible)."""
    rng = np.random.default_rng(seed)
    m = n + 300
    u1 = 0.3 * lfilter([1.0], [1.0, -0.9], rng.normal(size=m))
    u2 = 0.5 * lfilter([1.0], [1.0, -0.5], rng.normal(size=m))
    x1 = lfilter([0.5], [1.0, -0.8], u1) + lfilter([0.0, 0.3], [1.0, -0.8], u2) + 1
    x2 = lfilter([0.4], [1.0, -0.6], u2) + 1
    df = pd.DataFrame(
        {
            "u1": u1,
            "u2": u2,
            "y1": x1 + noise * rng.normal(size=m),
            "y2": x2 + noise * rng.normal(size=m),
        }
    )
    return df.iloc[300:].reset_index(drop=True)


@pytest.fixture(scope="module")
def train():
    return plant(3000, seed=0)


@pytest.fixture(scope="module")
def fitted(train):
    return FaultDetector(FirstOrderOE(), outputs=OUTPUTS).fit(train)


# ---------------------------------------------------------------------------
# calibration honoured, faults detected by the right residual
# ---------------------------------------------------------------------------
def test_false_alarm_rate_honoured_on_fresh_data(fitted):
    fresh = plant(20000, seed=1)
    rate = np.mean(fitted.predict(fresh) == -1)
    assert 0.002 < rate <= 2 * 0.01
    info = fitted.calibration_
    assert info["method"] == "quantile" and info["exact"]
    assert info["n_folds"] == 5 and info["n_fault_free"] == 3000
    # washout dropped at the start of each of the 5 held-out folds
    assert info["n_scores"] == 3000 - 5 * 40
    assert np.isnan(fitted.oof_scores_).sum() == 5 * 40


def test_block_max_bounds_alarms_per_window(train):
    det = FaultDetector(
        FirstOrderOE(), OUTPUTS, calibration="block_max", block_length=50,
        false_alarm_rate=0.05,
    ).fit(train)
    assert det.calibration_["n_scores"] == 5 * ((600 - 40) // 50)
    fresh = plant(30000, seed=2)
    alarms = det.predict(fresh) == -1
    windows = alarms[: 30000 // 50 * 50].reshape(-1, 50).any(axis=1)
    assert windows.mean() <= 2 * 0.05
    # per window, not per sample: a much higher threshold than the quantile
    quantile = FaultDetector(FirstOrderOE(), OUTPUTS, false_alarm_rate=0.05)
    assert np.all(det.residual_bands_ > quantile.fit(train).residual_bands_)


@pytest.mark.parametrize(("faulty", "quiet"), [("y2", "y1"), ("y1", "y2")])
def test_step_fault_detected_by_its_residual(fitted, faulty, quiet):
    X = plant(3000, seed=3)
    X.loc[1500:, faulty] += 0.25  # sensor bias, ~12 noise sigmas
    with pytest.warns(FutureWarning, match="monitor"):
        alarms = fitted.predict_residual_alarms(X)  # deprecated, still working
    assert list(alarms.columns) == ["residual_y1", "residual_y2"]
    assert alarms.index.equals(X.index)
    assert alarms[f"residual_{faulty}"].iloc[1500:].mean() > 0.97
    assert alarms[f"residual_{quiet}"].iloc[1500:].mean() < 0.03
    dd = fitted.predict(X) == -1
    ind = detection_indices(dd, (X.index >= 1500).astype(float), t_on=300)
    assert ind.detected and ind.t_dt <= 2 and ind.r_fd < 0.03


def test_persistence_filter_and_washout(fitted):
    X = plant(1000, seed=4)
    X.loc[500:502, "y2"] += 1.0  # 3-sample glitch
    X.loc[700:, "y2"] += 1.0
    short = fitted.predict(X)
    det = clone(fitted).set_params(min_alarm_duration=5).fit(plant(3000, seed=0))
    long_ = det.predict(X)
    assert np.all(short[500:503] == -1) and np.all(long_[495:510] == 1)
    assert np.all(long_[700:704] == 1) and np.all(long_[704:] == -1)
    # against a manual filter on the transform output
    # (persistence per residual, then any residual)
    s = np.abs(det.transform(X)) > det.residual_bands_
    s[: det.washout_] = False
    manual = np.array(
        [s[max(k - 4, 0) : k + 1].all(axis=0).any() and k >= 4 for k in range(1000)]
    )
    assert_array_equal(long_ == -1, manual)


def test_alarm_hold_bridges_intermittent_alarms(fitted):
    X = plant(1200, seed=14)
    on = (np.arange(1200) // 20) % 2 == 1  # fault effect 20 s on, 20 s off
    on[:600] = False
    X.loc[on, "y2"] += 1.0
    det = clone(fitted).set_params(alarm_hold=25).fit(plant(3000, seed=0))
    plain = fitted.predict(X) == -1
    held = det.predict(X) == -1
    assert plain[on].all() and plain[600:][~on[600:]].mean() < 0.03
    # one sustained alarm from the first effect on
    assert held[620:].all()
    fs = np.r_[np.zeros(600), np.ones(600)]
    assert detection_indices(plain, fs).t_dt > 500
    assert detection_indices(held, fs).t_dt <= 20.0
    assert det.monitor(X).residual_alarms[620:, 1].all()


def test_washout_auto_and_groups_at_predict(fitted, train):
    assert fitted.washout_ == 40
    X = plant(400, seed=5)
    raw = np.max(np.abs(fitted.transform(X)) / fitted.scales_, axis=1)
    # the cold start really is large
    assert raw[0] > 10 * fitted.statistic_thresholds_.max()
    assert np.all(fitted.predict(X)[:40] == 1)
    groups = np.r_[np.zeros(200), np.ones(200)]
    pred = fitted.predict(X, groups=groups)
    assert np.all(pred[200:240] == 1)
    # restart at 200: the second half equals a separate simulation
    r = fitted.transform(X, groups=groups)
    assert_allclose(r[200:], fitted.transform(X.iloc[200:]))
    assert not np.allclose(r[200:210], fitted.transform(X)[200:210])
    det = FaultDetector(FirstOrderOE(), OUTPUTS, washout=7).fit(train)
    assert det.washout_ == 7


# ---------------------------------------------------------------------------
# outlier-detector conventions and transformer API
# ---------------------------------------------------------------------------
def test_decision_score_predict_consistency(fitted):
    X = plant(2000, seed=6)
    X.loc[1000:, "y1"] -= 0.3
    scores = fitted.score_samples(X)
    decision = fitted.decision_function(X)
    assert_allclose(decision, scores - fitted.offset_)
    assert_array_equal(fitted.predict(X), np.where(decision < 0, -1, 1))
    assert fitted.predict(X).dtype.kind == "i"
    assert fitted.offset_ == -1.0
    assert_allclose(
        fitted.residual_bands_, fitted.statistic_thresholds_ * fitted.scales_
    )
    with pytest.warns(FutureWarning, match="residual_bands_"):
        assert_array_equal(fitted.thresholds_, fitted.residual_bands_)
    assert_array_equal(fitted.statistic_thresholds_, fitted.calibrated_thresholds_)
    # predict is the OR of the per-residual alarms
    assert_array_equal(
        fitted.predict(X) == -1, fitted.monitor(X).residual_alarms.any(axis=1)
    )


def test_threshold_scale_multiplies(train, fitted):
    det = FaultDetector(FirstOrderOE(), OUTPUTS, threshold_scale=1.5).fit(train)
    assert_allclose(det.statistic_thresholds_, 1.5 * fitted.calibrated_thresholds_)
    assert_allclose(det.calibrated_thresholds_, fitted.calibrated_thresholds_)


def test_set_output_pandas_keeps_index(train):
    X = plant(500, seed=7)
    X.index = pd.RangeIndex(1000, 1500)
    det = FaultDetector(FirstOrderOE(), OUTPUTS).set_output(transform="pandas")
    out = det.fit(train).transform(X)
    assert isinstance(out, pd.DataFrame)
    assert out.index.equals(X.index)
    assert list(out.columns) == ["residual_y1", "residual_y2"]
    assert_allclose(out["residual_y2"], X["y2"] - det.estimators_["y2"].predict(
        X[["u2"]].to_numpy()))
    ft = clone(det).fit_transform(train)
    assert isinstance(ft, pd.DataFrame) and ft.index.equals(train.index)


def test_fitted_attributes(fitted, train):
    assert fitted.outputs_ == OUTPUTS
    assert set(fitted.estimators_) == {"y1", "y2"}
    assert fitted.n_features_in_ == 4
    assert list(fitted.feature_names_in_) == ["u1", "u2", "y1", "y2"]
    assert fitted.scales_.shape == (2,) and np.all(fitted.scales_ > 0)
    assert fitted.oof_residuals_.shape == (3000, 2)
    # scales are the robust scale of the out-of-fold residuals (noise ~0.02)
    assert_allclose(fitted.scales_, 0.02, rtol=0.2)


def test_plain_linear_regression_arrays_default_outputs():
    rng = np.random.default_rng(8)
    U = rng.normal(size=(1500, 3))
    y = U @ [1.0, -2.0, 0.5] + 0.1 * rng.normal(size=1500)
    X = np.column_stack([U, y])
    det = FaultDetector(LinearRegression()).fit(X)  # last column = output
    assert det.washout_ == 0
    assert det.outputs_ == {"x3": ["x0", "x1", "x2"]}
    assert det.get_feature_names_out().tolist() == ["residual_x3"]
    assert det.monitor(X).residual_alarms.shape == (1500, 1)
    assert_allclose(det.transform(X)[:, 0], y - det.estimators_["x3"].predict(U))
    Xf = X.copy()
    Xf[700:, 3] += 1.0
    assert np.mean(det.predict(Xf)[700:] == -1) > 0.99
    # list of outputs: inputs are all other columns
    det2 = FaultDetector(LinearRegression(), outputs=[3]).fit(X)
    assert_allclose(det2.residual_bands_, det.residual_bands_)
    assert FaultDetector(LinearRegression(), outputs=[2, 3]).fit(X).outputs_ == {
        "x2": ["x0", "x1"], "x3": ["x0", "x1"]}


def test_fault_labels_exclude_rows_and_split_the_record(train):
    X = train.copy()
    X.loc[1000:1199, "y2"] += 5.0  # grossly faulty, but labelled
    labels = np.zeros(3000)
    labels[1000:1200] = 1
    det = FaultDetector(FirstOrderOE(), OUTPUTS).fit(X, labels)
    assert np.all(np.isnan(det.oof_scores_[1000:1200]))
    # same as fitting the fault-free rows with the gap marked as a restart
    keep = labels == 0
    ref = FaultDetector(FirstOrderOE(), OUTPUTS).fit(
        X[keep], groups=np.r_[np.zeros(1000), np.ones(1800)]
    )
    assert_allclose(det.residual_bands_, ref.residual_bands_)
    assert_allclose(det.scales_, ref.scales_)
    assert det.calibration_["n_fault_free"] == 2800
    # and a threshold as if the fault were not there
    clean = FaultDetector(FirstOrderOE(), OUTPUTS).fit(train)
    assert_allclose(det.residual_bands_, clean.residual_bands_, rtol=0.2)


def test_groups_make_group_folds(train):
    groups = np.repeat(np.arange(6), 500)
    det = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3).fit(train, groups=groups)
    assert det.calibration_["n_folds"] == 3
    # each of the 6 experiments is held out once, washout after each start
    assert det.calibration_["n_scores"] == 3000 - 6 * 40


def test_cv_splitter_and_iterable(train):
    det = FaultDetector(FirstOrderOE(), OUTPUTS, cv=KFold(4)).fit(train)
    assert det.calibration_["n_folds"] == 4
    folds = [(np.arange(1500, 3000), np.arange(1500)),
             (np.arange(1500), np.arange(1500, 3000))]
    det = FaultDetector(FirstOrderOE(), OUTPUTS, cv=folds).fit(train)
    assert det.calibration_["n_scores"] == 3000 - 2 * 40


@pytest.mark.slow
def test_n_jobs_gives_identical_results(train, fitted):
    det = FaultDetector(FirstOrderOE(), OUTPUTS, n_jobs=2).fit(train)
    assert_array_equal(det.residual_bands_, fitted.residual_bands_)
    assert_allclose(det.oof_residuals_, fitted.oof_residuals_)


class WithNJobs(FirstOrderOE):
    """FirstOrderOE with an ``n_jobs`` parameter that records what it got."""

    def __init__(self, washout=40, n_jobs=None):
        super().__init__(washout=washout)
        self.n_jobs = n_jobs

    def fit(self, X, y, groups=None):
        self.fitted_n_jobs_ = self.n_jobs
        return super().fit(X, y, groups=groups)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("det_jobs", "model_jobs", "refit_jobs"),
    [(2, None, 2), (None, None, None), (2, 1, 1)],
)
def test_refit_models_take_n_jobs(train, fitted, det_jobs, model_jobs, refit_jobs):
    # the final refit runs after the folds, each model with the detector's
    # n_jobs unless the estimator chose its own; the models do not change
    det = FaultDetector(WithNJobs(n_jobs=model_jobs), OUTPUTS, n_jobs=det_jobs)
    det.fit(train)
    assert [m.fitted_n_jobs_ for m in det.estimators_.values()] == [refit_jobs] * 2
    assert det.estimator.n_jobs == model_jobs  # the given estimator is untouched
    assert_array_equal(det.residual_bands_, fitted.residual_bands_)
    for name, model in det.estimators_.items():
        assert model.a_ == fitted.estimators_[name].a_


def test_inputs_not_modified_and_pickle(fitted):
    X = plant(300, seed=9)
    before = X.copy()
    labels = np.zeros(300)
    det = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3, false_alarm_rate=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        det.fit(X, labels)
    fitted.predict(X)
    pd.testing.assert_frame_equal(X, before)
    assert np.all(labels == 0)
    again = pickle.loads(pickle.dumps(fitted))
    assert_array_equal(again.decision_function(X), fitted.decision_function(X))


def test_too_few_calibration_samples_warns(train):
    det = FaultDetector(FirstOrderOE(), OUTPUTS, false_alarm_rate=0.001)
    with pytest.warns(UserWarning, match="calibration samples"):
        det.fit(train.iloc[:600])
    assert not det.calibration_["exact"]
    # never silently: the warning says so, and the thresholds are the maxima
    assert_allclose(det.calibrated_thresholds_, np.nanmax(det.oof_statistics_, axis=0))


def _three_scenarios():
    """Healthy, bias fault on y1, bias fault on y2 (1500 samples each)."""
    parts, labels = [], []
    for i, col in enumerate([None, "y1", "y2"]):
        X = plant(1500, seed=20 + i)
        lab = np.zeros(1500)
        if col is not None:
            X.loc[900:, col] += 0.2
            lab[900:] = 1
        parts.append(X)
        labels.append(lab)
    X = pd.concat(parts, ignore_index=True)
    return X, np.concatenate(labels), np.repeat([0, 1, 2], 1500)


@pytest.mark.slow
def test_grid_search_with_detection_scorer():
    X, y, groups = _three_scenarios()
    search = GridSearchCV(
        FaultDetector(FirstOrderOE(), OUTPUTS, cv=3),
        {"threshold_scale": [1.0, 50.0], "false_alarm_rate": [0.01, 0.0005]},
        scoring=make_detection_scorer("f1", tolerance=20),
        cv=LeaveOneGroupOut(),
    )
    search.fit(X, y, groups=groups)
    # threshold_scale=50 misses the 10-sigma faults (F1 = 0); at scale 1 both
    # faults are found, with a few false-alarm blips at the calibrated rate
    # (persistence is calibrated too, so it no longer lowers that rate)
    assert search.best_params_["threshold_scale"] == 1.0
    best = search.best_index_
    assert search.cv_results_["split1_test_score"][best] > 0.3
    assert search.cv_results_["split2_test_score"][best] > 0.6
    assert np.all(search.cv_results_["mean_test_score"][[1, 3]] == 0.0)


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"outputs": {"Z": ["u1"]}}, "'Z'.*not a column of X"),
        ({"outputs": {"y1": ["u1", "W"]}}, "'W'.*not a column of X"),
        ({"outputs": {"y1": ["u1", "y1"]}}, "'y1' is listed among its own inputs"),
        ({"outputs": {"y1": []}}, r"no input columns.*outputs\[.y1.\]"),
        ({"outputs": ["u1", "u2", "y1", "y2"]}, "lists every column"),
        ({"outputs": [2]}, "no column names|not a column"),
        ({"false_alarm_rate": 0.5}, "false_alarm_rate.*range"),
        ({"false_alarm_rate": 0.0}, "false_alarm_rate.*range"),
        ({"false_alarm_rate": 0.7}, "false_alarm_rate.*range"),
        ({"calibration": "max"}, "calibration"),
        ({"min_alarm_duration": 0}, "min_alarm_duration"),
        ({"washout": 700}, "shorter than the washout"),
        ({"calibration": "block_max", "block_length": 590}, "block_length"),
    ],
)
def test_bad_parameters(train, params, match):
    params = {"estimator": FirstOrderOE(), "outputs": OUTPUTS, **params}
    with pytest.raises(ValueError, match=match):
        FaultDetector(**params).fit(train)


def test_bad_fit_data(train):
    det = FaultDetector(FirstOrderOE(), OUTPUTS)
    with pytest.raises(ValueError, match="y \\(fault labels\\) has 10 entries"):
        det.fit(train, np.zeros(10))
    with pytest.raises(ValueError, match="every row as faulty"):
        det.fit(train, np.ones(3000))
    with pytest.raises(ValueError, match="one label per row of X"):
        det.fit(train, groups=np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        det.fit(train.assign(u1=np.nan))
    with pytest.raises(ValueError, match="1 feature"):
        FaultDetector(LinearRegression()).fit(np.ones((50, 1)))
    with pytest.raises(ValueError, match=r"positions 0\.\.3"):
        FaultDetector(LinearRegression(), outputs=7).fit(np.ones((50, 4)))
    with pytest.raises(ValueError, match="n_samples=3"):
        FaultDetector(LinearRegression()).fit(np.ones((3, 2)))


def test_bad_predict_data(fitted):
    X = plant(200, seed=10)
    with pytest.raises(ValueError, match="NaN"):
        fitted.transform(X.assign(y1=np.nan))
    with pytest.raises(ValueError, match="infinity"):
        fitted.predict(X.assign(u2=np.inf))
    with pytest.raises(ValueError, match="one label per row of X"):
        fitted.predict(X, groups=[0, 1, 2])
    with pytest.raises(ValueError, match="feature names"):
        fitted.predict(X[["u2", "u1", "y1", "y2"]])
    with pytest.raises(ValueError, match="features"), pytest.warns(
        UserWarning, match="valid feature names"
    ):
        fitted.predict(X.to_numpy()[:, :3])


# ---------------------------------------------------------------------------
# property tests: odd lengths and values
# ---------------------------------------------------------------------------
@settings(max_examples=15, deadline=None)
@given(
    n=st.integers(40, 160),
    p=st.integers(2, 5),
    seed=st.integers(0, 2**16),
    magnitude=st.sampled_from([1e-3, 1.0, 1e4]),
    min_alarm_duration=st.integers(1, 4),
    washout=st.integers(0, 3),
    constant_output=st.booleans(),
)
def test_detector_properties(
    n, p, seed, magnitude, min_alarm_duration, washout, constant_output
):
    rng = np.random.default_rng(seed)
    X = magnitude * rng.normal(size=(n, p))
    X[:, -1] = magnitude if constant_output else X[:, -1] + X[:, 0]
    det = FaultDetector(
        LinearRegression(), cv=3, false_alarm_rate=0.1,
        min_alarm_duration=min_alarm_duration, washout=washout,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        det.fit(X)
    Xt = X[::-1].copy()
    r = det.transform(Xt)
    assert r.shape == (n, 1) and np.all(np.isfinite(r))
    pred = det.predict(Xt)
    assert pred.shape == (n,) and set(np.unique(pred)) <= {-1, 1}
    assert np.all(pred[: washout + min_alarm_duration - 1] == 1)
    assert_allclose(det.decision_function(Xt), det.score_samples(Xt) - det.offset_)
    assert np.all(np.isfinite(det.residual_bands_)) and np.all(det.residual_bands_ >= 0)
    alarms = det.monitor(Xt).residual_alarms
    assert alarms.shape == (n, 1) and alarms.dtype == bool
    # one residual: its alarms are exactly predict's
    assert_array_equal(alarms[:, 0], pred == -1)


@pytest.mark.parametrize(
    "estimator", [FirstOrderOE(), DynamicGMDHRegressor(n_d=1, max_layers=2)]
)
def test_causal_prefix(train, estimator):
    det = FaultDetector(estimator, OUTPUTS, min_alarm_duration=3).fit(train)
    X = plant(600, seed=13)
    X.loc[300:, "y1"] += 0.3
    for k in (50, 301, 450):
        assert_allclose(det.transform(X.iloc[:k]), det.transform(X)[:k])
        assert_array_equal(det.predict(X.iloc[:k]), det.predict(X)[:k])


# ---------------------------------------------------------------------------
# with the package's own dynamic GMDH network (the default estimator)
# ---------------------------------------------------------------------------
@pytest.mark.slow
def test_default_estimator_is_dynamic_gmdh(train):
    det = FaultDetector(outputs=OUTPUTS)
    assert det.estimator is None  # constructor stays pure
    det.fit(train.iloc[:1500])
    assert all(isinstance(m, DynamicGMDHRegressor) for m in det.estimators_.values())
    assert det.washout_ == max(m.washout_ for m in det.estimators_.values())


@pytest.mark.slow
def test_dynamic_gmdh_detector_calibrated_and_detects(train):
    est = DynamicGMDHRegressor(n_d=1, max_layers=2)
    det = FaultDetector(est, outputs=OUTPUTS).fit(train)
    fresh = plant(10000, seed=11)
    assert np.mean(det.predict(fresh) == -1) <= 2 * 0.01
    X = plant(2000, seed=12)
    X.loc[1000:, "y2"] += 0.25
    alarms = det.monitor(X).residual_alarms
    assert alarms[1000:, 1].mean() > 0.9
    assert alarms[1000:, 0].mean() < 0.05
    # groups reach the network: a restart equals a separate simulation
    groups = np.r_[np.zeros(1000), np.ones(1000)]
    assert_allclose(det.transform(X, groups=groups)[1000:],
                    det.transform(X.iloc[1000:]))


def test_metadata_routing_carries_groups_to_fit():
    X, y, groups = _three_scenarios()
    with config_context(enable_metadata_routing=True):
        det = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3).set_fit_request(
            groups=True
        )
        search = GridSearchCV(
            det, {"threshold_scale": [1.0]},
            scoring=make_detection_scorer(), cv=LeaveOneGroupOut(),
        ).fit(X, y, groups=groups)
    info = search.best_estimator_.calibration_
    # one fold per experiment; 3 fault-free stretches, washout after each
    assert info["n_folds"] == 3 and info["n_fault_free"] == 3300
    assert info["n_scores"] == 3300 - 3 * 40


# ---------------------------------------------------------------------------
# bad input in the detector
# ---------------------------------------------------------------------------
def _h_record():
    from gmdh_sklearn.damadics import fault_free_record

    return fault_free_record(1500, random_state=0)[["CV", "P1", "P2", "T1", "X", "F"]]


def test_default_outputs_model_the_last_column_from_the_rest():
    H = _h_record()
    det = FaultDetector(LinearRegression()).fit(H)  # documented: last column
    assert det.outputs_ == {"F": ["CV", "P1", "P2", "T1", "X"]}
    assert det.get_feature_names_out().tolist() == ["residual_F"]
    assert det.predict(H).shape == (1500,)


def test_detector_rejects_nan_or_unhashable_groups():
    H = _h_record()
    det = FaultDetector(LinearRegression()).fit(H)
    bad = np.r_[np.zeros(750), np.full(750, np.nan)]
    for method in (det.predict, det.transform, det.decision_function,
                   det.monitor):
        with pytest.raises(ValueError, match="missing or infinite label"):
            method(H, groups=bad)
    with pytest.raises(ValueError, match="missing or infinite label"):
        FaultDetector(LinearRegression()).fit(H, groups=bad)
    lists = np.empty(1500, dtype=object)
    lists[:] = [[0]] * 1500
    with pytest.raises(ValueError, match="unhashable"):
        det.predict(H, groups=lists)


def test_cv_indices_outside_the_data_rejected():
    H = _h_record()
    cv = [(np.arange(100), np.arange(5000, 5100))]
    with pytest.raises(ValueError, match="cv fold 0 has test indices outside"):
        FaultDetector(LinearRegression(), ["F"], cv=cv).fit(H)
    cv = [(np.arange(-5, 100), np.arange(200, 300))]
    with pytest.raises(ValueError, match="train indices outside"):
        FaultDetector(LinearRegression(), ["F"], cv=cv).fit(H)


# ---------------------------------------------------------------------------
# per-residual calibration, accumulating statistics
# ---------------------------------------------------------------------------
def test_one_residuals_tail_never_sets_anothers_band(train):
    """A residual with a heavy out-of-fold tail keeps its own band."""
    X = train.copy()
    rng = np.random.default_rng(3)
    spikes = rng.choice(3000, 60, replace=False)
    X.loc[spikes, "y2"] += 0.5  # y2 has 25-sigma outliers, y1 none
    det = FaultDetector(FirstOrderOE(), OUTPUTS, false_alarm_rate=0.05).fit(X)
    clean = FaultDetector(FirstOrderOE(), OUTPUTS, false_alarm_rate=0.05).fit(train)
    # y1's band is what it is without y2's outliers (within sampling noise)
    assert det.statistic_thresholds_[0] == pytest.approx(
        clean.statistic_thresholds_[0], rel=0.15
    )
    assert det.statistic_thresholds_[0] < 4  # not pulled to y2's 25 scales
    # jointly: the whole detector meets the rate on the calibration data
    oof = det.oof_statistics_
    ok = ~np.isnan(oof[:, 0])
    any_alarm = np.any(oof[ok] > det.statistic_thresholds_, axis=1)
    assert any_alarm.mean() <= 0.05


def test_calibrate_joint_known_answer():
    from gmdh_sklearn._thresholds import calibrate_joint

    a = np.arange(1.0, 11.0)  # residual 0: 1..10
    b = 10 * a[::-1]  # residual 1: 100..10, reversed in time
    seg = np.zeros(10, dtype=int)
    thr, info = calibrate_joint(np.column_stack([a, b]), seg, false_alarm_rate=0.3)
    # joint rank of each sample = max(rank_a, rank_b) = max(k, 11 - k), k=1..10
    # -> sorted 6,6,7,7,8,8,9,9,10,10; conformal rank ceil(11 * 0.7) = 8 -> 9
    assert info["rank"] == 8 and info["common_rank"] == 9
    assert_allclose(thr, [9.0, 90.0])
    assert info["n_scores"] == 10 and info["exact"]
    # alarms on the calibration data: rank > 9 in either residual, 2 of 10
    alarms = (a > thr[0]) | (b > thr[1])
    assert alarms.sum() == 2


def test_statistics_known_answers():
    z = np.array([1.0, 1.0, 1.0, -3.0, 0.0, 2.0])
    seg = np.array([0, 0, 0, 0, 1, 1])
    assert_allclose(Instant().evaluate(z, seg)[:, 0], np.abs(z))
    # EWMA with window 3 -> lambda 0.5, restarted at the new segment
    e = EWMA(window=3).evaluate(z, seg)[:, 0]
    assert_allclose(e, [0.5, 0.75, 0.875, 1.0625, 0.0, 1.0])
    # CUSUM with allowance 0.5: S+ 0.5, 1, 1.5, 0 | 0, 1.5; S- 0, 0, 0, 2.5 | 0, 0
    c = CUSUM(allowance=0.5).evaluate(z, seg)[:, 0]
    assert_allclose(c, [0.5, 1.0, 1.5, 2.5, 0.0, 1.5])
    assert z[3] == -3.0  # input not modified


@pytest.mark.parametrize("statistic", ["ewma", "cusum"])
def test_accumulating_statistic_meets_the_rate(train, statistic):
    det = FaultDetector(FirstOrderOE(), OUTPUTS, statistic=statistic,
                        calibration="block_max", block_length=100,
                        false_alarm_rate=0.05).fit(train)
    fresh = plant(40000, seed=11)
    alarms = det.predict(fresh) == -1
    windows = alarms[: 40000 // 100 * 100].reshape(-1, 100).any(axis=1)
    assert windows.mean() <= 2 * 0.05
    assert det.calibration_["statistic"] == statistic


@pytest.mark.slow
def test_small_bias_missed_by_instant_caught_by_accumulating():
    """Package data with plant-like sensor noise (PLANT_NOISE): a persistent
    flow-sensor bias of one noise sigma (-0.05, as injected in the real
    record) is invisible per sample; an EWMA or a CUSUM, calibrated to the
    same per-window false-alarm rate, catches it."""
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import PolynomialFeatures

    from gmdh_sklearn.damadics import PLANT_NOISE, fault_free_record

    cols = ["CV", "P1", "P2", "T1", "X", "F"]
    train = pd.concat(
        [fault_free_record(1200, random_state=s, noise=PLANT_NOISE)[cols]
         for s in range(4)], ignore_index=True)
    groups = np.repeat(np.arange(4), 1200)
    test = fault_free_record(1800, random_state=9, noise=PLANT_NOISE)[cols]
    test.loc[900:, "F"] -= PLANT_NOISE["F"]
    common = {"outputs": {"F": ["X", "P1", "P2", "T1"]}, "cv": 4, "washout": 60,
              "calibration": "block_max", "block_length": 300,
              "false_alarm_rate": 0.1}
    share = {}
    for stat in ("instant", "ewma", "cusum"):
        det = FaultDetector(
            make_pipeline(PolynomialFeatures(3), LinearRegression()),
            statistic=stat, window=60, drift=0.5, **common,
        ).fit(train, groups=groups)
        a = det.predict(test) == -1
        share[stat] = (a[60:900].mean(), a[900:].mean())
    assert share["instant"][1] < 0.05, share
    assert share["ewma"][1] > 0.3, share
    assert share["cusum"][1] > 0.8, share
    assert all(pre < 0.02 for pre, _ in share.values()), share


# ---------------------------------------------------------------------------
# ResidualGenerator
# ---------------------------------------------------------------------------
def test_residual_generator_named_residuals_same_output(train):
    from gmdh_sklearn import ResidualGenerator

    gen = ResidualGenerator(
        LinearRegression(),
        {"y1_a": ("y1", ["u1"]), "y1_b": ("y1", ["u2"]), "y2": ["u2"]},
    ).fit(train)
    assert gen.get_feature_names_out().tolist() == [
        "residual_y1_a", "residual_y1_b", "residual_y2"]
    assert gen.measured_ == {"y1_a": "y1", "y1_b": "y1", "y2": "y2"}
    r = gen.transform(train)
    pred = gen.estimators_["y1_b"].predict(train[["u2"]].to_numpy())
    assert_allclose(r[:, 1], train["y1"] - pred)
    # the detector takes a generator whole
    det = FaultDetector(gen, cv=3).fit(train)
    assert det.get_feature_names_out().tolist() == gen.get_feature_names_out().tolist()
    with pytest.raises(ValueError, match="outputs=None"):
        FaultDetector(gen, OUTPUTS).fit(train)
    with pytest.raises(ValueError, match="names a residual twice"):
        ResidualGenerator(LinearRegression(), ["y1", "y1"]).fit(train)


def test_residual_generator_routes_groups():
    from gmdh_sklearn import ResidualGenerator

    X = plant(1000, seed=12)
    groups = np.r_[np.zeros(500), np.ones(500)]
    gen = ResidualGenerator(FirstOrderOE(), OUTPUTS).fit(X, groups=groups)
    # legacy (routing off): FirstOrderOE accepts groups, so it restarts at 500
    assert_allclose(gen.transform(X, groups=groups)[500:], gen.transform(X.iloc[500:]))
    with config_context(enable_metadata_routing=True):
        est = FirstOrderOE().set_fit_request(groups=True).set_predict_request(
            groups=True)
        gen2 = ResidualGenerator(est, OUTPUTS).fit(X, groups=groups)
        r2 = gen2.transform(X, groups=groups)
    assert_allclose(r2, gen.transform(X, groups=groups))
    # a model without groups is simulated once per segment
    lin = ResidualGenerator(LinearRegression(), OUTPUTS).fit(X)
    assert_allclose(lin.transform(X, groups=groups), lin.transform(X))


def test_one_failed_experiment_warns_and_keeps_other_bands():
    """A model that fails on one held-out record must not silently widen the
    band: the detector names the record; the other residual's band is kept."""
    X = plant(3000, seed=0)
    X.loc[2200:2219, "y2"] += 1.0  # the model fails on record 4 (50 sigmas)
    groups = np.repeat(np.arange(6), 500)
    with pytest.warns(UserWarning, match=r"residual 'y2'.*experiment\(s\) \[4\]"):
        det = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3).fit(X, groups=groups)
    clean = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3).fit(
        plant(3000, seed=0), groups=groups
    )
    assert det.residual_bands_[0] == pytest.approx(clean.residual_bands_[0], rel=0.15)


def _heteroscedastic_plant(n, seed):
    df = plant(n, seed, noise=0.0)
    rng = np.random.default_rng(seed + 100)
    df["y1"] += 0.02 * rng.normal(size=n)
    df["y2"] += (0.005 + 0.08 * (df["u2"] > 0.3)) * rng.normal(size=n)
    return df


@pytest.mark.slow
def test_adaptive_band_follows_the_operating_point_and_keeps_the_rate():
    train = _heteroscedastic_plant(6000, 0)
    kw = {"calibration": "block_max", "block_length": 100, "false_alarm_rate": 0.05}
    det = FaultDetector(FirstOrderOE(), OUTPUTS, band="adaptive", **kw).fit(train)
    fresh = _heteroscedastic_plant(40000, 1)
    alarms = det.predict(fresh) == -1
    windows = alarms[: 40000 // 100 * 100].reshape(-1, 100).any(axis=1)
    assert windows.mean() <= 2 * 0.05
    bands = det.monitor(fresh).bands
    noisy = (fresh["u2"] > 0.3).to_numpy()
    # y2's band is wider where its noise is, y1's (homoscedastic) barely moves
    assert np.median(bands[noisy, 1]) > 1.3 * np.median(bands[~noisy, 1])
    assert np.median(bands[noisy, 0]) < 1.2 * np.median(bands[~noisy, 0])
    const = FaultDetector(FirstOrderOE(), OUTPUTS, **kw).fit(train)
    assert_allclose(
        const.monitor(fresh).bands, np.broadcast_to(const.residual_bands_, (40000, 2))
    )
    assert len(det.band_models_) == 2 and const.band_models_ is None
    with pytest.warns(FutureWarning, match="band_models_"):
        models = det.scale_models_  # deprecated: the band models' estimators
    assert models == [b.estimator_ for b in det.band_models_]


@pytest.mark.parametrize("band", ["constant", "adaptive"])
@pytest.mark.slow
def test_monitor_is_every_method_from_one_simulation(train, band):
    det = FaultDetector(FirstOrderOE(), OUTPUTS, band=band, cv=3,
                        statistic="ewma", window=5).fit(train)
    X = plant(800, seed=21)
    X.loc[400:, "y2"] += 0.3
    groups = np.repeat([0, 1], 400)
    out = det.monitor(X, groups=groups)
    assert_allclose(out.residuals, det.transform(X, groups=groups))
    assert_allclose(
        -np.max(out.statistics / det.statistic_thresholds_, axis=1),
        det.score_samples(X, groups=groups),
    )
    if band == "constant":
        assert_allclose(
            out.bands, np.broadcast_to(det.residual_bands_, out.bands.shape)
        )
    else:  # the band follows the operating point, around the calibrated one
        local = out.bands / det.residual_bands_
        assert np.all(local > 0) and np.all(local.std(axis=0) > 0.01)
    with pytest.warns(FutureWarning):  # the deprecated methods, one release
        assert_array_equal(out.statistics, det.evaluate(X, groups=groups))
        assert_array_equal(out.bands, det.bands(X, groups=groups))
        assert_array_equal(
            out.residual_alarms, det.predict_residual_alarms(X, groups=groups)
        )
    assert_array_equal(out.alarms, det.predict(X, groups=groups) == -1)
    assert out.alarms[450:].mean() > 0.9 and out.alarms[:400].mean() < 0.1


def test_band_features_are_causal_and_restart_per_segment():
    from gmdh_sklearn.evaluation import bands as _bands

    rng = np.random.default_rng(4)
    U = rng.normal(size=(300, 2))
    p = rng.normal(size=300)
    seg = np.repeat([0, 1], 150)
    f = _bands.scale_features(U, p, seg)
    assert f.shape == (300, 4 * 2 + 4)
    # the band at sample k uses nothing after k
    U2, p2 = U.copy(), p.copy()
    U2[200:] += 5.0
    p2[200:] -= 3.0
    assert_allclose(_bands.scale_features(U2, p2, seg)[:200], f[:200])
    # a new segment starts from rest: its features do not see the previous one
    assert_allclose(_bands.scale_features(U[150:], p[150:], seg[150:]), f[150:])


def test_local_scale_target_finite_after_a_huge_spike():
    """A model failing on one record leaves spikes 1e9x the noise in the
    residual; the moving mean of its square (a running sum) then rounds
    slightly below zero next to them, and the log target must stay finite."""
    from scipy.ndimage import uniform_filter1d

    from gmdh_sklearn.evaluation.bands import _SMOOTH, log_local_scale

    size = 2 * _SMOOTH + 1
    rng = np.random.default_rng(0)
    r = 1e-5 * rng.normal(size=3000)
    r[rng.integers(3000, size=30)] += 1e4 * rng.normal(size=30)
    assert uniform_filter1d(r**2, size, mode="nearest").min() < 0  # the trap
    target = log_local_scale(r, np.zeros(3000, dtype=int))
    assert np.isfinite(target).all()
    # unchanged where the moving mean is positive: the log of its root
    quiet = 1e-3 * rng.normal(size=500)
    assert_allclose(
        log_local_scale(quiet, np.zeros(500, dtype=int)),
        0.5 * np.log(uniform_filter1d(quiet**2, size, mode="nearest")), rtol=1e-12,
    )


@pytest.mark.parametrize(("short", "part"), [
    ({"statistic": "cusum", "drift": 0.25}, {"statistic": CUSUM(allowance=0.25)}),
    ({"statistic": "ewma", "window": 12}, {"statistic": EWMA(window=12)}),
    ({"band": "adaptive"}, {"band": AdaptiveBand()}),
])
@pytest.mark.slow
def test_parts_as_objects_equal_their_string_shorthands(train, short, part):
    X = plant(1500, seed=31)
    X.loc[700:, "y2"] += 0.2
    a = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3, **short).fit(train.iloc[:3000])
    b = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3, **part).fit(train.iloc[:3000])
    assert_array_equal(a.statistic_thresholds_, b.statistic_thresholds_)
    assert_array_equal(a.decision_function(X), b.decision_function(X))
    assert type(a.statistic_) is type(b.statistic_)
    # grid-searchable: the part's own parameters through set_params
    if "statistic" in part:
        key = next(iter(part["statistic"].get_params()))
        b.set_params(**{f"statistic__{key}": 1.0 if key == "allowance" else 3})


def test_shorthand_parameter_with_a_statistic_object_is_rejected():
    X = plant(600, seed=32)
    with pytest.raises(ValueError, match="window=10 applies to the string forms"):
        FaultDetector(FirstOrderOE(), OUTPUTS, statistic=CUSUM(), window=10).fit(X)
