"""Tests of FaultIsolator, its kernels and the DAMADICS isolation pipeline."""

import numpy as np
import pandas as pd
import pytest
from sklearn import config_context
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.frozen import FrozenEstimator
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import GridSearchCV, GroupKFold
from sklearn.pipeline import Pipeline
from threadpoolctl import threadpool_limits

from gmdh_sklearn import FaultDetector, FaultIsolator
from gmdh_sklearn._isolator import merge_diagnoses, window_features

OUTPUTS = {"y1": ["u1", "u2"], "y2": ["u1", "u2"]}
#: Fault effects: "a" and "c" are the same bias on y1 (indistinguishable by
#: construction), "b" a bias on y2, "d" (never trained) a negative y2 bias.
EFFECTS = {
    "a": ("y1", 1.0),
    "c": ("y1", 1.0),
    "b": ("y2", 1.0),
    "d": ("y2", -1.0),
    "tiny": ("y1", 1e-4),
}


def _record(label, rng, n=300, onset=120):
    u = np.cumsum(rng.normal(size=(n, 2)), axis=0) * 0.05
    df = pd.DataFrame({"u1": u[:, 0], "u2": u[:, 1]})
    df["y1"] = df["u1"] + 0.05 * rng.normal(size=n)
    df["y2"] = df["u2"] + 0.05 * rng.normal(size=n)
    y = np.full(n, "OK", dtype=object)
    if label != "OK":
        col, bias = EFFECTS[label]
        df.loc[onset:, col] += bias
        y[onset:] = label
    return df, y


def _data(labels, seed=0, **kw):
    rng = np.random.default_rng(seed)
    parts = [_record(lab, rng, **kw) for lab in labels]
    X = pd.concat([p[0] for p in parts], ignore_index=True)
    y = np.concatenate([p[1] for p in parts])
    groups = np.repeat(np.arange(len(parts)), [len(p[1]) for p in parts])
    return X, y, groups


def _isolator(**kw):
    params = {
        "classifier": HistGradientBoostingClassifier(max_iter=30, random_state=0),
        "windows": (10, 30),
        "smoothing": 10,
        "random_state": 0,
        **kw,
    }
    det = FaultDetector(LinearRegression(), outputs=OUTPUTS, false_alarm_rate=0.01)
    return FaultIsolator(det, **params)


@pytest.fixture(autouse=True, scope="module")
def _one_openmp_thread():
    # HistGradientBoosting's OpenMP threads spin against the other jobs of a
    # loaded 2-core machine (100x slower); one thread is fast on small data.
    with threadpool_limits(1, user_api="openmp"):
        yield


@pytest.fixture(scope="module")
def fitted():
    X, y, g = _data(["OK", "OK", "a", "b", "c"] * 3)
    return _isolator().fit(X, y, groups=g), (X, y, g)


# ---------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------
def test_window_features_match_pandas_rolling_per_segment():
    rng = np.random.default_rng(1)
    inputs = rng.normal(size=(50, 2))
    resid = rng.normal(size=(50, 1))
    segment = np.repeat([0, 1, 2], [20, 5, 25])  # the middle one < window
    F, names = window_features(inputs, resid, segment, (8,))
    df = pd.DataFrame(np.hstack([resid, inputs]), columns=["r0", "x0", "x1"])
    roll = df.groupby(segment).rolling(8, min_periods=1)
    mean = roll.mean().reset_index(drop=True)
    std = roll.std(ddof=0).reset_index(drop=True)
    for c in ("r0", "x0", "x1"):
        np.testing.assert_allclose(F[:, names.index(f"mean8_{c}")], mean[c])
        np.testing.assert_allclose(F[:, names.index(f"std8_{c}")], std[c], atol=1e-7)
    # the rate is this window's mean minus the one w rows earlier (in-segment)
    rate = F[:, names.index("rate8_r0")]
    assert rate[0] == 0.0 and rate[20] == 0.0  # segment starts
    np.testing.assert_allclose(rate[40], mean["r0"][40] - mean["r0"][32])
    # correlation with a column: equal to pandas' rolling correlation
    corr = F[:, names.index("corr8_r0_x0")]
    ref = df["r0"][25:].rolling(8).corr(df["x0"][25:]).to_numpy()
    np.testing.assert_allclose(corr[25 + 7 :], ref[7:], atol=1e-8)


def test_merge_diagnoses_known_answer():
    conf = np.array(
        [
            [90, 0, 0, 10],  # 0 is clean
            [0, 50, 45, 5],  # 1 and 2 confuse each other
            [0, 40, 60, 0],
            [5, 0, 0, 95],
        ]
    )
    assert merge_diagnoses(conf, 0.3) == [[0], [1, 2], [3]]
    assert merge_diagnoses(conf, 0.05) == [[0, 3], [1, 2]]
    assert merge_diagnoses(conf, 1.0) == [[0], [1], [2], [3]]
    assert merge_diagnoses(conf, 0.05, max_size=2) == [[0, 3], [1, 2]]
    assert merge_diagnoses(conf, 0.0, max_size=3) == [[0, 3], [1, 2]]
    assert merge_diagnoses(conf, 0.0, max_size=1) == [[0], [1], [2], [3]]


# ---------------------------------------------------------------------------
# the estimator
# ---------------------------------------------------------------------------
@pytest.mark.slow
def test_indistinguishable_faults_share_a_diagnosis(fitted):
    iso, _ = fitted
    assert ("a", "c") in iso.diagnoses_
    assert ("b",) in iso.diagnoses_
    assert ("OK",) in iso.diagnoses_
    assert iso.confusion_.shape == (4, 4)
    assert list(iso.classes_) == ["OK", "a", "b", "c"]


def test_declared_diagnosis_is_ok_until_the_alarm_then_the_fault(fitted):
    iso, _ = fitted
    X, _, g = _data(["b", "a"], seed=7)
    diag = iso.predict_diagnosis(X, groups=g)
    alarm = iso.detector_.predict(X, groups=g) == -1
    assert set(diag[~alarm]) == {"OK"}
    first = slice(150, 300)  # record 0, fault b from 120
    second = slice(450, 600)  # record 1, fault a from 420
    assert np.mean(diag[first] == "b") > 0.9
    assert np.mean(diag[second] == "a|c") > 0.9
    pred = iso.predict(X, groups=g)
    assert set(pred[~alarm]) == {"OK"}
    # the predicted label always lies inside the declared diagnosis
    assert all(p in d.split("|") for p, d in zip(pred, diag, strict=True))
    proba = iso.predict_proba(X, groups=g)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert np.all(proba[~alarm, 0] == 1.0)


def test_diagnose_returns_what_the_separate_methods_give(fitted):
    iso, _ = fitted
    X, _, g = _data(["b", "a", "OK"], seed=8)
    out = iso.diagnose(X, groups=g)
    assert set(out) == {"diagnosis", "proba", "residuals", "alarm"}
    np.testing.assert_array_equal(out.diagnosis, iso.predict_diagnosis(X, groups=g))
    np.testing.assert_allclose(out.proba, iso.predict_proba(X, groups=g))
    np.testing.assert_allclose(out.residuals, iso.detector_.transform(X, groups=g))
    np.testing.assert_array_equal(
        out.alarm, iso.detector_.predict(X, groups=g) == -1
    )


@pytest.mark.slow
def test_out_of_fold_isolation_scores_held_out_records():
    from gmdh_sklearn.damadics._isolation import out_of_fold_isolation

    labels = ["OK", "a", "b"] * 3
    X, y, g = _data(labels, seed=9)
    rec = out_of_fold_isolation(_isolator(), X, y, g, cv=3, t_on=60.0)
    # one row per faulty record, each scored by a model that never saw it
    assert len(rec) == 6 and sorted(rec["fault"]) == ["a"] * 3 + ["b"] * 3
    assert set(rec["fold"]) == {0, 1, 2}
    # "a" (y1 bias) and "b" (y2 bias) are distinct: each record isolated
    assert rec["detected"].all() and rec["isolated"].all()
    assert (rec["diagnosis"] == rec["fault"]).all()
    np.testing.assert_array_equal(rec["dacc"], 1.0)


@pytest.mark.slow
def test_detector_prefit_is_used_as_is_and_unfitted_is_fitted(fitted):
    iso, (X, y, g) = fitted
    det = iso.detector_
    assert det is not iso.detector  # a clone was fitted on the fault-free rows
    assert det.calibration_["n_fault_free"] == int(np.sum(y == "OK"))
    frozen = FrozenEstimator(det)
    iso2 = _isolator(classifier=None).set_params(detector=frozen)
    iso2.set_params(classifier=HistGradientBoostingClassifier(max_iter=30))
    thr = det.residual_bands_.copy()
    iso2.fit(X, y, groups=g)
    assert iso2.detector_ is frozen
    np.testing.assert_array_equal(det.residual_bands_, thr)


def test_unseen_fault_in_predict_data_is_not_an_error(fitted):
    iso, _ = fitted
    X, y, g = _data(["d"], seed=3)
    assert "d" not in iso.classes_
    pred = iso.predict(X, groups=g)
    proba = iso.predict_proba(X, groups=g)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert set(pred) <= set(iso.classes_)
    assert 0.0 <= iso.score(X, y, groups=g) < 1.0


def test_records_shorter_than_the_window(fitted):
    iso, _ = fitted
    X = _data(["OK"], seed=4, n=5, onset=3)[0]
    assert iso.predict(X).shape == (5,)
    assert set(iso.predict_diagnosis(X)) == {"OK"}
    # and in fit: some records shorter than the longest window
    X2, y2, g2 = _data(["OK", "a", "b"] * 2, seed=5, n=60, onset=20)
    iso2 = _isolator(windows=(10, 100)).fit(X2, y2, groups=g2)
    assert iso2.n_train_rows_ > 0


def test_single_class_is_a_clear_error():
    X, y, g = _data(["OK", "OK"])
    with pytest.raises(ValueError, match=r"at least 2 classes.*Add fault-free"):
        _isolator().fit(X, y, groups=g)


def test_alarms_on_one_class_only_is_a_clear_error():
    X_ok, _, g_ok = _data(["OK", "OK"])
    det = FaultDetector(LinearRegression(), outputs=OUTPUTS, washout=10)
    det.fit(X_ok, groups=g_ok)
    X, _, g = _data(["a", "a"], seed=2)
    # "OK" only inside the washout, where the detector never alarms
    y = np.where(np.arange(len(X)) % 300 < 5, "OK", "a").astype(object)
    with pytest.raises(ValueError, match="alarms on rows of only 1 class"):
        _isolator().set_params(detector=FrozenEstimator(det)).fit(X, y, groups=g)


@pytest.mark.slow
def test_no_detector_classifies_every_row():
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], 90)
    X = rng.normal(size=(270, 2)) + np.c_[y == 1, y == 2] * 3.0
    iso = FaultIsolator(windows=(1,), smoothing=1, random_state=0).fit(X, y)
    assert iso.ok_label_ == 0 and iso.detector_ is None
    assert iso.score(X, y) > 0.95
    assert iso.diagnoses_ == [(0,), (1,), (2,)]


@pytest.mark.slow
def test_grid_search_routes_groups_in_a_pipeline():
    X, y, g = _data(["OK", "a", "b"] * 4, seed=11)
    with config_context(enable_metadata_routing=True):
        iso = _isolator().set_fit_request(groups=True)
        iso.set_score_request(groups=True).set_predict_request(groups=True)
        pipe = Pipeline([("iso", iso)])
        search = GridSearchCV(
            pipe, {"iso__merge_threshold": [0.3, 1.0]}, cv=GroupKFold(2)
        )
        search.fit(X, y, groups=g)
        assert search.best_score_ > 0.8
        assert search.best_estimator_.predict(X, groups=g).shape == y.shape


@pytest.mark.slow
def test_residual_generators_add_features(fitted):
    iso, (X, y, g) = fitted
    gen = FaultDetector(LinearRegression(), outputs={"y1": ["u1"]})
    iso3 = _isolator(residual_generators=[gen]).fit(X, y, groups=g)
    assert iso3.residual_scale_.shape == (3,)
    assert len(iso3.feature_names_) > len(iso.feature_names_)
    assert iso3.residual_generators_[0] is not gen  # fitted clone


# ---------------------------------------------------------------------------
# DAMADICS: training records disjoint from the test, Table 3
# ---------------------------------------------------------------------------
SMALL = {
    "faults": (1, 18),
    "n_per_fault": 2,
    "n_fault_free": 1,
    "duration": 600,
    "t_from": (200.0, 300.0),
    "ramp": (200.0, 400.0),
}


def test_isolation_seeds_are_disjoint_from_the_benchmark_streams():
    from gmdh_sklearn.damadics import BenchmarkConfig, benchmark_seeds
    from gmdh_sklearn.damadics._isolation import IsolationTrainingConfig, _record_plan

    for seed in (0, 1, 2):
        plan = _record_plan(IsolationTrainingConfig(random_state=seed))
        ours = {p["seed"] for p in plan}
        cfg = BenchmarkConfig(random_state=seed)
        ident, valid, ff, scen = benchmark_seeds(cfg)
        assert not ours & {*ident, *valid, *ff, scen}
        assert len(ours) == len(plan)  # one noise seed per record
        strengths = np.array([p["strength"] for p in plan])
        assert strengths.min() >= 0.15 and strengths.max() <= 1.0
        assert not np.isin(strengths, (0.25, 0.5, 0.75)).any()
        assert {p["ramped"] for p in plan} == {True, False}
        assert {p["mixed"] for p in plan} == {True, False}
        assert sum(p["fault"] == 0 for p in plan) == 6


@pytest.mark.slow
def test_isolation_training_data_labels_and_ramps():
    from gmdh_sklearn.damadics._isolation import (
        IsolationTrainingConfig,
        isolation_training_data,
    )

    config = IsolationTrainingConfig(random_state=3, **SMALL)
    X, y, groups, info = isolation_training_data(config)
    assert list(X.columns) == ["CV", "P1", "P2", "T1", "X", "F"]
    assert len(X) == len(y) == len(groups) == 5 * 600
    assert set(y) == {"OK", "f1", "f18"}
    plan = info["plan"]
    for rec, item in plan.iterrows():
        lab = y[groups == rec]
        onset = int(np.ceil(item["t_from"]))
        if item["fault"] == 0:
            assert set(lab) == {"OK"}
            continue
        # the label follows the fault strength: OK before the fault
        assert set(lab[: onset - 1]) == {"OK"}
        assert set(lab[onset + 1 :]) == {f"f{item['fault']}"}
    # the same configuration gives the same data
    X2, y2, _, _ = isolation_training_data(config)
    pd.testing.assert_frame_equal(X, X2)
    assert (y == y2).all()


@pytest.mark.slow
def test_table3_columns_summary_and_figure():
    import matplotlib

    matplotlib.use("Agg")
    from gmdh_sklearn.damadics import Scenario, run_scenarios
    from gmdh_sklearn.damadics._isolation import (
        TABLE3_COLUMNS,
        IsolationTrainingConfig,
        isolation_markdown,
        isolation_training_data,
        make_isolator,
        plot_isolation_confusion,
        table3,
    )

    X, y, groups, _ = isolation_training_data(
        IsolationTrainingConfig(random_state=4, **SMALL)
    )
    lags = {"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]}
    det = FaultDetector(LinearRegression(), outputs=lags, washout=60, alarm_hold=50)
    det.fit(X[y == "OK"], groups=groups[y == "OK"])
    iso = make_isolator(det, cv=2, windows=(10, 30), smoothing=20)
    iso.set_params(classifier=HistGradientBoostingClassifier(max_iter=20))
    iso.fit(X, y, groups=groups)
    scen = [Scenario(1, "big", duration=1200), Scenario(18, "big", duration=1200)]
    scen = [s.__class__(s.fault, s.mode, t_hor=1200.0) for s in scen]
    frames = run_scenarios(scen, random_state=5, independent_noise=True)
    res = table3(det, scen, frames, iso, keep={("f18", "B")})
    assert list(res.table.columns) == TABLE3_COLUMNS
    assert list(res.table.index) == [("f1", "B"), ("f18", "B")]
    assert res.detected.all()
    for _, row in res.table.iterrows():
        members = row["diagnosis"].split("|")
        assert row["diagnosis"] in res.summary["diagnoses"] or members == ["OK"]
        assert row["dacc"] == (1 / len(members) if row["isolated"] else 0.0)
    s = res.summary
    assert s["n_isolated"] <= s["n_isolated_any_size"] <= s["n_detected"] == 2
    assert res.confusion.to_numpy().sum() == 2
    assert set(res.traces) == {("f18", "B")}
    assert "Table 3" in isolation_markdown(res)
    ax = plot_isolation_confusion(res)
    assert ax.get_xlabel() == "declared diagnosis at t_hor"


@pytest.mark.slow
def test_out_of_fold_confusion_with_a_class_in_one_record_only():
    X, y, g = _data(["OK", "OK", "a", "b", "a", "b", "c"], seed=12)
    iso = _isolator().fit(X, y, groups=g)
    assert iso.confusion_ is not None
    # "c" is only ever predicted by models that never saw it: its rows go
    # to the look-alike "a", so the two share a diagnosis
    c = list(iso.classes_).index("c")
    assert iso.confusion_[c, c] == 0
    assert ("a", "c") in iso.diagnoses_


def test_isolability_structure_explains_misdiagnosed_and_undetected():
    from gmdh_sklearn.damadics._isolation import isolability_structure

    idx = pd.MultiIndex.from_tuples(
        [("f1", "B"), ("f4", "I"), ("f8", "B"), ("f18", "B"), ("f6", "I")],
        names=["fault", "mode"],
    )
    sig = pd.DataFrame(
        {
            "sig_F": [0.5, -3.5, np.nan, 140.0, 117.0],
            "sig_X": [-26.0, -22.0, np.nan, 0.0, 0.2],
        },
        index=idx,
    )
    table = pd.DataFrame(
        {"diagnosis": ["f1", "f1", "OK", "f18|f6", "f18|f6"]}, index=idx
    )
    detected = pd.Series([True, True, False, True, True], index=idx)

    from types import SimpleNamespace

    iso = SimpleNamespace(  # the attributes isolability_structure reads
        classes_=np.array(["OK", "f1", "f18", "f4", "f6", "f8"]),
        confusion_=None,
        diagnoses_=[("OK",), ("f1",), ("f18", "f6"), ("f4",), ("f8",)],
    )
    lines = isolability_structure(iso, sig, table, detected)
    assert lines[0].startswith("{f18, f6}: out of fold declared as another member")
    # both raise F and leave X inside one scale: the same direction
    assert lines[0].endswith(
        "The same direction for all (F +, X 0): the faults move the residuals alike."
    )
    assert lines[1] == (
        "f4 I: declared f1 at t_hor; its signature while alarmed (F -3.5, "
        "X -22.0); the mean signature of f1 on Step I is (F +0.5, X -26.0)."
    )
    assert lines[2].startswith("f8: never detected on Step I")
    assert len(lines) == 3  # f1 B and f18 B hold their fault


def test_isolation_training_records_take_the_setting_noise():
    from gmdh_sklearn.damadics import (
        PLANT_NOISE,
        BenchmarkConfig,
        isolation_training_config,
    )
    from gmdh_sklearn.damadics._isolation import (
        IsolationTrainingConfig,
        _record_plan,
        _simulate_record,
    )

    # the default run keeps DABLib's noise, the plant-like one the plant's
    assert isolation_training_config().noise is True
    assert isolation_training_config(BenchmarkConfig()) == IsolationTrainingConfig()
    plant = isolation_training_config(BenchmarkConfig.plant_like(n_jobs=1))
    assert plant.noise == PLANT_NOISE and plant.n_jobs == 1
    assert BenchmarkConfig.plant_like().quick().isolation_training.noise == PLANT_NOISE
    own = IsolationTrainingConfig(n_per_fault=1)
    assert isolation_training_config(BenchmarkConfig(isolation_training=own)) is own
    # same seeds, same plan; the plant's F noise (0.05) is ~25x DABLib's
    small = {"faults": (18,), "n_per_fault": 1, "n_fault_free": 1, "duration": 300,
             "t_from": (100.0, 200.0)}
    dablib = IsolationTrainingConfig(random_state=2, **small)
    noisy = IsolationTrainingConfig(random_state=2, noise=PLANT_NOISE, **small)
    assert _record_plan(dablib) == _record_plan(noisy)
    item = _record_plan(dablib)[-1]  # the fault-free record
    quiet = _simulate_record(item, dablib)
    loud = _simulate_record(item, noisy)
    diff = (loud["F"] - quiet["F"]).std()
    assert 0.04 < diff < 0.06
    assert np.allclose(loud["CV"], quiet["CV"])
    with pytest.raises(ValueError, match="noise"):
        IsolationTrainingConfig(noise={"Q": 0.1})
    with pytest.raises(ValueError, match="noise"):
        IsolationTrainingConfig(noise="plant")
