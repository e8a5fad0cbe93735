"""Tests of gmdh_sklearn.metrics: DAMADICS/PICalc indices, event detection, scorer."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal
from sklearn.base import BaseEstimator

from gmdh_sklearn.metrics import (
    DetectionIndices,
    detection_indices,
    event_detection,
    make_detection_scorer,
)

N = 1500  # a Step-I abrupt scenario: 0..1499 s at 1 Hz, fault at 900 s


def _abrupt(strength=0.5, t_from=900, n=N):
    fs = np.zeros(n)
    fs[t_from:] = strength
    return fs


def _dd(*ranges, n=N):
    dd = np.zeros(n, dtype=bool)
    for a, b in ranges:
        dd[a:b] = True
    return dd


# ---------------------------------------------------------------------------
# detection_indices: hand-built decisions with known answers
# ---------------------------------------------------------------------------
def test_clean_detection():
    ind = detection_indices(_dd((905, N)), _abrupt(), t_on=300, t_hor=1500)
    assert isinstance(ind, DetectionIndices)
    assert ind.detected
    assert ind.t_dt == 5.0
    assert ind.r_fd == 0.0
    assert ind.r_td == pytest.approx(595 / 600)
    assert ind.fs_d == 0.5
    assert ind.t_from == 900.0 and math.isnan(ind.t_to)
    assert ind.t_on == 300.0 and ind.t_hor == 1500.0


def test_false_alarms_before_fault_and_in_setup_zone():
    # 50 s of alarm in the set-up zone (ignored), 10 s inside [t_on, t_from)
    dd = _dd((100, 150), (400, 410), (930, N))
    ind = detection_indices(dd, _abrupt(), t_on=300, t_hor=1500)
    assert ind.r_fd == pytest.approx(10 / 600)
    assert ind.r_fd_raw == pytest.approx(10 / 600)
    assert ind.t_dt == 30.0


def test_last_rising_edge_is_the_detection_time():
    dd = _dd((910, 920), (950, N))
    ind = detection_indices(dd, _abrupt(), t_on=300, t_hor=1500)
    assert ind.t_dt == 50.0
    # r_td counts from the first latched edge (910): 10 + 550 s
    assert ind.r_td == pytest.approx(560 / 600)


def test_edge_on_first_fault_sample():
    ind = detection_indices(_dd((900, N)), _abrupt(0.75), t_on=300, t_hor=1500)
    assert ind.detected and ind.t_dt == 0.0
    assert ind.r_td == 1.0 and ind.fs_d == 0.75


def test_alarm_already_high_at_t_from_is_not_determinable():
    dd = _dd((850, N))
    ind = detection_indices(dd, _abrupt(), t_on=300, t_hor=1500)
    assert not ind.detected
    assert (ind.t_dt, ind.r_fd, ind.r_td, ind.fs_d) == (-1.0, -1.0, -1.0, -1.0)
    # ungated rates still tell what happened
    assert ind.r_fd_raw == pytest.approx(50 / 600)
    assert ind.r_td_raw == 1.0


def test_alarm_high_at_t_from_then_re_rises():
    dd = _dd((850, 920), (930, N))
    ind = detection_indices(dd, _abrupt(), t_on=300, t_hor=1500)
    assert ind.t_dt == 30.0
    # DD high 900..919 came before any latched edge: not counted in r_td
    assert ind.r_td == pytest.approx(570 / 600)
    assert ind.r_fd == pytest.approx(50 / 600)


def test_no_detection():
    ind = detection_indices(np.zeros(N), _abrupt(), t_on=300, t_hor=1500)
    assert not ind.detected
    assert (ind.t_dt, ind.r_fd, ind.r_td, ind.fs_d) == (-1.0, -1.0, -1.0, -1.0)
    assert ind.r_fd_raw == 0.0 and ind.r_td_raw == 0.0


def test_fault_free_record():
    dd = _dd((500, 512))
    ind = detection_indices(dd, np.zeros(N), t_on=300, t_hor=1500)
    assert math.isnan(ind.t_from) and math.isnan(ind.r_td_raw)
    assert ind.t_dt == -1.0 and ind.r_fd == -1.0
    assert ind.r_fd_raw == pytest.approx(12 / 1200)


def test_fault_that_ends_inside_the_zone():
    fs = np.zeros(N)
    fs[900:1200] = 1.0
    dd = _dd((1000, 1100), (1300, 1310))  # the edge at 1300 is fault-free
    ind = detection_indices(dd, fs, t_on=300, t_hor=1500)
    assert ind.t_to == 1200.0
    assert ind.t_dt == 100.0
    assert ind.r_fd == pytest.approx(10 / (600 + 300))
    assert ind.r_td == pytest.approx(100 / 300)


def test_edges_outside_the_zone_are_ignored():
    fs = _abrupt()
    # edge after the horizon and in the set-up zone: nothing latched
    dd = _dd((50, 60), (1450, N))
    ind = detection_indices(dd, fs, t_on=300, t_hor=1400)
    assert not ind.detected
    ind = detection_indices(dd, fs, t_on=300, t_hor=1500)
    assert ind.t_dt == 550.0


def test_fault_started_before_t_on_measures_t_from_inside_zone():
    fs = np.zeros(N)
    fs[100:] = 1.0
    ind = detection_indices(_dd((310, N)), fs, t_on=300, t_hor=1500)
    assert ind.t_from == 300.0 and ind.t_dt == 10.0
    # no fault-free time in the zone: r_fd not determinable
    assert ind.r_fd == -1.0 and math.isnan(ind.r_fd_raw)


def test_incipient_ramp_sensitivity_and_signed_strength():
    t = np.arange(2400.0)
    fs = -np.clip((t - 900) / 900, 0, 1) * (t >= 900)
    dd = t >= 1350
    ind = detection_indices(dd, fs, t_on=300, t_hor=2400)
    # fs is exactly 0 at t=900 (ramp start): the measured fault zone starts
    # at 901, and t_dt is counted from there
    assert ind.t_from == 901.0
    assert ind.t_dt == 449.0
    assert ind.fs_d == pytest.approx(-0.5)


def test_non_unit_sampling_and_default_horizon():
    t = np.arange(0, 1500, 0.5)
    fs = (t >= 900).astype(float)
    dd = t >= 910
    ind = detection_indices(dd, fs, t, t_on=300)
    assert ind.t_hor == 1500.0  # end of data (last sample + one step)
    assert ind.t_dt == 10.0
    assert ind.r_td == pytest.approx(590 / 600)
    # a horizon beyond the data is clipped
    assert detection_indices(dd, fs, t, t_on=300, t_hor=1e6).t_hor == 1500.0


def test_to_dict_is_one_table_row():
    row = detection_indices(_dd((905, N)), _abrupt()).to_dict()
    assert set(row) >= {"t_dt", "r_fd", "r_td", "fs_d", "detected"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"decision": -np.ones(N)}, "predict\\(X\\) == -1"),
        ({"decision": np.full(N, 2)}, "binary"),
        ({"decision": np.zeros(N - 1)}, "inconsistent numbers"),
        ({"fault_strength": np.full(N, np.nan)}, "NaN"),
        ({"t": np.zeros(N)}, "strictly increasing"),
        ({"t_hor": 200}, "empty"),
    ],
)
def test_detection_indices_bad_input(kwargs, match):
    args = {"decision": np.zeros(N), "fault_strength": _abrupt(), **kwargs}
    with pytest.raises(ValueError, match=match):
        detection_indices(**args)


# ---------------------------------------------------------------------------
# detection_indices against a sample-by-sample re-implementation of PICalc
# ---------------------------------------------------------------------------
def _picalc_loop(dd, fs, t_on, t_hor):
    """Straightforward per-sample PICalc emulation (1 Hz, t = 0, 1, ...)."""
    n = len(dd)
    t_hor = min(t_hor, n)
    t_dt = fs_d = -1.0
    t_from = None
    last_fall = last_fault = -1
    prev_dd = prev_fault = latched = False
    fd_int = td_int = 0.0
    for k in range(n):
        in_bz = t_on <= k < t_hor
        fault = in_bz and fs[k] != 0
        if fault:
            last_fault = k
            if t_from is None:
                t_from = float(k)
        if in_bz and prev_fault and not fault:
            last_fall = k
        if fault and dd[k] and not prev_dd:
            t_dt, fs_d, latched = k - t_from, fs[k], True
        if in_bz and not fault and dd[k]:
            fd_int += 1
        if fault and latched and dd[k]:
            td_int += 1
        prev_dd, prev_fault = bool(dd[k]), fault
    t_to = float(last_fall) if last_fall > last_fault else None
    if not latched:
        return -1.0, -1.0, -1.0, -1.0
    fd_den = (t_from - t_on) + (t_hor - t_to if t_to is not None else 0)
    td_den = (t_to if t_to is not None else t_hor) - t_from
    r_fd = fd_int / fd_den if fd_den > 0 else -1.0
    r_td = td_int / td_den if td_den > 0 else -1.0
    return t_dt, r_fd, r_td, fs_d


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(20, 120),
    dd_bits=st.lists(st.booleans(), min_size=120, max_size=120),
    fault_start=st.integers(0, 119),
    fault_len=st.integers(0, 119),
    strength=st.sampled_from([0.25, -0.5, 1.0]),
    t_on=st.integers(0, 30),
    t_hor=st.integers(31, 150),
    run=st.integers(1, 8),
    carry=st.integers(0, 6),
)
@pytest.mark.slow
def test_detection_indices_match_picalc_loop(
    n, dd_bits, fault_start, fault_len, strength, t_on, t_hor, run, carry
):
    # runs of equal bits make edges rarer and more realistic
    dd = np.repeat(np.asarray(dd_bits), run)[:n]
    if dd.size < n:
        dd = np.r_[dd, np.zeros(n - dd.size, dtype=bool)]
    # an alarm carried over the fault start (no edge there)
    dd[max(fault_start - carry, 0) : fault_start + carry] = True
    fs = np.zeros(n)
    fs[fault_start : fault_start + fault_len] = strength
    ind = detection_indices(dd, fs, t_on=t_on, t_hor=t_hor) if t_on < n else None
    if ind is None:
        return
    ref = _picalc_loop(dd, fs, t_on, t_hor)
    assert (ind.t_dt, ind.fs_d) == pytest.approx(ref[::3])
    assert ind.r_fd == pytest.approx(ref[1])
    assert ind.r_td == pytest.approx(ref[2])
    for rate in (ind.r_fd, ind.r_td):
        assert rate == -1.0 or 0.0 <= rate <= 1.0
    assert ind.detected == (ind.t_dt >= 0)


# ---------------------------------------------------------------------------
# event detection
# ---------------------------------------------------------------------------
def test_event_detection_known_answer():
    y = np.r_[np.zeros(50), np.ones(20), np.zeros(50), np.ones(20)]
    alarm = np.zeros(140, dtype=bool)
    alarm[10:12] = True  # false alarm
    alarm[55:70] = True  # event 1 detected after 5 samples
    alarm[135:140] = True  # event 2 only after 15 samples
    res = event_detection(y, alarm, tolerance=10)
    assert (res.n_events, res.n_detected) == (2, 1)
    assert_array_equal(res.delays, [5, -1])
    # late alarm of event 2 is not a false alarm (it is inside the event)
    assert (res.n_alarm_runs, res.n_false_alarm_runs) == (3, 1)
    assert res.recall == 0.5 and res.precision == pytest.approx(2 / 3)
    assert res.f1 == pytest.approx(2 * 0.5 * (2 / 3) / (0.5 + 2 / 3))
    assert res.false_alarm_rate == pytest.approx(2 / 100)
    assert res.mean_delay == 5.0
    # without tolerance: anything during the event counts
    res = event_detection(y, alarm)
    assert_array_equal(res.delays, [5, 15])
    assert res.recall == 1.0


def test_event_detection_window_past_event_end_and_alarm_before_start():
    y = np.r_[np.zeros(10), np.ones(3), np.zeros(20)]
    alarm = np.zeros(33, dtype=bool)
    alarm[15:17] = True  # after the 3-sample event, within tolerance 6
    res = event_detection(y, alarm, tolerance=6)
    assert res.n_detected == 1 and res.delays[0] == 5 and res.precision == 1.0
    assert event_detection(y, alarm, tolerance=4).n_detected == 0
    # an alarm already on at the event start detects it with delay 0
    alarm = np.zeros(33, dtype=bool)
    alarm[8:11] = True
    res = event_detection(y, alarm, tolerance=0)
    assert res.delays[0] == 0 and res.n_false_alarm_runs == 0


def test_event_detection_groups_split_events_and_runs():
    y = np.ones(20)
    alarm = np.zeros(20, dtype=bool)
    alarm[2] = True
    groups = np.r_[np.zeros(10), np.ones(10)]
    res = event_detection(y, alarm, groups=groups)
    assert res.n_events == 2 and res.n_detected == 1
    assert_array_equal(res.event_starts, [0, 10])
    assert_array_equal(res.event_ends, [9, 19])
    # tolerance window clipped at the group end
    res = event_detection(np.r_[np.zeros(8), np.ones(2), np.zeros(10)],
                          np.r_[np.zeros(10), np.ones(10)], tolerance=5,
                          groups=groups)
    assert res.n_detected == 0 and res.n_false_alarm_runs == 1


def test_event_detection_zero_division_and_perfect():
    res = event_detection(np.zeros(10), np.zeros(10))
    assert res.precision == 0.0 and res.recall == 0.0 and res.f1 == 0.0
    res = event_detection(np.zeros(10), np.zeros(10), zero_division=1.0)
    assert res.precision == 1.0 and res.recall == 1.0
    y = np.r_[np.zeros(5), 0.3 * np.ones(5), np.zeros(5)]
    res = event_detection(y, y != 0, tolerance=0)
    assert (res.precision, res.recall, res.f1, res.false_alarm_rate) == (1, 1, 1, 0)


def test_event_detection_bad_input():
    with pytest.raises(ValueError, match="predict"):
        event_detection(np.zeros(5), [1, -1, 1, 1, 1])
    with pytest.raises(ValueError, match="inconsistent"):
        event_detection(np.zeros(5), np.zeros(4))
    with pytest.raises(ValueError, match="tolerance"):
        event_detection(np.zeros(5), np.zeros(5), tolerance=-1)


def _event_reference(y, alarm, tol):
    n = len(y)
    events, k = [], 0
    while k < n:
        if y[k] != 0:
            s = k
            while k + 1 < n and y[k + 1] != 0:
                k += 1
            events.append((s, k))
        k += 1
    delays, covered = [], np.zeros(n, bool)
    for s, e in events:
        w = e if tol is None else min(s + tol, n - 1)
        hits = [i for i in range(s, w + 1) if alarm[i]]
        delays.append(hits[0] - s if hits else -1)
        covered[s : max(e, w) + 1] = True
    runs, k = [], 0
    while k < n:
        if alarm[k]:
            s = k
            while k + 1 < n and alarm[k + 1]:
                k += 1
            runs.append(covered[s : k + 1].any())
        k += 1
    return delays, runs


@settings(max_examples=60, deadline=None)
@given(
    y_bits=st.lists(st.booleans(), min_size=1, max_size=80),
    a_bits=st.lists(st.booleans(), min_size=80, max_size=80),
    tol=st.one_of(st.none(), st.integers(0, 10)),
)
def test_event_detection_matches_reference(y_bits, a_bits, tol):
    y = np.asarray(y_bits, dtype=float)
    alarm = np.asarray(a_bits[: len(y)])
    res = event_detection(y, alarm, tolerance=tol)
    delays, runs = _event_reference(y, alarm, tol)
    assert res.delays.tolist() == delays
    assert res.n_alarm_runs == len(runs)
    assert res.n_false_alarm_runs == runs.count(False)
    for v in (res.precision, res.recall, res.f1, res.false_alarm_rate):
        assert 0.0 <= v <= 1.0


# ---------------------------------------------------------------------------
# scorer
# ---------------------------------------------------------------------------
class _FixedAlarms(BaseEstimator):
    """Returns preset -1/+1 labels (stands in for a fitted detector)."""

    def __init__(self, labels=None):
        self.labels = labels

    def fit(self, X, y=None):
        return self

    def predict(self, X):
        return np.asarray(self.labels)


def test_make_detection_scorer():
    y = np.r_[np.zeros(50), np.ones(20), np.zeros(30)]
    labels = np.ones(100, dtype=int)
    labels[60:70] = -1  # detection after 10 samples
    labels[20] = -1  # one false alarm sample
    est = _FixedAlarms(labels)
    X = np.zeros((100, 2))
    assert make_detection_scorer("recall", tolerance=10)(est, X, y) == 1.0
    assert make_detection_scorer("recall", tolerance=9)(est, X, y) == 0.0
    assert make_detection_scorer("precision")(est, X, y) == 0.5
    assert make_detection_scorer()(est, X, y) == pytest.approx(2 / 3)
    far = make_detection_scorer("neg_false_alarm_rate")(est, X, y)
    assert far == pytest.approx(-1 / 80)
    with pytest.raises(ValueError, match="metric"):
        make_detection_scorer("accuracy")
    with pytest.raises(ValueError, match="-1 \\(alarm\\)"):
        make_detection_scorer()(_FixedAlarms(np.zeros(100)), X, y)
