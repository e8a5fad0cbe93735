"""Band models: how wide each residual's band is at each sample.

A band model predicts the *relative local scale* of one residual (1 = the
residual's global scale); the detector divides the normalised residual by
it before the statistic, and the band in the residual's unit is the
threshold times the scale times that local scale.

* :class:`ConstantBand`: local scale 1 everywhere, one band per residual.
* :class:`AdaptiveBand`: a regressor of the log of the residual's smoothed
  magnitude on what the model sees (its inputs, their recent change and its
  own prediction, now and over the last tens of samples), never on the
  measured output itself (a fault there would widen its own band). A
  residual generator's error is largest in transients and in the corners of
  the operating range; a constant band is set by the worst phase.

Both have a batch form (``features`` then ``relative_scale``, causal: the
band at sample ``k`` uses nothing after ``k``) and an ``update(U,
prediction)`` that carries the features' state between calls of one running
record and gives the batch numbers whatever the block sizes (exactly with
the default trees, see :meth:`AdaptiveBand.update`).
"""

import itertools
from typing import ClassVar

import numpy as np
from scipy.ndimage import uniform_filter1d
from sklearn.base import BaseEstimator, clone
from sklearn.utils._param_validation import HasMethods
from sklearn.utils.validation import check_is_fitted
from threadpoolctl import threadpool_limits

from .._tree_eval import compile_trees
from .statistics import _Stateful, ewma_weight

__all__ = ["AdaptiveBand", "AdaptiveCenter", "ConstantBand"]

#: Half-width (samples) of the centred window that smooths the target (a
#: 5-sample moving RMS: the scale changes within a few samples after a
#: set-point step, a wider window blurs it and widens the band there).
_SMOOTH = 2
#: Effective windows (samples) of the causal exponential means of the
#: features' recent history: a model error after a set-point change lasts
#: for tens of samples (the plant's and the model's own transients), which
#: the change of the inputs at one sample does not show.
_HISTORY = (10, 60)
#: Effective window of the prediction's mean (how far it moved lately).
_DRIFT_WINDOW = 30
#: Lower bound of the local scale, relative to the residual's global scale:
#: a band never shrinks below a fifth of the constant one.
_FLOOR = 0.2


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
        its mean over the shorter window, and ``mean(p) - p`` over
        :data:`_DRIFT_WINDOW` samples. All causal, each segment from rest
        (the means' recursions are ``scipy.signal.lfilter``'s, operation for
        operation: one compiled pass per segment, :func:`_band_rows`).
    """
    U = np.ascontiguousarray(U, dtype=float)
    pred = np.ascontiguousarray(prediction, dtype=float)
    segment = np.asarray(segment)
    n, p = U.shape
    F = np.empty((n, 4 * p + 4))
    cuts = np.r_[0, np.flatnonzero(segment[1:] != segment[:-1]) + 1, n]
    short, long = _HISTORY
    lams = ewma_weight(short), ewma_weight(long), ewma_weight(_DRIFT_WINDOW)
    for a, b in itertools.pairwise(cuts):
        if b > a:
            F[a:b] = _band_rows(U[a:b], pred[a:b], U[a], pred[a], True,
                                np.zeros(p), np.zeros(p), np.zeros(1), np.zeros(1),
                                *lams)
    return F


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


def _default_estimator():
    from sklearn.ensemble import HistGradientBoostingRegressor

    # no early stopping: its random validation split of autocorrelated rows
    # stops at a different iteration for another row order (the fitted band
    # then depended on the order of the folds)
    return HistGradientBoostingRegressor(
        max_iter=100, max_leaf_nodes=15, learning_rate=0.1, early_stopping=False,
        random_state=0,
    )


def _compiled_or_none(model):
    """The compiled trees of a plain fitted ``HistGradientBoostingRegressor``
    with numerical features and a supported loss, else ``None``."""
    from sklearn.ensemble import HistGradientBoostingRegressor

    # the exact class: a subclass may change what predict returns
    if type(model) is not HistGradientBoostingRegressor:
        return None
    try:
        return compile_trees(model)
    except ValueError:  # categorical features or a loss it does not invert
        return None


class _Band(_Stateful, BaseEstimator):
    """What both band models share: the state of the features' ``update``."""


class ConstantBand(_Band):
    """One band per residual: the relative local scale is 1 everywhere.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.evaluation import ConstantBand
    >>> ConstantBand().update(np.zeros((3, 2)), np.zeros(3)).tolist()
    [1.0, 1.0, 1.0]
    """

    def features(self, U, prediction, segment):
        """No features: an empty array of ``len(prediction)`` rows."""
        return np.zeros((np.shape(prediction)[0], 0))

    def fit(self, features, residual, segment, scale):
        """Nothing to fit.

        Returns
        -------
        self : ConstantBand
        """
        self.fitted_ = True
        return self

    def relative_scale(self, features):
        """Ones, one per row of ``features``."""
        return np.ones(np.shape(features)[0])

    def update(self, U, prediction):
        """Ones, one per row of the block."""
        return np.ones(np.shape(prediction)[0])


class AdaptiveBand(_Band):
    """A band that follows the operating point: a model of the local scale.

    The target is the log of the residual's centred 5-sample moving RMS
    relative to its global scale; the features (:func:`scale_features`)
    are the model's inputs, their change and its prediction, now and as
    causal exponential means over the last 10 and 60 samples. The
    predicted relative scale is floored at 0.2 (a band never narrower
    than a fifth of the constant one).

    Parameters
    ----------
    estimator : regressor or None, default=None
        Model of the log local scale, cloned for every fit; ``None``: a
        ``HistGradientBoostingRegressor(max_iter=100, max_leaf_nodes=15,
        learning_rate=0.1, early_stopping=False, random_state=0)``.

    Attributes
    ----------
    estimator_ : regressor
        Fitted by :meth:`fit`. When it is a ``HistGradientBoostingRegressor``
        with numerical features only (the default), the band evaluates its
        trees compiled (:func:`gmdh_sklearn.utils.compile_trees`, the same
        numbers as its ``predict`` at a small part of the cost per call);
        any other regressor is called through its ``predict``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.linear_model import LinearRegression
    >>> from gmdh_sklearn.evaluation import AdaptiveBand
    >>> rng = np.random.default_rng(0)
    >>> U = rng.normal(size=(400, 1))
    >>> r = rng.normal(size=400) * (1 + (U[:, 0] > 0))   # wider for u > 0
    >>> seg = np.zeros(400, dtype=int)
    >>> band = AdaptiveBand(LinearRegression())
    >>> F = band.features(U, np.zeros(400), seg)
    >>> local = band.fit(F, r, seg, scale=1.0).relative_scale(F)
    >>> bool(local[U[:, 0] > 0].mean() > local[U[:, 0] < 0].mean())
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "estimator": [HasMethods(["fit", "predict"]), None],
    }

    def __init__(self, estimator=None):
        self.estimator = estimator

    def features(self, U, prediction, segment):
        """The features of a whole record, restarted at every segment start.

        Parameters
        ----------
        U : ndarray of shape (n_samples, n_inputs)
            The residual's model inputs.
        prediction : ndarray of shape (n_samples,)
            The model's output.
        segment : ndarray of int of shape (n_samples,)

        Returns
        -------
        features : ndarray of shape (n_samples, 4 n_inputs + 4)
        """
        return scale_features(U, prediction, segment)

    def fit(self, features, residual, segment, scale):
        """Fit the local model (the band's scale, the centre's mean) on rows
        of one residual.

        Parameters
        ----------
        features : ndarray of shape (n_samples, n_features)
            From :meth:`features`.
        residual : ndarray of shape (n_samples,)
            The (centred) fault-free residual at those rows.
        segment : ndarray of int of shape (n_samples,)
            Segment ids (the target's smoothing does not cross a change).
        scale : float
            The residual's global scale.

        Returns
        -------
        self : AdaptiveBand
        """
        self._validate_params()
        model = (
            _default_estimator() if self.estimator is None else clone(self.estimator)
        )
        # one thread: these small fits run inside joblib workers and next to
        # the residual generators; OpenMP threads on top of them only contend
        with threadpool_limits(limits=1, user_api="openmp"):
            model.fit(features, self._target(residual, segment, scale))
        self.estimator_ = model
        self._compiled = (model, _compiled_or_none(model))
        return self

    def _target(self, residual, segment, scale):
        """What the model learns: the log of the local scale relative to
        ``scale``."""
        return log_local_scale(residual, segment) - np.log(scale)

    def _on_finite_rows(self, features, fill, predict):
        """``predict`` of the rows whose features are all finite, ``fill``
        elsewhere (a model output that is not finite, whose residual alarms
        anyway, poisons the features' means)."""
        check_is_fitted(self, "estimator_")
        features = np.asarray(features, dtype=float)
        if features.shape[0] == 0:  # an empty block of a running record
            return np.zeros(0)
        finite = np.isfinite(features).all(axis=1)
        if finite.all():
            return predict(features)
        out = np.full(features.shape[0], fill)
        if finite.any():
            out[finite] = predict(features[finite])
        return out

    def _trees(self):
        """The compiled trees of ``estimator_``, or ``None``."""
        cached = getattr(self, "_compiled", None)
        # rebuilt when estimator_ was replaced, or for a band pickled before
        # the compiled form existed
        if cached is None or cached[0] is not self.estimator_:
            cached = self._compiled = (
                self.estimator_, _compiled_or_none(self.estimator_)
            )
        return cached[1]

    def _predict(self, features):
        """``estimator_.predict(features)``, through the compiled trees if any."""
        trees = self._trees()
        if trees is not None:
            return trees.predict(features)
        with threadpool_limits(limits=1, user_api="openmp"):
            return self.estimator_.predict(features)

    def relative_scale(self, features):
        """Predicted local scale relative to the global one, floored.

        Parameters
        ----------
        features : ndarray of shape (n_samples, n_features)

        Returns
        -------
        local : ndarray of shape (n_samples,)
            1 (the constant band) at rows whose features are not finite.
        """
        return self._on_finite_rows(
            features, 1.0, lambda F: np.maximum(np.exp(self._predict(F)), _FLOOR)
        )

    def update(self, U, prediction):
        """Relative local scale of the next rows of one running record.

        Parameters
        ----------
        U : ndarray of shape (n_samples, n_inputs)
        prediction : ndarray of shape (n_samples,)

        Returns
        -------
        local : ndarray of shape (n_samples,)
            Equal to :meth:`relative_scale` of :meth:`features` over the
            whole record so far, whatever the block sizes: the features
            exactly, the scale exactly for an estimator that predicts row
            by row (trees, the default) and to rounding for one whose
            ``predict`` is a matrix product.
        """
        features = self._update_features(U, prediction)
        # after the first block of a record (checked there by relative_scale),
        # finite features go straight to the trees: the checks were a third
        # of a one-row update
        if (getattr(self, "_running", False) and features.shape[0]
                and np.isfinite(features).all()):
            return np.maximum(np.exp(self._predict(features)), _FLOOR)
        local = self.relative_scale(features)
        self._running = features.shape[0] > 0
        return local

    def _update_features(self, U, prediction):
        U = np.atleast_2d(np.asarray(U, dtype=float))
        pred = np.asarray(prediction, dtype=float).reshape(-1)
        if pred.shape[0] == 0:  # an empty block: no features, the state as it was
            return np.zeros((0, 4 * U.shape[1] + 4))
        state = getattr(self, "state_", None)
        start = np.zeros(U.shape[0], dtype=bool)
        if state is None:
            p = U.shape[1]
            state = {
                "U": U[:1], "pred": pred[:1],
                "ewma": [np.zeros(p), np.zeros(p), np.zeros(()), np.zeros(())],
            }
            start[:1] = True
        short, long = _HISTORY
        z = [np.array(e, dtype=float).reshape(-1) for e in state["ewma"]]
        # one compiled pass over the block: the operations of scale_features
        # (|diff|, lfilter's EWMA recursion, the drift), which as a dozen
        # numpy and scipy calls were most of a one-row update
        F = _band_rows(
            np.ascontiguousarray(U), np.ascontiguousarray(pred),
            np.asarray(state["U"], dtype=float).reshape(-1),
            float(np.asarray(state["pred"]).reshape(-1)[0]), bool(start[0]),
            *z, ewma_weight(short), ewma_weight(long), ewma_weight(_DRIFT_WINDOW),
        )
        state["ewma"] = [z[0], z[1], z[2].reshape(()), z[3].reshape(())]
        if U.shape[0]:
            state["U"], state["pred"] = U[-1:], pred[-1:]
        self.state_ = state
        return F


def _band_rows(U, pred, u_prev, p_prev, fresh, z0, z1, z2, z3, lam_s, lam_l, lam_d):
    """:func:`scale_features` of the next rows of a running record from the
    state (the last row, the four EWMA states, updated in place)."""
    n, p = U.shape
    F = np.empty((n, 4 * p + 4))
    for k in range(n):
        for j in range(p):
            u = U[k, j]
            du = 0.0 if (k == 0 and fresh) else abs(
                u - (U[k - 1, j] if k else u_prev[j]))
            F[k, j] = u
            F[k, p + j] = du
            y = z0[j] + lam_s * du
            z0[j] = du * 0.0 - y * (lam_s - 1.0)
            F[k, 2 * p + 1 + j] = y
            y = z1[j] + lam_l * du
            z1[j] = du * 0.0 - y * (lam_l - 1.0)
            F[k, 3 * p + 1 + j] = y
        pk = pred[k]
        dp = 0.0 if (k == 0 and fresh) else abs(pk - (pred[k - 1] if k else p_prev))
        F[k, 2 * p] = pk
        F[k, 4 * p + 1] = dp
        y = z2[0] + lam_s * dp
        z2[0] = dp * 0.0 - y * (lam_s - 1.0)
        F[k, 4 * p + 2] = y
        y = z3[0] + lam_d * pk
        z3[0] = pk * 0.0 - y * (lam_d - 1.0)
        F[k, 4 * p + 3] = y - pk
    return F


try:  # a time-stepping loop: compiled when numba is there, plain otherwise
    from numba import njit

    _band_rows = njit(cache=True, nogil=True)(_band_rows)
except ImportError:  # pragma: no cover
    pass


class AdaptiveCenter(AdaptiveBand):
    """A centre that follows the operating point: a model of the local mean.

    A residual generator identified on noisy records keeps a systematic
    error that depends on the operating point and its recent history (the
    phase of a set-point cycle, the transient after a step): a slow part of
    the fault-free residual that an accumulating statistic (CUSUM, GLR)
    sums up and its threshold must cover. This model predicts that part
    from the same causal features as :class:`AdaptiveBand` (the residual
    model's inputs, their change and its prediction, never the measured
    output), in units of the residual's scale; the detector subtracts it
    from the normalised residual before the band and the statistic (a
    second stage of the residual generator, cross-fitted out of fold like
    the bands). Rows whose features are not finite get 0.

    Parameters
    ----------
    estimator : regressor or None, default=None
        Model of the local mean, cloned for every fit; ``None``: the
        default trees of :class:`AdaptiveBand`.

    Attributes
    ----------
    estimator_ : regressor

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.linear_model import LinearRegression
    >>> from gmdh_sklearn.evaluation import AdaptiveCenter
    >>> rng = np.random.default_rng(0)
    >>> U = rng.normal(size=(400, 1))
    >>> r = 0.5 * U[:, 0] + 0.1 * rng.normal(size=400)   # a systematic error
    >>> seg = np.zeros(400, dtype=int)
    >>> center = AdaptiveCenter(LinearRegression())
    >>> F = center.features(U, np.zeros(400), seg)
    >>> offset = center.fit(F, r, seg, scale=0.5).local_center(F)
    >>> bool(np.std(r / 0.5 - offset) < 0.3)
    True
    """

    def _target(self, residual, segment, scale):
        """What the model learns: the residual in units of ``scale`` (the
        target is not smoothed, ``segment`` unused)."""
        return np.asarray(residual, dtype=float) / scale

    def local_center(self, features):
        """Predicted local mean of the normalised residual.

        Parameters
        ----------
        features : ndarray of shape (n_samples, n_features)

        Returns
        -------
        offset : ndarray of shape (n_samples,)
            0 at rows whose features are not finite.
        """
        return self._on_finite_rows(
            features, 0.0, lambda F: np.asarray(self._predict(F), dtype=float)
        )

    def relative_scale(self, features):
        """Not a band: use :meth:`local_center`."""
        raise TypeError("AdaptiveCenter predicts a local mean: use local_center.")

    def update(self, U, prediction):
        """Local mean of the next rows of one running record.

        Equal to :meth:`local_center` of :meth:`features` over the whole
        record so far, whatever the block sizes (as :meth:`AdaptiveBand.update`).

        Parameters
        ----------
        U : ndarray of shape (n_samples, n_inputs)
        prediction : ndarray of shape (n_samples,)

        Returns
        -------
        offset : ndarray of shape (n_samples,)
        """
        return self.local_center(self._update_features(U, prediction))


def compiled_evaluation(models):
    """Whether every fitted band or centre model evaluates in compiled,
    GIL-free kernels (a constant band, or compiled trees): then their
    records' bits do not depend on the thread that runs them."""
    return all(
        isinstance(m, ConstantBand)
        or (isinstance(m, AdaptiveBand) and m._trees() is not None)
        for m in models
    )


#: The string shorthands of ``FaultDetector(band=...)``.
BANDS = {"constant": ConstantBand, "adaptive": AdaptiveBand}
