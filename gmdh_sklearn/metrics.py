"""Fault-detection performance indices and scikit-learn scorers.

Two families of scores, both computed on sampled binary detection decisions:

* :func:`detection_indices` -- the DAMADICS benchmark's own indices (detection
  time ``t_dt``, false and true detection rates ``r_fd`` / ``r_td``, detection
  sensitivity ``fs_d``) with the conventions of the benchmark's calculator
  PICalc (DABLib v1.22): time zones, latching of the *last* rising edge,
  ``-1`` for "not determinable".
* :func:`event_detection` -- event-level precision / recall / F1 over labelled
  fault events with a detection-delay tolerance, and
  :func:`make_detection_scorer`, a scorer for ``GridSearchCV`` built on it.

Point-adjusted F1 (one alarm anywhere in an event marks the whole event as
detected, point by point) is deliberately not offered: it rewards random
detectors.

{references_dablib_bartys2006}
"""

from dataclasses import asdict, dataclass, field
from numbers import Integral, Real

import numpy as np
from sklearn.metrics import make_scorer
from sklearn.utils._param_validation import Interval, StrOptions, validate_params
from sklearn.utils.validation import check_consistent_length, column_or_1d

from ._docs import fill_text
from ._segments import check_groups, segment_ids

__doc__ = fill_text(__doc__)

__all__ = [
    "DetectionIndices",
    "EventDetection",
    "IsolationIndices",
    "detection_indices",
    "event_detection",
    "isolation_indices",
    "make_detection_scorer",
]

_NOT_DETERMINABLE = -1.0


# ---------------------------------------------------------------------------
# input validation helpers
# ---------------------------------------------------------------------------
#: A bound of the benchmark zone: a finite time (a NaN bound would silently
#: mean "no zone" and every index "not determinable").
_ZONE_TIME = Interval(Real, None, None, closed="neither")


def _as_binary(values, name):
    """1-D boolean array from a binary decision signal (nonzero = detection)."""
    arr = column_or_1d(np.asarray(values), warn=False)
    if arr.dtype.kind == "b":
        return arr.copy()
    if arr.dtype.kind not in "iuf":
        raise ValueError(
            f"{name} must be a binary (0/1 or boolean) array; got dtype {arr.dtype}."
        )
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinity; pass a 0/1 signal.")
    bad = ~np.isin(arr, (0, 1))
    if bad.any():
        hint = ""
        if np.any(arr == -1):
            hint = (
                " It contains -1: outlier-detector predictions (-1 alarm, +1 "
                "normal) must be converted first, e.g. pass "
                "`detector.predict(X) == -1`."
            )
        raise ValueError(
            f"{name} must be binary (0/1 or boolean, 1 = detection); found "
            f"value {arr[bad][0]!r}.{hint}"
        )
    return arr.astype(bool)


def _as_finite_1d(values, name):
    arr = column_or_1d(np.asarray(values), warn=False)
    if arr.dtype.kind == "b":
        arr = arr.astype(float)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be numeric; got dtype {arr.dtype}.")
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinity; pass finite values.")
    return arr


def _runs(mask, segment):
    """Start and end (inclusive) indices of maximal True runs of ``mask``.

    A run never crosses a change of ``segment``.
    """
    n = mask.shape[0]
    if n == 0:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    new_seg = np.ones(n, dtype=bool)
    new_seg[1:] = segment[1:] != segment[:-1]
    prev = np.zeros(n, dtype=bool)
    prev[1:] = mask[:-1]
    nxt = np.zeros(n, dtype=bool)
    nxt[:-1] = mask[1:]
    seg_end = np.ones(n, dtype=bool)
    seg_end[:-1] = new_seg[1:]
    starts = np.flatnonzero(mask & (~prev | new_seg))
    ends = np.flatnonzero(mask & (~nxt | seg_end))
    return starts, ends


# ---------------------------------------------------------------------------
# DAMADICS / PICalc indices
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class DetectionIndices:
    """DAMADICS detection indices of one scenario (see :func:`detection_indices`).

    ``-1.0`` means "not determinable" (PICalc convention); ``nan`` marks a
    time that does not exist in the scenario (``t_from`` of a fault-free
    record, ``t_to`` of a fault that lasts to the horizon).

    Attributes
    ----------
    t_dt : float
        Detection time: from ``t_from`` to the last rising edge of the
        decision inside the fault zone. ``-1`` if there is no such edge.
    r_fd : float
        False detection rate in [0, 1] (PICalc), ``-1`` unless detected.
    r_td : float
        True detection rate in [0, 1] (PICalc), ``-1`` unless detected.
    fs_d : float
        Fault strength at the last rising edge, ``-1`` unless detected.
    detected : bool
        Whether a rising edge of the decision was latched in the fault zone.
    t_from, t_to : float
        Measured fault start / end inside the benchmark zone.
    t_on, t_hor : float
        Start and end of the benchmark zone actually used (``t_hor`` is
        clipped to the end of the data).
    r_fd_raw : float
        Fraction of the fault-free benchmark zone with the decision high,
        without PICalc's "-1 unless detected" gating; defined for fault-free
        records too (``nan`` if the zone holds no fault-free sample).
    r_td_raw : float
        Fraction of the fault zone with the decision high, without gating on
        a latched edge (``nan`` without a fault).
    """

    t_dt: float
    r_fd: float
    r_td: float
    fs_d: float
    detected: bool
    t_from: float
    t_to: float
    t_on: float
    t_hor: float
    r_fd_raw: float
    r_td_raw: float

    def to_dict(self):
        """The indices as a plain ``dict`` (one row of a results table)."""
        return asdict(self)


@validate_params(
    {
        "decision": ["array-like"],
        "fault_strength": ["array-like"],
        "t": ["array-like", None],
        "t_on": [_ZONE_TIME],
        "t_hor": [_ZONE_TIME, None],
    },
    prefer_skip_nested_validation=True,
)
def detection_indices(decision, fault_strength, t=None, *, t_on=300.0, t_hor=None):
    """DAMADICS detection indices of one scenario, with PICalc's conventions.

    The benchmark's calculator (PICalc, DABLib v1.22) works on the binary
    detection decision ``DD`` and the fault-strength signal ``fs`` of one
    scenario. Samples are treated as zero-order-hold values: sample ``k``
    holds from ``t[k]`` to ``t[k+1]`` (the last sample for the median step).

    Zones
        set-up zone ``t < t_on``; benchmark zone ``BZ = t_on <= t < t_hor``;
        ``BZ-fault = BZ & (fs != 0)``; ``BZ-fault-free = BZ & (fs == 0)``.
        ``t_from`` / ``t_to`` are *measured*: the first sample of ``BZ-fault``
        and the first fault-free sample after the last faulty one, if that
        sample still lies in ``BZ`` (otherwise ``t_to`` is undefined, ``nan``).
    Detection time ``t_dt`` and sensitivity ``fs_d``
        latched at every rising edge of ``DD`` (``DD[k]`` high, ``DD[k-1]``
        low; ``DD[-1]`` counts as low) while ``BZ-fault`` holds, so the final
        value belongs to the *last* edge: ``t_dt = t[k] - t_from``,
        ``fs_d = fs[k]``. A decision that is already high at ``t_from`` and
        never re-rises latches nothing: ``t_dt = -1``.
    False detection rate
        ``r_fd = integral(DD over BZ-fault-free) /
        [(t_from - t_on) + (t_hor - t_to if t_to is defined)]``.
    True detection rate
        ``r_td = integral(DD over BZ-fault, counted from the first latched
        edge on) / ((t_to if defined else t_hor) - t_from)``.
    "Not determinable"
        ``r_fd``, ``r_td`` and ``fs_d`` are ``-1`` unless an edge was
        latched (also when a denominator is zero). The ungated rates are
        returned as ``r_fd_raw`` / ``r_td_raw`` (use ``r_fd_raw`` for the
        false-alarm rate of fault-free records, where PICalc reports ``-1``).

    PICalc gates ``r_td`` on a latched ``t_dt >= 0.5 s`` in continuous time;
    on sampled decisions an edge on the very first faulty sample has
    ``t_dt = 0`` and is treated as a detection here (gate ``t_dt >= 0``).

    Parameters
    ----------
    decision : array-like of shape (n_samples,)
        Binary detection decision ``DD`` (1/True = fault detected). To score
        a :class:`~gmdh_sklearn.FaultDetector`, pass
        ``detector.predict(X) == -1``.
    fault_strength : array-like of shape (n_samples,)
        Fault strength ``fs`` (nonzero = fault active), e.g. DGen's ``f``
        column or 0/1 labels. Its signed value is reported as ``fs_d``.
    t : array-like of shape (n_samples,), default=None
        Strictly increasing sample times in seconds. ``None`` means
        ``0, 1, 2, ...`` (DGen's 1 Hz records starting at 0 s).
    t_on : float, default=300.0
        End of the set-up zone (Step I: 300 s); finite.
    t_hor : float, default=None
        Horizon; ``None`` = end of the data. Step I: 1500 s (abrupt), 2400 s
        (incipient short), 5100 s (incipient medium), 85500 s (incipient
        long). Finite, greater than ``t_on``; clipped to the end of the
        data.

    Returns
    -------
    indices : DetectionIndices
        ``t_dt``, ``r_fd``, ``r_td``, ``fs_d``, ``detected``, ``t_from``,
        ``t_to``, ``t_on``, ``t_hor``, ``r_fd_raw``, ``r_td_raw``.

    See Also
    --------
    event_detection : event-level precision and recall with a delay tolerance.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.metrics import detection_indices
    >>> fs = np.r_[np.zeros(900), np.full(600, 0.5)]          # fault at 900 s
    >>> dd = np.zeros(1500, dtype=bool)
    >>> dd[400:410] = True                                    # false alarm
    >>> dd[905:] = True                                       # detection
    >>> ind = detection_indices(dd, fs, t_on=300, t_hor=1500)
    >>> ind.t_dt, round(ind.r_fd, 4), round(ind.r_td, 4), ind.fs_d
    (5.0, 0.0167, 0.9917, 0.5)
    """
    dd = _as_binary(decision, "decision")
    fs = _as_finite_1d(fault_strength, "fault_strength")
    check_consistent_length(dd, fs)
    n = dd.shape[0]
    if n == 0:
        raise ValueError("decision and fault_strength are empty; pass n_samples>=1.")
    if t is None:
        t = np.arange(n, dtype=float)
    else:
        t = _as_finite_1d(t, "t")
        check_consistent_length(dd, t)
        if n > 1 and not np.all(np.diff(t) > 0):
            raise ValueError("t must be strictly increasing (sample times in s).")
    step = np.diff(t)
    last_step = float(np.median(step)) if n > 1 else 1.0
    dt = np.append(step, last_step)
    t_end = float(t[-1] + last_step)
    t_on = float(t_on)
    t_hor = t_end if t_hor is None else min(float(t_hor), t_end)
    if t_hor <= t_on:
        raise ValueError(
            f"The benchmark zone [t_on, t_hor) = [{t_on}, {t_hor}) is empty; "
            "pass t_hor > t_on (and data reaching beyond t_on)."
        )

    bz = (t >= t_on) & (t < t_hor)
    bz_fault = bz & (fs != 0)
    bz_free = bz & (fs == 0)
    dd_time = np.where(dd, dt, 0.0)

    free_time = float(dt[bz_free].sum())
    r_fd_raw = float(dd_time[bz_free].sum() / free_time) if free_time > 0 else np.nan

    if not bz_fault.any():
        return DetectionIndices(
            t_dt=_NOT_DETERMINABLE,
            r_fd=_NOT_DETERMINABLE,
            r_td=_NOT_DETERMINABLE,
            fs_d=_NOT_DETERMINABLE,
            detected=False,
            t_from=np.nan,
            t_to=np.nan,
            t_on=t_on,
            t_hor=t_hor,
            r_fd_raw=r_fd_raw,
            r_td_raw=np.nan,
        )

    fault_idx = np.flatnonzero(bz_fault)
    t_from = float(t[fault_idx[0]])
    after = fault_idx[-1] + 1
    t_to = float(t[after]) if after < n and bz[after] else np.nan
    fault_time = float(dt[bz_fault].sum())
    r_td_raw = float(dd_time[bz_fault].sum() / fault_time)

    prev = np.zeros(n, dtype=bool)
    prev[1:] = dd[:-1]
    edges = np.flatnonzero(dd & ~prev & bz_fault)
    if edges.size == 0:
        t_dt = r_fd = r_td = fs_d = _NOT_DETERMINABLE
        detected = False
    else:
        detected = True
        t_dt = float(t[edges[-1]] - t_from)
        fs_d = float(fs[edges[-1]])
        fd_den = (t_from - t_on) + (0.0 if np.isnan(t_to) else t_hor - t_to)
        r_fd = (
            float(dd_time[bz_free].sum() / fd_den) if fd_den > 0 else _NOT_DETERMINABLE
        )
        latched = np.arange(n) >= edges[0]
        td_den = (t_hor if np.isnan(t_to) else t_to) - t_from
        r_td = (
            float(dd_time[bz_fault & latched].sum() / td_den)
            if td_den > 0
            else _NOT_DETERMINABLE
        )
    return DetectionIndices(
        t_dt=t_dt,
        r_fd=r_fd,
        r_td=r_td,
        fs_d=fs_d,
        detected=detected,
        t_from=t_from,
        t_to=t_to,
        t_on=t_on,
        t_hor=t_hor,
        r_fd_raw=r_fd_raw,
        r_td_raw=r_td_raw,
    )


# ---------------------------------------------------------------------------
# event-level detection
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class EventDetection:
    """Event-level detection scores (see :func:`event_detection`).

    Attributes
    ----------
    precision : float
        Share of alarm runs that are not false alarms.
    recall : float
        Share of fault events detected within the tolerance.
    f1 : float
        Harmonic mean of ``precision`` and ``recall``.
    false_alarm_rate : float
        Share of fault-free samples (outside every event's region) with an
        alarm.
    n_events, n_detected : int
        Number of fault events and of detected ones.
    n_alarm_runs, n_false_alarm_runs : int
        Number of alarm runs and of those touching no event region.
    delays : ndarray of int
        Per event, samples from its start to the first alarm in its
        detection window; ``-1`` for a missed event.
    event_starts, event_ends : ndarray of int
        First and last sample index of each event.
    """

    precision: float
    recall: float
    f1: float
    false_alarm_rate: float
    n_events: int
    n_detected: int
    n_alarm_runs: int
    n_false_alarm_runs: int
    delays: np.ndarray = field(repr=False)
    event_starts: np.ndarray = field(repr=False)
    event_ends: np.ndarray = field(repr=False)

    @property
    def mean_delay(self):
        """Mean delay (samples) over detected events; ``nan`` if none."""
        hit = self.delays >= 0
        return float(self.delays[hit].mean()) if hit.any() else np.nan


@validate_params(
    {
        "y_true": ["array-like"],
        "y_alarm": ["array-like"],
        "tolerance": [Interval(Integral, 0, None, closed="left"), None],
        "groups": ["array-like", None],
        "zero_division": [Interval(Real, 0, 1, closed="both")],
    },
    prefer_skip_nested_validation=True,
)
def event_detection(y_true, y_alarm, *, tolerance=None, groups=None, zero_division=0.0):
    """Event-level precision, recall and F1 of alarms against fault labels.

    Definitions (all in samples; nothing is point-adjusted):

    * An **event** is a maximal run of consecutive samples with
      ``y_true != 0`` inside one group (a ramp of fault strengths is one
      event). Event ``e`` spans samples ``[s_e, e_e]``.
    * Its **detection window** is ``[s_e, s_e + tolerance]`` (may reach past
      the event end, to allow for a lagging detector), or the event itself
      ``[s_e, e_e]`` when ``tolerance=None``; clipped to the group.
    * The event is **detected** if any alarm lies in its window (an alarm
      that is already on at ``s_e`` counts, with delay 0). The delay is the
      first alarm in the window minus ``s_e``.
    * An **alarm run** is a maximal run of consecutive alarms inside a group.
      It is a **false alarm** if it touches no event region
      ``[s_e, max(e_e, window end)]``.
    * ``recall = n_detected / n_events``, ``precision = 1 -
      n_false_alarm_runs / n_alarm_runs``; ``zero_division`` is returned for
      an empty denominator (no events, no alarms); ``f1`` is 0 when
      precision and recall are both 0.
    * ``false_alarm_rate``: alarms per fault-free sample outside all event
      regions (sample-level, as a detector's ``false_alarm_rate`` is set).

    Parameters
    ----------
    y_true : array-like of shape (n_samples,)
        Fault labels or strengths; nonzero = faulty sample.
    y_alarm : array-like of shape (n_samples,)
        Binary alarms (1/True = alarm). For a
        :class:`~gmdh_sklearn.FaultDetector` pass ``detector.predict(X) == -1``.
    tolerance : int, default=None
        Largest detection delay in samples still counted as a detection;
        ``None`` = any time during the event.
    groups : array-like of shape (n_samples,), default=None
        Experiment labels, one hashable, non-missing label per sample:
        events and alarm runs never cross a change of group.
    zero_division : float in [0, 1], default=0.0
        Value of precision / recall with an empty denominator.

    Returns
    -------
    result : EventDetection
        ``precision``, ``recall``, ``f1``, ``false_alarm_rate``, counts,
        per-event ``delays`` and ``mean_delay``.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.metrics import event_detection
    >>> y = np.r_[np.zeros(50), np.ones(20), np.zeros(50), np.ones(20)]
    >>> alarm = np.zeros(140, dtype=bool)
    >>> alarm[10:12] = True      # a false alarm
    >>> alarm[55:70] = True      # first event detected after 5 samples
    >>> res = event_detection(y, alarm, tolerance=10)
    >>> res.recall, res.precision, res.delays.tolist()
    (0.5, 0.5, [5, -1])
    """
    labels = _as_finite_1d(y_true, "y_true")
    alarm = _as_binary(y_alarm, "y_alarm")
    check_consistent_length(labels, alarm)
    n = labels.shape[0]
    # one run id per row; check_groups rejects missing and unhashable labels
    segment = segment_ids(groups=check_groups(groups, n), n_samples=n)

    starts, ends = _runs(labels != 0, segment)
    # last index of the group that contains each event start
    group_last = np.flatnonzero(np.r_[segment[1:] != segment[:-1], True])
    seg_last = group_last[segment[starts]] if starts.size else starts
    if tolerance is None:
        win_end = ends
    else:
        win_end = np.minimum(starts + int(tolerance), seg_last)

    alarm_idx = np.flatnonzero(alarm)
    first = np.searchsorted(alarm_idx, starts)
    has_next = first < alarm_idx.size
    padded = np.r_[alarm_idx, -1]  # sentinel: index alarm_idx.size -> -1
    first_alarm = padded[first]
    hit = has_next & (first_alarm <= win_end)
    delays = np.where(hit, first_alarm - starts, -1).astype(np.intp)

    region = np.zeros(n + 1, dtype=np.intp)
    np.add.at(region, starts, 1)
    np.add.at(region, np.maximum(ends, win_end) + 1, -1)
    covered = np.cumsum(region[:n]) > 0

    run_starts, run_ends = _runs(alarm, segment)
    cov_cum = np.r_[0, np.cumsum(covered)]
    touches = cov_cum[run_ends + 1] - cov_cum[run_starts] > 0
    n_runs = int(run_starts.size)
    n_false = int(np.sum(~touches))
    n_events = int(starts.size)
    n_detected = int(hit.sum())

    precision = (n_runs - n_false) / n_runs if n_runs else float(zero_division)
    recall = n_detected / n_events if n_events else float(zero_division)
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    free = ~covered & (labels == 0)
    far = float(alarm[free].mean()) if free.any() else 0.0
    return EventDetection(
        precision=float(precision),
        recall=float(recall),
        f1=float(f1),
        false_alarm_rate=far,
        n_events=n_events,
        n_detected=n_detected,
        n_alarm_runs=n_runs,
        n_false_alarm_runs=n_false,
        delays=delays,
        event_starts=starts.astype(np.intp),
        event_ends=ends.astype(np.intp),
    )


# ---------------------------------------------------------------------------
# scorer
# ---------------------------------------------------------------------------
_SCORER_METRICS = ("f1", "precision", "recall", "neg_false_alarm_rate")


def _event_score(y_true, y_pred, *, metric, tolerance, zero_division):
    y_pred = column_or_1d(np.asarray(y_pred), warn=False)
    if not np.all(np.isin(y_pred, (-1, 1))):
        raise ValueError(
            "The detection scorer expects predictions in {-1 (alarm), +1 "
            "(normal)} from an outlier-detector predict()."
        )
    res = event_detection(
        y_true, y_pred == -1, tolerance=tolerance, zero_division=zero_division
    )
    if metric == "neg_false_alarm_rate":
        return -res.false_alarm_rate
    return getattr(res, metric)


@validate_params(
    {
        "metric": [StrOptions(set(_SCORER_METRICS))],
        "tolerance": [Interval(Integral, 0, None, closed="left"), None],
        "zero_division": [Interval(Real, 0, 1, closed="both")],
    },
    prefer_skip_nested_validation=True,
)
def make_detection_scorer(metric="f1", *, tolerance=None, zero_division=0.0):
    """Scorer for ``GridSearchCV`` / ``cross_validate`` of a fault detector.

    The scorer calls ``estimator.predict(X)`` (-1 alarm, +1 normal, as
    :class:`~gmdh_sklearn.FaultDetector` returns), and compares the alarms
    with ``y``, the fault labels or strengths of the held-out rows (nonzero =
    faulty), through :func:`event_detection`. The held-out rows are simulated
    as one record, so use one experiment per test fold (e.g.
    ``LeaveOneGroupOut`` over scenarios). Greater is better for every metric.

    Parameters
    ----------
    metric : {"f1", "precision", "recall", "neg_false_alarm_rate"}, default="f1"
        Which attribute of :class:`EventDetection` to return;
        ``"neg_false_alarm_rate"`` is minus the sample-level false-alarm rate.
    tolerance : int, default=None
        Detection-delay tolerance in samples (see :func:`event_detection`).
    zero_division : float in [0, 1], default=0.0
        Precision / recall with an empty denominator (e.g. a fault-free test
        fold has no events: recall = ``zero_division``).

    Returns
    -------
    scorer : callable
        ``scorer(estimator, X, y) -> float``.

    Examples
    --------
    >>> from gmdh_sklearn.metrics import make_detection_scorer
    >>> scorer = make_detection_scorer("f1", tolerance=30)
    >>> # GridSearchCV(FaultDetector(...), {"threshold_scale": [1, 1.5]},
    >>> #              scoring=scorer, cv=LeaveOneGroupOut())
    """
    return make_scorer(
        _event_score,
        response_method="predict",
        metric=metric,
        tolerance=tolerance,
        zero_division=zero_division,
    )


# ---------------------------------------------------------------------------
# DAMADICS / PICalc isolation indices
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class IsolationIndices:
    """DAMADICS isolation indices of one scenario (see :func:`isolation_indices`).

    ``-1.0`` means "not determinable" (PICalc convention): every index is
    ``-1`` unless the detection decision latched a rising edge in the fault
    zone.

    Attributes
    ----------
    isolated : bool
        A rising edge of ``PID`` was latched after the detection and ``PID``
        stays high from the last such edge to ``t_hor``.
    t_it : float
        Isolation time: from ``t_from`` to the last latched rising edge of
        ``PID``; ``-1`` if none.
    r_fi : float
        False isolation rate: time with ``PID`` high in the fault-free part
        of the benchmark zone over its length; ``-1`` unless an isolation
        edge was latched.
    r_ti : float
        True isolation rate: time with ``PID`` high in the fault zone, from
        the first latched edge on, over the fault zone's length; ``-1``
        unless an isolation edge was latched.
    r_mi : float
        Mismatch isolation rate: integral of ``CID`` after the detection
        over ``t_hor - t_on``; ``-1`` unless detected.
    fs_i : float
        Fault strength at the last latched rising edge of ``PID``; ``-1`` if
        none.
    dacc : float
        Diagnosis accuracy ``1 / L`` of the diagnosis declared at ``t_hor``
        (``L`` faults indicated) when ``isolated``; ``0`` when detected but
        not isolated; ``-1`` unless detected.
    detected : bool
        Whether the detection decision latched an edge in the fault zone.
    """

    isolated: bool
    t_it: float
    r_fi: float
    r_ti: float
    r_mi: float
    fs_i: float
    dacc: float
    detected: bool

    def to_dict(self):
        """The indices as a plain ``dict`` (one row of a results table)."""
        return asdict(self)


def _as_count(values, name):
    arr = _as_finite_1d(values, name)
    if np.any(arr < 0) or np.any(arr != np.round(arr)):
        raise ValueError(f"{name} must hold non-negative integer counts.")
    return arr


@validate_params(
    {
        "detection": ["array-like"],
        "isolation": ["array-like"],
        "fault_strength": ["array-like"],
        "t": ["array-like", None],
        "complementary": ["array-like", None],
        "n_indicated": ["array-like", None],
        "t_on": [_ZONE_TIME],
        "t_hor": [_ZONE_TIME, None],
    },
    prefer_skip_nested_validation=True,
)
def isolation_indices(
    detection,
    isolation,
    fault_strength,
    t=None,
    *,
    complementary=None,
    n_indicated=None,
    t_on=300.0,
    t_hor=None,
):
    """DAMADICS isolation indices of one scenario, with PICalc's conventions.

    The signals of an FDI method (benchmark definition, Appendix I): the
    detection decision ``DD``, the primary isolation decision ``PID`` (high
    while the declared diagnosis contains the simulated fault), ``CID`` (how
    many complementary elementary diagnoses -- not containing the simulated
    fault -- are indicated) and ``L``, the number of faults indicated.
    Samples are zero-order-hold values and the zones are those of
    :func:`detection_indices` (``BZ = t_on <= t < t_hor``, ``BZ-fault = BZ &
    fs != 0``, ``t_from`` / ``t_to`` measured from ``fs``).

    Gate
        Isolation is evaluated only after a detection (PICalc replaces the
        ``BZ`` gate by ``t_dt >= 0``): from the first rising edge of ``DD``
        latched in ``BZ-fault`` on. Without such an edge every index is
        ``-1`` and ``isolated`` is ``False``.
    Isolation time ``t_it`` and sensitivity ``fs_i``
        latched at every rising edge of ``PID`` (``PID[-1]`` counts as low)
        inside ``BZ-fault`` and the gate; the last one counts:
        ``t_it = t[k] - t_from``, ``fs_i = fs[k]``; ``-1`` if none.
    ``isolated``
        ``t_it`` latched and ``PID`` high on the last sample before
        ``t_hor`` (so high from the last edge to ``t_hor``).
    False / true isolation rates
        ``r_fi = integral(PID over BZ-fault-free) / [(t_from - t_on) +
        (t_hor - t_to if t_to is defined)]`` and ``r_ti = integral(PID over
        BZ-fault, from the first latched PID edge on) / ((t_to or t_hor) -
        t_from)``, as ``r_fd`` / ``r_td``; ``-1`` unless ``t_it`` latched
        (or with a zero denominator).
    Mismatch isolation rate
        ``r_mi = integral(CID over BZ, after the detection) / (t_hor - t_on)``
        (0 ... N-2 for N elementary diagnoses).
    Diagnosis accuracy
        ``dacc = 1 / L`` at the last sample before ``t_hor`` if ``isolated``
        (the permanent diagnosis), ``0`` if detected but not isolated (the
        final diagnosis misses the fault), ``-1`` if not detected.

    Parameters
    ----------
    detection : array-like of shape (n_samples,)
        Binary detection decision ``DD``.
    isolation : array-like of shape (n_samples,)
        Binary primary isolation decision ``PID``.
    fault_strength : array-like of shape (n_samples,)
        Fault strength ``fs`` (nonzero = fault active).
    t : array-like of shape (n_samples,), default=None
        Strictly increasing sample times (s); ``None`` = ``0, 1, 2, ...``.
    complementary : array-like of shape (n_samples,), default=None
        ``CID``, non-negative integers; ``None`` = 0 everywhere.
    n_indicated : array-like of shape (n_samples,), default=None
        ``L``, faults in the declared diagnosis (the fault-free decision
        counts as one, as PICalc's ``FFID``); ``None`` = 1 everywhere.
    t_on : float, default=300.0
        End of the set-up zone.
    t_hor : float, default=None
        Horizon; ``None`` = end of the data (clipped to it).

    Returns
    -------
    indices : IsolationIndices

    See Also
    --------
    detection_indices : the detection indices, and the zones.
    gmdh_sklearn.FaultIsolator : an isolator whose decisions these score.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.metrics import isolation_indices
    >>> fs = np.r_[np.zeros(900), np.full(600, 0.5)]
    >>> dd = np.r_[np.zeros(905), np.ones(595)]
    >>> pid = np.r_[np.zeros(960), np.ones(540)]         # isolated after 60 s
    >>> cid = np.r_[np.zeros(930), np.ones(30), np.zeros(540)]  # wrong 30 s
    >>> ind = isolation_indices(dd, pid, fs, complementary=cid,
    ...                         n_indicated=np.full(1500, 2), t_hor=1500)
    >>> ind.isolated, ind.t_it, ind.r_ti, ind.r_mi, ind.dacc
    (True, 60.0, 0.9, 0.025, 0.5)
    """
    dd = _as_binary(detection, "detection")
    pid = _as_binary(isolation, "isolation")
    fs = _as_finite_1d(fault_strength, "fault_strength")
    check_consistent_length(dd, pid, fs)
    n = dd.shape[0]
    cid = (
        np.zeros(n)
        if complementary is None
        else _as_count(complementary, "complementary")
    )
    n_ind = np.ones(n) if n_indicated is None else _as_count(n_indicated, "n_indicated")
    check_consistent_length(dd, cid, n_ind)
    det = detection_indices(dd, fs, t, t_on=t_on, t_hor=t_hor)
    if not det.detected:
        nd = _NOT_DETERMINABLE
        return IsolationIndices(False, nd, nd, nd, nd, nd, nd, False)
    t = np.arange(n, dtype=float) if t is None else _as_finite_1d(t, "t")
    step = np.diff(t)
    dt = np.append(step, float(np.median(step)) if n > 1 else 1.0)
    bz = (t >= det.t_on) & (t < det.t_hor)
    bz_fault = bz & (fs != 0)
    bz_free = bz & (fs == 0)
    prev = np.zeros(n, dtype=bool)
    prev[1:] = dd[:-1]
    gate = np.arange(n) >= np.flatnonzero(dd & ~prev & bz_fault)[0]
    prev[1:] = pid[:-1]
    edges = np.flatnonzero(pid & ~prev & bz_fault & gate)
    r_mi = float(np.sum((cid * dt)[bz & gate]) / (det.t_hor - det.t_on))
    last = np.flatnonzero(bz)[-1]
    if edges.size == 0:
        nd = _NOT_DETERMINABLE
        return IsolationIndices(False, nd, nd, nd, r_mi, nd, 0.0, True)
    t_it = float(t[edges[-1]] - det.t_from)
    fs_i = float(fs[edges[-1]])
    pid_time = np.where(pid, dt, 0.0)
    t_to = det.t_to
    fi_den = (det.t_from - det.t_on) + (0.0 if np.isnan(t_to) else det.t_hor - t_to)
    r_fi = float(pid_time[bz_free].sum() / fi_den) if fi_den > 0 else _NOT_DETERMINABLE
    ti_den = (det.t_hor if np.isnan(t_to) else t_to) - det.t_from
    latched = np.arange(n) >= edges[0]
    r_ti = (
        float(pid_time[bz_fault & latched].sum() / ti_den)
        if ti_den > 0
        else _NOT_DETERMINABLE
    )
    isolated = bool(pid[last])
    dacc = 1.0 / max(float(n_ind[last]), 1.0) if isolated else 0.0
    return IsolationIndices(isolated, t_it, r_fi, r_ti, r_mi, fs_i, dacc, True)
