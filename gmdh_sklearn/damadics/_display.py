"""Heat-map of a DAMADICS detection table (Table 2 layout: fault × mode).

matplotlib is imported only inside :meth:`DetectionTableDisplay.plot`
(``pip install "gmdh-sklearn[plot]"``).
"""

import numpy as np

from .._docs import fill_doc
from .._pyplot import pyplot
from ._tables import LABELS, MODE_CODES

# Colour index per cell: "not detected" first, then by residual; blank = no
# scenario (masked).
_LABEL_CODE = {
    "": np.nan,
    "ND": 0.0,
    **{lab: float(i + 1) for i, lab in enumerate(LABELS[:-1])},
}


@fill_doc
class DetectionTableDisplay:
    """Heat-map of a Table-2-style detection table (fault × mode).

    Parameters
    ----------
    table : DataFrame
        Index = faults, columns include the mode columns; cells ``DM_F``,
        ``DM_X``, ``DM_F,X``, ``ND`` or empty (no scenario), as returned by
        ``run_benchmark(...).table2``.
    reference : DataFrame, optional
        A second table of the same layout (e.g. the published one [1]_),
        drawn beside.
    modes : sequence of str, default=("S", "M", "B", "I")
        Mode columns to draw (abrupt small, medium, big; incipient).

    Attributes
    ----------
    figure_ : matplotlib Figure
    axes_ : list of Axes

    {references_mrugalski2003}

    Examples
    --------
    >>> import pandas as pd
    >>> from gmdh_sklearn.damadics import DetectionTableDisplay
    >>> t = pd.DataFrame({"S": ["DM_F", ""], "M": ["ND", "DM_X"]}, index=["f1", "f2"])
    >>> d = DetectionTableDisplay(t, modes=("S", "M")).plot()
    >>> len(d.axes_)
    1
    """

    def __init__(self, table, *, reference=None, modes=MODE_CODES):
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

    def plot(self, *, titles=("this package", "Mrugalski et al. 2003")):
        """Draw the heat-map(s), one per table, side by side.

        Parameters
        ----------
        titles : tuple of str, default=("this package", "Mrugalski et al. 2003")
            Axes titles of ``table`` and ``reference``.

        Returns
        -------
        self : DetectionTableDisplay
        """
        plt = pyplot()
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
