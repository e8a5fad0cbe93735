"""Plots for identification and fault detection (matplotlib, optional).

Three Display objects in the style of :mod:`sklearn.metrics` displays: they
hold the data, ``plot`` draws it and stores the artists (``figure_``,
``ax_`` ...), and ``from_*`` class methods compute the data from a fitted
estimator. matplotlib is imported only inside ``plot`` so that the package
works without it (``pip install "gmdh-sklearn[plot]"`` adds it).

* :class:`ModelOutputDisplay` — system vs. model output (seed Fig. 8);
* :class:`ResidualDisplay` — residuals with their thresholds, the alarms
  and the fault window (seed Fig. 9);
* :class:`DetectionTableDisplay` — a heat-map of a Table-2-style detection
  table, optionally beside the seed's published one.
"""

import numpy as np
import pandas as pd

__all__ = ["DetectionTableDisplay", "ModelOutputDisplay", "ResidualDisplay"]


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(
            "Plotting needs matplotlib: pip install 'gmdh-sklearn[plot]'."
        ) from exc
    return plt


def _as_1d(name, values, n=None):
    arr = np.asarray(values, dtype=float).ravel()
    if n is not None and arr.shape[0] != n:
        raise ValueError(
            f"{name} has {arr.shape[0]} values, expected {n} (one per time step)."
        )
    return arr


class ModelOutputDisplay:
    """System output against the free-run model output (seed Fig. 8).

    Parameters
    ----------
    time : array-like of shape (n_samples,)
        Time stamps (seconds).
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
    """Residuals with thresholds, alarms and the fault window (seed Fig. 9).

    Parameters
    ----------
    time : array-like of shape (n_samples,)
        Time stamps (seconds).
    residuals : DataFrame of shape (n_samples, n_residuals)
        One column per residual (e.g. ``residual_F``, ``residual_X``).
    thresholds : mapping, optional
        ``{column: threshold}``; drawn as ``±threshold``.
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
        self.thresholds = dict(thresholds or {})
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

    @classmethod
    def from_detector(cls, detector, X, *, time=None, fault_window=None, axes=None):
        """Residuals, thresholds and per-residual alarms of a fitted detector.

        Uses ``detector.transform`` (residuals), ``detector.thresholds_``
        and, if the detector has it, ``predict_residual_alarms``.
        """
        res = detector.transform(X)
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
        # one band per residual column, in the residual's unit (for an
        # accumulating statistic it bounds that statistic, not each sample)
        thresholds = dict(
            zip(res.columns, map(float, detector.thresholds_), strict=True)
        )
        alarms = None
        if hasattr(detector, "predict_residual_alarms"):
            alarms = detector.predict_residual_alarms(X)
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
            if col in self.thresholds:
                thr = float(self.thresholds[col])
                ax.axhline(thr, ls="--", color="tab:red", lw=1)
                ax.axhline(-thr, ls="--", color="tab:red", lw=1)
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


_LABEL_CODE = {"": np.nan, "ND": 0.0, "DM_F": 1.0, "DM_X": 2.0, "DM_F,X": 3.0}


class DetectionTableDisplay:
    """Heat-map of a Table-2-style detection table (fault × mode).

    Parameters
    ----------
    table : DataFrame
        Index = faults, columns include the mode columns; cells ``DM_F``,
        ``DM_X``, ``DM_F,X``, ``ND`` or empty (no scenario).
    reference : DataFrame, optional
        A second table of the same layout (e.g. the seed's), drawn beside.
    modes : sequence of str, default=("S", "M", "B", "I")
        Mode columns to draw.

    Attributes
    ----------
    figure_ : matplotlib Figure
    axes_ : list of Axes

    Examples
    --------
    >>> import pandas as pd
    >>> from gmdh_sklearn.plotting import DetectionTableDisplay
    >>> t = pd.DataFrame({"S": ["DM_F", ""], "M": ["ND", "DM_X"]}, index=["f1", "f2"])
    >>> d = DetectionTableDisplay(t, modes=("S", "M")).plot()
    >>> len(d.axes_)
    1
    """

    def __init__(self, table, *, reference=None, modes=("S", "M", "B", "I")):
        self.modes = tuple(modes)
        self.table = self._check(table, "table")
        self.reference = (
            None if reference is None else self._check(reference, "reference")
        )

    def _check(self, table, name):
        missing = [m for m in self.modes if m not in table.columns]
        if missing:
            raise ValueError(f"{name} lacks mode columns {missing}.")
        cells = table[list(self.modes)].fillna("")
        bad = sorted(set(cells.to_numpy().ravel()) - set(_LABEL_CODE))
        if bad:
            raise ValueError(
                f"{name} has unknown cells {bad}; use {sorted(_LABEL_CODE)}."
            )
        return cells

    def plot(self, *, titles=("this package", "seed paper")):
        """Draw the heat-map(s); returns ``self``."""
        plt = _pyplot()
        from matplotlib.colors import ListedColormap

        tables = (
            [self.table] if self.reference is None else [self.table, self.reference]
        )
        n_rows = self.table.shape[0]
        fig, axes = plt.subplots(
            1,
            len(tables),
            figsize=(3.2 * len(tables) + 1, 0.32 * n_rows + 1.2),
            squeeze=False,
        )
        cmap = ListedColormap(["#d9d9d9", "#4575b4", "#91bfdb", "#1a9850"])
        for ax, tab, title in zip(axes[0], tables, titles, strict=False):
            codes = np.vectorize(_LABEL_CODE.get, otypes=[float])(tab.to_numpy())
            ax.imshow(
                np.ma.masked_invalid(codes),
                cmap=cmap,
                vmin=-0.5,
                vmax=3.5,
                aspect="auto",
            )
            for (i, j), lab in np.ndenumerate(tab.to_numpy()):
                if lab:
                    ax.text(
                        j,
                        i,
                        lab.replace("DM_", ""),
                        ha="center",
                        va="center",
                        fontsize=7,
                    )
            ax.set_xticks(range(len(self.modes)), self.modes)
            ax.set_yticks(range(n_rows), [str(i) for i in tab.index])
            ax.set_title(title, fontsize="small")
        self.axes_, self.figure_ = list(axes[0]), fig
        return self
