"""Reading a plant record: the table, its time column, signals and segments.

Every check raises :class:`InputError` with one line saying what is wrong
and what to do; ``gmdh-monitor`` prints it and exits with status 2 before
any fitting or monitoring.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd


class InputError(ValueError):
    """Bad input of ``gmdh-monitor``: one line for the user, exit status 2."""


PARQUET_SUFFIXES = (".parquet", ".pq")


def parquet_engine():
    """The installed Parquet reader (``"pyarrow"``/``"fastparquet"``) or None."""
    for name in ("pyarrow", "fastparquet"):
        try:
            __import__(name)
        except ImportError:
            continue
        return name
    return None


def read_table(path):
    """A CSV or Parquet file as a DataFrame (every column as read)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file.")
    if path.suffix.lower() in PARQUET_SUFFIXES:
        engine = parquet_engine()
        if engine is None:
            raise InputError(
                f"cannot read {path}: reading Parquet needs pyarrow or fastparquet "
                "(pip install pyarrow), neither is installed; or export the data "
                "as CSV."
            )
        try:
            return pd.read_parquet(path, engine=engine)
        except Exception as exc:  # the engines raise many types
            raise InputError(f"cannot read {path} as Parquet: {exc}") from None
    try:
        table = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
            OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc)
        raise InputError(f"cannot read {path} as CSV: {first}") from None
    if table.shape[0] == 0:
        raise InputError(f"{path} has a header but no data rows.")
    return table


def require_columns(table, columns, path):
    """Raise unless every name in ``columns`` is a column of ``table``."""
    missing = [c for c in columns if c not in table.columns]
    if missing:
        have = ", ".join(map(str, table.columns[:20]))
        raise InputError(
            f"{path} has no column(s) {', '.join(missing)} (it has: {have}); "
            "check the residual specs and the time column name."
        )


def _first_bad(series, bad):
    i = int(np.flatnonzero(bad)[0])
    return i + 1, series.iloc[i]


def numeric_signals(table, columns):
    """The ``columns`` as a float DataFrame; NaN where a value is missing.

    Raises when a column holds text that is not a number (a missing value,
    empty or ``NaN``, is allowed: the record is cut there).
    """
    out = {}
    for col in columns:
        raw = table[col]
        if raw.dtype.kind in "biuf":
            out[col] = raw.astype(float)
            continue
        values = pd.to_numeric(raw, errors="coerce")
        bad = (values.isna() & raw.notna()).to_numpy()
        if bad.any():
            row, value = _first_bad(raw, bad)
            raise InputError(
                f"column {col!r} is not numeric: {int(bad.sum())} value(s) are not "
                f"numbers (first {value!r} in data row {row}); fix or blank them "
                "(a blank value cuts the record there)."
            )
        out[col] = values.astype(float)
    return pd.DataFrame(out, index=table.index)


def time_seconds(table, column):
    """Seconds since the first row of the time column (numbers or dates).

    Raises when the column is missing, has empty or unparseable values, or
    does not increase (a time that goes backwards or repeats).
    """
    if column not in table.columns:
        have = ", ".join(map(str, table.columns[:20]))
        raise InputError(
            f"no time column {column!r} (columns: {have}); name it with --time."
        )
    raw = table[column]
    if raw.isna().any():
        row, _ = _first_bad(raw, raw.isna().to_numpy())
        raise InputError(
            f"time column {column!r} has {int(raw.isna().sum())} empty value(s) "
            f"(first in data row {row}); every row needs a time."
        )
    if raw.dtype.kind in "biuf":
        t = raw.to_numpy(dtype=float)
    else:
        numbers = pd.to_numeric(raw, errors="coerce")
        if numbers.notna().all():
            t = numbers.to_numpy(dtype=float)
        else:
            stamps = pd.to_datetime(raw, errors="coerce", format="mixed")
            bad = stamps.isna().to_numpy()
            if bad.any():
                row, value = _first_bad(raw, bad)
                raise InputError(
                    f"time column {column!r} holds values that are neither numbers "
                    f"nor dates (first {value!r} in data row {row})."
                )
            t = (stamps - stamps.iloc[0]).dt.total_seconds().to_numpy()
    if not np.all(np.isfinite(t)):
        row, value = _first_bad(raw, ~np.isfinite(t))
        raise InputError(
            f"time column {column!r} has a non-finite value {value!r} in data "
            f"row {row}."
        )
    step = np.diff(t)
    if (step <= 0).any():
        i = int(np.flatnonzero(step <= 0)[0])
        how = "goes backwards" if step[i] < 0 else "repeats a time"
        raise InputError(
            f"time column {column!r} {how} at data row {i + 2} ({raw.iloc[i + 1]!r} "
            f"after {raw.iloc[i]!r}); sort the file by time and remove duplicate "
            "rows (or split it into one file per record)."
        )
    return t


@dataclass
class Segments:
    """How a record is cut: a segment id per row (-1: row not used)."""

    ids: np.ndarray
    median_step: float
    notes: list = field(default_factory=list)

    @property
    def used(self):
        return self.ids >= 0

    @property
    def n_segments(self):
        return int(self.ids.max()) + 1 if self.used.any() else 0

    def lengths(self):
        return np.bincount(self.ids[self.used], minlength=self.n_segments)


def _fmt(value):
    return str(value)


def cut_segments(t, signals, times, *, gap_factor=3.0, min_length=1,
                 median_step=None, max_notes=10):
    """Cut a record at time gaps and at rows with missing values.

    Parameters
    ----------
    t : ndarray of shape (n,)
        Seconds, increasing.
    signals : DataFrame of shape (n, p)
        The signals used; a row with any NaN is not used and cuts the record.
    times : Series of shape (n,)
        The time column as read (for the notes).
    gap_factor : float, default=3.0
        A step longer than ``gap_factor`` times the median step is a gap.
    min_length : int, default=1
        Segments shorter than this (rows) are not used.
    median_step : float or None, default=None
        The sampling step (s); ``None``: the median step of ``t``.
    max_notes : int, default=10
        Notes listed one by one; the rest are counted.

    Returns
    -------
    Segments
    """
    n = t.shape[0]
    step = np.diff(t)
    if median_step is None:
        median_step = float(np.median(step)) if n > 1 else 1.0
    missing = signals.isna().to_numpy()
    bad_row = missing.any(axis=1)
    gap = np.zeros(n, dtype=bool)  # gap[i]: a gap between rows i-1 and i
    gap[1:] = step > gap_factor * median_step
    notes = []
    for i in np.flatnonzero(gap):
        notes.append((i,
            f"gap of {step[i - 1]:g} s between t={_fmt(times.iloc[i - 1])} and "
            f"t={_fmt(times.iloc[i])} (more than {gap_factor:g} x the median step "
            f"{median_step:g} s): cut"
        ))
    # runs of rows with missing values
    edges = np.diff(np.r_[0, bad_row.astype(np.int8), 0])
    cols = np.asarray(signals.columns)
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                    strict=True):
        which = cols[missing[a:b].any(axis=0)]
        notes.append((a,
            f"{b - a} row(s) with missing values at t={_fmt(times.iloc[a])}"
            f"..{_fmt(times.iloc[b - 1])} (in {', '.join(map(str, which))}): "
            "not used, cut"
        ))
    start = gap | np.r_[True, bad_row[:-1]]
    ids = np.cumsum(start & ~bad_row) - 1
    ids = np.where(bad_row, -1, ids)
    # drop segments that are too short, renumber the rest
    if (ids >= 0).any():
        lengths = np.bincount(ids[ids >= 0])
        short = np.flatnonzero(lengths < min_length)
        for s in short:
            rows = np.flatnonzero(ids == s)
            notes.append((rows[0],
                f"segment of {lengths[s]} row(s) at t={_fmt(times.iloc[rows[0]])}"
                f"..{_fmt(times.iloc[rows[-1]])} is shorter than {min_length} "
                "rows: not used"
            ))
        keep = lengths >= min_length
        new = np.cumsum(keep) - 1
        ids = np.where((ids >= 0) & keep[np.maximum(ids, 0)], new[np.maximum(ids, 0)],
                       -1)
    notes = [text for _, text in sorted(notes, key=lambda note: note[0])]
    if len(notes) > max_notes:
        notes = [*notes[:max_notes], f"... and {len(notes) - max_notes} more cuts"]
    return Segments(ids=ids.astype(np.intp), median_step=median_step, notes=notes)
