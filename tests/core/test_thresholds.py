"""Tests of the threshold-calibration and alarm kernels (gmdh_sklearn._thresholds)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from gmdh_sklearn._segments import position_in_segment, segment_ids
from gmdh_sklearn._thresholds import (
    MAD_TO_SIGMA,
    block_maxima,
    calibrate_joint,
    conformal_rank,
    persistent_scores,
    robust_scale,
)


def test_segment_ids_gaps_and_groups():
    pos = np.array([0, 1, 2, 5, 6, 7, 8, 9])
    grp = np.array([0, 0, 0, 0, 0, 1, 1, 1])
    assert_array_equal(segment_ids(pos), [0, 0, 0, 1, 1, 1, 1, 1])
    assert_array_equal(segment_ids(pos, grp), [0, 0, 0, 1, 1, 2, 2, 2])
    assert_array_equal(segment_ids(groups=np.array(list("aabba"))), [0, 0, 1, 1, 2])
    assert_array_equal(segment_ids(n_samples=3), [0, 0, 0])
    assert segment_ids(np.zeros(0, dtype=int)).shape == (0,)


def test_position_in_segment():
    seg = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2])
    assert_array_equal(position_in_segment(seg), [0, 1, 2, 0, 1, 0, 1, 2, 3])


def test_robust_scale_known_values():
    r = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0], [100.0, 0.0]])
    # median 3, |r - 3| = 2 1 0 1 97 -> MAD 1
    scale = robust_scale(r, "mad")
    assert scale[0] == pytest.approx(MAD_TO_SIGMA)
    # all-zero column: floored, strictly positive, tiny
    assert 0 < scale[1] < 1e-6
    assert_allclose(robust_scale(r, "std")[0], np.std(r[:, 0], ddof=1))
    assert_array_equal(robust_scale(r, None), [1.0, 1.0])


def test_robust_scale_consistent_for_gaussian_and_mad_fallback():
    rng = np.random.default_rng(0)
    r = 0.3 * rng.normal(size=(20000, 1))
    assert robust_scale(r, "mad")[0] == pytest.approx(0.3, rel=0.03)
    # more than half identical -> MAD 0 -> standard deviation
    q = np.r_[np.zeros(60), rng.normal(size=40)][:, None]
    assert_allclose(robust_scale(q, "mad"), np.std(q, ddof=1))


@pytest.mark.parametrize(
    ("n", "alpha", "rank"),
    [(99, 0.01, 99), (100, 0.01, 100), (199, 0.01, 198), (9, 0.1, 9), (19, 0.05, 19)],
)
def test_conformal_rank(n, alpha, rank):
    assert conformal_rank(n, alpha) == rank


def test_calibrate_quantile_known_answer():
    rng = np.random.default_rng(1)
    scores = rng.permutation(np.arange(1.0, 101.0))
    seg = np.zeros(100, dtype=int)
    thr, info = calibrate_joint(scores, seg, false_alarm_rate=0.1)
    # one residual: k = ceil(101 * 0.9) = 91 -> the 91st smallest score
    assert thr[0] == 91.0
    assert info["rank"] == 91 and info["n_scores"] == 100 and info["exact"]
    # too few scores for the rank: largest score, flagged
    thr, info = calibrate_joint(scores[:50], seg[:50], false_alarm_rate=0.01)
    assert thr[0] == scores[:50].max() and not info["exact"]


def test_calibrate_block_max_known_answer():
    # 2 segments of 25 samples, block_length 10 -> 2 + 2 full blocks
    scores = np.arange(50.0)
    seg = np.r_[np.zeros(25, int), np.ones(25, int)]
    assert_array_equal(block_maxima(scores, seg, 10), [9, 19, 34, 44])
    thr, info = calibrate_joint(
        scores, seg, false_alarm_rate=0.2, method="block_max", block_length=10
    )
    # rank ceil(5 * 0.8) = 4 of the 4 maxima
    assert thr[0] == 44 and info["n_scores"] == 4 and info["exact"]
    assert info["block_length"] == 10
    thr, info = calibrate_joint(
        scores, seg, false_alarm_rate=0.2, method="block_max", block_length=30
    )
    assert info["n_scores"] == 0 and np.isnan(thr[0])


def test_quantile_coverage_is_finite_sample_exact():
    # exchangeable scores: P(new > threshold) = 1 - k / (n + 1) <= alpha
    rng = np.random.default_rng(2)
    n, alpha, reps = 49, 0.1, 4000
    cal = rng.normal(size=(reps, n))
    new = rng.normal(size=reps)
    k = conformal_rank(n, alpha)
    thr = np.sort(cal, axis=1)[:, k - 1]
    rate = np.mean(new > thr)
    expected = 1 - k / (n + 1)  # 0.1 exactly here
    assert expected <= alpha
    assert abs(rate - expected) < 4 * np.sqrt(expected * (1 - expected) / reps)


def _persistent_reference(s, seg, washout, d, hold=1):
    out = np.zeros_like(s)
    pos = position_in_segment(seg)
    for k in range(len(s)):
        if pos[k] < washout + d - 1:
            continue
        out[k] = s[k - d + 1 : k + 1].min()
    held = out.copy()
    for k in range(len(s)):
        held[k] = out[k - min(hold - 1, pos[k]) : k + 1].max()
    return held


def test_persistent_scores_known_answer():
    s = np.array([5.0, 1, 7, 8, 9, 2, 6, 6, 6, 6])
    seg = np.zeros(10, dtype=int)
    assert_array_equal(persistent_scores(s, seg), s)
    assert_array_equal(
        persistent_scores(s, seg, min_duration=3), [0, 0, 1, 1, 7, 2, 2, 2, 6, 6]
    )
    assert_array_equal(
        persistent_scores(s, seg, washout=2, min_duration=2),
        [0, 0, 0, 7, 8, 2, 2, 6, 6, 6],
    )
    # input untouched
    assert s[0] == 5.0


@settings(max_examples=40, deadline=None)
@given(
    data=st.lists(st.floats(0, 10), min_size=1, max_size=60),
    cuts=st.lists(st.integers(0, 59), max_size=4),
    washout=st.integers(0, 5),
    d=st.integers(1, 7),
    hold=st.integers(1, 6),
)
def test_persistent_scores_matches_reference(data, cuts, washout, d, hold):
    s = np.asarray(data)
    seg = np.zeros(len(s), dtype=int)
    for c in cuts:
        seg[c % len(s) :] += 1
    seg = segment_ids(groups=seg)
    kw = {"washout": washout, "min_duration": d, "hold": hold}
    got = persistent_scores(s, seg, **kw)
    assert_array_equal(got, _persistent_reference(s, seg, washout, d, hold))
    # 2-D: columns filtered independently
    both = persistent_scores(np.c_[s, 2 * s], seg, **kw)
    assert_array_equal(both[:, 1], 2 * got)


def test_hold_known_answer_and_segments():
    s = np.array([0.0, 5, 0, 0, 0, 0, 0, 0, 3])
    seg = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1])
    one = np.zeros(9, int)
    assert_array_equal(persistent_scores(s, one, hold=3), [0, 5, 5, 5, 0, 0, 0, 0, 3])
    assert_array_equal(persistent_scores(s, one, hold=7), [0, 5, 5, 5, 5, 5, 5, 5, 3])
    # the hold stops at the restart
    assert_array_equal(persistent_scores(s, seg, hold=7), [0, 5, 5, 5, 5, 5, 0, 0, 3])
