"""Tests of gmdh_sklearn.metrics.isolation_indices (DAMADICS / PICalc)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gmdh_sklearn.metrics import IsolationIndices, isolation_indices

N = 1500  # a Step-I abrupt scenario, fault at 900 s


def _abrupt(strength=0.5, t_from=900, n=N):
    fs = np.zeros(n)
    fs[t_from:] = strength
    return fs


def _sig(*ranges, n=N, value=1):
    out = np.zeros(n)
    for a, b in ranges:
        out[a:b] = value
    return out


# ---------------------------------------------------------------------------
# hand-built decision signals with known answers
# ---------------------------------------------------------------------------
def test_clean_isolation():
    dd = _sig((905, N))
    pid = _sig((960, N))
    ind = isolation_indices(dd, pid, _abrupt(), t_hor=1500)
    assert isinstance(ind, IsolationIndices)
    assert ind.detected and ind.isolated
    assert ind.t_it == 60.0
    assert ind.r_fi == 0.0
    assert ind.r_ti == pytest.approx(540 / 600)
    assert ind.r_mi == 0.0
    assert ind.fs_i == 0.5
    assert ind.dacc == 1.0


def test_not_detected_is_not_determinable_even_if_pid_is_high():
    # PID high during the fault but DD never rises in the fault zone
    ind = isolation_indices(np.zeros(N), _sig((950, N)), _abrupt(), t_hor=1500)
    assert not ind.detected and not ind.isolated
    assert ind.to_dict() == {
        "isolated": False,
        "t_it": -1.0,
        "r_fi": -1.0,
        "r_ti": -1.0,
        "r_mi": -1.0,
        "fs_i": -1.0,
        "dacc": -1.0,
        "detected": False,
    }


def test_pid_edge_before_the_detection_is_not_latched():
    # PID rises at 920 but the detection only at 950: the 920 edge is
    # outside the gate, PID never re-rises -> nothing latched
    dd = _sig((950, N))
    pid = _sig((920, N))
    ind = isolation_indices(dd, pid, _abrupt(), t_hor=1500)
    assert ind.detected and not ind.isolated
    assert (ind.t_it, ind.r_ti, ind.fs_i) == (-1.0, -1.0, -1.0)
    assert ind.dacc == 0.0


def test_last_rising_edge_and_wrong_final_diagnosis():
    dd = _sig((905, N))
    pid = _sig((910, 1000), (1100, 1400))  # drops before t_hor
    cid = _sig((1000, 1100), (1400, N))  # a wrong diagnosis instead
    ind = isolation_indices(dd, pid, _abrupt(), complementary=cid, t_hor=1500)
    assert ind.t_it == 200.0
    assert not ind.isolated and ind.dacc == 0.0
    assert ind.r_ti == pytest.approx(390 / 600)
    assert ind.r_mi == pytest.approx(200 / 1200)


def test_false_isolation_after_the_fault_ends_and_dacc_of_a_set():
    fs = np.zeros(N)
    fs[900:1200] = 1.0
    dd = _sig((905, 1300))
    pid = _sig((930, 1250))  # stays high 50 s after the fault ended
    n_ind = np.full(N, 3)
    ind = isolation_indices(dd, pid, fs, n_indicated=n_ind, t_hor=1500)
    assert ind.t_it == 30.0
    assert ind.r_fi == pytest.approx(50 / (600 + 300))
    assert ind.r_ti == pytest.approx(270 / 300)
    # PID low at the horizon: not isolated
    assert not ind.isolated and ind.dacc == 0.0
    pid[1250:] = 1
    ind = isolation_indices(dd, pid, fs, n_indicated=n_ind, t_hor=1500)
    assert ind.isolated and ind.dacc == pytest.approx(1 / 3)


def test_mismatch_counts_only_after_the_detection_and_inside_the_zone():
    dd = _sig((1000, N))
    cid = _sig((400, 500), (950, 1100), (1450, N), value=2)
    ind = isolation_indices(
        dd, _sig((1100, N)), _abrupt(), complementary=cid, t_hor=1450
    )
    # only 1000..1099 counts (the horizon cuts the last run), CID = 2
    assert ind.r_mi == pytest.approx(2 * 100 / (1450 - 300))


def test_non_unit_sampling():
    t = np.arange(0, 1500, 0.5)
    fs = (t >= 900).astype(float)
    ind = isolation_indices(t >= 905, t >= 930, fs, t, t_hor=1500)
    assert ind.t_it == 30.0 and ind.r_ti == pytest.approx(570 / 600)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"isolation": np.full(N, 2)}, "binary"),
        ({"complementary": -np.ones(N)}, "non-negative integer"),
        ({"n_indicated": np.full(N, 0.5)}, "non-negative integer"),
        ({"complementary": np.zeros(N - 1)}, "inconsistent numbers"),
        ({"t_hor": 100}, "empty"),
    ],
)
def test_isolation_indices_bad_input(kwargs, match):
    args = {
        "detection": np.zeros(N),
        "isolation": np.zeros(N),
        "fault_strength": _abrupt(),
        **kwargs,
    }
    with pytest.raises(ValueError, match=match):
        isolation_indices(**args)


# ---------------------------------------------------------------------------
# a sample-by-sample re-implementation (PICalc's loop) under hypothesis
# ---------------------------------------------------------------------------
def _picalc_loop(dd, pid, cid, n_ind, fs, t_on, t_hor):
    n = len(dd)
    t_from = t_to = None
    for k in range(n):
        if t_on <= k < t_hor and fs[k] != 0 and t_from is None:
            t_from = k
    if t_from is None:
        return None
    last_fault = max(k for k in range(n) if t_on <= k < t_hor and fs[k] != 0)
    if last_fault + 1 < min(n, t_hor):
        t_to = last_fault + 1
    t_dt = -1
    t_it = fs_i = -1
    first_pid = None
    det_on = False
    pid_fault = pid_free = mism = 0.0
    prev_dd = prev_pid = False
    last_pid = False
    for k in range(n):
        in_bz = t_on <= k < t_hor
        fault = in_bz and fs[k] != 0
        if dd[k] and not prev_dd and fault:
            t_dt = k - t_from
            det_on = True
        if det_on and pid[k] and not prev_pid and fault:
            t_it = k - t_from
            fs_i = fs[k]
            if first_pid is None:
                first_pid = k
        if in_bz and det_on:
            mism += cid[k]
        if in_bz and pid[k] and not fault:
            pid_free += 1
        if fault and pid[k] and first_pid is not None:
            pid_fault += 1
        if in_bz:
            last_pid = (pid[k], n_ind[k])
        prev_dd, prev_pid = dd[k], pid[k]
    if t_dt < 0:
        return (False, -1, -1, -1, -1, -1, -1)
    hor = min(n, t_hor)
    r_mi = mism / (hor - t_on)
    if t_it < 0:
        return (False, -1, -1, -1, r_mi, -1, 0.0)
    fi_den = (t_from - t_on) + (hor - t_to if t_to is not None else 0)
    ti_den = (t_to if t_to is not None else hor) - t_from
    r_fi = pid_free / fi_den if fi_den > 0 else -1
    r_ti = pid_fault / ti_den if ti_den > 0 else -1
    isolated = bool(last_pid[0])
    dacc = 1 / max(last_pid[1], 1) if isolated else 0.0
    return (isolated, t_it, r_fi, r_ti, r_mi, fs_i, dacc)


@given(
    dd=st.lists(st.booleans(), min_size=60, max_size=60),
    pid=st.lists(st.booleans(), min_size=60, max_size=60),
    cid=st.lists(st.integers(0, 3), min_size=60, max_size=60),
    n_ind=st.lists(st.integers(1, 4), min_size=60, max_size=60),
    start=st.integers(0, 59),
    stop=st.integers(1, 60),
    t_on=st.integers(0, 20),
    t_hor=st.integers(25, 70),
)
@settings(max_examples=300, deadline=None)
@pytest.mark.slow
def test_isolation_indices_match_picalc_loop(
    dd, pid, cid, n_ind, start, stop, t_on, t_hor
):
    dd, pid = np.array(dd), np.array(pid)
    cid, n_ind = np.array(cid), np.array(n_ind)
    fs = np.zeros(60)
    fs[start:stop] = 0.5
    ref = _picalc_loop(dd, pid, cid, n_ind, fs, t_on, t_hor)
    if ref is None:
        return
    ind = isolation_indices(
        dd, pid, fs, complementary=cid, n_indicated=n_ind, t_on=t_on, t_hor=t_hor
    )
    got = (ind.isolated, ind.t_it, ind.r_fi, ind.r_ti, ind.r_mi, ind.fs_i, ind.dacc)
    assert got[0] == ref[0]
    np.testing.assert_allclose(got[1:], ref[1:], atol=1e-12)
