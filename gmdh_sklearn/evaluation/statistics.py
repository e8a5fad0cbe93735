"""Residual evaluation statistics: one small class per statistic.

Each statistic turns normalised residuals ``z`` (one column per residual)
into a non-negative value per sample, higher = more abnormal, and exists
in two forms that give exactly the same numbers:

* ``evaluate(z, segment)``: a whole record at once, restarted at every
  segment start (fresh state, the object itself unchanged);
* ``update(z)``: the next sample(s) of one running record, carrying the
  recursion's state between calls (``reset()`` restarts it). The state is
  plain numpy arrays, so a pickled statistic resumes where it stopped.

A residual that is not finite (a model that simulated to NaN or infinity)
cannot be evaluated: its statistic there is ``+inf`` (an alarm, never
"normal"), and the recursion skips it (the sample enters as 0).
"""

import copy
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from scipy.signal import lfilter
from sklearn.base import BaseEstimator, clone
from sklearn.exceptions import NotFittedError
from sklearn.utils._param_validation import HasMethods, Interval

from .._segments import position_in_segment

__all__ = [
    "CUSUM", "EWMA", "GLR", "Instant", "Maximum", "VarianceCUSUM", "Whitened",
    "causal_ewma", "ewma_weight",
]


def ewma_weight(window):
    """EWMA weight ``lambda = 2 / (window + 1)`` of an effective window.

    An EWMA with this weight has the same variance reduction of white noise
    as a moving mean of ``window`` samples: ``lambda / (2 - lambda) =
    1 / window``.
    """
    return 2.0 / (float(window) + 1.0)


def _ewma_filter(x, lam, state=None):
    """``e_k = lam x_k + (1 - lam) e_{k-1}`` along axis 0; returns ``e`` and
    the filter state after the last row (``state``: the one before)."""
    if state is None:
        return lfilter([lam], [1.0, lam - 1.0], x, axis=0), None
    if x.shape[0] == 0:  # lfilter returns an uninitialised final state then
        return np.array(x, dtype=float), state
    # a running record's few rows: lfilter's recursion compiled (its call
    # overhead was most of a one-row update), the same operations and bits
    z = np.array(state, dtype=float).reshape(-1)
    x2 = np.ascontiguousarray(x, dtype=float).reshape(x.shape[0], -1)
    e = _ewma_resume(x2, float(lam), z)
    return e.reshape(np.shape(x)), z.reshape(np.shape(state))


def _ewma_resume(x, lam, z):
    """``lfilter([lam], [1, lam - 1], x, axis=0, zi=z[None])`` (direct form
    II transposed, term by term in its order); ``z`` updated in place."""
    n, m = x.shape
    e = np.empty_like(x)
    a1 = lam - 1.0
    for j in range(m):
        zj = z[j]
        for k in range(n):
            xn = x[k, j]
            yn = zj + lam * xn
            zj = xn * 0.0 - yn * a1
            e[k, j] = yn
        z[j] = zj
    return e


def causal_ewma(x, segment, window):
    """EWMA of ``x`` along axis 0 with effective ``window``, restarted at 0 at
    every segment start (``segment``: one id per row, contiguous runs)."""
    lam = ewma_weight(window)
    cuts = np.flatnonzero(np.diff(segment)) + 1
    parts = [_ewma_filter(part, lam)[0] for part in np.split(x, cuts)]
    return np.concatenate(parts) if parts else np.array(x, dtype=float)


def _cusum(z, starts, allowance, hi, lo):
    """Two-sided CUSUM ``max(S+, S-)`` of ``z`` restarted at ``starts``;
    ``hi`` / ``lo`` (the sums before the first row) are updated in place."""
    n, m = z.shape
    out = np.empty((n, m))
    for k in range(n):
        if starts[k]:
            hi[:] = 0.0
            lo[:] = 0.0
        for j in range(m):
            hi[j] = max(0.0, hi[j] + z[k, j] - allowance[j])
            lo[j] = max(0.0, lo[j] - z[k, j] - allowance[j])
            out[k, j] = max(hi[j], lo[j])
    return out


def _variance_cusum(z, starts, allowance, hi):
    """One-sided CUSUM of ``z**2 - 1`` restarted at ``starts``; ``hi`` (the
    sums before the first row) is updated in place."""
    n, m = z.shape
    out = np.empty((n, m))
    for k in range(n):
        if starts[k]:
            hi[:] = 0.0
        for j in range(m):
            hi[j] = max(0.0, hi[j] + z[k, j] * z[k, j] - 1.0 - allowance[j])
            out[k, j] = hi[j]
    return out


try:  # a time-stepping loop: compiled when numba is there, plain otherwise
    from numba import njit

    _cusum = njit(cache=True)(_cusum)
    _ewma_resume = njit(cache=True)(_ewma_resume)
    _variance_cusum = njit(cache=True)(_variance_cusum)
except ImportError:  # pragma: no cover
    pass


def _as_block(z):
    """``z`` as a new float (n, m) array and the mask of its finite entries."""
    z = np.array(z, dtype=float)
    if z.ndim == 1:
        z = z[:, None]
    finite = np.isfinite(z)
    if not finite.all():
        z[~finite] = 0.0
    return z, finite


def _not_evaluable(g, finite):
    """``+inf`` where the residual was not finite: such a sample alarms."""
    if not finite.all():
        g[~finite] = np.inf
    return g


class _Stateful:
    """The state of ``update``, kept in ``state_`` (plain arrays, picklable)."""

    def reset(self):
        """Forget the state: the next ``update`` starts a new record.

        Returns
        -------
        self : object
        """
        self.state_ = None
        return self


class _Statistic(_Stateful, BaseEstimator):
    """What the three statistics share: validation, the two forms, state.

    Subclasses define ``_batch(z, segment)`` (a whole record of finite
    ``z``) and ``_step(z)`` (the next rows, using and updating ``state_``).
    """

    _parameter_constraints: ClassVar[dict] = {}

    def _check(self):
        self._validate_params()
        return self

    def evaluate(self, z, segment=None):
        """The statistic over a whole record (the object is not changed).

        Parameters
        ----------
        z : array-like of shape (n_samples, n_residuals) or (n_samples,)
            Normalised residuals, rows in time order.
        segment : array-like of int of shape (n_samples,), default=None
            Segment ids (contiguous runs); the recursion restarts at every
            change. ``None``: one segment.

        Returns
        -------
        g : ndarray of shape (n_samples, n_residuals)
            Non-negative; ``+inf`` where ``z`` is not finite.
        """
        self._check()
        z, finite = _as_block(z)
        if segment is None:
            segment = np.zeros(z.shape[0], dtype=np.intp)
        segment = np.asarray(segment)
        if z.shape[0] == 0:
            return np.abs(z)
        return _not_evaluable(self._batch(z, segment), finite)

    def update(self, z):
        """The statistic of the next sample(s), continuing the record.

        Parameters
        ----------
        z : array-like of shape (n_residuals,) or (n_samples, n_residuals)
            One sample or a block of samples, in time order.

        Returns
        -------
        g : ndarray of the shape of ``z``
            Equal to the rows of :meth:`evaluate` over the whole record
            so far, whatever the block sizes.
        """
        one = np.ndim(z) == 1
        z, finite = _as_block(np.atleast_2d(z) if one else z)
        if getattr(self, "state_", None) is None:  # checked once per record
            self._check()
            self.state_ = self._initial_state(z.shape[1])
        g = _not_evaluable(self._step(z), finite)
        return g[0] if one else g

    def _initial_state(self, m):
        return np.zeros(m)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = False
        return tags


class Instant(_Statistic):
    """The instantaneous statistic ``|z_k|``: the test of one sample.

    The detection test of Mrugalski et al. (2003): a residual alarms when
    it leaves its band at a single sample. No memory.

    Examples
    --------
    >>> from gmdh_sklearn.evaluation import Instant
    >>> Instant().evaluate([[1.0], [-2.0]]).ravel().tolist()
    [1.0, 2.0]
    """

    def _batch(self, z, segment):
        return np.abs(z)

    def _step(self, z):
        return np.abs(z)

    def _initial_state(self, m):
        return ()


class EWMA(_Statistic):
    """Absolute exponentially weighted moving average of ``z``.

    ``|e_k|`` with ``e_k = lambda z_k + (1 - lambda) e_{k-1}``, ``e = 0``
    before a record's first sample and ``lambda = 2 / (window + 1)``: a
    small persistent shift that no single sample shows adds up, and white
    noise is averaged down as by a moving mean of ``window`` samples.

    Parameters
    ----------
    window : int >= 1, default=30
        Effective window (samples).

    Examples
    --------
    >>> from gmdh_sklearn.evaluation import EWMA
    >>> stat = EWMA(window=3)  # lambda = 0.5
    >>> stat.evaluate([[1.0], [1.0], [1.0]]).ravel().tolist()
    [0.5, 0.75, 0.875]
    >>> [float(stat.update([1.0])[0]) for _ in range(3)]
    [0.5, 0.75, 0.875]
    """

    _parameter_constraints: ClassVar[dict] = {
        "window": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, window=30):
        self.window = window

    def _batch(self, z, segment):
        return np.abs(causal_ewma(z, segment, self.window))

    def _step(self, z):
        e, self.state_ = _ewma_filter(z, ewma_weight(self.window), self.state_)
        return np.abs(e)


class CUSUM(_Statistic):
    """Two-sided CUSUM of a mean shift of ``z`` (Basseville & Nikiforov 1993).

    ``max(S+_k, S-_k)`` with ``S+_k = max(0, S+_{k-1} + z_k - allowance)``
    and ``S-_k = max(0, S-_{k-1} - z_k - allowance)``, both 0 before a
    record's first sample: a shift larger than ``allowance`` accumulates
    until it crosses the threshold, smaller ones are forgotten.

    Parameters
    ----------
    allowance : float >= 0 or array-like of shape (n_residuals,), default=0.5
        In units of the residual's scale: half the smallest shift to
        detect quickly.

    Examples
    --------
    >>> from gmdh_sklearn.evaluation import CUSUM
    >>> CUSUM(allowance=0.5).evaluate([[1.0], [1.0], [-1.0]]).ravel().tolist()
    [0.5, 1.0, 0.5]
    """

    _parameter_constraints: ClassVar[dict] = {
        "allowance": [Interval(Real, 0, None, closed="left"), "array-like"],
    }

    def __init__(self, allowance=0.5):
        self.allowance = allowance

    def _check(self):
        super()._check()
        if not np.all(np.asarray(self.allowance, dtype=float) >= 0):
            raise ValueError(
                f"The CUSUM allowance must be >= 0 (in residual scales); got "
                f"{self.allowance!r}."
            )
        return self

    def _allowance(self, m):
        return np.array(
            np.broadcast_to(np.asarray(self.allowance, dtype=float), (m,))
        )

    def _batch(self, z, segment):
        m = z.shape[1]
        starts = position_in_segment(segment) == 0
        return _cusum(
            np.ascontiguousarray(z), starts, self._allowance(m), np.zeros(m),
            np.zeros(m),
        )

    def _step(self, z):
        m = z.shape[1]
        hi, lo = self.state_
        return _cusum(
            np.ascontiguousarray(z), np.zeros(z.shape[0], dtype=bool),
            self._allowance(m), hi, lo,
        )

    def _initial_state(self, m):
        return (np.zeros(m), np.zeros(m))


class VarianceCUSUM(CUSUM):
    """One-sided CUSUM of an increase of the variance of ``z``.

    ``S_k = max(0, S_{k-1} + z_k^2 - 1 - allowance)``, 0 before a record's
    first sample: the log-likelihood-ratio CUSUM of a change of a unit
    variance to a larger one (Basseville & Nikiforov 1993, §2.2), up to
    a factor: a fault that widens the residual without moving its mean (a
    leak that makes the positioner hunt) accumulates, which no test of the
    mean sees. With ``z`` of unit variance, ``allowance`` ``k`` tunes it to
    a variance ratio ``s`` with ``k = ln(s) / (1 - 1/s) - 1`` (0.39 for
    ``s = 2``, 0.65 for ``s = 3``).

    Parameters
    ----------
    allowance : float >= 0 or array-like of shape (n_residuals,), default=0.5

    Examples
    --------
    >>> from gmdh_sklearn.evaluation import VarianceCUSUM
    >>> VarianceCUSUM(allowance=0.5).evaluate([[2.0], [0.0], [-2.0]]).ravel().tolist()
    [2.5, 1.0, 3.5]
    """

    def _batch(self, z, segment):
        m = z.shape[1]
        starts = position_in_segment(segment) == 0
        return _variance_cusum(
            np.ascontiguousarray(z), starts, self._allowance(m), np.zeros(m)
        )

    def _step(self, z):
        m = z.shape[1]
        return _variance_cusum(
            np.ascontiguousarray(z), np.zeros(z.shape[0], dtype=bool),
            self._allowance(m), self.state_,
        )

    def _initial_state(self, m):
        return np.zeros(m)


def _glr_kernel(padded, n, window):
    """Windowed GLR of rows ``padded[window - 1:]`` (``window - 1`` rows of
    history first): ``max_L |sum of the last L rows| / sqrt(L)``.

    The sums grow one lag at a time, the same additions in the same order
    whatever the blocks, so the batch and running forms agree bitwise.
    """
    acc = np.zeros((n, padded.shape[1]))
    best = np.zeros((n, padded.shape[1]))
    for lag in range(1, window + 1):
        acc += padded[window - lag : window - lag + n]
        np.maximum(best, np.abs(acc) * (1.0 / np.sqrt(lag)), out=best)
    return best


class GLR(_Statistic):
    """Window-limited GLR test of a mean shift of ``z`` (unit variance).

    The generalised likelihood ratio of a change in the mean of white
    Gaussian ``z`` of unit variance, maximised over the shift's size and its
    start within the last ``window`` samples (Basseville & Nikiforov 1993,
    §2.4.3), as the standardised mean ``max_L |z_k + ... + z_(k-L+1)| /
    sqrt(L)``, ``1 <= L <= window`` (``sqrt(2 ln LR)``): a shift of ``delta``
    that lasted ``L`` samples reaches ``delta sqrt(L)`` whatever ``delta``,
    where a CUSUM is tuned to one size by its allowance. Samples before a
    record's start count as 0 (the windows there are shorter). Cost per
    sample: ``window`` additions (vectorised over the samples of a block).

    Parameters
    ----------
    window : int >= 1, default=100
        Longest shift duration considered (samples).

    Examples
    --------
    >>> from gmdh_sklearn.evaluation import GLR
    >>> GLR(window=4).evaluate([[1.0], [1.0], [1.0], [1.0]]).ravel().tolist()
    [1.0, 1.4142135623730951, 1.7320508075688772, 2.0]
    """

    _parameter_constraints: ClassVar[dict] = {
        "window": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, window=100):
        self.window = window

    def _batch(self, z, segment):
        w, m = int(self.window), z.shape[1]
        cuts = np.flatnonzero(np.diff(segment)) + 1
        parts = [
            _glr_kernel(np.vstack([np.zeros((w - 1, m)), part]), part.shape[0], w)
            for part in np.split(z, cuts)
        ]
        return np.concatenate(parts)

    def _step(self, z):
        w = int(self.window)
        padded = np.vstack([self.state_, z])
        self.state_ = padded[padded.shape[0] - (w - 1):]
        return _glr_kernel(padded, z.shape[0], w)

    def _initial_state(self, m):
        return np.zeros((int(self.window) - 1, m))


def _ar_fit(z, segment, order):
    """Least-squares AR(``order``) coefficients of every column of ``z``,
    from the lagged pairs inside each segment; and the innovations."""
    pos = position_in_segment(segment)
    rows = np.flatnonzero(pos >= order)
    m = z.shape[1]
    coef = np.zeros((m, order))
    innov = z[rows].copy()
    if rows.size <= order:
        return coef, innov
    for j in range(m):
        lagged = np.column_stack([z[rows - i, j] for i in range(1, order + 1)])
        coef[j] = np.linalg.lstsq(lagged, z[rows, j], rcond=None)[0]
        innov[:, j] = z[rows, j] - lagged @ coef[j]
    return coef, innov


def _whiten(padded, n, coef, scale):
    """``(z_k - sum_i a_i z_(k-i)) / scale`` of rows ``padded[p:]`` (``p``
    rows of history first), elementwise in a fixed order: bitwise the same
    in any blocks."""
    p = coef.shape[1]
    e = np.array(padded[p:p + n])
    for i in range(1, p + 1):
        e -= coef[:, i - 1] * padded[p - i:p - i + n]
    return e / scale


class Whitened(_Statistic):
    """A statistic of the AR pre-whitened residual (innovations).

    Model error is slow: a fault-free residual is autocorrelated, so a
    statistic that accumulates (CUSUM, GLR) mistakes its slow excursions
    for shifts and its threshold must cover them. An AR filter ``A(q) = 1 -
    a_1 q^-1 - ... - a_p q^-p`` fitted on fault-free residuals by least
    squares (:meth:`fit`) turns them into their innovations ``e_k = A(q)
    z_k / s`` (``s``: 1.4826 MAD of the innovations, so ``e`` has unit
    scale), on which ``statistic`` runs; a mean shift ``delta`` of ``z``
    becomes a shift ``delta A(1) / s`` of ``e`` (the optimal test of a shift
    in Gaussian AR noise, Basseville & Nikiforov 1993, §3.1). The filter
    restarts at every record start (the ``p`` samples before it count as
    0) and its last ``p`` inputs are the state of :meth:`update`.

    :class:`~gmdh_sklearn.FaultDetector` fits it on the out-of-fold
    normalised residuals after the washout, before calibrating the
    thresholds.

    Parameters
    ----------
    statistic : statistic object, default=None
        Evaluated on the innovations; ``None``: ``CUSUM()``.
    order : int >= 1, default=2
        AR order ``p``.

    Attributes
    ----------
    coef_ : ndarray of shape (n_residuals, order)
        ``a_1 ... a_p`` per residual.
    innovation_scale_ : ndarray of shape (n_residuals,)
        ``s`` per residual, relative to ``z``'s unit.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.evaluation import CUSUM, Whitened
    >>> rng = np.random.default_rng(0)
    >>> e = rng.normal(size=20000)
    >>> z = np.zeros(20000)
    >>> for k in range(1, 20000):
    ...     z[k] = 0.9 * z[k - 1] + e[k]
    >>> stat = Whitened(CUSUM(allowance=0.5), order=1).fit(z[:, None])
    >>> round(float(stat.coef_[0, 0]), 2)
    0.9
    """

    _parameter_constraints: ClassVar[dict] = {
        "statistic": [None, HasMethods(["evaluate", "update"])],
        "order": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, statistic=None, order=2):
        self.statistic = statistic
        self.order = order

    def _inner(self):
        return CUSUM() if self.statistic is None else clone(self.statistic)

    def fit(self, z, segment=None):
        """Fit the AR filter on fault-free normalised residuals.

        Parameters
        ----------
        z : array-like of shape (n_samples, n_residuals) or (n_samples,)
            Fault-free, rows in time order; non-finite entries count as 0.
        segment : array-like of int of shape (n_samples,), default=None
            Segment ids: no lagged pair crosses a change.

        Returns
        -------
        self : Whitened
        """
        self._validate_params()
        z, _ = _as_block(z)
        segment = np.zeros(z.shape[0], dtype=np.intp) if segment is None else (
            np.asarray(segment))
        if z.shape[0] <= 2 * self.order:
            raise ValueError(
                f"Whitened(order={self.order}) needs more than {2 * self.order} "
                f"fault-free samples to fit its AR filter; got {z.shape[0]}."
            )
        self.coef_, innov = _ar_fit(z, segment, int(self.order))
        med = np.median(innov, axis=0)
        mad = 1.482602218505602 * np.median(np.abs(innov - med), axis=0)
        std = innov.std(axis=0)
        scale = np.where(mad > 0, mad, std)
        self.innovation_scale_ = np.where(scale > 0, scale, 1.0)
        self.state_ = None
        return self

    def _check(self):
        super()._check()
        if not hasattr(self, "coef_"):
            raise NotFittedError(
                "This Whitened statistic has no AR filter yet: call fit(z) on "
                "fault-free normalised residuals (FaultDetector.fit does)."
            )
        return self

    def _coef(self, m):
        if self.coef_.shape[0] != m:
            raise ValueError(
                f"Whitened was fitted on {self.coef_.shape[0]} residual(s), got "
                f"{m}."
            )
        return self.coef_, self.innovation_scale_

    def _batch(self, z, segment):
        coef, scale = self._coef(z.shape[1])
        p = coef.shape[1]
        cuts = np.flatnonzero(np.diff(segment)) + 1
        e = np.concatenate([
            _whiten(np.vstack([np.zeros((p, z.shape[1])), part]), part.shape[0],
                    coef, scale)
            for part in np.split(z, cuts)
        ])
        return self._inner().evaluate(e, segment)

    def _step(self, z):
        coef, scale = self._coef(z.shape[1])
        hist, inner = self.state_
        padded = np.vstack([hist, z])
        e = _whiten(padded, z.shape[0], coef, scale)
        self.state_ = (padded[padded.shape[0] - coef.shape[1]:], inner)
        return inner.update(e)

    def _initial_state(self, m):
        return (np.zeros((self.coef_.shape[1], m)), self._inner())


class Maximum(_Statistic):
    """The largest of several statistics, each in its fault-free unit.

    No single statistic is best for every fault: a CUSUM of a small
    allowance sees the smallest persistent shifts but is slow on large ones,
    a GLR is fast on large shifts. :meth:`fit` evaluates each statistic on
    fault-free normalised residuals and keeps its largest value per residual
    (``scales_``); the statistic is then ``max_i g_i / scales_[i]``: above a
    threshold ``c`` exactly when some statistic exceeds ``c`` times its own
    fault-free maximum, so the detector's one calibrated threshold per
    residual acts as one threshold per statistic.
    :class:`~gmdh_sklearn.FaultDetector` fits it on the out-of-fold
    normalised residuals after the washout, before the calibration.

    Parameters
    ----------
    statistics : list of statistic objects, default=None
        ``None``: ``[CUSUM(allowance=0.1), GLR(window=600)]``. A statistic
        with a ``fit`` method (:class:`Whitened`) is fitted first.

    Attributes
    ----------
    statistics_ : list of statistic objects
        The (fitted) statistics.
    scales_ : ndarray of shape (n_statistics, n_residuals)
        Each statistic's fault-free maximum per residual.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.evaluation import CUSUM, GLR, Maximum
    >>> z = np.random.default_rng(0).normal(size=(3000, 1))
    >>> stat = Maximum([CUSUM(allowance=0.5), GLR(window=100)]).fit(z)
    >>> float(stat.evaluate(z).max())
    1.0
    """

    _parameter_constraints: ClassVar[dict] = {
        "statistics": [None, list, tuple],
    }

    def __init__(self, statistics=None):
        self.statistics = statistics

    def _members(self):
        if self.statistics is None:
            return [CUSUM(allowance=0.1), GLR(window=600)]
        members = list(self.statistics)
        if not members or not all(
            hasattr(m, "evaluate") and hasattr(m, "update") for m in members
        ):
            raise ValueError(
                "Maximum(statistics=...) takes a non-empty list of statistic "
                f"objects (with evaluate and update), got {self.statistics!r}."
            )
        return [clone(m) for m in members]

    def fit(self, z, segment=None):
        """Each statistic's fault-free maximum per residual.

        Parameters
        ----------
        z : array-like of shape (n_samples, n_residuals) or (n_samples,)
            Fault-free normalised residuals, rows in time order.
        segment : array-like of int of shape (n_samples,), default=None

        Returns
        -------
        self : Maximum
        """
        self._validate_params()
        z, _ = _as_block(z)
        if z.shape[0] == 0:
            raise ValueError("Maximum.fit needs at least one fault-free sample.")
        members = self._members()
        scales = []
        for m in members:
            if hasattr(m, "fit"):
                m.fit(z, segment)
            g = m.evaluate(z, segment)
            peak = g.max(axis=0)
            scales.append(np.where(peak > 0, peak, 1.0))
        self.statistics_, self.scales_ = members, np.array(scales)
        self.state_ = None
        return self

    def _check(self):
        super()._check()
        if not hasattr(self, "scales_"):
            raise NotFittedError(
                "This Maximum statistic has no scales yet: call fit(z) on "
                "fault-free normalised residuals (FaultDetector.fit does)."
            )
        return self

    def _combine(self, parts, m):
        if self.scales_.shape[1] != m:
            raise ValueError(
                f"Maximum was fitted on {self.scales_.shape[1]} residual(s), got {m}."
            )
        out = parts[0] / self.scales_[0]
        for g, s in zip(parts[1:], self.scales_[1:], strict=True):
            np.maximum(out, g / s, out=out)
        return out

    def _batch(self, z, segment):
        return self._combine(
            [m.evaluate(z, segment) for m in self.statistics_], z.shape[1]
        )

    def _step(self, z):
        return self._combine([m.update(z) for m in self.state_], z.shape[1])

    def _initial_state(self, m):
        return [copy.deepcopy(s).reset() for s in self.statistics_]


#: The string shorthands of ``FaultDetector(statistic=...)``.
STATISTICS = {"instant": Instant, "ewma": EWMA, "cusum": CUSUM, "glr": GLR}
