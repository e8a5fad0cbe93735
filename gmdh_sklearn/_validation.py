"""Input validation shared by the estimators: targets and numerical range.

Two layers that every regressor of the package routes its data through:

* :func:`check_target` -- what scikit-learn regressors take as ``y`` (float,
  int and bool targets, a 2-D column, a sparse column or matrix) becomes a
  dense float64 array; anything else (strings, complex numbers) is a
  ``ValueError`` that says what to do.
* Numerical range. Statistics of the data (means, standard deviations, the
  R² of :func:`r2_score_scaled`) are computed on the data divided by a
  power of two near its largest magnitude (:func:`pow2_unit`). Dividing by a
  power of two is exact in binary floating point, so ordinarily scaled data
  give bit-identical results, while data near the ends of the float64 range
  (``1e300``, ``1e-300``) no longer overflow or underflow in their squares.
  :func:`check_spread` rejects a column whose range itself exceeds float64.
"""

import numpy as np
import scipy.sparse as sp
from sklearn.metrics import r2_score

#: A target whose range is below this fraction of its magnitude is constant:
#: its variation sits in the last few of float64's 16 digits.
CONSTANT_RTOL = 1e-12


def check_target(y, *, name="y"):
    """A regression target as a dense float64 array of 1 or 2 dimensions.

    Mirrors scikit-learn's regressors (``validate_data(..., y_numeric=True)``
    then float arithmetic): bool and integer targets are taken as numbers, a
    sparse target is densified with its shape kept, numeric strings are
    converted. Call it on the ``y`` that ``validate_data`` returned (length
    and finiteness of numeric input are checked there).

    Parameters
    ----------
    y : array-like or sparse matrix of shape (n_samples,) or (n_samples, n_outputs)
    name : str, default="y"
        Name used in error messages.

    Returns
    -------
    y : ndarray of float64, a new array

    Raises
    ------
    ValueError
        For text or complex targets, more than two dimensions, or NaN /
        infinite values.
    """
    if sp.issparse(y):
        y = y.toarray()
    arr = np.asarray(y)
    if arr.ndim not in (1, 2):
        raise ValueError(
            f"{name} must be 1-D (one target) or 2-D (one column per target), "
            f"got an array of shape {arr.shape}"
        )
    if arr.dtype.kind == "c":
        raise ValueError(
            f"{name} is complex; a regression target must be real: pass its real "
            "part, modulus or phase as separate columns"
        )
    if arr.dtype.kind not in "biuf":
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError):
            example = next(iter(arr.ravel()), None)
            raise ValueError(
                f"{name} must hold numbers (a regression target), got values of "
                f"dtype {arr.dtype} such as {str(example)!r}; encode the target as "
                "numbers, or use a classifier for class labels"
            ) from None
    arr = np.array(arr, dtype=np.float64)  # always a new array
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinity; pass finite values")
    return arr


def pow2_unit(A, axis=0):
    """Power of two at or just below ``max |A|`` along ``axis`` (1 for zeros).

    ``A / pow2_unit(A)`` lies in ``(-2, 2)`` and is exact (no rounding).
    """
    amax = np.max(np.abs(A), axis=axis)
    _, exponent = np.frexp(amax)  # amax = m * 2**exponent, 0.5 <= m < 1
    return np.where(amax > 0, np.ldexp(1.0, exponent - 1), 1.0)


def check_spread(A, name):
    """Raise if a column's range ``max - min`` exceeds the float64 range."""
    with np.errstate(over="ignore", invalid="ignore"):
        spread = np.max(A, axis=0) - np.min(A, axis=0)
    if not np.all(np.isfinite(spread)):
        raise ValueError(
            f"the range (max - min) of {name} exceeds the float64 range "
            f"(about 1.8e308) in at least one column; divide {name} by a common "
            "factor (e.g. 1e10) before fitting"
        )


def is_constant(A, weights=None):
    """Per column: whether the range is negligible *relative* to the magnitude.

    A column is constant when ``max - min <= CONSTANT_RTOL * max |A|`` over
    the rows of positive weight, so that ``1e-300 * y`` is as variable as
    ``y`` and ``1e6 + 1e-9 * noise`` is constant.
    """
    if weights is not None:
        A = A[weights > 0]
    unit = pow2_unit(A)
    An = A / unit
    spread = np.max(An, axis=0) - np.min(An, axis=0)
    return spread <= CONSTANT_RTOL * np.max(np.abs(An), axis=0)


def weighted_mean_std(A, weights):
    """Column means and standard deviations, free of overflow and underflow.

    Computed on ``A`` divided by :func:`pow2_unit` and scaled back, so the
    result is bit-identical to the direct formula wherever that one neither
    overflows nor underflows.
    """
    unit = pow2_unit(A)
    An = A / unit
    mean = np.average(An, axis=0, weights=weights)
    std = np.sqrt(np.average((An - mean) ** 2, axis=0, weights=weights))
    return mean * unit, std * unit


def r2_score_scaled(y_true, y_pred, sample_weight=None):
    """:func:`sklearn.metrics.r2_score` (uniform average) free of overflow.

    R² is invariant to a common scale of ``y_true`` and ``y_pred``; both are
    divided by the power of two of their largest magnitude per output, so a
    target of ``1e300`` scores as one of ``1``.
    """
    y_true = np.asarray(y_true, dtype=np.float64)
    y_pred = np.asarray(y_pred, dtype=np.float64)
    unit = pow2_unit(
        np.vstack([y_true.reshape(len(y_true), -1), y_pred.reshape(len(y_pred), -1)])
    )
    if y_true.ndim == 1:
        unit = unit[0]
    return r2_score(y_true / unit, y_pred / unit, sample_weight=sample_weight)


def check_fault_labels(y, n):
    """Fault-free mask of per-row fault labels (``0`` = fault-free).

    Parameters
    ----------
    y : array-like of shape (n,) or None
        Numeric or boolean labels or strengths; ``None``: every row
        fault-free.
    n : int
        Rows of ``X``.

    Returns
    -------
    fault_free : ndarray of bool of shape (n,)
    """
    from sklearn.utils.validation import column_or_1d

    if y is None:
        return np.ones(n, dtype=bool)
    labels = column_or_1d(np.asarray(y), warn=False)
    if labels.shape[0] != n:
        raise ValueError(
            f"y (fault labels) has {labels.shape[0]} entries but X has {n} "
            "rows; pass one label per row of X (0 = fault-free, nonzero = "
            "faulty), or y=None."
        )
    try:
        if labels.dtype.kind not in "biufO":
            raise TypeError
        labels = labels.astype(float)
    except (TypeError, ValueError):
        raise ValueError(
            f"Unknown label type: y (fault labels) must be numeric or "
            f"boolean; got dtype {labels.dtype}. Use 0 for fault-free "
            "rows, nonzero for faulty ones."
        ) from None
    if not np.all(np.isfinite(labels)):
        raise ValueError("y (fault labels) contains NaN or infinity.")
    fault_free = labels == 0
    if not fault_free.any():
        raise ValueError(
            "y marks every row as faulty (nonzero); the detector needs "
            "fault-free rows (y == 0) to fit and calibrate."
        )
    return fault_free


def check_items(values, constraints, name):
    """Every item of a list parameter satisfies one of ``constraints``.

    scikit-learn's parameter validation checks that a parameter is a list;
    this checks its items with the same constraint objects (``HasMethods``,
    types, ``Interval``) and the same wording.

    Parameters
    ----------
    values : list or tuple
    constraints : list
        Constraints as in ``_parameter_constraints``.
    name : str
        The parameter's name, for the message.

    Raises
    ------
    ValueError
        Naming the first item that fits none of them, and what it must be.
    """
    from sklearn.utils._param_validation import make_constraint

    made = [make_constraint(c) for c in constraints]
    for i, value in enumerate(values):
        if not any(c.is_satisfied_by(value) for c in made):
            kinds = " or ".join(str(c) for c in made)
            raise ValueError(
                f"{name}[{i}] must be {kinds}; got {value!r}. Pass a list of "
                "such objects."
            )
