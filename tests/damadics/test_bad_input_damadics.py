"""Bad input to the DAMADICS benchmark, its settings, metrics and command (issue 23).

One test per kind of bad input (an unchecked field, a NaN zone bound, a
length beyond the data, a record without its fault, a setting combination,
an unusable report path), each with the probe's cases; then hypothesis
fuzzing of the same entry points: whatever they get, they return or raise a
``ValueError`` / ``TypeError`` with our message, never another exception.
Nothing here simulates more than a few seconds of plant.
"""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gmdh_sklearn.damadics import (
    NARXMLP,
    BenchmarkConfig,
    IsolationTrainingConfig,
    LagFeatures,
    Scenario,
    benchmark_detector,
    identification_data,
    isolation_training_data,
    run_benchmark,
    run_scenario,
)
from gmdh_sklearn.damadics._cli import main
from gmdh_sklearn.metrics import detection_indices, isolation_indices

FUZZ = settings(
    max_examples=int(os.environ.get("FUZZ_EXAMPLES", 60)),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

# ------------------------------------------------------ BenchmarkConfig ---


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"n_id_records": -1}, "'n_id_records'.*range \\[2, inf\\)"),
        ({"n_id_records": 0}, "'n_id_records'"),
        ({"n_id_records": 1}, "'n_id_records'"),
        ({"id_duration": float("inf")}, "'id_duration'"),
        ({"id_duration": float("nan")}, "'id_duration'"),
        ({"id_duration": -5.0}, "'id_duration'"),
        ({"id_duration": 100.0}, "shorter than the detector's washout"),
        ({"n_valid_records": 0}, "'n_valid_records'"),
        ({"n_ff_scenarios": 0}, "'n_ff_scenarios'"),
        ({"compressed_ramp": 0.0}, "'compressed_ramp'"),
        ({"random_state": -1}, "'random_state'"),
        ({"random_state": 2**32}, "'random_state'"),
        ({"n_jobs": 0}, "non-zero"),
        ({"excitation": "steps"}, "'excitation'"),
        ({"noise": "loud"}, "'noise'"),
        ({"detector": [("statistic", "cusum")]}, "'detector'"),
        ({"detector": {1: 2}}, "parameter names"),
        ({"estimator": "ridge"}, "'estimator'"),
        ({"estimator": [None]}, "list of regressors"),
        ({"scenarios": [("f99", "B")]}, "not a Step-I scenario"),
        ({"scenarios": []}, "empty"),
        ({"scenarios": "f99"}, "Unknown fault"),
        ({"isolation_training": {"n_per_fault": 1}}, "'isolation_training'"),
        ({"table1": "yes"}, "'table1'"),
    ],
)
def test_benchmark_config_rejects_bad_fields_when_made(fields, match):
    with pytest.raises((ValueError, TypeError), match=match):
        BenchmarkConfig(**fields)


def test_a_field_set_after_construction_is_checked_by_every_entry_point():
    cfg = BenchmarkConfig()
    cfg.n_id_records = 0
    for call in (benchmark_detector, identification_data, run_benchmark):
        with pytest.raises(ValueError, match="'n_id_records'"):
            call(cfg)


@pytest.mark.parametrize("config", [{"n_id_records": 2}, "default", 3])
def test_functions_taking_a_config_reject_other_types(config):
    for call in (benchmark_detector, identification_data, run_benchmark):
        with pytest.raises(TypeError, match="config must be a BenchmarkConfig"):
            call(config)


def test_isolation_training_config_rejects_bad_fields():
    cases = [
        ({"faults": ()}, "at least one fault"),
        ({"faults": (0, 20)}, "fault id 1 … 19"),
        ({"n_per_fault": 0}, "'n_per_fault'"),
        ({"duration": float("inf")}, "'duration'"),
        ({"t_from": (800.0, 1500.0)}, "'t_from'.*< 1500"),
        ({"t_from": (float("nan"), 500.0)}, "'t_from'"),
        ({"strength": (0.5, 0.2)}, "'strength'"),
        ({"ramp": (10.0,)}, "'ramp'"),
        ({"mixed_share": 2.0}, "'mixed_share'"),
        ({"n_jobs": 0}, "non-zero"),
    ]
    for fields, match in cases:
        with pytest.raises((ValueError, TypeError), match=match):
            IsolationTrainingConfig(**fields)
    with pytest.raises(TypeError, match="IsolationTrainingConfig"):
        isolation_training_data({"n_per_fault": 1})


# ------------------------------------------------ settings and the CLI ---


def test_plant_noise_applies_to_the_static_model_without_the_network_degree():
    from gmdh_sklearn.evaluation import Maximum

    cfg = BenchmarkConfig.from_options(plant_noise=True, model="static")
    assert cfg.noise == "plant" and cfg.excitation == "mixed"
    assert "estimator__degree" not in cfg.detector
    det = benchmark_detector(cfg)  # builds: every parameter exists
    assert isinstance(det.statistic, Maximum) and det.center == "adaptive"
    assert det.washout == 10 and cfg.n_id_records == 20


def test_a_setting_the_estimator_cannot_take_fails_before_any_simulation(monkeypatch):
    from gmdh_sklearn.damadics import _benchmark

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated before the settings were checked")

    monkeypatch.setattr(_benchmark, "_records", no_simulation)
    cfg = BenchmarkConfig.static_model(detector={"estimator__degree": 2})
    with pytest.raises(ValueError, match="degree"):
        run_benchmark(cfg)


def test_cli_checks_the_settings_before_any_work(tmp_path, capsys, monkeypatch):
    import gmdh_sklearn.damadics._cli as cli

    called = []
    monkeypatch.setattr(cli, "run_benchmark", lambda *a, **k: called.append(a))
    # --plant-noise with the static model: a valid setting, built up front
    parser = cli.build_parser()
    args = parser.parse_args(["--plant-noise", "--model", "static",
                              "--out", str(tmp_path)])
    cfg = cli.validate_args(parser, args)
    assert cfg.noise == "plant" and cfg.estimator is not None
    # a bad one ends the command with one line and status 2, nothing run
    monkeypatch.setattr(
        cli.BenchmarkConfig, "from_options",
        classmethod(lambda c, **k: c(detector={"no_such_parameter": 1})),
    )
    with pytest.raises(SystemExit) as exc:
        main(["--out", str(tmp_path), "--scenarios", "f18B"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and not called
    assert err.count("\n") == 1 and "these settings cannot run together" in err
    assert "no_such_parameter" in err


def test_cli_too_long_report_path_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--out", "x" * 300, "--scenarios", "f18B"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.count("\n") == 1 and "argument --out" in err
    assert "Traceback" not in err and "(300 characters)" in err


def test_cli_plant_noise_is_the_public_plant_like_setting():
    from gmdh_sklearn.damadics._cli import build_parser, config_from_args

    for extra in ([], ["--quick"], ["--model", "static"], ["--seed", "4"]):
        args = build_parser().parse_args(["--plant-noise", "--n-jobs", "2", *extra])
        fields = {"n_jobs": 2, "random_state": args.seed}
        expected = BenchmarkConfig.from_options(
            plant_noise=True, model=args.model, quick=args.quick, **fields
        )
        got = config_from_args(args)
        # the estimator is an unfitted object: compare its parameters
        assert repr(got.estimator) == repr(expected.estimator)
        got.estimator = expected.estimator
        assert got == expected


# ------------------------------------------------------- the simulator ---


def test_a_scenario_whose_run_ends_before_its_fault_is_rejected():
    with pytest.raises(ValueError, match=r"ends before the fault starts.*duration >"):
        run_scenario(Scenario(18, "big", t_from=2000, t_hor=3000, duration=1000))
    with pytest.raises(ValueError, match="ends before the fault starts"):
        Scenario(1, "big", duration=900)  # t_from = 900: the fault never acts
    # a run shorter than the horizon but with the fault inside stays valid
    assert Scenario(1, "big", duration=1200).duration == 1200


# -------------------------------------------------- lags beyond the data ---


@pytest.mark.parametrize("n_lag", [10**9, 200, 50])
def test_a_lag_as_long_as_the_data_is_a_clear_error(n_lag):
    rng = np.random.default_rng(0)
    X, y = rng.uniform(size=(50, 2)), rng.uniform(size=50)
    for est in (NARXMLP(n_lag=n_lag), LagFeatures(n_lag=n_lag)):
        with pytest.raises(ValueError, match=f"n_lag={n_lag} needs sequences of more"):
            est.fit(X, y)
    # per sequence: two records of 30 rows cannot take a lag of 30
    groups = np.repeat([0, 1], 30)
    X, y = rng.uniform(size=(60, 2)), rng.uniform(size=60)
    with pytest.raises(ValueError, match="longest has 30 samples"):
        NARXMLP(n_lag=30).fit(X, y, groups=groups)
    assert NARXMLP(n_lag=2, random_state=0).fit(X, y, groups=groups).n_lag == 2


def test_isolation_and_table1_functions_check_their_arguments():
    from types import SimpleNamespace

    from gmdh_sklearn.damadics import (
        PAPER_OUTPUTS,
        make_dynamic,
        out_of_fold_isolation,
        run_isolation,
        table1,
        table3,
    )

    def nothing(*args):
        return None

    part = SimpleNamespace(monitor=nothing, diagnose=nothing, fit=nothing)
    with pytest.raises(ValueError, match="'max_faults'"):
        table3(part, [], [], part, max_faults=0)
    with pytest.raises(ValueError, match="'detector'"):
        table3(object(), [], [], part)
    with pytest.raises(ValueError, match="one run per scenario"):
        table3(part, [Scenario(18, "big")], [], part)
    with pytest.raises(ValueError, match="'cv'"):
        out_of_fold_isolation(part, [[0]], [0], [0], cv=1)
    with pytest.raises(ValueError, match="one run per scenario"):
        run_isolation(None, [Scenario(18, "big")], [], IsolationTrainingConfig())
    dynamic = make_dynamic(BenchmarkConfig())
    for kw, match in [({"washout": -1}, "'washout'"), ({"n_lag": 1.5}, "'n_lag'")]:
        with pytest.raises(ValueError, match=match):
            table1((None, None), (None, None), outputs=PAPER_OUTPUTS,
                   dynamic=dynamic, static=dynamic, **kw)


# ------------------------------------------------------------ metrics ---


def test_scenario_scoring_rejects_bad_zones_and_durations():
    from gmdh_sklearn.damadics._scoring import score_residual_alarms

    t = np.arange(100.0)
    alarms = {"F": t >= 60}
    for args, kw, match in [
        ((np.nan, 50, 100), {}, "'t_on'"),
        ((10, np.nan, 100), {}, "'t_from'"),
        ((10, 50, np.inf), {}, "'t_hor'"),
        ((60, 50, 100), {}, "t_on <= t_from < t_hor"),
        ((10, 50, 100), {"min_duration": -1}, "'min_duration'"),
        ((10, 50, 100), {"min_duration": 1e9}, "not shorter than the fault zone"),
        ((10, 50, 100), {"min_share": 2.0}, "'min_share'"),
    ]:
        with pytest.raises(ValueError, match=match):
            score_residual_alarms(alarms, t, *args, **kw)
    assert score_residual_alarms(alarms, t, 10, 50, 100)["detected"]



@pytest.mark.parametrize("bound", ["t_on", "t_hor"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_isolation_indices_reject_a_non_finite_zone_bound_like_detection(bound, value):
    fs = np.r_[np.zeros(900), np.full(600, 0.5)]
    dd = np.r_[np.zeros(905), np.ones(595)]
    pid = np.r_[np.zeros(960), np.ones(540)]
    for call in (
        lambda **kw: isolation_indices(dd, pid, fs, **kw),
        lambda **kw: detection_indices(dd, fs, **kw),
    ):
        with pytest.raises(ValueError, match=f"'{bound}' parameter"):
            call(**{bound: value})
    assert isolation_indices(dd, pid, fs).t_it == 60.0  # the default still works


# ------------------------------------------------------------- fuzzing ---

_OUR_ERRORS = (ValueError, TypeError)

numbers = st.one_of(
    st.integers(-(2**40), 2**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([True, None, "3", 1e300, -0.0]),
)


def _our_error(exc, *names):
    """Our messages name the field or parameter and what it takes."""
    text = str(exc)
    assert isinstance(exc, _OUR_ERRORS), repr(exc)
    assert len(text) > 20 and any(n in text for n in names), text


@FUZZ
@given(
    name=st.sampled_from(
        ["n_id_records", "id_duration", "n_valid_records", "n_ff_scenarios",
         "compressed_ramp", "random_state", "n_jobs"]
    ),
    value=numbers,
)
@example(name="id_duration", value=float("inf"))
@example(name="id_duration", value=float("nan"))
@example(name="n_id_records", value=-1)
def test_fuzz_benchmark_config_fields(name, value):
    try:
        cfg = BenchmarkConfig(**{name: value})
    except Exception as exc:
        _our_error(exc, name)
        return
    # accepted: the functions taking it build their parts without simulating
    got = getattr(cfg, name)
    assert got is None or (not isinstance(got, float) or math.isfinite(got))
    det = benchmark_detector(cfg)
    assert det.cv == min(5, max(2, cfg.n_id_records))


@FUZZ
@given(
    n_lag=st.one_of(st.integers(-3, 10**12), st.sampled_from([1.5, None, "2"])),
    n=st.integers(1, 40),
)
@example(n_lag=10**9, n=30)
def test_fuzz_lag_parameters(n_lag, n):
    rng = np.random.default_rng(1)
    X, y = rng.uniform(size=(n, 1)), rng.uniform(size=n)
    for est in (NARXMLP(n_lag=n_lag, estimator=_ridge()), LagFeatures(n_lag=n_lag)):
        try:
            out = est.fit(X, y).predict(X) if isinstance(est, NARXMLP) else (
                est.fit(X).transform(X)
            )
        except Exception as exc:
            _our_error(exc, "n_lag")
            continue
        assert len(out) == n and np.all(np.isfinite(out))


def _ridge():
    from sklearn.linear_model import Ridge

    return Ridge()


@FUZZ
@given(
    t_on=numbers,
    t_hor=numbers,
    shift=st.integers(0, 200),
)
@example(t_on=float("nan"), t_hor=None, shift=0)
@example(t_on=300.0, t_hor=float("nan"), shift=0)
def test_fuzz_isolation_zone_bounds(t_on, t_hor, shift):
    fs = np.r_[np.zeros(900), np.full(600, 0.5)]
    dd = np.r_[np.zeros(905 + shift), np.ones(595 - shift)]
    pid = np.r_[np.zeros(960), np.ones(540)]
    try:
        ind = isolation_indices(dd, pid, fs, t_on=t_on, t_hor=t_hor)
    except Exception as exc:
        _our_error(exc, "t_on", "t_hor")
        return
    assert isinstance(ind.isolated, bool)
    assert all(
        np.isfinite(v) for v in (ind.t_it, ind.r_fi, ind.r_ti, ind.r_mi, ind.dacc)
    )


@FUZZ
@given(
    t_from=numbers,
    t_hor=st.one_of(numbers, st.none()),
    duration=st.one_of(st.integers(-5, 4000), st.none(), st.just(float("nan"))),
)
@example(t_from=2000.0, t_hor=3000.0, duration=1000)
def test_fuzz_scenario_time_zones(t_from, t_hor, duration):
    try:
        sc = Scenario(18, "big", t_from=t_from, t_hor=t_hor, duration=duration)
    except Exception as exc:
        _our_error(exc, "t_from", "t_hor", "duration")
        return
    # accepted: the fault acts inside the run
    assert 0 <= sc.t_on <= sc.t_from < sc.t_hor and sc.duration > sc.t_from
