"""Known-answer tests of the DAMADICS actuator model (MODEL.md §3, §9)."""

import numpy as np
import pandas as pd
import pytest

from gmdh_sklearn.damadics import (
    NOISE_STD,
    FaultSchedule,
    Scenario,
    fault_free_record,
    run_scenario,
    simulate,
)
from gmdh_sklearn.damadics import _actuator as act


def _valve_flow(x, p1=3.5e6, p2=2.6e6, t1=43.0, f2=0.0, f3=0.0, f5=0.0, f6=0.0):
    pv = act._vapour_pressure(t1)
    return act._valve(x * act.L, p1, p2, t1, pv, f2, f3, f5, f6, True,
                      act.TABLES[:6])


def test_vapour_pressure_and_density():
    assert act._vapour_pressure(43.0) == pytest.approx(8800, rel=2e-3)  # 8.8 kPa
    rho = act._density(43.0, 3.5e6, act.CT_X, act.CT_Y)
    # water at 43 degC is 991 kg/m^3, compressed by 3.5 MPa (C = 4.7e-10 1/Pa)
    assert rho == pytest.approx(991.0 * (1 + 4.75e-10 * 3.5e6), rel=1e-3)


def test_static_valve_law_known_answers():
    # MODEL §3.5 sanity: X = 0.5 -> F ~ 29 t/h, X = 0.625 -> F ~ 16 t/h
    fvc, f = _valve_flow(0.5, p1=3.5e6, p2=2.6e6)
    assert f == pytest.approx(29.6, abs=0.6)
    assert fvc == pytest.approx(0.9e6 / 0.725 * np.pi * 0.05**2 / 4, rel=1e-9)
    assert _valve_flow(0.625)[1] == pytest.approx(16.0, abs=0.8)
    # equal-percentage: one tenth of the stroke multiplies Kv by exp(-0.5)
    assert _valve_flow(0.4)[1] / _valve_flow(0.3)[1] == pytest.approx(
        np.exp(-0.5) * np.sqrt(1.0), rel=1e-9)
    # end section: closed valve passes nothing, f6 leaks 0.1 * Kv_max
    assert _valve_flow(1.0)[1] == 0.0
    assert _valve_flow(1.0, f6=1.0)[1] == pytest.approx(
        0.1 * 120 / np.exp(0) * 100 * np.sqrt(0.9 / act._density(
            43.0, 3.5e6, act.CT_X, act.CT_Y)) * act._density(
            43.0, 3.5e6, act.CT_X, act.CT_Y) / 1000, rel=1e-9)
    # f5 removes 5 % of the main flow
    assert _valve_flow(0.5, f5=1.0)[1] == pytest.approx(0.95 * _valve_flow(0.5)[1])


def test_choked_flow_under_f7():
    # f7: T1 + 200 + 100 fs -> vapour pressure above P1 -> critical flow
    t1f = 43.0 + 200.0 + 25.0
    pv = act._vapour_pressure(t1f)
    assert pv > 3.5e6
    fvc7, f7 = act._valve(0.5 * act.L, 3.5e6, 2.6e6, t1f, pv, 0, 0, 0, 0, True,
                          act.TABLES[:6])
    fvc, _ = _valve_flow(0.5)
    # P1 is replaced by pv: the plug force grows with pv - P2 (> 2.5 MPa)
    assert fvc7 == pytest.approx((pv - 2.6e6) / 0.725 * np.pi * 0.05**2 / 4)
    assert fvc7 > 2.5 * fvc
    # the flow is limited by the critical pressure drop Km (pv - rc pv)
    rho = act._density(t1f, pv, act.CT_X, act.CT_Y)
    rc = np.interp(pv, act.RC_X, act.RC_Y)
    dp_crit = 0.725 * pv * (1 - rc)
    assert f7 == pytest.approx(100 * 120 * np.exp(-2.5) * np.sqrt(dp_crit * 1e-6 / rho)
                               * rho / 1000, rel=1e-9)


def test_bypass_fully_open():
    f = act._bypass(3.5e6, 2.6e6, act._vapour_pressure(43.0), 1.0, act.RC_X,
                    act.RC_Y, act.KMB_X, act.KMB_Y)
    assert f == pytest.approx(100 * 19.75 * np.sqrt(0.9e-3), rel=1e-9)  # 59 m^3/h
    assert act._bypass(3.5e6, 2.6e6, 8800.0, 0.0, act.RC_X, act.RC_Y, act.KMB_X,
                       act.KMB_Y) == 0.0


def test_dablib_reference_f13_incipient(shared_dir):
    path = shared_dir / "damadics" / "dablib_dgen_f13_incipient_reference.csv"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    ref = pd.read_csv(path)
    n = len(ref)
    assert n == 1725
    sc = Scenario(13, "incipient", duration=n)
    ours = run_scenario(sc, random_state=0)
    np.testing.assert_allclose(ours["CV"].to_numpy(), ref["CV"].to_numpy(),
                               atol=1e-7)
    np.testing.assert_allclose(ours["fault_strength"].to_numpy(),
                               ref["f13"].to_numpy(), atol=1e-7)
    for col, rcol in (("X", "Xn"), ("F", "Fn")):
        d = ours[col].to_numpy() - ref[rcol].to_numpy()
        assert abs(d.mean()) < 1e-3, col
        assert d.std() < 0.003, col
    # noise-free simulation against the noisy reference: start-up transient
    clean = run_scenario(sc, noise=False)
    assert clean["X"].iloc[4] == pytest.approx(0.156, abs=0.005)
    assert clean["X"].iloc[5] == pytest.approx(0.342, abs=0.01)
    assert ref["Xn"].iloc[4] == pytest.approx(clean["X"].iloc[4], abs=0.01)
    for col, rcol in (("X", "Xn"), ("F", "Fn"), ("P1", "P1n"), ("P2", "P2n"),
                      ("T1", "T1n")):
        d = clean[col].to_numpy() - ref[rcol].to_numpy()
        # what is left is the reference's own noise (sigma 1.414e-3)
        assert abs(d.mean()) < 6e-4, col
        assert d.std() < 0.0025, col
    # tracking lag of the positioner, X' - CV, as in the reference
    lag = clean["X"] - clean["CV"]
    ref_lag = ref["Xn"] - ref["CV"]
    assert lag.mean() == pytest.approx(ref_lag.mean(), abs=1e-3)
    assert lag.std() == pytest.approx(ref_lag.std(), abs=1e-3)


def test_steady_state_force_balance():
    # MODEL §3.4: at X = 50 % the chamber holds about 145 kPa gauge
    n = 60
    u = pd.DataFrame({"CV": np.full(n, 0.5), "P1": 3.5e6 / 4e6, "P2": 2.6e6 / 4e6,
                      "T1": 43.0 / 200.0})
    df = simulate(u, noise=False, extended=True)
    assert df["X"].iloc[-1] == pytest.approx(0.5, abs=0.01)
    assert df["Ps"].iloc[-1] * 1e3 == pytest.approx(145.0, abs=3.0)
    assert df["Pz"].iloc[-1] == pytest.approx(0.6)
    # with the valve at rest the P controller output sits in the E/P dead zone
    assert abs(2 * df["CVI"].iloc[-1] - 1) < 0.54


def test_travel_bounds_and_end_stops():
    u = pd.DataFrame({"CV": np.r_[np.zeros(100), np.ones(100), np.zeros(100)],
                      "P1": 0.875, "P2": 0.65, "T1": 0.215})
    df = simulate(u, noise=False)
    # fully open at the lower stop, fully closed at the upper stop, and back
    assert df["X"].iloc[90] == 0.0
    assert df["X"].iloc[190] == pytest.approx(1.0, abs=1e-9)
    assert df["F"].iloc[190] == 0.0
    # back open: the positioner's E/P dead zone leaves X a hair above the stop
    assert df["X"].iloc[290] < 1e-3
    # f1 (clogging) at 0.75 limits the closing travel to 0.25 of the stroke
    df1 = simulate(u, {1: FaultSchedule(0.75, t_from=0)}, noise=False)
    assert df1["X"].max() == pytest.approx(0.25, abs=1e-9)


def test_friction_backlash_f4():
    # the positioner loop closes around the friction backlash: a moderate dead
    # band (f4 = 0.05 -> 6 % of the stroke) is compensated, a full-stroke one
    # (f4 = 1) is not
    n = 400
    t = np.arange(n)
    cv = 0.5 + 0.2 * np.sin(2 * np.pi * t / 100)
    u = pd.DataFrame({"CV": cv, "P1": 0.875, "P2": 0.65, "T1": 0.215})
    a = simulate(u, noise=False)
    b = simulate(u, {4: FaultSchedule(0.05, t_from=0)}, noise=False)
    c = simulate(u, {4: FaultSchedule(1.0, t_from=0)}, noise=False)
    err_a = (a["X"] - a["CV"]).loc[100:].abs().mean()
    assert err_a == pytest.approx(0.0104, abs=1e-3)
    assert (b["X"] - a["X"]).loc[100:].abs().mean() < 1e-4
    assert (c["X"] - c["CV"]).loc[100:].abs().mean() > 0.1


def test_noise_level_and_cv_noise_filtered():
    noisy = fault_free_record(600, random_state=5)
    clean = fault_free_record(600, noise=False)
    d = noisy - clean
    for c in ("P1", "P2", "T1"):
        assert d[c].std() == pytest.approx(NOISE_STD, rel=0.1)
    assert pytest.approx(1.414e-3, rel=1e-3) == NOISE_STD
    # CV noise entering the actuator is filtered by the set-point filter:
    # X' differs from the noise-free run by about the sensor noise only
    assert d["X"].loc[300:].std() < 2 * NOISE_STD
    assert (d["CV"] == 0).all()  # DGen records the undisturbed CV


def test_fast_km_lookup_equals_table_lookup():
    xs = np.r_[np.linspace(-1, 101, 20001), np.arange(0, 101, 1.0), 99.5]
    fast = [act._km_lut(x, act.KM_X, act.KM_Y) for x in xs]
    ref = [act._lut(x, act.KM_X, act.KM_Y) for x in xs]
    np.testing.assert_array_equal(fast, ref)
    assert act._lut(55.0, act.KM_X, act.KM_Y) == pytest.approx(0.6975)
