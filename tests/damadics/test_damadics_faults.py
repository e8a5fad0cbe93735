"""The 19 DAMADICS faults: metadata, schedules, validation, and their effects
in the DGen setting (DABLib v1.22 fault table, fault generator FGen and data
generator DGen)."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gmdh_sklearn.damadics import (
    FAULTS,
    FaultSchedule,
    Scenario,
    _tables,
    fault_free_record,
    fault_info,
    run_scenarios,
    simulate,
    step1_scenarios,
)

GROUPS = {"valve": [1, 2, 3, 4, 5, 6, 7], "servomotor": [8, 9, 10, 11],
          "positioner": [12, 13, 14, 15], "external": [16, 17, 18, 19]}


def test_fault_table():
    assert sorted(FAULTS) == list(range(1, 20))
    for group, ids in GROUPS.items():
        assert [f for f in FAULTS if FAULTS[f].group == group] == ids
    assert {f for f in FAULTS if FAULTS[f].direction == -1} == {12, 14, 19}
    assert {f for f in FAULTS if FAULTS[f].range == (-1.0, 1.0)} == {4, 12, 13,
                                                                     14, 17, 19}
    # DGen refuses abrupt f3 f4 f5 f6 f9 and S/M for f2 f11 f15 f17 (§5.3)
    for f in (3, 4, 5, 6, 9):
        assert FAULTS[f].modes == ("incipient",)
    for f in (2, 11, 17):
        assert FAULTS[f].modes == ("big", "incipient")
    assert FAULTS[15].modes == ("big",)
    incipient = {f: FAULTS[f].t_fd for f in FAULTS if FAULTS[f].t_fd}
    assert incipient == {2: 86400.0, 3: 86400.0, 4: 3600.0, 5: 86400.0,
                         6: 86400.0, 9: 86400.0, 11: 86400.0, 13: 900.0,
                         17: 3600.0, 18: 86400.0}
    assert fault_info("f13") is FAULTS[13] and fault_info(13) is FAULTS[13]
    assert FAULTS[4].t_hor("incipient") == 5100.0
    assert FAULTS[2].t_hor("incipient") == 85500.0
    assert FAULTS[1].t_hor("small") == 1500.0


@pytest.mark.parametrize("bad", [0, 20, -1, "f0", "x3", 2.5, None, True])
def test_unknown_fault_id(bad):
    with pytest.raises(ValueError, match=r"valid faults are 1\.\.19"):
        fault_info(bad)


def test_dgen_refuses_undefined_modes():
    with pytest.raises(ValueError, match=r"valid modes for f3: \['incipient'\]"):
        Scenario(3, "big")
    with pytest.raises(ValueError, match="valid modes for f15"):
        Scenario(15, "small")
    with pytest.raises(ValueError, match="unknown mode"):
        Scenario(1, "huge")


def test_fgen_schedule_values():
    s = FaultSchedule(0.75, direction=-1, t_from=900)
    np.testing.assert_array_equal(s.value([0, 899.99, 900, 1e6]),
                                  [0, 0, -0.75, -0.75])
    r = FaultSchedule(1.0, t_from=900, t_fd=86400)
    assert r.value(85500) == pytest.approx(84600 / 86400)  # 0.979 at t_hor
    assert r.rate == pytest.approx(1 / 86400)
    w = FaultSchedule(0.5, t_from=10, t_to=20)
    np.testing.assert_array_equal(w.value([9, 10, 19, 20]), [0, 0.5, 0.5, 0])
    assert math.isinf(s.rate)


@pytest.mark.parametrize("kwargs, match", [
    ({"strength": 1.5}, "strength must lie in"),
    ({"strength": -0.1}, "strength must lie in"),
    ({"strength": 0.5, "direction": 0}, "direction"),
    ({"strength": 0.5, "t_fd": -1}, "t_fd"),
    ({"strength": 0.5, "t_from": 10, "t_to": 5}, "t_to"),
    ({"strength": float("nan")}, "NaN"),
])
def test_schedule_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FaultSchedule(**kwargs)


def _u(n=50):
    return pd.DataFrame({"CV": np.full(n, 0.6), "P1": 0.875, "P2": 0.65,
                         "T1": 0.215})


def test_fault_value_validation_in_simulate():
    u = _u()
    with pytest.raises(ValueError, match=r"outside its range \[0.0, 1.0\]"):
        simulate(u, {1: FaultSchedule(0.5, direction=-1)})
    with pytest.raises(ValueError, match="outside its range"):
        simulate(u, {18: np.full(50, 1.2)})
    with pytest.raises(ValueError, match="length 50"):
        simulate(u, {18: np.zeros(49)})
    with pytest.raises(ValueError, match="NaN"):
        simulate(u, {18: np.r_[np.zeros(49), np.nan]})
    with pytest.raises(ValueError, match="valid faults"):
        simulate(u, {20: 0.5})
    with pytest.raises(ValueError, match="mapping"):
        simulate(u, [1, 2])


def test_custom_strength_array_matches_schedule():
    # a per-sample array is held for each second: a step at an integer second
    # is the same as the FGen step
    u = _u(80)
    arr = np.where(np.arange(80) >= 40, 0.5, 0.0)
    a = simulate(u, {18: arr}, random_state=1)
    b = simulate(u, {18: FaultSchedule(0.5, t_from=40)}, random_state=1)
    pd.testing.assert_frame_equal(a, b)
    assert a["fault"].tolist() == [0] * 40 + [18] * 40


def test_several_faults_columns():
    u = _u(60)
    df = simulate(u, {19: FaultSchedule(0.3, direction=-1, t_from=20),
                      "f16": FaultSchedule(0.5, t_from=40)}, random_state=0)
    assert {"f16", "f19"} <= set(df.columns)
    assert df["fault"].iloc[30] == 19 and df["fault"].iloc[50] == 16
    assert df["fault_strength"].iloc[50] == 0.5
    assert df["f19"].iloc[50] == -0.3


# ---------------------------------------------------------------------------
# fault effects of MODEL §9.2 (same noise seed, mean difference 950-1200 s)
# ---------------------------------------------------------------------------
EFFECTS = [  # scenario, expected dX' mean, dF' mean, tolerance
    ((1, "small"), 0.001, -0.003, 0.006),
    ((1, "big"), -0.232, 0.293, 0.015),
    ((2, "big"), 0.004, -0.256, 0.015),
    ((7, "small"), -0.014, -0.002, 0.01),
    ((8, "big"), 0.0, 0.0, 0.001),
    ((10, "big"), -0.077, 0.147, 0.015),
    ((11, "big"), 0.011, -0.012, 0.005),
    ((12, "big"), -0.012, 0.019, 0.005),
    ((13, "small"), 0.0, 0.162, 0.01),
    ((14, "big"), 0.0, 0.0, 1e-12),
    ((15, "big"), 0.376, -0.518, 0.03),
    ((16, "big"), -0.068, 0.142, 0.015),
    ((17, "big"), -0.010, 0.103, 0.01),
    ((18, "small"), 0.0, 0.167, 0.01),
    ((19, "small"), 0.0, 0.052, 0.005),
]


def test_table2_layout_is_a_view_of_the_fault_table():
    # One fault table: Table 2's rows, mode columns, descriptions and the 44
    # Step-I cells all come from FAULTS and MODES.
    assert _tables.MODE_CODES == ("S", "M", "B", "I")
    assert tuple(f"f{i}" for i in range(1, 20)) == _tables.ROWS
    cells = {f"{f}{m}" for f, m in _tables.step1_cells()}
    assert len(cells) == 44
    assert cells == {sc.name for sc in step1_scenarios()}
    assert _tables.DGEN_MODES["f13"] == "SMBI" and _tables.DGEN_MODES["f15"] == "B"
    seed = _tables.published_table2()
    assert seed.loc["f8", "description"] == FAULTS[8].name
    assert seed.loc["f8", "description"] == "Twisted servomotor's piston rod"
    assert _tables.n_detected(seed) == 31


@pytest.fixture(scope="module")
def effects():
    n = 1201
    ok = fault_free_record(n, random_state=11)
    scs = [Scenario(f, m, duration=n) for (f, m), *_ in EFFECTS]
    runs = run_scenarios(scs, random_state=11, n_jobs=2)
    return {sc.name: (df - ok).loc[950:1200] for sc, df in zip(scs, runs,
                                                               strict=True)}


@pytest.mark.slow
@pytest.mark.parametrize("spec", EFFECTS, ids=lambda e: f"f{e[0][0]}{e[0][1][0]}")
def test_fault_effect_matches_model_9_2(effects, spec):
    (f, m), dx, dfl, tol = spec
    d = effects[f"f{f}{m[0].upper()}"]
    assert d["X"].mean() == pytest.approx(dx, abs=tol)
    assert d["F"].mean() == pytest.approx(dfl, abs=tol)
    if abs(dfl) > 0.05:  # the sign of the main effect
        assert np.sign(d["F"].mean()) == np.sign(dfl)
    if abs(dx) > 0.05:
        assert np.sign(d["X"].mean()) == np.sign(dx)


@pytest.mark.slow
def test_fault_effects_on_other_signals(effects):
    assert effects["f7S"]["T1"].mean() == pytest.approx(0.784, abs=0.003)
    assert effects["f17B"]["P2"].mean() == pytest.approx(-0.49, abs=0.01)
    # f19 and f18 change F' only, f14 none of the five measurements
    for name in ("f19S", "f18S"):
        d = effects[name]
        assert (d[["X", "P1", "P2", "T1", "CV"]].abs().to_numpy().max()) < 1e-12
    d = effects["f14B"]
    assert d[["X", "F", "P1", "P2", "T1", "CV"]].abs().to_numpy().max() == 0.0


def test_f14_changes_only_extended_ps():
    u = _u(120)
    a = simulate(u, extended=True, random_state=3)
    b = simulate(u, {14: FaultSchedule(0.75, direction=-1, t_from=60)},
                 extended=True, random_state=3)
    cols = ["CV", "P1", "P2", "T1", "X", "F", "Pz", "CVI"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    np.testing.assert_allclose(b["Ps"].loc[60:], np.clip(a["Ps"].loc[60:] * 1.75,
                                                         0, 1))


@settings(max_examples=15, deadline=None)
@given(fid=st.integers(1, 19), value=st.floats(-1.0, 1.0, allow_nan=False))
def test_any_fault_value_in_range_simulates(fid, value):
    lo, hi = FAULTS[fid].range
    u = _u(6)
    if lo <= value <= hi:
        df = simulate(u, {fid: value}, random_state=0)
        assert df.shape[0] == 6
        assert np.isfinite(df.drop(columns="fault").to_numpy()).all()
        assert df[["CV", "P1", "P2", "T1", "X", "F"]].to_numpy().min() >= 0
        assert df[["CV", "P1", "P2", "T1", "X", "F"]].to_numpy().max() <= 1
    else:
        with pytest.raises(ValueError, match="outside its range"):
            simulate(u, {fid: value})
