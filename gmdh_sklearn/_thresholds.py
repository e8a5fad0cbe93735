"""Threshold calibration and alarm logic for residual-based fault detection.

Pure functions on arrays (no estimators): robust residual scales, the
split-conformal per-residual joint calibration and its block-maximum
variant, and the alarm filters (washout, persistence, hold) that
:class:`~gmdh_sklearn.FaultDetector` applies. The evaluation statistics
are objects of :mod:`gmdh_sklearn.evaluation`.

Throughout, ``segment`` is an integer array, one entry per sample, that
changes value at every restart of the time series (new experiment, a gap
left by removed faulty rows, a fold boundary). Samples of one segment are
contiguous and in time order.
"""

import math

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from ._segments import position_in_segment

#: 1 / Phi^{-1}(3/4): makes the MAD a consistent estimator of a Gaussian sigma.
MAD_TO_SIGMA = 1.482602218505602


def robust_scale(residuals, method="mad"):
    """Per-column scale of residuals.

    Parameters
    ----------
    residuals : ndarray of shape (n, n_outputs)
        Fault-free (out-of-fold) residuals.
    method : {"mad", "std"} or None
        ``"mad"``: 1.4826 * median absolute deviation from the median (robust
        to the occasional outlier in the calibration data); ``"std"``:
        sample standard deviation; ``None``: no scaling (all ones).

    Returns
    -------
    scale : ndarray of shape (n_outputs,)
        Strictly positive scales. A zero MAD (more than half the residuals
        equal, e.g. a quantised signal) falls back to the standard deviation,
        a zero standard deviation to ``sqrt(eps) * (1 + max|r|)``, so that
        dividing by the scale stays finite.
    """
    r = np.asarray(residuals, dtype=float)
    n_out = r.shape[1]
    if method is None:
        return np.ones(n_out)
    std = r.std(axis=0, ddof=1) if r.shape[0] > 1 else np.zeros(n_out)
    if method == "std":
        scale = std
    else:
        med = np.median(r, axis=0)
        scale = MAD_TO_SIGMA * np.median(np.abs(r - med), axis=0)
        scale = np.where(scale > 0, scale, std)
    floor = np.sqrt(np.finfo(float).eps) * (1.0 + np.max(np.abs(r), axis=0))
    return np.where(scale > floor, scale, floor)


def conformal_rank(n, alpha):
    """Finite-sample rank ``ceil((n + 1) (1 - alpha))`` of the split-conformal
    quantile: a new exchangeable score exceeds the ``k``-th smallest of ``n``
    calibration scores with probability at most ``alpha``.
    """
    # guard against 99.00000000001 -> 100 from binary rounding
    return math.ceil((n + 1) * (1.0 - alpha) - 1e-9)


def block_maxima(scores, segment, block_length):
    """Maxima of non-overlapping windows of ``block_length`` samples.

    Windows are laid from the start of each segment and never cross a
    segment boundary; the incomplete window at the end of a segment is
    discarded (its maximum is over fewer samples, which would bias the
    threshold down).

    Returns
    -------
    maxima : ndarray of shape (n_blocks,)
    """
    scores = np.asarray(scores, dtype=float)
    pos = position_in_segment(segment)
    _, inv = np.unique(segment, return_inverse=True)
    seg_len = np.bincount(inv)
    n_full = seg_len[inv] // block_length
    keep = pos // block_length < n_full
    if not keep.any():
        return np.zeros(0)
    block_key = segment[keep].astype(np.int64) * (pos.max() + 1) + (
        pos[keep] // block_length
    )
    starts = np.flatnonzero(np.r_[True, block_key[1:] != block_key[:-1]])
    return np.maximum.reduceat(scores[keep], starts)


def persistent_scores(scores, segment, *, washout=0, min_duration=1, hold=1):
    """Scores after washout suppression, the persistence filter and the hold.

    First the minimum of the scores over the last ``min_duration`` samples
    of the segment, with samples of the first ``washout`` of each segment
    set to 0 (0 while fewer than ``min_duration`` post-washout samples
    exist); then the maximum of that over the last ``hold`` samples of the
    segment. Hence, for a threshold >= 0, ``filtered > threshold`` exactly
    when, at some sample among the last ``hold``, the ``min_duration``
    samples up to it all exceeded the threshold outside the washout: an
    on-delay (persistence) and an off-delay (hold) alarm filter, expressed
    as a score.

    Parameters
    ----------
    scores : ndarray of shape (n,) or (n, m)
        Non-negative scores (columns filtered independently).
    segment : ndarray of int of shape (n,)
    washout : int
    min_duration : int
    hold : int

    Returns
    -------
    filtered : ndarray of the shape of ``scores``
    """
    s = np.array(scores, dtype=float)  # copy: never modify the caller's array
    pos = position_in_segment(segment)
    s[pos < washout] = 0.0
    if min_duration > 1:
        s = minimum_filter1d(
            s,
            size=min_duration,
            axis=0,
            mode="constant",
            cval=0.0,
            origin=(min_duration - 1) // 2,
        )
        # the window must not reach into the previous segment
        s[pos < min_duration - 1] = 0.0
    if hold > 1 and s.shape[0]:
        cuts = np.flatnonzero(np.diff(segment)) + 1
        # causal window [k - hold + 1, k], per segment: no alarm is held
        # across a restart
        parts = [
            maximum_filter1d(
                part, hold, axis=0, mode="constant", cval=0.0, origin=(hold - 1) // 2
            )
            for part in np.split(s, cuts)
        ]
        s = np.concatenate(parts)
    return s


def _ranks(values):
    """1-based ranks of ``values`` (ties get the largest rank of the tie)."""
    srt = np.sort(values)
    return np.searchsorted(srt, values, side="right"), srt


def calibrate_joint(
    stats, segment, *, false_alarm_rate, method="quantile", block_length=100
):
    """Per-residual thresholds with a joint false-alarm rate.

    Each residual's filtered statistic is mapped to its empirical rank among
    its own calibration values (a per-residual probability-integral
    transform), the detector's score is the largest of those ranks over the
    residuals, and the split-conformal rank ``k = ceil((n + 1)(1 - alpha))``
    is taken of that maximum. Residual ``j``'s threshold is its own value
    at the resulting common rank ``r*``: a calibration unit raises an
    alarm (some residual above its threshold) exactly when its maximum rank
    exceeds ``r*``, so at most ``n - k`` of the ``n`` units alarm, and no
    residual's tail sets another residual's band.

    Parameters
    ----------
    stats : ndarray of shape (n, m)
        Out-of-fold statistics *as they alarm* (after the evaluation,
        persistence and hold filters), per residual.
    segment : ndarray of int of shape (n,)
    false_alarm_rate : float in (0, 0.5)
        ``alpha``: per sample (``"quantile"``) or per window of
        ``block_length`` samples (``"block_max"``).
    method : {"quantile", "block_max"}
    block_length : int

    Returns
    -------
    thresholds : ndarray of shape (m,)
        Alarm when a residual's statistic is strictly greater.
    info : dict
        ``method``, ``n_scores`` (samples or windows), ``rank`` (conformal
        rank ``k``), ``common_rank`` (``r*``, per-residual rank of every
        threshold), ``false_alarm_rate``, ``block_length``, ``exact``
        (``False`` when ``k > n_scores``: too few units for the rate, the
        largest value of each residual is used and the caller must warn).
    """
    stats = np.asarray(stats, dtype=float)
    if stats.ndim == 1:
        stats = stats[:, None]
    m = stats.shape[1]
    if method == "block_max":
        values = np.column_stack(
            [block_maxima(stats[:, j], segment, block_length) for j in range(m)]
        ) if stats.shape[0] else np.zeros((0, m))
    else:
        values = stats
    n = values.shape[0]
    info = {
        "method": method,
        "n_scores": int(n),
        "false_alarm_rate": float(false_alarm_rate),
        "block_length": int(block_length) if method == "block_max" else None,
    }
    if n == 0:
        info.update(rank=0, common_rank=0, exact=False)
        return np.full(m, np.nan), info
    ranks, sorted_vals = [], []
    for j in range(m):
        r, s = _ranks(values[:, j])
        ranks.append(r)
        sorted_vals.append(s)
    joint = np.max(np.column_stack(ranks), axis=1)
    k = conformal_rank(n, false_alarm_rate)
    exact = k <= n
    k_used = min(max(k, 1), n)
    common = int(np.partition(joint, k_used - 1)[k_used - 1])
    thresholds = np.array([s[common - 1] for s in sorted_vals])
    info.update(rank=int(k), common_rank=common, exact=bool(exact))
    return thresholds, info
