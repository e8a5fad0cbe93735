"""Tests of the DAMADICS benchmark: Table-2 layout, scenario scoring, Table 1."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gmdh_sklearn._segments import lag_matrix
from gmdh_sklearn.damadics._benchmark import parse_scenarios, summarize
from gmdh_sklearn.damadics._scoring import (
    permanent_detection,
    score_residual_alarms,
)
from gmdh_sklearn.damadics._table1 import NARXMLP
from gmdh_sklearn.damadics._tables import (
    DGEN_MODES,
    PUBLISHED_TABLE2,
    compare_table2,
    detection_label,
    n_detected,
    published_table2,
    step1_cells,
    table2,
)

# ---------------------------------------------------------------- Table 2 ---


def test_step1_cells_are_the_44_scenarios():
    cells = step1_cells()
    assert len(cells) == 44
    assert sum(m == "I" for _, m in cells) == 10
    assert sum(m != "I" for _, m in cells) == 34
    # DGen refuses abrupt f3, f4, f5, f6, f9 and abrupt S/M of f2, f11, f15, f17.
    for f in ("f3", "f4", "f5", "f6", "f9"):
        assert DGEN_MODES[f] == "I"
    for f in ("f2", "f11", "f15", "f17"):
        assert "S" not in DGEN_MODES[f] and "M" not in DGEN_MODES[f]


def test_step1_cells_match_the_simulator():
    from gmdh_sklearn.damadics import step1_scenarios
    from gmdh_sklearn.damadics._benchmark import _sc_dict

    got = [(d["fault"], d["mode"]) for d in map(_sc_dict, step1_scenarios())]
    assert sorted(got) == sorted(step1_cells())


def test_published_table_is_the_papers_table2():
    seed = published_table2()
    assert n_detected(seed) == 31
    # f10 abrupt S is blank in the seed's table (not reported)
    assert set(PUBLISHED_TABLE2) == set(step1_cells()) - {("f10", "S")}
    assert (seed.loc["f14", ["S", "M", "B"]] == "ND").all()
    assert seed.loc["f17", "I"] == "DM_F,X"
    assert seed.loc["f3", "S"] == ""  # DGen defines no abrupt f3


def test_table2_layout_blank_where_no_scenario():
    t = table2(
        pd.DataFrame(
            {"fault": ["f1", "f13"], "mode": ["S", "I"], "label": ["DM_X", "DM_F"]}
        )
    )
    assert list(t.columns) == ["description", "S", "M", "B", "I"]
    assert list(t.index) == [f"f{i}" for i in range(1, 20)]
    assert t.loc["f1", "S"] == "DM_X"
    assert t.loc["f13", "I"] == "DM_F"
    assert t.loc["f1", "M"] == ""
    assert n_detected(t) == 2
    assert t.loc["f17", "description"].startswith("Unexpected pressure")


@pytest.mark.parametrize(
    ("cells", "match"),
    [
        ({("f3", "S"): "ND"}, "no abrupt S scenario"),
        ({("f20", "S"): "ND"}, "Unknown fault"),
        ({("f1", "X"): "ND"}, "Unknown mode"),
        ({("f1", "S"): "yes"}, "Unknown label"),
    ],
)
def test_table2_rejects_bad_cells(cells, match):
    with pytest.raises(ValueError, match=match):
        table2(cells)


def test_table2_needs_columns():
    with pytest.raises(ValueError, match="missing"):
        table2(pd.DataFrame({"fault": ["f1"], "mode": ["S"]}))


def test_compare_table2_cells():
    ours = table2({("f18", "S"): "ND", ("f1", "B"): "DM_F,X"})
    comp = compare_table2(ours)
    assert list(comp.columns) == [
        "description",
        "S",
        "M",
        "B",
        "I",
        "paper S",
        "paper M",
        "paper B",
        "paper I",
    ]
    assert (comp.loc["f18", "S"], comp.loc["f18", "paper S"]) == ("ND", "DM_F")
    assert (comp.loc["f1", "B"], comp.loc["f1", "paper B"]) == ("DM_F,X", "DM_X")
    assert (comp.loc["f1", "S"], comp.loc["f1", "paper S"]) == ("–", "DM_X")  # not run
    assert comp.loc["f10", "paper S"] == "–"  # not reported by the paper
    assert comp.loc["f3", "S"] == comp.loc["f3", "paper S"] == ""


def test_detection_label():
    assert detection_label(True, True) == "DM_F,X"
    assert detection_label(False, True) == "DM_X"
    assert detection_label(True, False) == "DM_F"
    assert detection_label(False, False) == "ND"


def test_parse_scenarios():
    assert parse_scenarios(None) == step1_cells()
    assert parse_scenarios("all") == step1_cells()
    assert parse_scenarios("f18,f19") == [
        ("f18", "S"),
        ("f18", "M"),
        ("f18", "B"),
        ("f18", "I"),
        ("f19", "S"),
        ("f19", "M"),
        ("f19", "B"),
    ]
    assert parse_scenarios("f17:incipient, f2-B, 1") == [
        ("f1", "S"),
        ("f2", "B"),
        ("f17", "I"),
    ]
    assert parse_scenarios("44,4") == [("f2", "B"), ("f19", "B")]
    for bad, match in [
        ("f3B", "no mode B"),
        ("f20", "Unknown fault"),
        ("45", "out of range"),
        ("x1", "Cannot parse"),
        ("f1Q", "Unknown mode"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_scenarios(bad)


# ---------------------------------------------------------------- scoring ---


def test_permanent_detection_cases():
    t = np.arange(10.0)
    assert permanent_detection(t >= 6, t, 5, 10) == 6.0
    # detection that drops before the horizon is not permanent
    assert permanent_detection((t >= 6) & (t < 9), t, 5, 10) is None
    # high before t_from and never re-rising: t_dt not determinable
    assert permanent_detection(t >= 2, t, 5, 10) is None
    # last rising edge counts
    dd = np.isin(t, [5, 6, 8, 9])
    assert permanent_detection(dd, t, 5, 10) == 8.0
    # horizon shorter than the data: only the zone matters
    assert permanent_detection((t >= 6) & (t < 8), t, 5, 8) == 6.0


def _fake_indices(dd, t, fs, t_on, t_from, t_hor):
    from gmdh_sklearn.metrics import detection_indices

    r = detection_indices(dd, fs, t, t_on=t_on, t_hor=t_hor)
    return {k: getattr(r, k) for k in ("t_dt", "r_fd", "r_td", "fs_d")}


def test_score_residual_alarms_hand_made():
    t = np.arange(1500.0)
    fs = np.where(t >= 900, 0.75, 0.0)
    # F residual alarms permanently from 903 s; X pulses once per 100-s cycle
    a_f = t >= 903
    a_x = (t >= 950) & ((t % 100) < 10)
    # the detector's alarm hold of 100 s bridges the pulses
    held_x = np.array([a_x[max(0, k - 100) : k + 1].any() for k in range(1500)])
    row = score_residual_alarms(
        {"F": a_f, "X": held_x},
        t,
        300,
        900,
        1500,
        indices=_fake_indices,
        fault_strength=fs,
    )
    assert row["detected"] and row["label"] == "DM_F,X"
    assert row["t_edge"] == 903.0
    assert row["t_dt"] == 3.0 and row["fs_d"] == 0.75
    assert row["r_fd"] == 0.0
    assert row["r_td"] == pytest.approx(597 / 600)
    # without the hold the pulsing X residual does not detect on its own
    row0 = score_residual_alarms({"F": a_f, "X": a_x}, t, 300, 900, 1500)
    assert row0["label"] == "DM_F"


def test_score_residual_alarms_not_detected_and_false_alarm():
    t = np.arange(1500.0)
    fs = np.where(t >= 900, 0.25, 0.0)
    a_f = (t >= 500) & (t < 505)  # a false alarm only
    row = score_residual_alarms(
        {"F": a_f, "X": np.zeros(1500, bool)},
        t,
        300,
        900,
        1500,
        indices=_fake_indices,
        fault_strength=fs,
    )
    assert not row["detected"] and row["label"] == "ND" and np.isnan(row["t_edge"])
    assert row["t_dt"] == -1.0
    # alarm high from before t_from on: PICalc latches no edge
    row = score_residual_alarms(
        {"F": t >= 850, "X": np.zeros(1500, bool)},
        t,
        300,
        900,
        1500,
        indices=_fake_indices,
        fault_strength=fs,
    )
    assert not row["detected"] and row["t_dt"] == -1.0


def test_score_residual_alarms_alternating_residuals():
    t = np.arange(1000.0)
    a_f = (t >= 600) & ((t // 50) % 2 == 0)
    a_x = (t >= 600) & ((t // 50) % 2 == 1)
    row = score_residual_alarms({"F": a_f, "X": a_x}, t, 300, 500, 1000)
    assert row["detected"] and row["t_edge"] == 600.0
    assert row["label"] == "DM_F,X"  # each covers half of the detected stretch
    # X only at the very end: permanent on its own, but credited to F
    row = score_residual_alarms(
        {"F": t >= 600, "X": t >= 990}, t, 300, 500, 1000
    )
    assert row["label"] == "DM_F"
    # neither reaches the share: the larger one is named
    a_f = (t >= 600) & (t % 100 < 70)
    a_x = (t >= 600) & (t % 100 >= 70)
    row = score_residual_alarms(
        {"F": a_f, "X": a_x}, t, 300, 500, 1000, min_share=0.99
    )
    assert row["label"] == "DM_F"


def test_score_residual_alarms_length_check():
    with pytest.raises(ValueError, match="samples"):
        score_residual_alarms({"F": np.zeros(5, bool)}, np.arange(6.0), 0, 2, 6)


def test_summarize_bars():
    scen = pd.DataFrame(
        {
            "fault": ["f1", "f18", "f19"],
            "mode": ["B", "B", "S"],
            "detected": [True, True, False],
            "t_dt": [4.0, 8.0, -1.0],
        }
    )
    val = pd.DataFrame(
        {"r_fd": [0.0, 0.02], "alarm_rate": [0.0, 0.001], "false_detections": [0, 1]}
    )
    t1 = pd.DataFrame(
        {
            "output": ["F", "F", "X", "X"],
            "model": ["MLP (NARX, free run)", "dynamic GMDH"] * 2,
            "SSE_v": [1.0, 0.5, 0.1, 0.2],
        }
    )
    s = summarize(
        scen, val, t1, {"total_s": 12.0}, [("f1", "B"), ("f18", "B"), ("f19", "S")]
    )
    assert s["n_detected"] == 2 and s["published_detected_same_scenarios"] == 3
    assert s["mean_t_dt_big"] == 6.0
    assert s["false_detection_rate"] == pytest.approx(0.01)
    assert s["n_false_detections"] == 1
    assert s["table1_best_valid"] == {"F": "dynamic GMDH", "X": "MLP (NARX, free run)"}
    assert s["table1_dynamic_best"] is False


# ---------------------------------------------------------------- Table 1 ---


def test_lag_matrix_respects_groups():
    U = np.arange(6.0)[:, None]
    L = lag_matrix(U, 2, groups=[0, 0, 0, 1, 1, 1])
    assert L[:, 0].tolist() == U[:, 0].tolist()
    assert L[:, 1].tolist() == [0, 0, 1, 3, 3, 4]
    assert L[:, 2].tolist() == [0, 0, 0, 3, 3, 3]


@pytest.mark.slow
def test_narx_mlp_free_run_on_linear_system():
    # y(k) = 0.7 y(k-1) + 0.3 u(k): a NARX MLP simulated recursively tracks it
    rng = np.random.default_rng(0)
    u = np.repeat(rng.uniform(-0.5, 0.5, 100), 20)
    y = np.zeros_like(u)
    for k in range(1, u.size):
        y[k] = 0.7 * y[k - 1] + 0.3 * u[k]
    m = NARXMLP(n_lag=1, random_state=0).fit(u[:, None], y)
    yhat = m.predict(u[:, None])
    assert yhat.shape == y.shape
    assert np.sqrt(np.mean((yhat[10:] - y[10:]) ** 2)) < 0.1 * np.std(y)


def test_permanent_detection_needs_one_hold_before_horizon():
    t = np.arange(1500.0)
    dd = t >= 1450  # one alarm burst held to the horizon
    assert permanent_detection(dd, t, 900, 1500) == 1450.0
    assert permanent_detection(dd, t, 900, 1500, min_duration=100) is None
    assert permanent_detection(t >= 1300, t, 900, 1500, min_duration=100) == 1300.0
    row = score_residual_alarms({"F": dd}, t, 300, 900, 1500, min_duration=100)
    assert not row["detected"]


def test_score_residual_alarms_uses_given_decision():
    t = np.arange(100.0)
    a = {"F": t >= 60, "X": np.zeros(100, bool)}
    row = score_residual_alarms(a, t, 10, 50, 100, decision=t >= 70)
    assert row["t_edge"] == 70.0 and row["label"] == "DM_F"
    with pytest.raises(ValueError, match="decision"):
        score_residual_alarms(a, t, 10, 50, 100, decision=np.zeros(5, bool))


def test_benchmark_seeds_are_independent_of_counts():
    from gmdh_sklearn.damadics import BenchmarkConfig, benchmark_seeds

    a = benchmark_seeds(BenchmarkConfig(random_state=1, n_ff_scenarios=3))
    b = benchmark_seeds(BenchmarkConfig(random_state=1, n_ff_scenarios=7))
    assert a[0] == b[0] and a[1] == b[1] and a[3] == b[3]
    assert b[2][:3] == a[2]
    all_seeds = [*b[0], *b[1], *b[2], b[3]]
    assert len(set(all_seeds)) == len(all_seeds)
    assert benchmark_seeds(BenchmarkConfig(random_state=2))[0] != b[0]


@settings(max_examples=30, deadline=None)
@given(
    f_bits=st.lists(st.booleans(), min_size=5, max_size=80),
    seed=st.integers(0, 10_000),
    t_from_frac=st.floats(0.1, 0.9),
)
def test_score_residual_alarms_properties(f_bits, seed, t_from_frac):
    n = len(f_bits)
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    t_from = float(int(t_from_frac * n))
    alarms = {"F": np.array(f_bits), "X": rng.random(n) > 0.7}
    copies = {k: v.copy() for k, v in alarms.items()}
    row = score_residual_alarms(alarms, t, 0.0, t_from, float(n))
    for k in alarms:  # inputs never modified
        np.testing.assert_array_equal(alarms[k], copies[k])
    assert row["dd"].shape == (n,)
    if row["detected"]:
        assert t_from <= row["t_edge"] < n
        assert row["dd"][int(row["t_edge"]) :].all()
        assert row["label"] in ("DM_F", "DM_X", "DM_F,X")
    else:
        assert row["label"] == "ND" and np.isnan(row["t_edge"])


@settings(max_examples=30, deadline=None)
@given(nums=st.lists(st.integers(1, 44), min_size=1, max_size=10))
def test_parse_scenarios_numbers(nums):
    cells = step1_cells()
    got = parse_scenarios(",".join(map(str, nums)))
    assert got == [c for c in cells if c in {cells[k - 1] for k in nums}]


@pytest.mark.slow
def test_users_detector_is_the_benchmarks():
    """benchmark_detector() fitted on the identification records gives exactly
    the thresholds of the benchmark run (small configuration)."""
    from gmdh_sklearn.damadics import benchmark_detector
    from gmdh_sklearn.damadics._benchmark import (
        BenchmarkConfig,
        identification_data,
        run_benchmark,
    )

    cfg = BenchmarkConfig(
        n_id_records=2, id_duration=500, n_valid_records=1, n_ff_scenarios=1,
        scenarios=[("f18", "B")], table1=False,
        detector={"estimator__max_layers": 1, "estimator__n_select": 2,
                  "block_length": 100, "false_alarm_rate": 0.2},
        isolation=False,
    )
    res = run_benchmark(cfg)
    X, groups = identification_data(cfg)
    det = benchmark_detector(cfg).fit(X, groups=groups)
    np.testing.assert_array_equal(det.residual_bands_, res.detector.residual_bands_)
    assert det.calibration_["n_scores"] == res.detector.calibration_["n_scores"]
    # overrides are FaultDetector parameters
    assert benchmark_detector(cfg, statistic="cusum").statistic == "cusum"


@pytest.mark.slow
def test_plant_noise_cli_option_and_simulator_levels():
    from gmdh_sklearn.damadics import (
        PLANT_NOISE,
        benchmark_detector,
        fault_free_record,
    )
    from gmdh_sklearn.damadics import simulator_noise as _noise
    from gmdh_sklearn.damadics._cli import build_parser, config_from_args

    cfg = config_from_args(build_parser().parse_args(["--plant-noise"]))
    assert cfg.noise == "plant" and cfg.excitation == "mixed"
    from gmdh_sklearn.evaluation import CUSUM, GLR, Maximum, VarianceCUSUM

    assert cfg.detector["center"] == "adaptive" and cfg.n_id_records == 20
    det = benchmark_detector(cfg)
    assert isinstance(det.statistic, Maximum)
    assert [m.degree for m in det.estimator] == [2, 2]
    cusum, glr, var = det.statistic.statistics
    assert isinstance(cusum, CUSUM) and cusum.allowance == 0.1
    assert isinstance(glr, GLR) and glr.window == 600
    assert isinstance(var, VarianceCUSUM) and var.allowance == 0.5
    assert _noise(cfg) == PLANT_NOISE
    cfg = config_from_args(build_parser().parse_args([]))
    assert cfg.noise == "dablib" and cfg.excitation == "dgen" and _noise(cfg) is True
    # the level is per measurement; the same seed keeps the same streams
    a = fault_free_record(3000, random_state=3, noise=False)
    b = fault_free_record(3000, random_state=3, noise={"X": 0.025})
    c = fault_free_record(3000, random_state=3)
    assert np.std(b["X"] - a["X"]) == pytest.approx(0.025, rel=0.1)
    np.testing.assert_array_equal(b["F"], c["F"])
    with pytest.raises(ValueError, match="unknown measurement"):
        fault_free_record(10, noise={"Q": 0.1})
    with pytest.raises(ValueError, match="sigma >= 0"):
        fault_free_record(10, noise={"F": -1.0})


@pytest.mark.slow
def test_run_benchmark_with_isolation_table3_and_report(tmp_path):
    """isolation=True adds Table 3 on the same Step-I runs, timed, and the
    report gets its section, table3.csv and the confusion figure."""
    pytest.importorskip("matplotlib")
    from gmdh_sklearn.damadics._benchmark import BenchmarkConfig, run_benchmark
    from gmdh_sklearn.damadics._isolation import (
        TABLE3_COLUMNS,
        IsolationTrainingConfig,
    )
    from gmdh_sklearn.damadics._report import write_report

    assert BenchmarkConfig().isolation is True  # on by default, as the CLI
    training = IsolationTrainingConfig(
        faults=(1, 18), n_per_fault=2, n_fault_free=2, duration=600,
        t_from=(200.0, 300.0), ramp=(100.0, 300.0),
    )
    cfg = BenchmarkConfig(
        n_id_records=2, id_duration=500, n_valid_records=1, n_ff_scenarios=1,
        scenarios=[("f18", "B"), ("f1", "B")], table1=False, isolation=True,
        detector={"estimator__max_layers": 1, "estimator__n_select": 2,
                  "block_length": 100, "false_alarm_rate": 0.2},
        isolation_training=training,
    )
    res = run_benchmark(cfg)
    iso = res.isolation
    assert list(iso.table.columns) == TABLE3_COLUMNS
    assert list(iso.table.index) == [("f18", "B"), ("f1", "B")]
    assert res.timings["isolation_s"] > 0
    assert res.timings["isolation_s"] <= res.timings["total_s"]
    # the training set is the configured one: 2 faults x 2 + 2 fault-free
    assert len(iso.info["plan"]) == 6 and iso.info["training"] is training
    classes = {str(c) for c in iso.info["isolator"].classes_}
    for d in iso.table["diagnosis"]:
        assert set(d.split("|")) <= classes
    det = iso.table[iso.detected.to_numpy()]
    assert iso.summary["n_detected"] == len(det) == int(res.scenarios["detected"].sum())
    small = det["diagnosis"].str.count(r"\|") < 3
    assert iso.summary["n_isolated"] == int((det["isolated"] & small).sum())

    text = write_report(res, tmp_path, figures=True)
    assert "## Table 3 — fault isolation" in text
    assert "| scenario | " + " | ".join(TABLE3_COLUMNS) + " |" in text
    assert "of this run's" in text and "Isolability structure" in text
    csv = pd.read_csv(tmp_path / "table3.csv")
    assert list(csv.columns) == ["fault", "mode", *TABLE3_COLUMNS]
    assert (tmp_path / "table3_confusion.png").stat().st_size > 0
    # without isolation: no section, no file
    res.isolation = None
    text = write_report(res, tmp_path / "off", figures=False)
    assert "Table 3" not in text and not (tmp_path / "off" / "table3.csv").exists()


def test_config_holds_estimator_and_detector_overrides_not_copies():
    from gmdh_sklearn import DynamicGMDHRegressor
    from gmdh_sklearn.damadics import benchmark_detector
    from gmdh_sklearn.damadics._benchmark import (
        DETECTOR_DEFAULTS,
        DYNAMIC_CANDIDATES,
        DYNAMIC_DEFAULTS,
        BenchmarkConfig,
        make_dynamic,
    )
    from gmdh_sklearn.damadics._cli import build_parser, config_from_args

    det = benchmark_detector()
    assert {k: det.get_params()[k] for k in DETECTOR_DEFAULTS} == DETECTOR_DEFAULTS
    # the candidate structures the detector selects from, per output
    assert len(det.estimator) == len(DYNAMIC_CANDIDATES) == 2
    for model, cand in zip(det.estimator, DYNAMIC_CANDIDATES, strict=True):
        assert isinstance(model, DynamicGMDHRegressor)
        assert model.get_params() == make_dynamic(BenchmarkConfig(), cand).get_params()
    assert {k: det.estimator[0].get_params()[k] for k in DYNAMIC_DEFAULTS} == (
        DYNAMIC_DEFAULTS
    )
    assert (det.estimator[1].neuron, det.estimator[1].alpha) == (
        "narx_auto_increment", 1e-5,
    )
    cfg = BenchmarkConfig(detector={"estimator__n_select": 2, "alarm_hold": 5})
    assert make_dynamic(cfg).n_select == 2  # Table 1's dynamic GMDH as well
    det = benchmark_detector(cfg, estimator__n_d=2)
    assert [(m.n_select, m.n_d) for m in det.estimator] == [(2, 2), (2, 2)]
    assert det.alarm_hold == 5
    quick = config_from_args(build_parser().parse_args(["--quick"]))
    assert [m.max_layers for m in benchmark_detector(quick).estimator] == [2, 2]
    static = config_from_args(build_parser().parse_args(["--model", "static"]))
    det = benchmark_detector(static)
    assert det.washout == 10 and det.estimator.steps[-1][1].random_state == 0
    assert det.estimator is not static.estimator  # a clone: the config is reusable
    assert make_dynamic(static).max_layers == DYNAMIC_DEFAULTS["max_layers"]


@pytest.mark.slow
def test_table1_dynamic_row_is_the_detectors_final_refit():
    """Table 1's dynamic GMDH is the detector's final-refit network (not a
    second fit): the same SSE as fitting it on Table 1's scaled data, and the
    refit's own fit time; another estimator gets its own fit."""
    from sklearn.base import clone
    from sklearn.preprocessing import MinMaxScaler

    from gmdh_sklearn import GMDHRegressor
    from gmdh_sklearn.damadics._benchmark import (
        PAPER_OUTPUTS,
        BenchmarkConfig,
        _final_networks,
        _records,
        benchmark_detector,
        identification_data,
        make_candidates,
        make_dynamic,
        static_estimator,
    )
    from gmdh_sklearn.damadics._table1 import table1

    cfg = BenchmarkConfig(
        n_id_records=2, id_duration=400,
        detector={"estimator__max_layers": 1, "estimator__n_select": 2,
                  "block_length": 100, "false_alarm_rate": 0.2},
    )
    X, groups = identification_data(cfg)
    frames, g_va = _records(1, 400, [12345], "dgen")
    valid = (frames[0].reset_index(drop=True), g_va)
    # Table 1's network is the kept candidate; one candidate here, so that
    # a separate fit of `dynamic` is the same network
    dynamic = make_dynamic(cfg)
    det = benchmark_detector(cfg).set_params(estimator=[dynamic])
    det.fit(X, groups=groups)
    fitted = _final_networks(det, [dynamic])
    assert set(fitted) == set(PAPER_OUTPUTS)
    # with the benchmark's candidates, the networks kept are Table 1's
    both = benchmark_detector(cfg).fit(X, groups=groups)
    kept = _final_networks(both, make_candidates(cfg))
    for o in PAPER_OUTPUTS:
        assert kept[o][0].get_params() == both.estimator[both.selected_[o]].get_params()
    kw = {"outputs": PAPER_OUTPUTS, "dynamic": dynamic,
          "static": GMDHRegressor(random_state=0), "random_state": 0}
    reused, _ = table1((X, groups), valid, fitted=fitted, **kw)
    refit, _ = table1((X, groups), valid, **kw)
    dyn = reused["model"] == "dynamic GMDH"
    for col in ("SSE_t", "SSE_v"):
        # the same network up to rounding: the regressor rescales the
        # already scaled inputs of a Table 1 fit by their min/max (measured:
        # SSE equal to 3.5e-9 relative)
        np.testing.assert_allclose(reused[col], refit[col], rtol=1e-6)
    assert reused.loc[dyn, "fit_s"].tolist() == [
        det.generator_.fit_times_[o] for o in PAPER_OUTPUTS
    ]
    assert all(t > 0 for t in det.generator_.fit_times_.values())
    # the same layers as the network a Table 1 fit grows on its scaled data
    for o, ins in PAPER_OUTPUTS.items():
        U = MinMaxScaler((-1, 1)).fit_transform(X[ins].to_numpy(float))
        y = MinMaxScaler((-0.8, 0.8)).fit_transform(X[[o]].to_numpy(float))
        own = clone(dynamic).fit(U, y.ravel(), groups=groups)
        assert own.n_layers_ == fitted[o][0].n_layers_
        np.testing.assert_allclose(
            own.layer_criteria_, fitted[o][0].layer_criteria_, rtol=1e-6
        )
    # a detector with another estimator: Table 1 fits its own network
    other = benchmark_detector(
        BenchmarkConfig(n_id_records=2, estimator=static_estimator(0),
                        detector={"block_length": 100, "false_alarm_rate": 0.2})
    ).fit(X, groups=groups)
    assert _final_networks(other, [dynamic]) is None


def test_seed_names_of_the_paper_are_deprecated_for_published_ones():
    """The paper's table and structure were named "seed"; the old names warn
    for one release and give the same values."""
    from gmdh_sklearn.damadics import _benchmark, _tables

    with pytest.warns(FutureWarning, match="published_table2"):
        old = _tables.seed_table2()
    assert old.equals(published_table2())
    with pytest.warns(FutureWarning, match="PUBLISHED_TABLE2"):
        assert _tables.SEED_TABLE2 is PUBLISHED_TABLE2
    with pytest.warns(FutureWarning, match="PAPER_OUTPUTS"):
        assert _benchmark.SEED_OUTPUTS is _benchmark.PAPER_OUTPUTS
    with pytest.warns(FutureWarning, match="n_detected_published"):
        assert _benchmark.n_detected_seed() == _benchmark.n_detected_published() == 31
    ours = table2({("f18", "S"): "ND"})
    with pytest.warns(FutureWarning, match="reference="):
        old = compare_table2(ours, seed=published_table2())
    assert old.equals(compare_table2(ours))
    result = _benchmark.BenchmarkResult(*[None] * 4, published_table2(), *[None] * 6)
    with pytest.warns(FutureWarning, match="published_table2"):
        assert result.seed_table2 is result.published_table2
