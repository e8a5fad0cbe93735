"""Plots for identification and fault detection (matplotlib, optional).

Three Display objects in the style of :mod:`sklearn.metrics` displays: they
hold the data, ``plot`` draws it and stores the artists (``figure_``,
``ax_`` ...), and ``from_*`` class methods compute the data from a fitted
estimator. matplotlib is imported only inside ``plot`` so that the package
works without it (``pip install "gmdh-sklearn[plot]"`` adds it).

* :class:`ModelOutputDisplay` — system vs. model output (as Fig. 8 of [1]_);
* :class:`ResidualDisplay` — residuals with their thresholds, the alarms
  and the fault window (as Fig. 9 of [1]_).

The DAMADICS detection-table heat-map lives with the benchmark it belongs to,
:class:`gmdh_sklearn.damadics.DetectionTableDisplay` (importing it from here
is deprecated).

References
----------
.. [1] M. Mrugalski, E. Arinton and J. Korbicz, "Fault detection with dynamic
   GMDH neural networks: application to the DAMADICS benchmark problem",
   Proc. 5th IFAC Symposium SAFEPROCESS 2003, Washington D.C., pp. 969–974.
"""

import warnings

import numpy as np
import pandas as pd

__all__ = ["ModelOutputDisplay", "ResidualDisplay"]


from ._pyplot import pyplot as _pyplot


def _as_1d(name, values, n=None):
    arr = np.asarray(values, dtype=float).ravel()
    if n is not None and arr.shape[0] != n:
        raise ValueError(
            f"{name} has {arr.shape[0]} values, expected {n} (one per time step)."
        )
    return arr


class ModelOutputDisplay:
    """System output against the free-run model output.

    Parameters
    ----------
    time : array-like of shape (n_samples,)
        Time of each sample in seconds, the x axis.
    y_true : array-like of shape (n_samples,)
        Measured system output.
    y_pred : array-like of shape (n_samples,)
        Simulated model output.
    name : str, default="y"
        Name of the output (axis label).

    Attributes
    ----------
    figure_, ax_ : matplotlib Figure and Axes
        Set by :meth:`plot`.
    lines_ : list of Line2D
        System line, model line.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.plotting import ModelOutputDisplay
    >>> t = np.arange(5.0)
    >>> d = ModelOutputDisplay(t, np.sin(t), np.sin(t) + 0.01, name="F").plot()
    >>> len(d.lines_)
    2
    """

    def __init__(self, time, y_true, y_pred, *, name="y"):
        self.time = _as_1d("time", time)
        n = self.time.shape[0]
        self.y_true = _as_1d("y_true", y_true, n)
        self.y_pred = _as_1d("y_pred", y_pred, n)
        self.name = name

    @classmethod
    def from_estimator(
        cls, estimator, X, y, *, time=None, name=None, ax=None, **predict_params
    ):
        """Simulate a fitted model on ``X`` and plot it against ``y``.

        ``predict_params`` (e.g. ``groups``) are passed to ``predict``.
        ``time`` defaults to the index of ``X`` if it is a DataFrame.
        """
        y_pred = np.asarray(estimator.predict(X, **predict_params), dtype=float)
        if time is None:
            time = (
                X.index.to_numpy(dtype=float)
                if isinstance(X, pd.DataFrame)
                else np.arange(len(y_pred))
            )
        if name is None:
            name = getattr(y, "name", None) or "y"
        return cls(time, y, y_pred, name=name).plot(ax=ax)

    def plot(self, ax=None, *, title=None):
        """Draw the two curves; returns ``self``."""
        plt = _pyplot()
        if ax is None:
            _, ax = plt.subplots(figsize=(8, 3))
        line_true = ax.plot(
            self.time, self.y_true, "-", lw=1.0, color="k", label="system"
        )[0]
        line_pred = ax.plot(
            self.time, self.y_pred, ":", lw=1.5, color="tab:red", label="model"
        )[0]
        ax.set_xlabel("time [s]")
        ax.set_ylabel(self.name)
        ax.legend(loc="best", fontsize="small")
        if title:
            ax.set_title(title)
        self.ax_, self.figure_, self.lines_ = ax, ax.figure, [line_true, line_pred]
        return self


class ResidualDisplay:
    """Residuals with thresholds, alarms and the fault window.

    Parameters
    ----------
    time : array-like of shape (n_samples,)
        Time stamps (seconds).
    residuals : DataFrame of shape (n_samples, n_residuals)
        One column per residual (e.g. ``residual_F``, ``residual_X``).
    thresholds : mapping, optional
        ``{column: band}``. A band is a number (drawn as ``±band``), an
        array of shape (n_samples,) (a time-varying band, drawn as
        ``±band[k]``), or an array of shape (n_samples, 2) of lower and upper
        limits (a band around a centre, as
        :meth:`~gmdh_sklearn.FaultDetector.monitor` gives (``.bands``) with
        ``band="adaptive"``).
    alarms : DataFrame or array-like of bool, optional
        Alarm decision, one column per residual or a single column for the
        combined decision; alarm samples are shaded.
    fault_window : tuple of float, optional
        ``(t_from, t_hor)`` of the fault; shaded.

    Attributes
    ----------
    figure_ : matplotlib Figure
    axes_ : ndarray of Axes
        One per residual, top to bottom.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from gmdh_sklearn.plotting import ResidualDisplay
    >>> r = pd.DataFrame({"residual_F": np.zeros(10), "residual_X": np.ones(10)})
    >>> d = ResidualDisplay(np.arange(10), r, thresholds={"residual_F": 0.5},
    ...                     fault_window=(5, 10)).plot()
    >>> len(d.axes_)
    2
    """

    def __init__(
        self, time, residuals, *, thresholds=None, alarms=None, fault_window=None
    ):
        self.time = _as_1d("time", time)
        n = self.time.shape[0]
        if not isinstance(residuals, pd.DataFrame):
            residuals = pd.DataFrame(np.asarray(residuals, dtype=float).reshape(n, -1))
        if residuals.shape[0] != n:
            raise ValueError(
                f"residuals has {residuals.shape[0]} rows, expected {n} "
                "(one per time step)."
            )
        self.residuals = residuals
        self.thresholds = {
            col: self._check_band(col, band, n)
            for col, band in dict(thresholds or {}).items()
        }
        unknown = set(self.thresholds) - set(residuals.columns)
        if unknown:
            raise ValueError(
                f"thresholds given for {sorted(unknown)}, which are not residual "
                f"columns {list(residuals.columns)}."
            )
        if alarms is not None:
            if isinstance(alarms, pd.DataFrame):
                alarms = alarms.astype(bool)
            else:
                arr = np.asarray(alarms, dtype=bool)
                if arr.shape[0] != n:
                    raise ValueError(f"alarms has {arr.shape[0]} rows, expected {n}.")
                alarms = pd.DataFrame(arr.reshape(n, -1))
            if alarms.shape[0] != n:
                raise ValueError(f"alarms has {alarms.shape[0]} rows, expected {n}.")
        self.alarms = alarms
        if fault_window is not None:
            fault_window = tuple(float(v) for v in fault_window)
            if len(fault_window) != 2 or fault_window[1] < fault_window[0]:
                raise ValueError(
                    "fault_window must be (t_from, t_hor) with t_from <= t_hor."
                )
        self.fault_window = fault_window

    @staticmethod
    def _check_band(col, band, n):
        """A band as (n, 2) lower/upper limits, or a float for a constant one."""
        arr = np.asarray(band, dtype=float)
        if arr.ndim == 0:
            return float(arr)
        if arr.ndim == 1 and arr.shape[0] == n:
            return np.column_stack([-arr, arr])
        if arr.ndim == 2 and arr.shape == (n, 2):
            return arr
        raise ValueError(
            f"the band of {col!r} has shape {arr.shape}; pass a number, an "
            f"array of shape ({n},) or lower and upper limits of shape ({n}, 2)."
        )

    @classmethod
    def from_detector(cls, detector, X, *, time=None, fault_window=None, axes=None):
        """Residuals, bands and per-residual alarms of a fitted detector.

        Uses ``detector.monitor`` where the detector has it (residuals, the
        band at every sample -- constant, or following the operating point
        with ``band="adaptive"`` -- and the per-residual alarms from one
        simulation); otherwise ``detector.transform`` and its constant bands
        (``residual_bands_``).
        """
        mon = detector.monitor(X) if hasattr(detector, "monitor") else None
        res = detector.transform(X) if mon is None else mon.residuals
        res = (
            res
            if isinstance(res, pd.DataFrame)
            else pd.DataFrame(res, columns=detector.get_feature_names_out())
        )
        if time is None:
            time = (
                X.index.to_numpy(dtype=float)
                if isinstance(X, pd.DataFrame)
                else np.arange(len(res))
            )
        # the band of each residual column, in the residual's unit (for an
        # accumulating statistic it bounds that statistic, not each sample)
        if mon is not None:
            half = mon.bands
            center = np.asarray(getattr(detector, "centers_", 0.0)) + np.zeros(
                half.shape[1]
            )
            thresholds = {
                col: np.column_stack([center[j] - half[:, j], center[j] + half[:, j]])
                for j, col in enumerate(res.columns)
            }
        else:
            thresholds = dict(
                zip(res.columns, map(float, detector.residual_bands_), strict=True)
            )
        alarms = None if mon is None else mon.residual_alarms
        return cls(
            time,
            res.reset_index(drop=True),
            thresholds=thresholds,
            alarms=None if alarms is None else np.asarray(alarms, dtype=bool),
            fault_window=fault_window,
        ).plot(axes=axes)

    def plot(self, axes=None, *, title=None):
        """Draw one panel per residual; returns ``self``."""
        plt = _pyplot()
        cols = list(self.residuals.columns)
        if axes is None:
            _, axes = plt.subplots(
                len(cols), 1, figsize=(8, 2.2 * len(cols)), sharex=True, squeeze=False
            )
            axes = axes[:, 0]
        axes = np.atleast_1d(np.asarray(axes, dtype=object))
        if axes.shape[0] != len(cols):
            raise ValueError(
                f"need {len(cols)} axes (one per residual), got {axes.shape[0]}."
            )
        for j, (ax, col) in enumerate(zip(axes, cols, strict=True)):
            ax.plot(
                self.time, self.residuals[col].to_numpy(dtype=float), lw=0.8, color="k"
            )
            band = self.thresholds.get(col)
            if isinstance(band, float):
                ax.axhline(band, ls="--", color="tab:red", lw=1)
                ax.axhline(-band, ls="--", color="tab:red", lw=1)
            elif band is not None:
                for side in (0, 1):
                    ax.plot(self.time, band[:, side], ls="--", color="tab:red", lw=1)
            if self.fault_window is not None:
                ax.axvspan(*self.fault_window, color="tab:orange", alpha=0.15, lw=0)
            if self.alarms is not None:
                a = self.alarms.iloc[:, j if self.alarms.shape[1] > 1 else 0].to_numpy()
                if a.any():
                    lo, hi = ax.get_ylim()
                    ax.fill_between(
                        self.time,
                        lo,
                        hi,
                        where=a,
                        color="tab:red",
                        alpha=0.15,
                        step="mid",
                        lw=0,
                    )
                    ax.set_ylim(lo, hi)
            ax.set_ylabel(str(col))
        axes[-1].set_xlabel("time [s]")
        if title:
            axes[0].set_title(title)
        self.axes_, self.figure_ = axes, axes[0].figure
        return self


def __getattr__(name):
    # The old home of the DAMADICS display, kept for one release; importing
    # the generic displays never imports the DAMADICS subpackage.
    if name == "DetectionTableDisplay":
        warnings.warn(
            "gmdh_sklearn.plotting.DetectionTableDisplay is deprecated and will "
            "be removed in the next release; import it from gmdh_sklearn.damadics.",
            FutureWarning,
            stacklevel=2,
        )
        from importlib import import_module

        return import_module("gmdh_sklearn.damadics").DetectionTableDisplay
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
