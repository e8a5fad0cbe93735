"""A fitted FaultIsolator's diagnosis of a running record, row by row.

:meth:`FaultIsolator.diagnose` averages over trailing windows with running
sums over the whole record (``cumsum``): the state here is those running
sums (added one row at a time, as ``cumsum`` adds), their last rows back to
the longest window, the window means back to one window, and the running
alarm episode, so that every row gets the numbers of the batch diagnosis.
"""

import numpy as np

from ._isolator import _correlation_columns, _membership, _signature_columns
from ._simulator import pad_rows

__all__ = ["OnlineIsolation"]


class _RunningMean:
    """Means of ``A[lo_k : k + 1]`` of a running record as ``_rolling_mean``.

    Keeps the running sum (``cumsum`` with a leading zero row) of the last
    ``depth + 1`` rows; ``k`` counts every row ever added.
    """

    def __init__(self, width, depth):
        self.cs = np.zeros((1, width))  # cs[i] = sum of rows < first + i
        self.first = 0  # global index of row 0 of cs
        self.depth = int(depth)
        self.k = 0

    def add(self, A, lo):
        """Means of the new rows ``A`` (global rows ``k..``), windows from
        the global rows ``lo``."""
        n = A.shape[0]
        if self.k == 0:
            new = np.cumsum(A, axis=0)
        else:
            new = np.cumsum(np.concatenate([self.cs[-1:], A]), axis=0)[1:]
        cs = np.concatenate([self.cs, new])
        k = self.k + np.arange(n)
        mean = (cs[k + 1 - self.first] - cs[lo - self.first]) / (k + 1 - lo)[:, None]
        self.k += n
        keep = min(cs.shape[0], self.depth + 1)
        self.first += cs.shape[0] - keep
        self.cs = cs[-keep:]
        return mean


class _WindowFeatures:
    """``window_features`` of a running record (see :mod:`._isolator`)."""

    def __init__(self, p, q, windows):
        self.p, self.q, self.windows = p, q, tuple(windows)
        self.both = {w: _RunningMean(p + q, w) for w in self.windows}
        self.sq = {w: _RunningMean(p + q, w) for w in self.windows}
        self.prod = _RunningMean(p * q, max(self.windows))
        # window means back to one window (the rates' previous windows)
        self.means = {w: np.zeros((0, p + q)) for w in self.windows}
        self.k = 0

    def add(self, inputs, residuals, seg_start):
        n, p, q = inputs.shape[0], self.p, self.q
        k = self.k + np.arange(n)
        both = np.hstack([residuals, inputs])
        cols, means = [residuals, inputs], {}
        for w in self.windows:
            lo = np.maximum(k - w + 1, seg_start)
            m = self.both[w].add(both, lo)
            sq = self.sq[w].add(both**2, lo)
            sd = np.sqrt(np.maximum(sq - m**2, 0.0))
            hist = np.concatenate([self.means[w], m])
            first = self.k - self.means[w].shape[0]
            prev = np.maximum(k - w, seg_start)
            rate = m[:, :q] - hist[prev - first, :q]
            cols += [m, sd, rate]
            means[w] = (m, sd, lo)
            self.means[w] = hist[-(w + 1):]
        w = max(self.windows)
        m, sd, lo = means[w]
        if q:
            cols += _signature_columns(m[:, :q])
        prod = self.prod.add(
            (residuals[:, :, None] * inputs[:, None, :]).reshape(n, q * p), lo
        ).reshape(n, q, p)
        if q:
            cols.append(_correlation_columns(prod, m, sd, q))
        self.k += n
        return np.hstack(cols)


class OnlineIsolation:
    """The running diagnosis of a fitted :class:`FaultIsolator`.

    ``update(X, residuals, alarms)`` with the rows of the monitor of the
    isolator's detector gives the rows of ``FaultIsolator.diagnose`` of the
    whole record (``diagnosis``, ``proba``).

    Parameters
    ----------
    isolator : FaultIsolator
        Fitted.
    detector : FaultDetector
        The monitor's detector: it must be the isolator's ``detector_``.
    """

    def __init__(self, isolator, detector):
        from sklearn.utils.validation import check_is_fitted

        check_is_fitted(isolator)
        if isolator.detector_ is not detector:
            raise ValueError(
                "The isolator's detector_ is not this detector: pass the "
                "isolator to the stream() of the detector it was fitted with "
                "(isolator.detector_.stream(isolator))."
            )
        if isolator.residual_generators_:
            raise ValueError(
                "An isolator with residual_generators cannot be streamed yet; "
                "the online monitor streams the detector's residuals only."
            )
        self.iso = isolator
        self.scale = np.asarray(isolator.residual_scale_, dtype=float)
        self.classes = isolator.classes_
        self.k = self.classes.shape[0]
        self.member = _membership(isolator)
        self.cols = np.searchsorted(self.classes, isolator.classifier_.classes_)
        ok_col = int(np.searchsorted(self.classes, isolator.ok_label_))
        self.has_ok = ok_col < self.k and self.classes[ok_col] == isolator.ok_label_
        self.ok_col = ok_col
        self.ok_diag = int(np.argmax(self.member[ok_col])) if self.has_ok else 0
        self.names = np.asarray(
            ["|".join(str(c) for c in d) for d in isolator.diagnoses_], dtype=object
        )
        self.p = int(isolator.n_features_in_)
        self.q = self.scale.shape[0]
        self.features = _WindowFeatures(self.p, self.q, isolator.windows_)
        self.smooth = _RunningMean(self.k, isolator.smoothing)
        self.n_seen = 0
        self.seg_start = 0
        self.episode = (None, None, 0)  # (segment start, alarm, first row)

    def reset(self):
        """A new segment: windows and episodes restart (the sums run on)."""
        self.seg_start = self.n_seen
        return self

    def update(self, X, residuals, alarms):
        n = X.shape[0]
        if n == 0:
            return {"diagnosis": np.zeros(0, dtype=object),
                    "proba": np.zeros((0, self.k))}
        alarm = np.asarray(alarms, dtype=bool)
        F = self.features.add(X, residuals / self.scale, self.seg_start)
        full = np.zeros((n, self.k))
        if alarm.any():
            raw = np.zeros((int(alarm.sum()), self.k))
            raw[:, self.cols] = self.iso.classifier_.predict_proba(F[alarm])
            full[alarm] = raw
        # the alarm episode of every row: a run of one alarm state in a segment
        g = self.n_seen + np.arange(n)
        lo_ep = np.empty(n, dtype=np.intp)
        seg, state, start = self.episode
        for i in range(n):
            if seg != self.seg_start or state != alarm[i]:
                seg, state, start = self.seg_start, bool(alarm[i]), int(g[i])
            lo_ep[i] = start
        self.episode = (seg, state, start)
        lo = np.maximum(g - self.iso.smoothing + 1, lo_ep)
        mean = self.smooth.add(full, lo)
        proba = np.zeros((n, self.k))
        proba[alarm] = mean[alarm]
        if self.has_ok:
            proba[~alarm, self.ok_col] = 1.0
        declared = np.argmax((pad_rows(proba) @ self.member)[:n], axis=1)
        if self.has_ok:
            declared[~alarm] = self.ok_diag
        self.n_seen += n
        return {"diagnosis": self.names[declared], "proba": proba}
