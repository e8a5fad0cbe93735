"""Experiment boundaries: one validation of ``groups`` and one segment encoding.

A record may hold several experiments (sequences) one after another. The
public API says which row belongs to which experiment with ``groups``, one
hashable label per row; each maximal run of equal consecutive labels is one
*segment*, and every dynamic computation restarts at a segment's first row.

Internally a segmentation is held in one form, the boundary array
``bounds = [0, b_1, ..., n_samples]`` (segment ``i`` is rows
``bounds[i]:bounds[i + 1]``). Per-row run ids and ``(start, stop)`` pairs are
derived from it where a kernel wants them.
"""

import itertools
import numbers

import numpy as np
import pandas as pd

_GROUPS_HELP = (
    "groups gives the experiment label of every row (time step) of X: rows "
    "with the same label in one run form one sequence, and a dynamic model "
    "restarts at every change of label"
)


def check_groups(groups, n_samples, *, name="groups"):
    """Validate per-row experiment labels.

    Parameters
    ----------
    groups : array-like of shape (n_samples,) or None
        One hashable, non-missing label per row.
    n_samples : int
        Number of rows the labels must cover.
    name : str, default="groups"
        Parameter name used in error messages.

    Returns
    -------
    groups : ndarray of shape (n_samples,) or None
        The labels as a new 1-D array; ``None`` stays ``None`` (one sequence).

    Raises
    ------
    ValueError
        If the labels are not 1-D, do not match ``n_samples``, are missing
        (NaN, None, NaT: a missing label would make every such row a sequence
        of its own) or are not hashable.
    """
    if groups is None:
        return None
    if hasattr(groups, "toarray"):
        raise ValueError(
            f"{name} must be a dense 1-D array of labels, got a sparse matrix; "
            f"{_GROUPS_HELP}"
        )
    try:
        arr = np.asarray(groups)
    except ValueError:  # ragged nested sequences
        raise ValueError(
            f"{name} must be a 1-D array with one hashable label per row, got a "
            f"nested sequence of uneven lengths; {_GROUPS_HELP}"
        ) from None
    if arr.ndim == 2 and 1 in arr.shape and arr.size == n_samples:
        arr = arr.ravel()
    if arr.ndim != 1 or arr.shape[0] != n_samples:
        raise ValueError(
            f"{name} must be a 1-D array with one label per row of X "
            f"({n_samples} rows), got shape {arr.shape}; {_GROUPS_HELP}, or pass "
            f"{name}=None for one sequence"
        )
    if arr.dtype == object:
        for value in arr:
            try:
                hash(value)
            except TypeError:
                raise ValueError(
                    f"{name} holds an unhashable label of type "
                    f"{type(value).__name__}; use ints or strings. {_GROUPS_HELP}"
                ) from None
    if arr.dtype.kind in "fc" and not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(
            f"{name} has a missing or infinite label at row {bad}; every row "
            f"needs a label ({_GROUPS_HELP}). Fill the gap with the label of its "
            "experiment, or cut the rows out of X as well"
        )
    if arr.dtype == object or arr.dtype.kind == "M":
        missing = pd.isna(arr)
        if missing.any():
            bad = int(np.flatnonzero(missing)[0])
            raise ValueError(
                f"{name} has a missing label at row {bad}; every row needs a "
                f"label ({_GROUPS_HELP}). Fill the gap with the label of its "
                "experiment, or cut the rows out of X as well"
            )
    return arr.copy()


def segment_bounds(groups, n_samples):
    """Boundary array ``[0, ..., n_samples]`` of the runs of equal labels.

    Parameters
    ----------
    groups : array-like of shape (n_samples,) or None
        Labels, validated with :func:`check_groups`; ``None`` = one segment.
    n_samples : int
        Number of rows.

    Returns
    -------
    bounds : ndarray of intp
        Strictly increasing except for an empty record (``[0, 0]``).
    """
    groups = check_groups(groups, n_samples)
    if groups is None or n_samples == 0:
        return np.array([0, n_samples], dtype=np.intp)
    change = np.flatnonzero(groups[1:] != groups[:-1]) + 1
    return np.concatenate([[0], change, [n_samples]]).astype(np.intp)


def bounds_to_ids(bounds):
    """Per-row run id ``0, 0, ..., 1, 1, ...`` of a boundary array."""
    bounds = np.asarray(bounds, dtype=np.intp)
    return np.repeat(np.arange(len(bounds) - 1, dtype=np.intp), np.diff(bounds))


def ids_to_bounds(ids):
    """Boundary array of per-row run ids (a new run wherever the id changes)."""
    ids = np.asarray(ids)
    n = ids.shape[0]
    if n == 0:
        return np.array([0, 0], dtype=np.intp)
    change = np.flatnonzero(ids[1:] != ids[:-1]) + 1
    return np.concatenate([[0], change, [n]]).astype(np.intp)


def segment_pairs(bounds):
    """``(start, stop)`` row pairs of a boundary array, empty segments skipped."""
    bounds = np.asarray(bounds, dtype=np.intp)
    return [(int(a), int(b)) for a, b in itertools.pairwise(bounds) if b > a]


def segment_ids(positions=None, groups=None, n_samples=None):
    """Run ids of contiguous, same-group stretches of a record.

    A new segment starts wherever ``positions`` is not the previous position
    plus one (a gap: removed rows, another fold) or ``groups`` changes.

    Parameters
    ----------
    positions : ndarray of int of shape (n,), default=None
        Row positions in the original record (sorted); ``None`` = ``0..n-1``.
    groups : ndarray of shape (n,), default=None
        Experiment labels of the same rows (validated by :func:`check_groups`).
    n_samples : int, default=None
        Length when both ``positions`` and ``groups`` are ``None``.

    Returns
    -------
    segment : ndarray of int of shape (n,)
        ``0, 0, ..., 1, 1, ...``: increasing run ids.
    """
    if positions is not None:
        n = len(positions)
    elif groups is not None:
        n = len(groups)
    elif isinstance(n_samples, numbers.Integral):
        n = int(n_samples)
    else:
        raise ValueError("segment_ids needs positions, groups or n_samples")
    groups = check_groups(groups, n)
    new = np.zeros(n, dtype=bool)
    if n > 1:
        if positions is not None:
            new[1:] |= np.diff(np.asarray(positions)) != 1
        if groups is not None:
            new[1:] |= groups[1:] != groups[:-1]
    return np.cumsum(new).astype(np.intp)


def position_in_segment(segment):
    """Index of every sample counted from the start of its segment."""
    n = segment.shape[0]
    idx = np.arange(n)
    start = np.ones(n, dtype=bool)
    start[1:] = segment[1:] != segment[:-1]
    return idx - np.maximum.accumulate(np.where(start, idx, 0))


def lag_matrix(U, n_lag, groups=None):
    """Stack ``U(k), U(k-1), …, U(k-n_lag)`` column blocks, per sequence.

    Before the start of each sequence the first sample is repeated, so the
    output keeps one row per input row (those rows lie in the washout).

    Parameters
    ----------
    U : array-like of shape (n_samples, n_features) or (n_samples,)
        Rows are time steps.
    n_lag : int
        Largest lag, >= 0.
    groups : array-like of shape (n_samples,), default=None
        Sequence labels (contiguous runs); lags never cross a boundary.

    Returns
    -------
    L : ndarray of shape (n_samples, n_features * (n_lag + 1))
        Block ``j`` (columns ``j * n_features`` to ``(j + 1) * n_features``)
        holds lag ``j``.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn._segments import lag_matrix
    >>> lag_matrix(np.arange(3.0)[:, None], 1).tolist()
    [[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]]
    """
    U = np.asarray(U, dtype=float)
    if U.ndim == 1:
        U = U[:, None]
    if not isinstance(n_lag, numbers.Integral) or isinstance(n_lag, bool) or n_lag < 0:
        raise ValueError(f"n_lag must be an int >= 0, got {n_lag!r}.")
    n, m = U.shape
    out = np.empty((n, m * (n_lag + 1)))
    for a, b in segment_pairs(segment_bounds(groups, n)):
        for j in range(n_lag + 1):
            block = out[a:b, j * m : (j + 1) * m]
            block[j:] = U[a : b - j] if b - a > j else U[a:a]
            block[: min(j, b - a)] = U[a]
    return out
