"""OnlineMonitor: a fitted FaultDetector watching a running record, row by row.

The models' simulation state (:mod:`gmdh_sklearn._simulator` for the
dynamic GMDH; a bounded window of past rows for models without feedback)
and the residual evaluation's (:class:`~gmdh_sklearn.evaluation.ResidualEvaluator`),
with an optional :class:`~gmdh_sklearn.FaultIsolator`'s running diagnosis
(:mod:`gmdh_sklearn._online_isolation`).
"""

import numpy as np
from sklearn.utils import Bunch
from sklearn.utils.validation import check_is_fitted

from ._simulator import pad_rows

__all__ = ["OnlineMonitor"]

_SUPPORTED = (
    "DynamicGMDHRegressor, GMDHRegressor, any estimator with a simulator() "
    "method (e.g. gmdh_sklearn.damadics.NARXMLP), scikit-learn regressors, and "
    "Pipelines of scikit-learn transformers and LagFeatures ending in one of "
    "those row-wise regressors"
)


def _is_lag_step(step):
    return type(step).__name__ == "LagFeatures" and type(step).__module__.startswith(
        "gmdh_sklearn"
    )


def _row_wise(est):
    """Whether ``est``'s predict / transform treats every row on its own."""
    from sklearn.pipeline import Pipeline

    from ._static import GMDHRegressor

    if isinstance(est, Pipeline):
        return False
    return isinstance(est, GMDHRegressor) or type(est).__module__.startswith(
        "sklearn."
    )


class _RowWindow:
    """A model without feedback: predicted on the block and the last
    ``memory`` rows of its segment (the lags of its LagFeatures steps)."""

    def __init__(self, model, memory):
        self.model, self.memory = model, int(memory)
        self.reset()

    def reset(self):
        self.past = None
        return self

    def update(self, X):
        h = 0 if self.past is None else self.past.shape[0]
        ext = X if self.past is None else np.concatenate([self.past, X])
        # a full tile of rows for every row, as BLAS computes a batch record's
        pred = np.asarray(self.model.predict(pad_rows(ext)), dtype=float)
        if self.memory:
            self.past = ext[-self.memory :].copy()
        return pred.reshape(pred.shape[0], -1)[h : h + X.shape[0], 0]


def _simulator_of(model, label):
    """The stateful simulation of residual ``label``'s fitted model."""
    from sklearn.pipeline import Pipeline

    if hasattr(model, "simulator"):
        return model.simulator()
    if isinstance(model, Pipeline):
        memory = 0
        for name, step in model.steps[:-1]:
            if step is None or step == "passthrough":
                continue
            if _is_lag_step(step):
                memory += int(step.n_lag)
            elif not _row_wise(step):
                raise ValueError(
                    f"The model of residual {label!r} is a Pipeline whose step "
                    f"{name!r} ({type(step).__name__}) the online monitor cannot "
                    f"stream. Supported: {_SUPPORTED}."
                )
        final = model.steps[-1][1]
        if _row_wise(final):
            return _RowWindow(model, memory)
    elif _row_wise(model):
        return _RowWindow(model, 0)
    raise ValueError(
        f"The model of residual {label!r} ({type(model).__name__}) cannot be "
        f"streamed: its state between rows is unknown. Supported: {_SUPPORTED}."
    )


class OnlineMonitor:
    """A fitted fault detector watching a running record, block by block.

    Made by :meth:`gmdh_sklearn.FaultDetector.stream`. It holds the state of
    every residual model (the dynamic networks' lagged inputs and fed-back
    outputs), of the statistic, the band models and the alarm filters, and
    of an isolator's running windows: ``update(X_new)`` on consecutive rows
    of a record, in blocks of any sizes, returns the rows that
    :meth:`~gmdh_sklearn.FaultDetector.monitor` (and
    :meth:`~gmdh_sklearn.FaultIsolator.diagnose`) gives on the whole
    record. The cost of a row does not grow with the history, and the
    monitor pickles: a restarted process resumes where it stopped.

    Equality is bitwise, except where a model's output goes through a BLAS
    product (the input parts of networks whose neurons are not all compiled,
    a linear model's ``X @ coef``): OpenBLAS computes a batch record's last
    ``n_samples % 4`` rows with other kernels than the rows of its full
    tiles of 4; this monitor computes every row as a full tile's (as the
    compiled networks' ``predict`` does). Those rows agree to rounding (a
    few units in the last place), and only they (at the end of every
    segment for a model simulated one segment at a time). A model whose
    ``predict`` is a matrix-vector product (``LinearRegression``: BLAS
    gemv, which OpenBLAS splits among threads by the record's length)
    agrees to rounding on every row.

    Parameters
    ----------
    detector : FaultDetector
        Fitted; its parts are copied (it is not changed).
    isolator : FaultIsolator, default=None
        Fitted on this detector: ``update`` then adds its ``diagnosis`` and
        ``proba``, as :meth:`~gmdh_sklearn.FaultIsolator.diagnose`.

    Attributes
    ----------
    n_seen_ : int
        Rows fed since the monitor was made (over all segments).

    Raises
    ------
    ValueError
        At construction, for a residual model whose state between rows the
        monitor cannot carry (naming the supported models).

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
    >>> online = det.stream()
    >>> alarms = np.concatenate([online.update(row).alarms for row in X])
    >>> bool(np.array_equal(alarms, det.monitor(X).alarms))
    True
    """

    def __init__(self, detector, isolator=None):
        check_is_fitted(detector)
        gen = detector.generator_
        self._columns = [(o, np.asarray(ins, dtype=np.intp))
                         for o, ins in gen.columns_.values()]
        self._models = [
            _simulator_of(gen.estimators_[label], label) for label in gen.columns_
        ]
        self._evaluator = detector.evaluator()
        names = getattr(detector, "feature_names_in_", None)
        self._names = None if names is None else [str(c) for c in names]
        self._n_features = int(detector.n_features_in_)
        self._isolation = None
        if isolator is not None:
            from ._online_isolation import OnlineIsolation

            self._isolation = OnlineIsolation(isolator, detector)
        self.n_seen_ = 0

    def reset(self):
        """Start a new segment: a restart of the plant, a new experiment.

        Equal to a change of ``groups`` in :meth:`FaultDetector.monitor`.

        Returns
        -------
        self : OnlineMonitor
        """
        for m in self._models:
            m.reset()
        self._evaluator.reset()
        if self._isolation is not None:
            self._isolation.reset()
        return self

    def _check(self, X):
        """``X`` as a 2-D float array of the detector's columns, or a ValueError."""
        if hasattr(X, "iloc") and getattr(X, "ndim", 2) == 1:  # a Series: one row
            X = X.to_frame().T
        if hasattr(X, "columns"):
            cols = [str(c) for c in X.columns]
            if self._names is not None and cols != self._names:
                missing = [c for c in self._names if c not in cols]
                extra = [c for c in cols if c not in self._names]
                raise ValueError(
                    f"X's columns {cols} are not the detector's {self._names} "
                    f"(missing: {missing}, unknown: {extra}); pass the columns "
                    "the detector was fitted on, in that order."
                )
        try:
            A = np.asarray(X, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"X must hold numbers (the detector's {self._n_features} "
                f"columns); converting it to float failed: {exc}"
            ) from None
        if A.ndim == 1:
            A = A.reshape(1, -1)
        if A.ndim != 2 or A.shape[1] != self._n_features:
            raise ValueError(
                f"X has shape {A.shape}; the detector takes rows of "
                f"{self._n_features} columns (one row, or a block "
                f"(n_rows, {self._n_features}))."
            )
        if not np.isfinite(A).all():
            i, j = np.argwhere(~np.isfinite(A))[0]
            col = self._names[j] if self._names is not None else f"column {j}"
            raise ValueError(
                f"X contains NaN or infinity (row {i} of this block, {col}); as "
                "FaultDetector.monitor, the online monitor takes finite "
                "measurements only: drop or fill the row, or reset() and "
                "continue after a gap. The state is unchanged."
            )
        return A

    def update(self, X):
        """Everything the detector says about the next rows of the record.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features) or (n_features,)
            The next row(s), in time order: a DataFrame with the detector's
            columns (a Series for one row), or an array in their order.

        Returns
        -------
        result : Bunch
            ``residuals``, ``statistics``, ``bands``, ``residual_alarms``,
            ``alarms``: these rows of :meth:`FaultDetector.monitor` on the
            whole record; with an isolator also ``diagnosis`` and ``proba``,
            the rows of :meth:`FaultIsolator.diagnose`.
        """
        A = self._check(X)
        n = A.shape[0]
        resid = np.empty((n, len(self._columns)))
        if n:
            for j, ((o, ins), model) in enumerate(
                zip(self._columns, self._models, strict=True)
            ):
                fused = getattr(model, "update_columns", None)
                pred = model.update(A[:, ins]) if fused is None else fused(A, ins)
                pred = np.asarray(pred, dtype=float).reshape(n)
                resid[:, j] = A[:, o] - pred
        out = self._evaluator.update(A, resid)
        self.n_seen_ += n
        fields = {
            "residuals": resid, "statistics": out["statistics"],
            "bands": out["bands"], "residual_alarms": out["residual_alarms"],
            "alarms": out["alarms"],
        }
        if self._isolation is not None:
            fields.update(self._isolation.update(A, resid, out["alarms"]))
        return Bunch(**fields)
