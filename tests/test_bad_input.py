"""Regression tests of issue 8: one test per case of the hostile probe.

Cases 1, 13 and the FaultDetector part of case 2 belong to the detector
(``tests/test_detector.py``).
"""

import warnings

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from gmdh_sklearn import DynamicGMDHRegressor, GMDHRegressor
from gmdh_sklearn import _synthesis as synthesis
from gmdh_sklearn._segments import lag_matrix
from gmdh_sklearn.damadics import _cli
from gmdh_sklearn.damadics import _scenarios as scenarios
from gmdh_sklearn.metrics import detection_indices, event_detection


@pytest.fixture(scope="module")
def data():
    rng = np.random.RandomState(0)
    X = rng.uniform(-1, 1, (300, 3))
    y = X[:, 0] * X[:, 1] + 0.5 * X[:, 2] + 0.01 * rng.randn(300)
    return X, y


def _static():
    return GMDHRegressor(random_state=0)


def _dynamic():
    return DynamicGMDHRegressor(n_d=1, n_select=4, max_layers=2, refinement="none")


def _cli_exit(capsys, monkeypatch, argv):
    """Exit status and stderr of a command line that must fail before any work."""

    def no_work(*args, **kwargs):
        raise AssertionError("the pipeline ran before the arguments were checked")

    monkeypatch.setattr(_cli, "run_benchmark", no_work)
    with pytest.raises(SystemExit) as exc:
        _cli.main(argv)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return exc.value.code, err


# -- groups ------------------------------------------------------------------
def test_nan_groups_rejected_by_dynamic_fit_and_predict(data):
    X, y = data
    groups = np.r_[np.zeros(150), np.full(150, np.nan)]
    with pytest.raises(ValueError, match="missing or infinite label at row 150"):
        _dynamic().fit(X, y, groups=groups)
    model = _dynamic().fit(X, y)
    with pytest.raises(ValueError, match="missing or infinite label"):
        model.predict(X, groups=groups)
    with pytest.raises(ValueError, match="missing or infinite label"):
        model.score(X, y, groups=groups)
    labels = np.r_[np.zeros(50), np.ones(20), np.zeros(50), np.ones(20)]
    alarms = np.zeros(140, dtype=bool)
    with pytest.raises(ValueError, match="missing or infinite label at row 0"):
        event_detection(labels, alarms, groups=np.full(140, np.nan))
    with pytest.raises(ValueError, match="missing label"):
        event_detection(labels, alarms, groups=np.array([None] * 140, dtype=object))
    unhashable = np.empty(140, dtype=object)
    unhashable[:] = [{"run": i // 70} for i in range(140)]
    with pytest.raises(ValueError, match="unhashable label of type dict"):
        event_detection(labels, alarms, groups=unhashable)
    with pytest.raises(ValueError, match="uneven lengths"):
        event_detection(labels, alarms, groups=[[1]] * 139 + [[1, 2]])
    with pytest.raises(ValueError, match="one label per row"):
        event_detection(labels, alarms, groups=np.zeros(139))
    # the two events of the record, not 40 NaN "sequences"
    assert event_detection(labels, alarms, groups=np.zeros(140)).n_events == 2
    with pytest.raises(ValueError, match="missing or infinite label"):
        lag_matrix(X, 2, groups)  # Table 1 baselines


# -- CLI ---------------------------------------------------------------------
def test_cli_out_rejects_existing_file_or_unwritable(tmp_path, capsys, monkeypatch):
    existing = tmp_path / "report.txt"
    existing.write_text("keep me")
    code, err = _cli_exit(capsys, monkeypatch, ["--out", str(existing)])
    assert code == 2 and "exists and is not a folder" in err
    assert existing.read_text() == "keep me"
    code, err = _cli_exit(capsys, monkeypatch, ["--out", str(existing / "sub")])
    assert code == 2 and "cannot write the report into" in err
    # a missing folder is created during validation, before any work
    new = tmp_path / "a" / "b"
    args = _cli.parse_args(["--out", str(new)])
    assert new.is_dir() and args.out == str(new)


def test_cli_scenarios_of_only_commas_rejected(capsys, monkeypatch, tmp_path):
    for spec in (",", " , ,", ",,,"):
        code, err = _cli_exit(
            capsys, monkeypatch, ["--scenarios", spec, "--out", str(tmp_path)]
        )
        assert code == 2 and "names no scenario" in err


def test_cli_rejects_bad_seed_and_n_jobs(capsys, monkeypatch, tmp_path):
    for seed in ("-1", str(2**32), "1.5"):
        code, err = _cli_exit(
            capsys, monkeypatch, ["--seed", seed, "--out", str(tmp_path)]
        )
        assert code == 2 and "argument --seed" in err
    for n_jobs in ("0", "-1000"):
        code, err = _cli_exit(
            capsys, monkeypatch, ["--n-jobs", n_jobs, "--out", str(tmp_path)]
        )
        assert code == 2 and "argument --n-jobs" in err
    assert _cli.parse_args(["--seed", str(2**32 - 1), "--out", str(tmp_path)])


def test_cli_rejects_empty_scenarios_and_out(capsys, monkeypatch, tmp_path):
    code, err = _cli_exit(
        capsys, monkeypatch, ["--scenarios", "", "--out", str(tmp_path)]
    )
    assert code == 2 and "names no scenario" in err
    for out in ("", "  "):
        code, err = _cli_exit(capsys, monkeypatch, ["--out", out])
        assert code == 2 and "empty path" in err


# -- numerical range ---------------------------------------------------------
@pytest.mark.parametrize("factor", [1e300, 1e160, 1e-300])
def test_static_fit_invariant_to_huge_or_tiny_input_scale(data, factor):
    X, y = data
    ref = _static().fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no overflow either
        model = _static().fit(X * factor, y)
        score = model.score(X * factor, y)
        dyn = _dynamic().fit(X * factor, y)
        dyn_score = dyn.score(X * factor, y)
    assert score == pytest.approx(ref.score(X, y), abs=1e-3) and score > 0.99
    assert model.x_std_ == pytest.approx(ref.x_std_ * factor, rel=1e-12)
    assert dyn_score == pytest.approx(_dynamic().fit(X, y).score(X, y), abs=1e-6)


def test_input_spread_beyond_float64_rejected(data):
    X, y = data
    X = X.copy()
    X[:, 0] = np.where(X[:, 0] > 0, 1.7e308, -1.7e308)
    with pytest.raises(ValueError, match="exceeds the float64 range"):
        _static().fit(X, y)


@pytest.mark.parametrize("factor", [1e300, 1e-300])
def test_static_fit_invariant_to_huge_or_tiny_target_scale(data, factor):
    X, y = data
    ref = _static().fit(X, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        model = _static().fit(X, y * factor)
        pred = model.predict(X)
        dyn = _dynamic().fit(X, y * factor)
        dyn_pred = dyn.predict(X)
        dyn_score = dyn.score(X, y * factor)
    assert np.all(np.isfinite(pred))
    np.testing.assert_allclose(pred / factor, ref.predict(X), rtol=1e-6, atol=1e-9)
    assert model.score(X, y * factor) == pytest.approx(ref.score(X, y), abs=1e-6)
    np.testing.assert_allclose(
        dyn_pred / factor, _dynamic().fit(X, y).predict(X), rtol=1e-6, atol=1e-9
    )
    assert np.isfinite(dyn_score)


def test_target_constancy_is_relative_to_its_magnitude(data):
    X, y = data
    # a tiny but varying target fits; a huge offset with noise in the last
    # digits is constant
    assert _static().fit(X, y * 1e-200).score(X, y * 1e-200) > 0.99
    with pytest.raises(ValueError, match="y is constant"):
        _static().fit(X, 1e6 + 1e-12 * y)
    with pytest.raises(ValueError, match="y is constant"):
        _dynamic().fit(X, 1e6 + 1e-12 * y)


# -- cost guard --------------------------------------------------------------
@pytest.mark.slow
def test_candidate_count_capped_with_warning(data):
    X, y = data
    with pytest.warns(UserWarning, match=r"layer 5 would hold 14,903,067 candidate"):
        model = GMDHRegressor(
            p=2, n_select=10000, max_layers=5, random_state=0
        ).fit(X, y)
    counts = [h["n_candidates"] for h in model.network_.history]
    assert counts[:4] == [3, 12, 102, 5457]
    assert len(counts) == 5 and counts[4] <= synthesis.MAX_CANDIDATES
    assert counts[4] > 0.95 * synthesis.MAX_CANDIDATES
    assert model.score(X, y) > 0.99


def test_first_layer_over_candidate_limit_raises(monkeypatch):
    monkeypatch.setattr(synthesis, "MAX_CANDIDATES", 100)
    X = np.random.RandomState(0).uniform(-1, 1, (60, 20))
    y = X[:, 0] - X[:, 1]
    with pytest.raises(ValueError, match=r"layer 1 would hold 190 candidate.*lower p"):
        GMDHRegressor().fit(X, y)
    with pytest.raises(ValueError, match="layer 1 would hold 190 candidate"):
        DynamicGMDHRegressor(n_d=0).fit(X, y)


# -- times -------------------------------------------------------------------
def test_detection_indices_reject_nonfinite_times():
    fs = np.r_[np.zeros(50), np.ones(50)]
    dd = np.zeros(100, dtype=bool)
    for kwargs in ({"t_on": np.nan}, {"t_hor": np.nan}, {"t_on": -np.inf},
                   {"t_hor": np.inf}):
        with pytest.raises(ValueError, match="must be a float in the range"):
            detection_indices(dd, fs, **kwargs)
    with pytest.raises(ValueError, match=r"zone .* is empty"):
        detection_indices(dd, fs, t_on=80, t_hor=20)
    for kwargs in ({"t_hor": np.inf}, {"t_on": np.nan}, {"t_fd": np.inf}):
        with pytest.raises(ValueError, match="must be a finite number of seconds"):
            scenarios.Scenario(2, "incipient", **kwargs)


# -- targets -----------------------------------------------------------------
@pytest.mark.parametrize("make", [_static, _dynamic])
def test_bool_target_fits_as_float(data, make):
    X, y = data
    target = y > 0
    model = make().fit(X, target)
    ref = make().fit(X, target.astype(float))
    np.testing.assert_array_equal(model.predict(X), ref.predict(X))
    assert model.score(X, target) == ref.score(X, target.astype(float))
    np.testing.assert_array_equal(
        make().fit(X, target.astype(int)).predict(X), ref.predict(X)
    )


@pytest.mark.parametrize("make", [_static, _dynamic])
def test_text_or_complex_target_rejected(data, make):
    X, y = data
    with pytest.raises(ValueError, match=r"y must hold numbers.*such as 'a'"):
        make().fit(X, np.where(y > 0, "a", "b"))
    with pytest.raises(ValueError, match="y must hold numbers"):
        make().fit(X, np.where(y > 0, "a", "b").astype(object))
    with pytest.raises(ValueError, match=r"[Cc]omplex"):
        make().fit(X, y + 1j)
    # numeric text is a number, as for sklearn's LinearRegression
    np.testing.assert_array_equal(
        make().fit(X, y.astype(str)).predict(X), make().fit(X, y).predict(X)
    )


@pytest.mark.parametrize("make", [_static, _dynamic])
def test_sparse_target_equals_dense(data, make):
    X, y = data
    dense = make().fit(X, y[:, None]).predict(X)
    pred = make().fit(X, csr_matrix(y[:, None])).predict(X)
    assert pred.shape == (300, 1)
    np.testing.assert_array_equal(pred, dense)
    np.testing.assert_allclose(dense[:, 0], make().fit(X, y).predict(X))


# -- simulator ---------------------------------------------------------------
@pytest.mark.slow
def test_long_simulation_warns_once_with_estimate(monkeypatch, capsys):
    monkeypatch.setattr(scenarios, "_LONG_WALL_S", 0.0)  # any run is "long"
    with pytest.warns(scenarios.LongSimulationWarning) as rec:
        scenarios.fault_free_record(4000, verbose=True)
    assert len(rec) == 1
    line = str(rec[0].message)
    assert "\n" not in line and "4,000 s" in line and "of wall clock" in line
    assert "verbose=True" in line
    err = capsys.readouterr().err
    assert "500/4000 s simulated" in err and "4000/4000 s simulated" in err
    with warnings.catch_warnings():
        warnings.simplefilter("error", scenarios.LongSimulationWarning)
        scenarios.fault_free_record(3600)  # an hour or less: no estimate
    with pytest.raises(ValueError, match="simulate the record in pieces"):
        scenarios.fault_free_record(10**9)


# -- issue 23: the detector and the isolator --------------------------------
class _NaNAbove:
    """A regressor that returns NaN where its first input exceeds ``limit``
    (a model that diverges on data unlike its training data)."""

    def __init__(self, limit=1e9):
        self.limit = limit

    def get_params(self, deep=True):
        return {"limit": self.limit}

    def set_params(self, **params):
        self.limit = params.get("limit", self.limit)
        return self

    def fit(self, X, y):
        from sklearn.linear_model import LinearRegression

        self.model_ = LinearRegression().fit(X, y)
        return self

    def predict(self, X):
        X = np.asarray(X, dtype=float)
        pred = self.model_.predict(X)
        return np.where(X[:, 0] > self.limit, np.nan, pred)


def _record(n=600, seed=0):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 2))
    return np.column_stack([u, u @ [1.0, -0.5] + 0.1 * rng.normal(size=n)])


def test_min_alarm_duration_longer_than_every_fold_raises():
    from sklearn.linear_model import LinearRegression

    from gmdh_sklearn import FaultDetector

    H = _record()  # 5 folds of 120 rows
    with pytest.raises(ValueError, match="min_alarm_duration=200 is longer than"):
        FaultDetector(LinearRegression(), min_alarm_duration=200).fit(H)
    # longer than some held-out segments only: a warning that names it
    groups = np.repeat(np.arange(6), [40, 112, 112, 112, 112, 112])
    for param in ({"min_alarm_duration": 60}, {"alarm_hold": 60},
                  {"statistic": "ewma", "window": 60}):
        name = next(iter(param)) if "window" not in param else "window"
        with pytest.warns(UserWarning, match=f"{name}=60 is longer than the shortest"):
            FaultDetector(LinearRegression(), cv=6, false_alarm_rate=0.05,
                          **param).fit(H, groups=groups)


def test_non_finite_out_of_fold_residual_raises_naming_it():
    from gmdh_sklearn import FaultDetector

    H = _record()
    H[400:410, 0] = 5.0  # rows the model cannot simulate
    named = r"residual 'x2' is not finite .*cv fold 3, rows 400..409"
    with pytest.raises(ValueError, match=named):
        FaultDetector(_NaNAbove(limit=4.0)).fit(H)
    groups = np.repeat(np.arange(6), 100)
    with pytest.raises(ValueError, match=r"experiment\(s\) \[4\]"):
        FaultDetector(_NaNAbove(limit=4.0), cv=6).fit(H, groups=groups)


@pytest.mark.parametrize("statistic", ["instant", "ewma", "cusum"])
@pytest.mark.parametrize("min_alarm_duration", [1, 5])
def test_nan_model_output_while_monitoring_is_an_alarm(statistic, min_alarm_duration):
    from gmdh_sklearn import FaultDetector

    det = FaultDetector(_NaNAbove(limit=4.0), statistic=statistic,
                        min_alarm_duration=min_alarm_duration).fit(_record())
    X = _record(seed=1)
    X[300:, 0] = 10.0  # the model returns NaN from row 300 on
    X[300:, 2] = X[300:, 1] * -0.5 + 10.0
    X[150, 0] = 10.0  # and at one isolated row
    out = det.monitor(X)
    bad = np.zeros(600, dtype=bool)
    bad[300:] = bad[150] = True
    assert np.isnan(out.residuals[bad]).all()
    assert np.isposinf(out.statistics[bad]).all()
    assert out.alarms[bad].all()
    assert (det.predict(X)[bad] == -1).all()  # never "normal"
    assert np.isneginf(det.score_samples(X)[bad]).all()
    assert np.isfinite(det.score_samples(X)[~bad]).all()


def test_isolator_keeps_the_labels_type():
    from gmdh_sklearn import FaultIsolator

    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 18], 200)
    X = rng.normal(size=(600, 2)) + np.c_[y == 1, y == 18] * 3.0
    g = np.repeat(np.arange(6), 100)
    with pytest.raises(ValueError, match="ok_label='OK' is a string, but the labels"):
        FaultIsolator(ok_label="OK").fit(X, y, groups=g)
    with pytest.raises(ValueError, match="ok_label=0 is a number, but the labels"):
        FaultIsolator(ok_label=0).fit(X, y.astype(str), groups=g)
    from sklearn.tree import DecisionTreeClassifier

    iso = FaultIsolator(classifier=DecisionTreeClassifier(random_state=0),
                        windows=(5,), smoothing=1, ok_label=0)
    iso.fit(X, y, groups=g)
    assert iso.classes_.dtype.kind == "i" and iso.classes_.tolist() == [0, 1, 18]
    assert iso.score(X, y, groups=g) > 0.9


def test_list_and_mapping_parameters_validated_by_kind():
    import pandas as pd
    from sklearn.linear_model import LinearRegression

    from gmdh_sklearn import FaultDetector, FaultIsolator, ResidualGenerator

    X = pd.DataFrame(_record(), columns=["u1", "u2", "F"])
    with pytest.raises(ValueError, match=r"outputs\['F'\] is None: give the input"):
        ResidualGenerator(LinearRegression(), {"F": None}).fit(X)
    with pytest.raises(ValueError, match=r"outputs\['F'\] is 3.5"):
        FaultDetector(LinearRegression(), {"F": 3.5}).fit(X)
    with pytest.raises(ValueError, match="'outputs' parameter"):  # a set
        ResidualGenerator(LinearRegression(), {"F"}).fit(X)
    det = FaultDetector(LinearRegression(), ["F"]).fit(X)
    y = np.r_[np.zeros(300, dtype=int), np.ones(300, dtype=int)]
    for bad in ([None], [det, "F"]):
        with pytest.raises(ValueError, match=r"residual_generators\[\d\] must be an "
                           "object implementing 'transform'"):
            FaultIsolator(det, residual_generators=bad).fit(X, y)
