"""Table 2 of Mrugalski, Arinton & Korbicz (2003): layout, published values.

Table 2 of [1]_ lists, for each
of the 19 DAMADICS faults and each Step-I mode (abrupt small / medium / big,
incipient), whether the fault was detected and by which residual:
``DM_F`` (residual of the flow model ``F = r_F(X, P1, P2, T1)``), ``DM_X``
(residual of the rod-displacement model ``X = r_X(CV, P1, P2, T1)``),
``DM_F,X`` (both) or ``ND`` (not detected). A blank cell is a mode the
DAMADICS data generator DGen does not define for that fault. Rows, columns
and descriptions are a view of the fault table :data:`._faults.FAULTS`.

{references_mrugalski2003}
"""

import warnings

import pandas as pd

from .._docs import fill_text
from ._faults import FAULTS as _FAULT_TABLE
from ._faults import MODES as _DGEN_MODES

__doc__ = fill_text(__doc__)

#: Table columns: the code (initial) of each DGen mode of the mode table
#: :data:`~gmdh_sklearn.damadics.MODES` (abrupt small / medium / big,
#: incipient), in its order.
MODE_CODES = tuple(mode[0].upper() for mode in _DGEN_MODES)

#: A mode as ``--scenarios`` may spell it (a mode name of
#: :data:`~gmdh_sklearn.damadics.MODES` or its code) -> its code.
MODE_CODE_OF = {
    **dict(zip(_DGEN_MODES, MODE_CODES, strict=True)),
    **{c: c for c in MODE_CODES},
}


def cell_of(scenario):
    """The table cell ``(fault, mode code)`` of a scenario, e.g. ``("f18", "B")``."""
    return f"f{int(scenario.fault)}", MODE_CODE_OF[scenario.mode]


#: Human-readable column headers.
MODE_NAMES = {m: "incipient" if m == "I" else f"abrupt {m}" for m in MODE_CODES}

#: Cell labels, from "seen by the flow residual" to "not detected".
LABELS = ("DM_F", "DM_X", "DM_F,X", "ND")

#: Step-I modes per table row (``"f1"`` … ``"f19"``) as column letters: 44
#: scenarios. A view of the fault table :data:`~gmdh_sklearn.damadics.FAULTS`.
DGEN_MODES = {
    f"f{fid}": "".join(mode[0].upper() for mode in info.modes)
    for fid, info in _FAULT_TABLE.items()
}

#: Row labels of the table, ``"f1"`` … ``"f19"``, one per fault of the fault
#: table :data:`~gmdh_sklearn.damadics.FAULTS`.
ROWS = tuple(DGEN_MODES)

#: Table 2 of Mrugalski, Arinton & Korbicz (2003) as published: reference
#: data from the paper, shown beside our result. f10 abrupt S is blank in the
#: paper's table (a Step-I scenario it did not report); it is shown as "–"
#: and counts as not detected there.
PUBLISHED_TABLE2 = {
    ("f1", "S"): "DM_X",
    ("f1", "M"): "DM_F,X",
    ("f1", "B"): "DM_X",
    ("f2", "B"): "DM_F",
    ("f2", "I"): "DM_F",
    ("f3", "I"): "DM_F",
    ("f4", "I"): "DM_X",
    ("f5", "I"): "ND",
    ("f6", "I"): "DM_F",
    ("f7", "S"): "DM_F,X",
    ("f7", "M"): "DM_X",
    ("f7", "B"): "DM_X",
    ("f8", "S"): "ND",
    ("f8", "M"): "ND",
    ("f8", "B"): "DM_X",
    ("f9", "I"): "ND",
    ("f10", "M"): "DM_X",
    ("f10", "B"): "DM_X",
    ("f11", "B"): "DM_X",
    ("f11", "I"): "DM_X",
    ("f12", "S"): "ND",
    ("f12", "M"): "ND",
    ("f12", "B"): "ND",
    ("f13", "S"): "DM_F",
    ("f13", "M"): "DM_F",
    ("f13", "B"): "DM_F",
    ("f13", "I"): "DM_F",
    ("f14", "S"): "ND",
    ("f14", "M"): "ND",
    ("f14", "B"): "ND",
    ("f15", "B"): "DM_X",
    ("f16", "S"): "ND",
    ("f16", "M"): "ND",
    ("f16", "B"): "DM_X",
    ("f17", "B"): "DM_F,X",
    ("f17", "I"): "DM_F,X",
    ("f18", "S"): "DM_F",
    ("f18", "M"): "DM_F",
    ("f18", "B"): "DM_F",
    ("f18", "I"): "DM_F",
    ("f19", "S"): "DM_F",
    ("f19", "M"): "DM_F",
    ("f19", "B"): "DM_F",
}


def step1_cells():
    """The ``(fault, mode)`` pairs of the 44 Step-I scenarios, in table order.

    Returns
    -------
    cells : list of tuple of str
        ``(fault, mode)`` with ``mode`` in ``"S"``, ``"M"``, ``"B"``, ``"I"``.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._tables import step1_cells
    >>> len(step1_cells())
    44
    """
    return [(f, m) for f in ROWS for m in MODE_CODES if m in DGEN_MODES[f]]


def detection_label(by_f, by_x):
    """Table-2 cell label for a scenario detected by the F and/or X residual.

    Parameters
    ----------
    by_f, by_x : bool
        Whether the flow (F) resp. rod-displacement (X) residual detected it.

    Returns
    -------
    label : str
        ``"DM_F"``, ``"DM_X"``, ``"DM_F,X"`` or ``"ND"``.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._tables import detection_label
    >>> detection_label(True, False), detection_label(False, False)
    ('DM_F', 'ND')
    """
    if by_f and by_x:
        return "DM_F,X"
    if by_f:
        return "DM_F"
    if by_x:
        return "DM_X"
    return "ND"


def table2(cells):
    """Lay out per-scenario detection labels as Table 2 of Mrugalski et al. (2003).

    Parameters
    ----------
    cells : mapping or DataFrame
        Either a mapping ``{(fault, mode): label}`` or a DataFrame with
        columns ``fault``, ``mode`` and ``label`` (one row per scenario).
        Faults are ``"f1"`` … ``"f19"``, modes ``"S"``, ``"M"``, ``"B"``,
        ``"I"``, labels one of ``DM_F``, ``DM_X``, ``DM_F,X``, ``ND``.

    Returns
    -------
    table : DataFrame
        Index ``fault`` (f1 … f19), columns ``description`` then the four
        modes; empty string where DGen defines no scenario, or where no
        result was given for a scenario that exists (e.g. a run on a subset).

    Raises
    ------
    ValueError
        On an unknown fault, mode or label, or a mode DGen does not define
        for that fault.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._tables import table2
    >>> t = table2({("f18", "S"): "DM_F"})
    >>> t.loc["f18", "S"], t.loc["f18", "M"], t.loc["f3", "S"]
    ('DM_F', '', '')
    """
    if isinstance(cells, pd.DataFrame):
        missing = {"fault", "mode", "label"} - set(cells.columns)
        if missing:
            raise ValueError(
                "table2 needs columns 'fault', 'mode', 'label'; missing "
                f"{sorted(missing)}."
            )
        items = list(zip(cells["fault"], cells["mode"], cells["label"], strict=True))
    else:
        items = [(f, m, lab) for (f, m), lab in dict(cells).items()]
    table = pd.DataFrame(
        "", index=pd.Index(list(ROWS), name="fault"), columns=list(MODE_CODES)
    )
    for fault, mode, label in items:
        if fault not in ROWS:
            raise ValueError(f"Unknown fault {fault!r}; use one of f1 … f19.")
        if mode not in MODE_CODES:
            raise ValueError(f"Unknown mode {mode!r}; use one of {MODE_CODES}.")
        if mode not in DGEN_MODES[fault]:
            raise ValueError(
                f"DGen defines no {MODE_NAMES[mode]} scenario for {fault}; its modes "
                f"are {list(DGEN_MODES[fault])}."
            )
        if label not in LABELS:
            raise ValueError(f"Unknown label {label!r}; use one of {LABELS}.")
        table.loc[fault, mode] = label
    table.insert(
        0, "description", [_FAULT_TABLE[int(f[1:])].name for f in table.index]
    )
    return table


def published_table2():
    """Table 2 as published by Mrugalski, Arinton & Korbicz (2003), same layout.

    The reference data of the paper (see the module references).

    Returns
    -------
    table : DataFrame
        As :func:`table2`.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import published_table2
    >>> published_table2().loc["f17", "B"]
    'DM_F,X'
    """
    return table2(PUBLISHED_TABLE2)


def seed_table2():
    """Deprecated name of :func:`published_table2` (removed in the next release)."""
    warnings.warn(
        "seed_table2() is deprecated and will be removed in the next release; "
        "use published_table2() (the paper's table, not a random seed).",
        FutureWarning,
        stacklevel=2,
    )
    return published_table2()


def __getattr__(name):
    if name == "SEED_TABLE2":
        warnings.warn(
            "SEED_TABLE2 is deprecated and will be removed in the next release; "
            "use PUBLISHED_TABLE2.",
            FutureWarning,
            stacklevel=2,
        )
        return PUBLISHED_TABLE2
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def n_detected(table):
    """Number of detected scenarios (cells other than ``ND`` and blank).

    Examples
    --------
    >>> from gmdh_sklearn.damadics._tables import n_detected, published_table2
    >>> n_detected(published_table2())
    31
    """
    values = table[list(MODE_CODES)].to_numpy().ravel()
    return int(sum(v not in ("", "ND") for v in values))


def compare_table2(ours, *, reference=None, seed=None):
    """Our Table 2 beside the published one: four mode columns each.

    Parameters
    ----------
    ours : DataFrame
        Output of :func:`table2`.
    reference : DataFrame, optional
        The reference table; defaults to :func:`published_table2` (the
        paper's).
    seed : DataFrame, optional
        Deprecated name of ``reference`` (removed in the next release).

    Returns
    -------
    table : DataFrame
        Columns ``description``, ``S``, ``M``, ``B``, ``I`` (ours) and
        ``paper S`` … ``paper I``; blank where DGen defines no scenario,
        ``"–"`` for a scenario that exists but has no result (not run here,
        or not reported in the reference). The ``paper`` prefix names the
        reference, Mrugalski, Arinton & Korbicz (2003) by default.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._tables import compare_table2, table2
    >>> c = compare_table2(table2({("f18", "S"): "ND"}))
    >>> c.loc["f18", "S"], c.loc["f18", "paper S"], c.loc["f18", "M"]
    ('ND', 'DM_F', '–')
    """
    if seed is not None:
        warnings.warn(
            "compare_table2(seed=...) is deprecated and will be removed in the "
            "next release; pass reference=...",
            FutureWarning,
            stacklevel=2,
        )
        reference = seed if reference is None else reference
    reference = published_table2() if reference is None else reference
    out = ours[["description"]].copy()
    for prefix, tab in (("", ours), ("paper ", reference)):
        for mode in MODE_CODES:
            out[prefix + mode] = [
                (tab.loc[f, mode] or "–") if mode in DGEN_MODES[f] else ""
                for f in out.index
            ]
    return out


def to_markdown(table, *, index_name="fault"):
    """Render a small DataFrame as a GitHub markdown table (no extra deps).

    Examples
    --------
    >>> import pandas as pd
    >>> from gmdh_sklearn.damadics._tables import to_markdown
    >>> print(to_markdown(pd.DataFrame({"a": [1]}, index=["x"]), index_name="k"))
    | k | a |
    | --- | --- |
    | x | 1 |
    """
    cols = [str(c) for c in table.columns]
    lines = [
        "| " + " | ".join([index_name, *cols]) + " |",
        "| " + " | ".join(["---"] * (len(cols) + 1)) + " |",
    ]
    for idx, row in table.iterrows():
        cells = [_fmt(v) for v in row.tolist()]
        lines.append("| " + " | ".join([str(idx), *cells]) + " |")
    return "\n".join(lines)


def _fmt(v):
    if isinstance(v, float):
        if v != v:  # NaN
            return "–"
        return f"{v:.4g}"
    return str(v)
