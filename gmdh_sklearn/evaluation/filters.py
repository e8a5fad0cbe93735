"""The alarm filters: persistence (on-delay) and hold (off-delay).

:class:`AlarmFilter` is the batch kernel
:func:`gmdh_sklearn._thresholds.persistent_scores` (washout excluded: the
detector zeroes its washout before) with a stateful ``update``: the last
``min_duration - 1`` statistics and ``hold - 1`` persisted values are all
the state, so the filtered values of a running record equal the batch ones
exactly (minima and maxima round nothing).
"""

from numbers import Integral
from typing import ClassVar

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from sklearn.base import BaseEstimator
from sklearn.utils._param_validation import Interval

from .._thresholds import persistent_scores
from .statistics import _Stateful

__all__ = ["AlarmFilter"]


def _causal(filt, x, size):
    """``filt`` over the window ``[k - size + 1, k]`` along axis 0, 0 outside."""
    return filt(x, size=size, axis=0, mode="constant", cval=0.0,
                origin=(size - 1) // 2)


class AlarmFilter(_Stateful, BaseEstimator):
    """Persistence then hold of non-negative statistics, per column.

    The minimum over the last ``min_duration`` samples (0 until that many
    exist in the record), then the maximum of that over the last ``hold``
    samples: above a threshold exactly when, at some sample among the last
    ``hold``, the ``min_duration`` samples up to it all exceeded it.

    Parameters
    ----------
    min_duration : int >= 1, default=1
    hold : int >= 1, default=1

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.evaluation.filters import AlarmFilter
    >>> g = np.array([[0.0], [2.0], [2.0], [0.0], [0.0], [0.0]])
    >>> AlarmFilter(min_duration=2, hold=2).evaluate(g).ravel().tolist()
    [0.0, 0.0, 2.0, 2.0, 0.0, 0.0]
    """

    _parameter_constraints: ClassVar[dict] = {
        "min_duration": [Interval(Integral, 1, None, closed="left")],
        "hold": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, min_duration=1, hold=1):
        self.min_duration = min_duration
        self.hold = hold

    def evaluate(self, g, segment=None):
        """Filtered statistics of a whole record (restarts at segments)."""
        self._validate_params()
        g = np.asarray(g, dtype=float)
        if segment is None:
            segment = np.zeros(g.shape[0], dtype=np.intp)
        return persistent_scores(
            g, np.asarray(segment), min_duration=self.min_duration, hold=self.hold
        )

    def update(self, g):
        """Filtered statistics of the next rows of one running record.

        Parameters
        ----------
        g : ndarray of shape (n_samples, n_columns)

        Returns
        -------
        filtered : ndarray of shape (n_samples, n_columns)
            Equal to the rows of :meth:`evaluate` over the record so far.
        """
        g = np.array(g, dtype=float)
        state = getattr(self, "state_", None)
        if state is None:  # checked once per record: the per-row cost matters online
            self._validate_params()
            empty = np.zeros((0, g.shape[1]))
            state = {"n": 0, "g": empty, "s": empty}
        n, d, h = g.shape[0], self.min_duration, self.hold
        s = g
        if d > 1:
            both = np.vstack([state["g"], g])
            s = _causal(minimum_filter1d, both, d)[-n:] if n else g
            pos = state["n"] + np.arange(n)
            s[pos < d - 1] = 0.0
            state["g"] = both[max(both.shape[0] - (d - 1), 0):]
        if h > 1:
            both = np.vstack([state["s"], s])
            out = _causal(maximum_filter1d, both, h)[-n:] if n else s
            state["s"] = both[max(both.shape[0] - (h - 1), 0):]
            s = out
        state["n"] += n
        self.state_ = state
        return s
