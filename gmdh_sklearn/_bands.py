"""Adaptive residual bands: a model of each residual's local scale.

A residual generator's error is not the same everywhere: it is largest in
the transients and in the corners of the operating range, smallest in the
steady parts. A constant band is set by the worst phase. Here the local
scale of residual ``j`` at sample ``k`` is predicted from what the model
sees (its inputs, their recent change and its own prediction, now and
over the last tens of seconds), never from the measured output itself (a
fault there would widen its own band), by a gradient-boosted regressor of
the log of the smoothed residual magnitude.
The detector divides the residual by that scale before its usual
calibration; cross-fitting keeps the normalised out-of-fold residuals
honest (each fold's scale comes from a model fitted on the other folds).
"""

import numpy as np
from scipy.ndimage import uniform_filter1d
from threadpoolctl import threadpool_limits

from ._segments import position_in_segment
from ._thresholds import causal_ewma

#: Half-width (samples) of the centred window that smooths the target (a
#: 5-sample moving RMS: the scale changes within a few seconds after a
#: set-point step; 11 samples blurred it and widened the band there).
_SMOOTH = 2
#: Effective windows (samples) of the causal exponential means of the
#: features' recent history: a model error after a set-point change lasts
#: for tens of seconds (the actuator's and the model's own transients), which
#: the change of the inputs at one sample does not show.
_HISTORY = (10, 60)
#: Lower bound of the local scale, relative to the residual's global scale:
#: a band never shrinks below a fifth of the constant one.
_FLOOR = 0.2


def _change(x, start):
    """``|x(k) - x(k-1)|``, 0 at every segment start."""
    d = np.zeros_like(x)
    if x.shape[0] > 1:
        d[1:] = np.abs(np.diff(x, axis=0))
    d[start] = 0.0
    return d


def scale_features(U, prediction, segment):
    """Features of the local-scale model: inputs, their change, the prediction.

    Parameters
    ----------
    U : ndarray of shape (n, p)
        The residual's model inputs.
    prediction : ndarray of shape (n,)
        The model's output (measured output minus residual).
    segment : ndarray of int of shape (n,)

    Returns
    -------
    features : ndarray of shape (n, 4 p + 4)
        ``U``, ``|U(k) - U(k-1)|`` (0 at a segment start), the prediction,
        the causal exponential means of ``|U(k) - U(k-1)|`` over the windows
        :data:`_HISTORY`, ``|p(k) - p(k-1)|`` of the prediction ``p`` and
        its mean over the shorter window, and ``mean(p) - p`` over 30
        samples (how far the prediction has moved lately). All causal: the
        band at sample ``k`` uses nothing after ``k``.
    """
    U = np.asarray(U, dtype=float)
    pred = np.asarray(prediction, dtype=float)
    segment = np.asarray(segment)
    start = position_in_segment(segment) == 0
    dU = _change(U, start)
    dp = _change(pred, start)
    short, long = _HISTORY
    return np.column_stack([
        U,
        dU,
        pred,
        causal_ewma(dU, segment, short),
        causal_ewma(dU, segment, long),
        dp,
        causal_ewma(dp, segment, short),
        causal_ewma(pred, segment, 30) - pred,
    ])


def log_local_scale(resid, segment):
    """Target: log of the centred moving RMS of a residual, per segment."""
    r2 = np.asarray(resid, dtype=float) ** 2
    out = np.empty_like(r2)
    cuts = np.flatnonzero(np.diff(segment)) + 1
    start = 0
    for part in np.split(r2, cuts):
        stop = start + part.shape[0]
        out[start:stop] = uniform_filter1d(part, 2 * _SMOOTH + 1, mode="nearest")
        start = stop
    # the running sum of uniform_filter1d leaves rounding residue of a large
    # spike (a model failing on one record) that can be slightly negative
    return 0.5 * np.log(np.maximum(out, 0.0) + np.finfo(float).tiny)


def _model(random_state=0):
    from sklearn.ensemble import HistGradientBoostingRegressor

    # no early stopping: its random validation split of autocorrelated rows
    # stops at a different iteration for another row order (the fitted band
    # then depended on the order of the folds)
    return HistGradientBoostingRegressor(
        max_iter=100, max_leaf_nodes=15, learning_rate=0.1, early_stopping=False,
        random_state=random_state,
    )


def fit_scale_model(features, resid, segment, scale):
    """Fit the local-scale model of one residual (rows already selected)."""
    model = _model()
    # one thread: these small fits run inside joblib workers and next to the
    # residual generators; OpenMP threads on top of them only contend
    with threadpool_limits(limits=1, user_api="openmp"):
        model.fit(features, log_local_scale(resid, segment) - np.log(scale))
    return model


def relative_scale(model, features):
    """Predicted local scale relative to the global one, floored."""
    with threadpool_limits(limits=1, user_api="openmp"):
        pred = model.predict(features)
    return np.maximum(np.exp(pred), _FLOOR)
