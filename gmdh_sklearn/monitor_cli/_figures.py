"""Figures of ``gmdh-monitor``: statistics against thresholds, alarms shaded.

matplotlib is optional (``pip install gmdh-sklearn[plot]``): without it the
commands write no figure and say so.
"""

import numpy as np

#: Points drawn per curve at most; longer records are drawn as the maximum
#: over consecutive samples, so that no alarm peak disappears.
MAX_POINTS = 20_000

NO_MATPLOTLIB = "no figure: matplotlib is not installed (pip install matplotlib)"


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _pooled(t, values):
    """Every ``k``-th time and the maximum of ``values`` over each ``k`` rows."""
    n = t.shape[0]
    k = max(1, -(-n // MAX_POINTS))
    if k == 1:
        return t, values
    stop = n // k * k
    pooled = np.fmax.reduceat(values[:stop], np.arange(0, stop, k), axis=0)
    return t[:stop:k], pooled


def _spans(alarm):
    """``(start, stop)`` row ranges of consecutive True values."""
    edges = np.diff(np.r_[0, alarm.astype(np.int8), 0])
    return zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)


def plot_statistics(path, t, statistics, thresholds, names, alarms=None, title=""):
    """One panel per residual: its statistic, its threshold, the alarms.

    Parameters
    ----------
    path : Path
        PNG to write.
    t : ndarray of shape (n,)
        Times (seconds or datetime64).
    statistics : ndarray of shape (n, m)
        The filtered statistic of each residual (NaN: no value).
    thresholds : ndarray of shape (m,)
        Where each residual's statistic alarms.
    names : list of str
    alarms : ndarray of bool of shape (n, m) or None
        Shaded per panel.
    title : str

    Returns
    -------
    note : str or None
        Why no figure was written, or None.
    """
    plt = _pyplot()
    if plt is None:
        return NO_MATPLOTLIB
    m = len(names)
    fig, axes = plt.subplots(m, 1, figsize=(10, 2.4 * m + 0.6), sharex=True,
                             squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        tt, s = _pooled(t, statistics[:, j])
        ax.plot(tt, s, lw=0.7, color="C0", label="statistic")
        ax.axhline(thresholds[j], color="k", ls="--", lw=0.9, label="threshold")
        if alarms is not None:
            ta, on = _pooled(t, alarms[:, j].astype(float))
            for a, b in _spans(on > 0):
                ax.axvspan(ta[a], ta[min(b, len(ta) - 1)], color="red", alpha=0.25,
                           lw=0)
        ax.set_ylabel(f"{names[j]}\n(residual scales)")
        # a fault's statistic grows far past the threshold: show up to 5 x it
        top = float(np.nanmax(s)) if np.isfinite(s).any() else 1.0
        thr = float(thresholds[j])
        ax.set_ylim(0, 1.05 * max(2 * thr, min(top, 5 * thr), 1e-12))
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return None
