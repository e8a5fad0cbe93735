"""DGen inputs, Step-I scenarios, the simulate() front end, identification
records and the closed-loop tank process (MODEL.md §5)."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gmdh_sklearn.damadics import (
    NOISE_STD,
    FaultSchedule,
    Scenario,
    dgen_inputs,
    fault_free_record,
    run_scenario,
    run_scenarios,
    simulate,
    simulate_tank_loop,
    step1_scenarios,
)

MEAS = ["CV", "P1", "P2", "T1", "X", "F"]


def _u(n=60, cv=0.6):
    return pd.DataFrame({"CV": np.full(n, cv), "P1": 0.875, "P2": 0.65,
                         "T1": 0.215})


def test_step1_scenarios():
    sc = step1_scenarios()
    assert len(sc) == 44
    assert len({s.name for s in sc}) == 44
    abrupt = [s for s in sc if s.mode != "incipient"]
    incip = [s for s in sc if s.mode == "incipient"]
    assert len(abrupt) == 34 and len(incip) == 10
    assert sc[:4] == [Scenario(1, "small"), Scenario(1, "medium"),
                      Scenario(1, "big"), Scenario(2, "big")]
    assert [s.fault for s in incip] == [2, 3, 4, 5, 6, 9, 11, 13, 17, 18]
    for s in abrupt:
        assert (s.t_on, s.t_from, s.t_fd, s.t_hor, s.duration) == (
            300, 900, 0, 1500, 1500)
        assert s.fs_max == {"small": 0.25, "medium": 0.5, "big": 0.75}[s.mode]
    t_hor = {s.fault: (s.t_fd, s.t_hor) for s in incip}
    assert t_hor[13] == (900, 2400) and t_hor[4] == (3600, 5100)
    assert t_hor[17] == (3600, 5100) and t_hor[2] == (86400, 85500)
    assert {s.direction for s in sc if s.fault in (12, 14, 19)} == {-1}
    assert step1_scenarios() == sc  # fixed order


def test_compressed_and_replace():
    s = Scenario(18, "incipient")
    c = s.compressed(t_fd=1800)
    assert (c.t_fd, c.t_hor, c.duration, c.fault, c.mode) == (
        1800, 3300, 3300, 18, "incipient")
    assert c.schedule.value(900 + 900) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="only incipient"):
        Scenario(1, "big").compressed(100)
    # dataclasses.replace works and re-validates
    r = dataclasses.replace(Scenario(1, "big"), fs_max=0.6)
    assert r.schedule.strength == 0.6
    with pytest.raises(ValueError, match="strength"):
        dataclasses.replace(Scenario(1, "big"), fs_max=1.6)


@pytest.mark.parametrize("kwargs, match", [
    ({"duration": -5}, "duration_s must be"),
    ({"duration": 0}, "duration_s must be"),
    ({"t_on": 1000}, "t_on <= t_from"),
    ({"direction": -1}, "outside its range"),
])
def test_scenario_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Scenario(1, "big", **kwargs)


def test_dgen_inputs():
    u = dgen_inputs(101)
    assert list(u.columns) == ["CV", "P1", "P2", "T1"] and u.index.name == "time_s"
    t = np.arange(101)
    np.testing.assert_allclose(u["CV"], 0.5 + 0.25 * np.sin(2 * np.pi * 0.01 * t))
    np.testing.assert_allclose(u["P2"] * 4e6, 2.6e6 + 26000 * np.sin(2 * t))
    np.testing.assert_allclose(u["T1"], 43 / 200)
    up = dgen_inputs(5, physical_units=True)
    assert up["P1"].iloc[0] == 3.5e6 and up["T1"].iloc[0] == 43.0
    for bad in (-1, 0, 2.5, np.nan, "10"):
        with pytest.raises(ValueError, match="duration_s"):
            dgen_inputs(bad)


def test_simulate_output_aligned_and_inputs_untouched():
    u = _u(40)
    u.index = pd.RangeIndex(100, 140, name="t")
    before = u.copy()
    df = simulate(u, random_state=0)
    pd.testing.assert_frame_equal(u, before)
    assert list(df.columns) == [*MEAS, "fault", "fault_strength"]
    assert df.index.equals(u.index)
    np.testing.assert_array_equal(df["CV"], u["CV"])  # undisturbed CV
    m = simulate({c: u[c].to_numpy() for c in u}, random_state=0)
    assert m.index.name == "time_s" and len(m) == 40
    np.testing.assert_array_equal(m[MEAS].to_numpy(), df[MEAS].to_numpy())


def test_simulate_physical_units():
    u = _u(40)
    phys = u * [1.0, 4e6, 4e6, 200.0]
    a = simulate(u, random_state=2)
    b = simulate(phys, random_state=2, physical_units=True)
    spans = {"CV": 1, "P1": 4e6, "P2": 4e6, "T1": 200, "X": 0.0381, "F": 40}
    for c, s in spans.items():
        np.testing.assert_allclose(b[c] / s, a[c], rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="physical_units=True"):
        simulate(phys)


@pytest.mark.parametrize("mutate, match", [
    (lambda u: u.drop(columns="P2"), r"lack column\(s\) \['P2'\]"),
    (lambda u: u.assign(P1=np.r_[np.nan, u["P1"].iloc[1:]]), "NaN or inf"),
    (lambda u: u.assign(T1=np.inf), "NaN or inf"),
    (lambda u: u.assign(CV=-0.1), "outside its transducer span"),
    (lambda u: u.iloc[:0], "at least one sample"),
])
def test_simulate_bad_inputs(mutate, match):
    with pytest.raises(ValueError, match=match):
        simulate(mutate(_u(10)))


def test_simulate_bad_options():
    with pytest.raises(ValueError, match="interpolation"):
        simulate(_u(5), interpolation="cubic")
    with pytest.raises(ValueError, match="random_state"):
        simulate(_u(5), random_state=-3)
    with pytest.raises(ValueError, match="DataFrame or a mapping"):
        simulate(np.zeros((5, 4)))


@pytest.mark.slow
def test_determinism_and_independent_seeds():
    sc = Scenario(19, "small", duration=1000)
    a = run_scenario(sc, random_state=7)
    b = run_scenario(sc, random_state=7)
    pd.testing.assert_frame_equal(a, b)
    c = run_scenario(sc, random_state=8)
    clean = run_scenario(sc, noise=False)
    na = (a - clean)[["P1", "P2", "T1"]].to_numpy()
    nc = (c - clean)[["P1", "P2", "T1"]].to_numpy()
    assert not np.array_equal(na, nc)
    assert abs(np.corrcoef(na[:, 0], nc[:, 0])[0, 1]) < 0.1
    # sensors are independent of one another
    assert abs(np.corrcoef(na[:, 0], na[:, 1])[0, 1]) < 0.1
    assert na.std() == pytest.approx(NOISE_STD, rel=0.1)
    g = run_scenario(sc, random_state=np.random.default_rng(1))
    assert g.shape == a.shape


@pytest.mark.slow
def test_run_scenarios_lanes_equal_single_runs():
    scs = [Scenario(1, "big", duration=950), Scenario(13, "small", duration=1000),
           Scenario(13, "incipient").compressed(t_fd=60)]
    many = run_scenarios(scs, random_state=4)
    par = run_scenarios(scs, random_state=4, n_jobs=2)
    for sc, m, p in zip(scs, many, par, strict=True):
        single = run_scenario(sc, random_state=4)
        pd.testing.assert_frame_equal(m, single)
        pd.testing.assert_frame_equal(p, single)
        assert len(m) == sc.duration and m.attrs["scenario"] == sc
    ind = run_scenarios(scs[:2], random_state=4, independent_noise=True)
    assert not np.array_equal(ind[0]["P1"].to_numpy()[:900],
                              ind[1]["P1"].to_numpy()[:900])
    # shared noise: before the fault the two scenarios are identical
    np.testing.assert_array_equal(many[0].to_numpy()[:900],
                                  many[1].to_numpy()[:900])
    assert run_scenarios([]) == []
    with pytest.raises(ValueError, match="expected a Scenario"):
        run_scenarios([(1, "big")])


@pytest.mark.slow
def test_scenario_fault_columns_and_fault_free_equivalence():
    sc = Scenario(13, "incipient").compressed(t_fd=100)
    df = run_scenario(sc, random_state=0)
    assert df["fault"].loc[:900].eq(0).all()
    assert df["fault"].loc[901:].eq(13).all()
    assert df["fault_strength"].loc[950] == pytest.approx(0.5)
    ok = fault_free_record(sc.duration, random_state=0)
    np.testing.assert_array_equal(df.to_numpy()[:901], ok.to_numpy()[:901])
    # a fault given to simulate() as a Scenario uses its schedule
    u = _u(30)
    a = simulate(u, Scenario(18, "small", t_on=0, t_from=10, duration=30),
                 random_state=0)
    b = simulate(u, {18: FaultSchedule(0.25, t_from=10)}, random_state=0)
    pd.testing.assert_frame_equal(a, b)


def test_fault_free_record_random_excitation():
    df = fault_free_record(900, excitation="random", random_state=3)
    again = fault_free_record(900, excitation="random", random_state=3)
    pd.testing.assert_frame_equal(df, again)
    other = fault_free_record(900, excitation="random", random_state=4)
    assert not np.array_equal(df["CV"], other["CV"])
    cv = df["CV"].to_numpy()
    assert cv.min() >= 0.25 and cv.max() <= 0.9
    edges = np.flatnonzero(np.diff(cv) != 0)
    holds = np.diff(edges)
    assert holds.min() >= 10 and holds.max() <= 60
    p1, p2, t1 = df["P1"] * 4e6, df["P2"] * 4e6, df["T1"] * 200
    assert p1.min() > 3.3e6 - 5e4 and p1.max() < 3.7e6 + 5e4
    assert p2.min() > 2.55e6 - 5e4 and p2.max() < 2.65e6 + 5e4
    assert t1.min() > 34 and t1.max() < 51
    # the actuator follows the steps (opening is slew-limited by venting)
    assert np.corrcoef(df["X"].loc[60:], df["CV"].loc[60:])[0, 1] > 0.85
    with pytest.raises(ValueError, match="excitation"):
        fault_free_record(10, excitation="chirp")
    with pytest.raises(ValueError, match="cv_range"):
        fault_free_record(10, excitation="random", cv_range=(0.9, 0.2))
    with pytest.raises(ValueError, match="duration_s"):
        fault_free_record(-10)


@pytest.mark.slow
def test_tank_loop_compensates_bypass_fault():
    ok = simulate_tank_loop(1500, random_state=0)
    f18 = simulate_tank_loop(1500, {18: FaultSchedule(0.25, t_from=900)},
                             random_state=0)
    assert "L" in ok.columns
    # the P level controller holds h near the set point (small P offset)
    assert ok["L"].loc[600:].mean() == pytest.approx(0.5, abs=0.01)
    late = slice(1200, 1499)
    # with the bypass open the controller closes the main valve further...
    assert f18["CV"].loc[late].mean() > ok["CV"].loc[late].mean() + 0.05
    assert f18["X"].loc[late].mean() > ok["X"].loc[late].mean() + 0.05
    # ...so the level and the total flow are restored
    assert f18["L"].loc[late].mean() == pytest.approx(ok["L"].loc[late].mean(),
                                                      abs=0.005)
    assert f18["F"].loc[late].mean() == pytest.approx(ok["F"].loc[late].mean(),
                                                      abs=0.02)
    with pytest.raises(ValueError, match="setpoint"):
        simulate_tank_loop(10, setpoint=1.5)


def test_verbose_progress(capsys):
    run_scenario(Scenario(1, "big", duration=1000), verbose=True)
    err = capsys.readouterr().err
    assert "500/1000 s simulated" in err and "1000/1000 s simulated" in err


@settings(max_examples=12, deadline=None)
@given(n=st.integers(1, 8),
       vals=st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=4, max_size=4),
       interp=st.sampled_from(["linear", "zoh"]))
def test_simulate_property(n, vals, interp):
    u = pd.DataFrame({c: np.full(n, v) for c, v in zip(["CV", "P1", "P2", "T1"],
                                                       vals, strict=True)})
    df = simulate(u, random_state=0, interpolation=interp)
    assert len(df) == n and df.index.equals(u.index)
    x = df[MEAS].to_numpy()
    assert np.isfinite(x).all() and x.min() >= 0.0 and x.max() <= 1.0


@pytest.mark.slow
def test_fault_free_records_equal_single_records_in_order():
    from gmdh_sklearn.damadics import PLANT_NOISE, fault_free_records

    kinds = ["random", "dgen", "dgen", "random", "dgen"]
    seeds = [5, 6, 7, 8, 9]
    got = fault_free_records(200, seeds, excitation=kinds, noise=PLANT_NOISE,
                             n_jobs=2)
    for s, k, df in zip(seeds, kinds, got, strict=True):
        ref = fault_free_record(200, excitation=k, random_state=s, noise=PLANT_NOISE)
        pd.testing.assert_frame_equal(df, ref)
    assert fault_free_records(50, []) == []
    with pytest.raises(ValueError, match="one per record"):
        fault_free_records(50, [1, 2], excitation=["dgen"])
    with pytest.raises(ValueError, match="'dgen' or 'random'"):
        fault_free_records(50, [1], excitation="sine")
