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

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from scipy.signal import lfilter
from sklearn.base import BaseEstimator
from sklearn.utils._param_validation import Interval

from .._segments import position_in_segment

__all__ = ["CUSUM", "EWMA", "Instant", "causal_ewma", "ewma_weight"]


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


try:  # a time-stepping loop: compiled when numba is there, plain otherwise
    from numba import njit

    _cusum = njit(cache=True)(_cusum)
    _ewma_resume = njit(cache=True)(_ewma_resume)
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


#: The string shorthands of ``FaultDetector(statistic=...)``.
STATISTICS = {"instant": Instant, "ewma": EWMA, "cusum": CUSUM}
