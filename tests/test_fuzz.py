"""Property-based fuzzing of every public entry point (issue 8).

Each call gets hostile but realistic input: extreme magnitudes, NaN and inf,
text, bool, int and sparse targets, missing and unhashable group labels,
empty or out-of-order times, odd parameters, odd command lines. Whatever
it gets, a call either returns valid output (finite, aligned with its input,
of the right shape, input unmodified) or raises a ``ValueError`` with a
message; any other exception, and any ``RuntimeWarning`` (an overflow is
not an answer), fails. The cases of the issue's table seed the search
(``@example``). Deterministic (``derandomize``): 100 examples per entry
point, the whole module in well under 60 s; ``FUZZ_EXAMPLES=1500`` searches
longer (the run before this suite was committed).
"""

import os
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from sklearn.base import BaseEstimator
from sklearn.linear_model import LinearRegression

from gmdh_sklearn import DynamicGMDHRegressor, FaultDetector, GMDHRegressor
from gmdh_sklearn.damadics import (
    FaultSchedule,
    Scenario,
    _cli,
    dgen_inputs,
    fault_free_record,
    run_scenario,
    simulate,
)
from gmdh_sklearn.evaluation import CUSUM, EWMA, AdaptiveBand, ConstantBand, Instant
from gmdh_sklearn.metrics import (
    detection_indices,
    event_detection,
    make_detection_scorer,
)

FUZZ = settings(
    max_examples=int(os.environ.get("FUZZ_EXAMPLES", 100)),
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def attempt(f, *args, **kwargs):
    """``(True, result)``, or ``(False, error)`` for a ValueError with a message.

    RuntimeWarnings (overflow, invalid values) are errors here.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        name = getattr(f, "__name__", type(f).__name__)
        try:
            result = f(*args, **kwargs)
        except ValueError as exc:
            assert str(exc).strip(), f"ValueError without a message from {f}"
            event(f"{name}: ValueError")
            return False, exc
        event(f"{name}: ok")
        return True, result


def assert_finite_aligned(pred, n, n_out=None):
    pred = np.asarray(pred)
    assert pred.shape[0] == n
    if n_out is not None:
        assert pred.shape[1:] == (() if n_out == 0 else (n_out,))
    assert np.all(np.isfinite(pred))


# ---------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------
MAGNITUDES = st.sampled_from([1.0, 1.0, 1e-300, 1e-150, 1e150, 1e300])
POISON = st.sampled_from([None, None, None, None, np.nan, np.inf, -np.inf])


@st.composite
def regression_data(draw, max_rows=60):
    """X, y of a smooth function, scaled, with optional poison and target type."""
    n = draw(st.one_of(st.integers(1, 8), st.integers(20, max_rows)))
    m = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, m)) * draw(MAGNITUDES)
    base = np.tanh(X[:, 0] / np.max(np.abs(X[:, 0]), initial=1e-300) + 0.3)
    y = (base + 0.05 * rng.standard_normal(n)) * draw(MAGNITUDES)
    poison = draw(POISON)
    if poison is not None and draw(st.booleans()):
        X[draw(st.integers(0, n - 1)), draw(st.integers(0, m - 1))] = poison
    elif poison is not None:
        y[draw(st.integers(0, n - 1))] = poison
    kind = draw(
        st.sampled_from(
            ["float", "float", "float", "bool", "int", "column", "sparse",
             "text", "numeric_text", "constant", "object"]
        )
    )
    if kind == "bool":
        y = y > np.median(y)
    elif kind == "int":
        with np.errstate(invalid="ignore"):
            y = np.round(np.nan_to_num(
                y / np.max(np.abs(y[np.isfinite(y)]), initial=1) * 5
            )).clip(-5, 5).astype(np.int64)
    elif kind == "column":
        y = y[:, None]
    elif kind == "sparse":
        y = csr_matrix(np.nan_to_num(y)[:, None])
    elif kind == "text":
        y = np.where(y > 0, "up", "down")
    elif kind == "numeric_text":
        y = y.astype(str)
    elif kind == "constant":
        y = np.full(n, 1e6) + 1e-12 * y
    elif kind == "object":
        y = y.astype(object)
    return X, y


GROUP_KINDS = st.sampled_from(
    ["none", "none", "two", "strings", "nan", "none_label", "unhashable", "short"]
)


def groups_for(kind, n):
    """Per-row labels of one kind; several kinds are invalid on purpose."""
    if kind == "none":
        return None
    half = np.r_[np.zeros(n // 2), np.ones(n - n // 2)]
    if kind == "two":
        return half
    if kind == "nan":
        return np.where(half > 0, np.nan, 0.0)
    if kind == "none_label" and n:
        g = half.astype(object)
        g[-1] = None
        return g
    if kind == "unhashable":
        g = np.empty(n, dtype=object)
        g[:] = [[int(v)] for v in half]
        return g
    if kind == "short":
        return half[1:]
    return np.where(half > 0, "run b", "run a")


WEIGHT_KINDS = ["none", "none", "ones", "random", "zeros", "negative", "nan", "short"]


def weights_for(kind, n):
    """Sample weights of one kind; several kinds are invalid on purpose."""
    rng = np.random.default_rng(n)
    w = {
        "none": None, "ones": np.ones(n), "random": rng.uniform(0, 3, n),
        "zeros": np.zeros(n), "negative": -np.ones(n),
        "nan": np.r_[np.nan, np.ones(max(n - 1, 0))][:n], "short": np.ones(n + 1),
    }[kind]
    return w


def copy_of(a):
    return a.copy() if hasattr(a, "copy") else a


def assert_unchanged(before, after):
    if hasattr(before, "toarray"):
        before, after = before.toarray(), after.toarray()
    before, after = np.asarray(before), np.asarray(after)
    if before.dtype == object:  # NaN != NaN: compare the printed labels
        assert after.dtype == object and list(map(repr, before)) == list(
            map(repr, after)
        )
    else:
        np.testing.assert_array_equal(before, after)


# ---------------------------------------------------------------------------
# estimators
# ---------------------------------------------------------------------------
@FUZZ
@given(
    data=regression_data(),
    neuron=st.sampled_from(["quadratic", "linear", "linear_cov", "tanh"]),
    p=st.integers(1, 4),
    n_select=st.sampled_from([1, 3, 10, 10000]),
    criterion=st.sampled_from(["regularity", "symmetric_regularity", "press"]),
    validation_fraction=st.floats(0.05, 0.95),
    weight_kind=st.sampled_from(WEIGHT_KINDS),
)
@example(  # case 6: n_select=10000 (capped at 100 000 candidates per layer)
    data=(np.random.RandomState(0).uniform(-1, 1, (300, 3)),
          np.linspace(0, 1, 300) ** 2),
    neuron="quadratic", p=2, n_select=10000, criterion="regularity",
    validation_fraction=0.3, weight_kind="none",
).via("issue 8 case 6")
def test_fuzz_static_regressor(data, neuron, p, n_select, criterion,
                               validation_fraction, weight_kind):
    X, y = data
    sample_weight = weights_for(weight_kind, len(X))
    X0, y0 = X.copy(), copy_of(y)
    model = GMDHRegressor(
        neuron,
        p=p,
        n_select=n_select,
        criterion=criterion,
        validation_fraction=validation_fraction,
        max_layers=4,
        random_state=0,
    )
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "layer .* would hold", UserWarning)
        ok, _ = attempt(model.fit, X, y, sample_weight=sample_weight)
    assert_unchanged(X0, X)
    assert_unchanged(y0, y)
    if not ok:
        return
    n_out = 1 if np.ndim(y) == 2 else 0
    ok, pred = attempt(model.predict, X)
    assert ok, pred
    assert_finite_aligned(pred, len(X), n_out)
    ok, score = attempt(model.score, X, y, sample_weight=sample_weight)
    assert ok and np.isfinite(score), score


@FUZZ
@given(
    data=regression_data(max_rows=80),
    neuron=st.sampled_from([
        "iir", "output_feedback", "activation_feedback", "narx", "narx_rational",
        "narx_auto_increment",
    ]),
    n_d=st.integers(0, 3),
    p=st.integers(1, 3),
    washout=st.sampled_from(["auto", 0, 5, 1000]),
    groups_kind=GROUP_KINDS,
    weight_kind=st.sampled_from(WEIGHT_KINDS),
    input_lags=st.sampled_from([0, 0, 1, 3, 100]),
)
@example(  # case 2: NaN labels make every NaN row its own sequence
    data=(np.linspace(-1, 1, 40)[:, None], np.sin(np.linspace(0, 6, 40))),
    neuron="iir", n_d=1, p=2, washout="auto", groups_kind="nan", weight_kind="none",
    input_lags=0,
).via("issue 8 case 2")
def test_fuzz_dynamic_regressor(data, neuron, n_d, p, washout, groups_kind,
                                weight_kind, input_lags):
    X, y = data
    groups = groups_for(groups_kind, len(X))
    sample_weight = weights_for(weight_kind, len(X))
    X0, y0, g0 = X.copy(), copy_of(y), copy_of(groups)
    model = DynamicGMDHRegressor(
        n_d=n_d, n_select=3, neuron=neuron, p=p, max_layers=2, washout=washout,
        refinement="none", input_lags=input_lags,
    )
    ok, _ = attempt(model.fit, X, y, groups=groups, sample_weight=sample_weight)
    assert_unchanged(X0, X)
    assert_unchanged(y0, y)
    if groups is not None:
        assert_unchanged(g0, groups)
    if not ok:
        return
    n_out = 1 if np.ndim(y) == 2 else 0
    ok, pred = attempt(model.predict, X, groups=groups)
    assert ok, pred
    assert_finite_aligned(pred, len(X), n_out)
    ok, score = attempt(model.score, X, y, groups=groups,
                        sample_weight=sample_weight)
    if ok:
        assert np.isfinite(score)


# ---------------------------------------------------------------------------
# detector (explicit outputs, default cv)
# ---------------------------------------------------------------------------
@FUZZ
@given(
    n=st.integers(1, 120),
    # the wrapped LinearRegression squares its data: beyond 1e150 it overflows
    scale=st.sampled_from([1.0, 1e-100, 1e100]),
    poison=POISON,
    far=st.sampled_from([0.01, 0.05, 0.2]),
    two_runs=st.booleans(),
    models=st.sampled_from(["single", "per_residual", "candidates"]),
    seed=st.integers(0, 2**16),
)
def test_fuzz_detector_methods(n, scale, poison, far, two_runs, models, seed):
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, (n, 2)) * scale
    X = pd.DataFrame(
        {"u0": u[:, 0], "u1": u[:, 1],
         "y": u[:, 0] - 0.5 * u[:, 1] + 0.01 * scale * rng.standard_normal(n)}
    )
    if poison is not None:
        X.iloc[rng.integers(n), rng.integers(3)] = poison
    groups = np.repeat([0, 1], [n // 2, n - n // 2]) if two_runs else None
    X0 = X.copy()
    estimator = {
        "single": LinearRegression(),
        "per_residual": {"y": LinearRegression()},
        "candidates": [LinearRegression(fit_intercept=False), LinearRegression()],
    }[models]
    det = FaultDetector(estimator, {"y": ["u0", "u1"]}, false_alarm_rate=far)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # few calibration windows
        ok, _ = attempt(det.fit, X, groups=groups)
        pd.testing.assert_frame_equal(X, X0)
        if not ok:
            return
        for method in ("transform", "score_samples", "decision_function", "predict"):
            ok, out = attempt(getattr(det, method), X, groups=groups)
            assert ok, (method, out)
            out = np.asarray(out)
            assert out.shape[0] == n, method
            if method == "predict":
                assert set(np.unique(out)) <= {-1, 1}
            elif method != "transform":
                # NaN marks the washout; everything else is finite
                assert not np.any(np.isinf(out)), method


# ---------------------------------------------------------------------------
# metrics
# ---------------------------------------------------------------------------
times = st.one_of(
    st.none(), st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(-10, 200).map(float),
)


@FUZZ
@given(
    n=st.integers(0, 120),
    onset=st.integers(0, 130),
    decision_kind=st.sampled_from(["bool", "01", "pm1", "float", "nan"]),
    t_on=times,
    t_hor=times,
    t_kind=st.sampled_from(["none", "regular", "shuffled", "nan"]),
    seed=st.integers(0, 2**16),
)
@example(n=100, onset=50, decision_kind="bool", t_on=np.nan, t_hor=None,
         t_kind="none", seed=0).via("issue 8 case 9")
@example(n=100, onset=50, decision_kind="bool", t_on=0.0, t_hor=np.nan,
         t_kind="none", seed=0).via("issue 8 case 9")
def test_fuzz_detection_indices(n, onset, decision_kind, t_on, t_hor, t_kind, seed):
    rng = np.random.default_rng(seed)
    dd = rng.random(n) < 0.3
    decision = {
        "bool": dd, "01": dd.astype(int), "pm1": np.where(dd, -1, 1),
        "float": dd.astype(float), "nan": np.where(dd, np.nan, 0.0),
    }[decision_kind]
    fs = (np.arange(n) >= onset) * 0.5
    t = {
        "none": None, "regular": np.arange(n) * 2.0,
        "shuffled": rng.permutation(n).astype(float),
        "nan": np.r_[np.arange(n - 1.0), np.nan][:n],
    }[t_kind]
    kwargs = {} if t_on is None else {"t_on": t_on}
    ok, res = attempt(detection_indices, decision, fs, t, t_hor=t_hor, **kwargs)
    if not ok:
        return
    for name in ("t_dt", "r_fd", "r_td", "fs_d"):
        v = getattr(res, name)
        assert v == -1.0 or (np.isfinite(v) and v >= 0), (name, v)
    for name in ("r_fd", "r_td"):
        assert getattr(res, name) <= 1.0
    assert np.isfinite(res.t_on) and np.isfinite(res.t_hor)
    assert res.t_hor > res.t_on


@FUZZ
@given(
    n=st.integers(0, 150),
    tolerance=st.one_of(st.none(), st.integers(0, 200)),
    seed=st.integers(0, 2**16),
    groups_kind=GROUP_KINDS,
)
@example(n=140, tolerance=None, seed=0, groups_kind="nan").via("issue 8 case 2")
def test_fuzz_event_detection(n, tolerance, seed, groups_kind):
    rng = np.random.default_rng(seed)
    labels = (rng.random(n) < 0.2).astype(float)
    alarms = rng.random(n) < 0.2
    groups = groups_for(groups_kind, n)
    ok, res = attempt(event_detection, labels, alarms, tolerance=tolerance,
                      groups=groups)
    if not ok:
        return
    for name in ("precision", "recall", "f1", "false_alarm_rate"):
        assert 0.0 <= getattr(res, name) <= 1.0
    assert len(res.delays) == res.n_events <= n
    assert res.n_detected <= res.n_events
    # the scorer built on it takes the same labels
    scorer = make_detection_scorer(tolerance=tolerance)
    predictor = _Constant(np.where(alarms, -1, 1))
    ok, value = attempt(scorer, predictor, np.zeros((n, 1)), labels)
    assert (not ok) or 0.0 <= value <= 1.0


class _Constant(BaseEstimator):
    """A fitted 'detector' returning fixed predictions (for the scorer)."""

    def __init__(self, pred):
        self.pred = pred

    def fit(self, X, y=None):
        return self

    def predict(self, X):
        return self.pred


# ---------------------------------------------------------------------------
# simulator
# ---------------------------------------------------------------------------
# (a whole float of 1e7 would really simulate for most of an hour)
durations = st.one_of(
    st.integers(-3, 40), st.floats(-1e3, 60.0),
    st.sampled_from([0.5, 10.0, np.nan, np.inf, -np.inf, 10**9, 2**70, True, "60"]),
)
seeds = st.one_of(st.none(), st.integers(-5, 2**64), st.sampled_from([1.5, "0"]))


@FUZZ
@given(duration=durations, random_state=seeds,
       excitation=st.sampled_from(["dgen", "random", "sine"]))
@example(duration=10**7 * 1000, random_state=0, excitation="dgen").via("case 15")
def test_fuzz_fault_free_record_and_inputs(duration, random_state, excitation):
    ok, df = attempt(fault_free_record, duration, excitation=excitation,
                     random_state=random_state)
    if ok:
        assert len(df) == int(duration)
        assert np.all(np.isfinite(df[["CV", "P1", "P2", "T1", "X", "F"]]))
    ok, u = attempt(dgen_inputs, duration)
    if ok:
        assert len(u) == int(duration) and np.all(np.isfinite(u))


@FUZZ
@given(
    n=st.integers(0, 30),
    value=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.5, 0.0, 1.0])),
    column=st.sampled_from(["CV", "P1", "P2", "T1", None]),
    fault=st.one_of(st.none(), st.integers(-1, 21), st.sampled_from(["f13", "x"])),
    strength=st.one_of(st.floats(-2, 2), st.sampled_from([np.nan, 0.5])),
    interpolation=st.sampled_from(["linear", "zoh", "cubic"]),
)
def test_fuzz_simulate(n, value, column, fault, strength, interpolation):
    inputs = pd.DataFrame({"CV": np.full(n, 0.6), "P1": 0.875, "P2": 0.65,
                           "T1": 0.215})
    if column is not None and n:
        inputs.loc[n // 2, column] = value
    elif column is None:
        inputs = inputs.drop(columns="T1")
    before = inputs.copy()
    faults = None if fault is None else {fault: strength}
    ok, df = attempt(simulate, inputs, faults, random_state=0,
                     interpolation=interpolation)
    pd.testing.assert_frame_equal(inputs, before)
    if ok:
        assert len(df) == n and df.index.equals(inputs.index)
        assert np.all(np.isfinite(df[["X", "F"]]))


@FUZZ
@given(
    fault=st.one_of(st.integers(-1, 21), st.sampled_from(["f2", "f99"])),
    mode=st.sampled_from(["small", "medium", "big", "incipient", "huge"]),
    t_from=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                     st.sampled_from([20.0, 900.0])),
    t_fd=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),
    schedule_t=st.floats(allow_nan=True, allow_infinity=True),
)
def test_fuzz_scenarios_and_schedules(fault, mode, t_from, t_fd, schedule_t):
    ok, sc = attempt(Scenario, fault, mode, t_on=10.0, t_from=t_from, t_fd=t_fd)
    if ok:
        assert 0 <= sc.t_on <= sc.t_from < sc.t_hor and np.isfinite(sc.t_hor)
        if sc.duration <= 200:
            ok, df = attempt(run_scenario, sc, random_state=0)
            assert ok, df
            assert len(df) == sc.duration and np.all(np.isfinite(df["F"]))
    ok, fs = attempt(FaultSchedule, 0.5, t_from=schedule_t)
    if ok:
        assert np.isfinite(fs.t_from)


# ---------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------
OPTIONS = {
    "--seed": st.sampled_from(["0", "-1", "3", str(2**32), "x", "1e3", ""]),
    "--n-jobs": st.sampled_from(["1", "0", "-1", "-100", "2", "two"]),
    "--scenarios": st.sampled_from(
        ["", ",", " , ", "f18B", "f3B", "1,44", "45", "all", "f1,,f2", "f20"]
    ),
    "--out": st.sampled_from(["new", "new/deeper", "", "file.txt", "file.txt/x",
                              "existing"]),
    "--model": st.sampled_from(["dynamic", "static", "neural"]),
}
FLAGS = ["--full", "--quiet", "--no-table1", "--no-figures", "--quick"]


@FUZZ
@given(
    items=st.lists(
        st.one_of(
            st.sampled_from(sorted(OPTIONS)).flatmap(
                lambda o: OPTIONS[o].map(lambda v, o=o: [o, v])
            ),
            st.sampled_from(FLAGS).map(lambda f: [f]),
            st.sampled_from([["--bogus"], ["stray"]]),
        ),
        max_size=5,
    )
)
@example(items=[["--scenarios", ","]]).via("issue 8 case 7")
@example(items=[["--seed", "-1"]]).via("issue 8 case 8")
@example(items=[["--scenarios", ""], ["--out", ""]]).via("issue 8 case 14")
@example(items=[["--out", "file.txt"]]).via("issue 8 case 3")
def test_fuzz_cli_argument_parsing(items, tmp_path_factory):
    base = tmp_path_factory.mktemp("cli")
    (base / "file.txt").write_text("x")
    (base / "existing").mkdir()
    argv = ["--out", str(base / "default")]
    for item in items:
        if item[0] == "--out" and item[1]:
            item = ["--out", str(base / item[1])]
        argv.extend(item)
    with pytest.MonkeyPatch.context() as mp:
        err = []
        mp.setattr(_cli._Parser, "exit", _record_exit(err))
        try:
            args = _cli.parse_args(argv)
        except SystemExit as exc:
            assert exc.code == 2
            assert len(err) == 1 and err[0].count("\n") == 1, err
            assert err[0].startswith("gmdh-damadics: error: ")
            return
    # accepted: every value is one the pipeline can use
    assert 0 <= args.seed < 2**32
    assert args.n_jobs is None or args.n_jobs != 0
    assert (base / args.out.split(str(base) + "/")[-1]).is_dir()
    cfg = _cli.config_from_args(args)
    assert cfg.scenarios is None or len(cfg.scenarios) >= 1


def _record_exit(store):
    def exit_(self, status=0, message=None):
        store.append(message or "")
        raise SystemExit(status)

    return exit_


# ---------------------------------------------------------------------------
# the detector's parts and settings (issue 23): lengths against the data,
# statistics as objects, band models; no output silently NaN
# ---------------------------------------------------------------------------
class NaNAbove(BaseEstimator):
    """A linear model that returns NaN where its first input exceeds 10 (one
    that diverges off its training range)."""

    def fit(self, X, y):
        self.model_ = LinearRegression().fit(X, y)
        return self

    def predict(self, X):
        X = np.asarray(X, dtype=float)
        return np.where(X[:, 0] > 10.0, np.nan, self.model_.predict(X))


@settings(FUZZ, max_examples=min(FUZZ.max_examples, 40))  # fits of many folds
@given(
    n=st.integers(2, 300),
    statistic=st.sampled_from(
        ["instant", "ewma", "cusum", Instant(), EWMA(window=5), CUSUM(allowance=0.0),
         CUSUM(allowance=2.0)]
    ),
    band=st.sampled_from(
        ["constant", ConstantBand(), AdaptiveBand(LinearRegression())]
    ),
    min_alarm_duration=st.sampled_from([1, 3, 50, 500]),
    alarm_hold=st.sampled_from([1, 20, 1000]),
    window=st.sampled_from([1, 30, 1000]),
    cv=st.sampled_from([2, 5, 10]),
    calibration=st.sampled_from(["quantile", "block_max"]),
    nan_from=st.one_of(st.none(), st.floats(0.0, 1.0)),
    seed=st.integers(0, 2**16),
)
def test_fuzz_detector_settings_and_model_nan(
    n, statistic, band, min_alarm_duration, alarm_hold, window, cv, calibration,
    nan_from, seed,
):
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, (n, 2))
    X = np.column_stack([u, u[:, 0] - 0.5 * u[:, 1] + 0.01 * rng.standard_normal(n)])
    params = {"window": window} if isinstance(statistic, str) else {}
    det = FaultDetector(
        NaNAbove(), {2: [0, 1]}, statistic=statistic, band=band,
        min_alarm_duration=min_alarm_duration, alarm_hold=alarm_hold, cv=cv,
        calibration=calibration, block_length=20, **params,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # short data: warned
        ok, _ = attempt(det.fit, X)
        if not ok:
            return
        assert np.all(np.isfinite(det.statistic_thresholds_))
        assert np.all(det.statistic_thresholds_ >= 0)
        X_new = X.copy()
        bad = np.zeros(n, dtype=bool)
        if nan_from is not None:  # the model's input where it returns NaN
            bad[int(nan_from * (n - 1)):] = True
            X_new[bad, 0] = 100.0
        ok, out = attempt(det.monitor, X_new)
        assert ok, out
    resid_ok = np.isfinite(out.residuals).all(axis=1)
    # no output silently NaN: a residual that cannot be evaluated alarms
    assert not np.isnan(out.statistics).any()
    assert out.alarms[~resid_ok].all()
    assert np.isfinite(out.statistics[resid_ok]).all()
    assert not np.isnan(out.bands[resid_ok]).any()


def _blocks_of(n, sizes):
    cuts, a = [], 0
    for s in sizes:
        if a >= n:
            break
        cuts.append(slice(a, min(a + s, n)))
        a += s
    if a < n:
        cuts.append(slice(a, n))
    return cuts


@FUZZ
@given(
    z=st.lists(
        st.lists(st.one_of(st.floats(-1e300, 1e300),
                           st.sampled_from([np.nan, np.inf, -np.inf])),
                 min_size=2, max_size=2),
        min_size=0, max_size=60,
    ),
    stat=st.sampled_from([Instant(), EWMA(window=1), EWMA(window=7),
                          CUSUM(allowance=0.5), CUSUM(allowance=[0.0, 3.0])]),
    sizes=st.lists(st.integers(0, 20), min_size=1, max_size=10),  # 0: empty blocks
)
def test_fuzz_statistics_update_equals_evaluate(z, stat, sizes):
    from sklearn.base import clone

    z = np.array(z, dtype=float).reshape(-1, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        batch = stat.evaluate(z)
        running = clone(stat)
        parts = [running.update(z[s]) for s in _blocks_of(z.shape[0], sizes)]
    got = np.vstack(parts) if parts else np.zeros((0, 2))
    np.testing.assert_array_equal(got, batch)
    assert not np.isnan(batch).any()
    assert (batch >= 0).all()
    assert np.isposinf(batch[~np.isfinite(z)]).all()


JUNK = [None, 3.5, [], ["nope"], "u0", ("y", ["u0"]), {"u0"}, [None], [["u0"]]]


@settings(FUZZ, max_examples=min(FUZZ.max_examples, 40))
@given(
    inputs=st.sampled_from(JUNK),
    generators=st.sampled_from([[], [None], [1], ["x"], [LinearRegression()]]),
    ok_label=st.sampled_from(["auto", 0, 1, "OK", "f1", -7]),
    text_labels=st.booleans(),
)
def test_fuzz_generator_and_isolator_arguments(inputs, generators, ok_label,
                                              text_labels):
    from gmdh_sklearn import FaultIsolator, ResidualGenerator

    rng = np.random.default_rng(0)
    X = pd.DataFrame(rng.normal(size=(120, 3)), columns=["u0", "u1", "y"])
    ok, _ = attempt(ResidualGenerator(LinearRegression(), {"y": inputs}).fit, X)
    y = np.repeat([0, 1], 60)
    if text_labels:
        y = np.where(y == 0, "OK", "f1").astype(object)
    from sklearn.tree import DecisionTreeClassifier

    iso = FaultIsolator(None, DecisionTreeClassifier(max_depth=2, random_state=0),
                        residual_generators=generators, ok_label=ok_label,
                        windows=(5,), cv=2)
    ok, _ = attempt(iso.fit, X, y)
    if ok:
        assert type(iso.classes_[0]) is type(np.asarray(y)[0]) or (
            np.asarray(iso.classes_).dtype.kind == np.asarray(y).dtype.kind
        )
        pred = iso.predict(X)
        assert set(pred.tolist()) <= set(np.asarray(y).tolist())
