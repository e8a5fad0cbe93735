"""Residual evaluation of a running record: a fitted detector's, stateful.

:class:`ResidualEvaluator` holds everything a fitted
:class:`~gmdh_sklearn.FaultDetector` does with residuals after its models
have simulated them -- normalisation, band models, statistic, washout,
alarm filters, thresholds -- with the state of each carried between calls.
``update(X, residuals)`` on consecutive blocks of a record gives exactly the
rows of ``FaultDetector.monitor`` on the whole record (statistics, bands,
alarms). :meth:`FaultDetector.stream` (:class:`~gmdh_sklearn.OnlineMonitor`)
adds the models' own simulation state.
"""

import copy

import numpy as np
from sklearn.utils import Bunch

from ._fast import FastPlan
from .filters import AlarmFilter

__all__ = ["ResidualEvaluator"]


class ResidualEvaluator:
    """Stateful evaluation of one running record's residuals.

    Made by :meth:`gmdh_sklearn.FaultDetector.evaluator`; picklable, so a
    restarted process resumes where it stopped.

    Parameters
    ----------
    detector : FaultDetector
        Fitted; its parts are copied (the detector is not changed).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.linear_model import LinearRegression
    >>> from gmdh_sklearn import FaultDetector
    >>> t = np.arange(1200.0)
    >>> noise = np.random.default_rng(1).normal(scale=0.05, size=1200)
    >>> X = np.column_stack([np.sin(t / 50), 3 * np.sin(t / 50) + noise])
    >>> det = FaultDetector(LinearRegression(), statistic="cusum").fit(X)
    >>> X[600:, 1] += 0.2                       # a sensor bias from t = 600
    >>> whole = det.monitor(X)
    >>> ev = det.evaluator()                    # block by block
    >>> parts = [ev.update(X[a:a + 64], whole.residuals[a:a + 64]).alarms
    ...          for a in range(0, 1200, 64)]
    >>> bool(np.array_equal(np.concatenate(parts), whole.alarms))
    True
    """

    def __init__(self, detector):
        self.centers = np.array(detector.centers_)
        self.scales = np.array(detector.scales_)
        self.thresholds = np.array(detector.statistic_thresholds_)
        self.residual_bands = np.array(detector.residual_bands_)
        self.columns = list(detector.generator_.columns_.values())
        self.washout = int(detector.washout_)
        # a copy, not a clone: a fitted statistic (Whitened) keeps its filter
        self.statistic = copy.deepcopy(detector.statistic_).reset()
        self.band_models = None if detector.band_models_ is None else [
            copy.deepcopy(b).reset() for b in detector.band_models_
        ]
        centers = getattr(detector, "center_models_", None)
        self.center_models = None if centers is None else [
            copy.deepcopy(c).reset() for c in centers
        ]
        self.alarm_filter = AlarmFilter(
            detector.min_alarm_duration, detector.alarm_hold
        )
        self.n_seen = 0

    def _columns(self):
        """``(output, input positions as an array)`` per residual, built once
        (a list index is converted on every ``X[:, ins]``)."""
        cols = getattr(self, "_cols", None)
        if cols is None:
            cols = self._cols = [(o, np.asarray(ins, dtype=np.intp))
                                 for o, ins in self.columns]
        return cols

    def _floor_thresholds(self):
        floor = getattr(self, "_floor", None)
        if floor is None:
            floor = self._floor = np.maximum(self.thresholds, np.finfo(float).tiny)
        return floor

    def _fast_rows(self, X, resid):
        """The compiled path's fields of these rows, or ``None`` (general path)."""
        plan = getattr(self, "_plan", False)
        if plan is False or (plan is not None and not plan.valid_for(self)):
            plan = self._plan = FastPlan.of(self)
        return None if plan is None else plan.run(self, X, resid)

    def reset(self):
        """Start a new record (a restart of the plant, a new experiment).

        Returns
        -------
        self : ResidualEvaluator
        """
        self.statistic.reset()
        self.alarm_filter.reset()
        for band in (self.band_models or []) + (self.center_models or []):
            band.reset()
        self.n_seen = 0
        return self

    def update(self, X, residuals):
        """Statistics, bands and alarms of the next rows of the record.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
            The rows of the record (the detector's columns), in time order.
        residuals : ndarray of shape (n_samples, n_residuals)
            Their residuals (``FaultDetector.transform`` of the record).

        Returns
        -------
        result : Bunch
            ``statistics``, ``bands``, ``residual_alarms``, ``alarms``: the
            rows of ``FaultDetector.monitor`` of the whole record.
        """
        X = np.asarray(X, dtype=float)
        n = X.shape[0]
        resid = np.asarray(residuals, dtype=float).reshape(n, len(self.scales))
        # a running record (every part's state made): one compiled pass
        fast = self._fast_rows(X, resid) if n else None
        if fast is not None:
            self.n_seen += n
            g, bands, residual_alarms, alarms = fast
            return Bunch(statistics=g, bands=bands,
                         residual_alarms=residual_alarms, alarms=alarms)
        z = (resid - self.centers) / self.scales
        if getattr(self, "center_models", None) is not None:
            offset = np.zeros_like(resid)
            for j, (o, ins) in enumerate(self.columns):
                offset[:, j] = self.center_models[j].update(
                    X[:, ins], X[:, o] - resid[:, j]
                )
            z = z - offset
        local = None
        if self.band_models is not None:
            local = np.ones_like(resid)
            for j, (o, ins) in enumerate(self._columns()):
                local[:, j] = self.band_models[j].update(
                    X[:, ins], X[:, o] - resid[:, j]
                )
            z = z / local
        evaluable = np.isfinite(z)
        # past the washout (every row of a long running record) the masks
        # change nothing: skipped, a tenth of a one-row update
        washing = self.n_seen < self.washout
        if washing:
            wash = self.n_seen + np.arange(n) < self.washout
            z = np.where(wash[:, None], 0.0, z)
        g = self.statistic.update(z)
        if washing:
            g[wash] = 0.0
        g = self.alarm_filter.update(g)
        if not evaluable.all():
            g[~evaluable] = np.inf
        self.n_seen += n
        residual_alarms = g / self._floor_thresholds() > 1.0
        bands = (
            np.broadcast_to(self.residual_bands, resid.shape).copy()
            if local is None else local * self.residual_bands
        )
        return Bunch(
            statistics=g, bands=bands, residual_alarms=residual_alarms,
            alarms=residual_alarms.any(axis=1),
        )
