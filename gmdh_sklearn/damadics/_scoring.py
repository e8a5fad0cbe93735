"""Scoring one Step-I scenario: decision signal, detection, DM_F / DM_X.

The detector's alarms (after its persistence filter and its alarm hold,
``FaultDetector(alarm_hold=...)``: an off-delay that keeps an alarm high for
``alarm_hold`` seconds after the last exceedance) are the benchmark's binary
detection decision DD. Why the hold: in the DGen setting
several faults are visible only during part of the 100-s CV cycle (F' is
clipped at 1 for about a quarter of it, and a clogged valve only differs at
the top of its travel), so the raw alarm pulses once per cycle; an operator
display latches such an alarm, and the DAMADICS indices (t_dt = time to the
*last* rising edge of DD) only reward a permanent decision.

Detection criterion (documented, used for Table 2 and the counts): a
scenario is *detected* when DD has a rising edge inside ``[t_from, t_hor)``
(the PICalc detection time ``t_dt`` is determinable) **and** DD stays high
from its last rising edge up to ``t_hor`` — the final decision is a
permanent detection, as PICalc's definition of ``t_dt`` intends — and that
edge lies at least one alarm hold before ``t_hor`` (otherwise one alarm
burst near the horizon would pass for a permanent detection). A DD that
is already high at ``t_from`` (a false alarm running into the fault) and
never re-rises leaves ``t_dt`` undeterminable and does not count.

Which residual: a residual is credited (``DM_F`` / ``DM_X`` / ``DM_F,X``)
when its own (held) alarms cover at least ``min_share`` (default half)
of the detected stretch ``[t_edge, t_hor)`` — it saw the fault for most of
the time the decision was up, not just a last blip. If no residual reaches
the share on its own (they alternate), the one with the largest share is
named.
"""

from numbers import Real

import numpy as np
from sklearn.utils._param_validation import Interval, validate_params

from .._docs import fill_doc
from ._tables import detection_label

#: A zone bound: a finite time (a NaN bound would silently mean "no zone").
_TIME = Interval(Real, None, None, closed="neither")
#: A duration or share: finite, non-negative.
_NON_NEGATIVE = Interval(Real, 0, None, closed="left")


def _check_zones(t_from, t_hor, t_on=None):
    """The zones in order, ``t_on <= t_from < t_hor``, or a ValueError."""
    low = t_from if t_on is None else t_on
    if not (low <= t_from < t_hor):
        zones = ("" if t_on is None else f"t_on={t_on}, ") + (
            f"t_from={t_from}, t_hor={t_hor}"
        )
        raise ValueError(
            f"The benchmark zones must satisfy t_on <= t_from < t_hor; got {zones}."
        )


@validate_params(
    {
        "dd": ["array-like"],
        "time": ["array-like"],
        "t_from": [_TIME],
        "t_hor": [_TIME],
        "min_duration": [_NON_NEGATIVE],
    },
    prefer_skip_nested_validation=True,
)
def permanent_detection(dd, time, t_from, t_hor, min_duration=0.0):
    """Last rising edge of ``dd`` in ``[t_from, t_hor)`` if it lasts to t_hor.

    Parameters
    ----------
    dd : array-like of bool
        Detection decision.
    time : array-like of float
        Time stamps (s), increasing.
    t_from, t_hor : float
        Fault start and benchmark horizon.
    min_duration : float, default=0
        The edge must lie at least this long before ``t_hor``: with an alarm
        hold of ``h`` seconds a single alarm burst keeps DD high for ``h``
        seconds, so only a decision that stays up for more than one hold
        period has shown that it is permanent.

    Returns
    -------
    t_edge : float or None
        Time of the last rising edge inside the window when DD stays high
        from it to the last sample before ``t_hor``; ``None`` otherwise.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._scoring import permanent_detection
    >>> permanent_detection([0, 0, 1, 1], [0, 1, 2, 3], 1, 4)
    2.0
    >>> permanent_detection([0, 1, 1, 0], [0, 1, 2, 3], 1, 4) is None
    True
    """
    _check_zones(t_from, t_hor)
    if min_duration >= t_hor - t_from:
        raise ValueError(
            f"min_duration={min_duration} s is not shorter than the fault zone "
            f"[t_from, t_hor) = [{t_from}, {t_hor}) s, so no detection could "
            "count; pass a shorter min_duration (the alarm hold) or a later t_hor."
        )
    dd = np.asarray(dd, dtype=bool).ravel()
    t = np.asarray(time, dtype=float).ravel()
    if dd.shape != t.shape:
        raise ValueError(f"dd has {dd.shape[0]} samples, time has {t.shape[0]}.")
    zone = (t >= t_from) & (t < t_hor)
    if not zone.any() or not dd[zone][-1]:
        return None
    prev = np.concatenate([[False], dd[:-1]])
    rising = dd & ~prev & zone
    if not rising.any():
        return None
    k = int(np.flatnonzero(rising)[-1])
    if t[k] > t_hor - min_duration:
        return None
    return float(t[k]) if dd[k:][zone[k:]].all() else None


@fill_doc
@validate_params(
    {
        "alarms": [dict],
        "time": ["array-like"],
        "t_on": [_TIME],
        "t_from": [_TIME],
        "t_hor": [_TIME],
        "indices": [callable, None],
        "fault_strength": ["array-like", None],
        "min_share": [Interval(Real, 0, 1, closed="both")],
        "decision": ["array-like", None],
        "min_duration": [_NON_NEGATIVE],
    },
    prefer_skip_nested_validation=True,
)
def score_residual_alarms(
    alarms,
    time,
    t_on,
    t_from,
    t_hor,
    *,
    indices=None,
    fault_strength=None,
    min_share=0.5,
    decision=None,
    min_duration=0.0,
):
    """Detection outcome of one scenario from per-residual alarms.

    Parameters
    ----------
    alarms : mapping
        ``{output: bool array}`` — each residual's alarms (after the
        detector's persistence filter and hold), e.g. ``{"F": a_F, "X": a_X}``.
    time : array-like of float
        Time stamps (s).
    t_on, t_from, t_hor : float
        Benchmark zones of the DAMADICS performance indices [1]_.
    indices : callable, optional
        ``indices(dd, time, fault_strength, t_on, t_from, t_hor) -> dict``
        computing the DAMADICS indices of the decision (``t_dt``, ``r_fd``,
        ``r_td``, ``fs_d``); omitted keys are not reported.
    fault_strength : array-like of float, optional
        Passed to ``indices``.
    min_share : float, default=0.5
        Share of ``[t_edge, t_hor)`` a residual's own held alarm must cover
        to be credited with the detection.
    min_duration : float, default=0
        See :func:`permanent_detection` (the benchmark passes its alarm
        hold).
    decision : array-like of bool, optional
        The combined decision DD if the detector provides it (e.g.
        ``FaultDetector.predict(X) == -1``); default: the OR of ``alarms``.

    Returns
    -------
    row : dict
        ``detected`` (bool), ``label`` (Table-2 cell), ``by`` (outputs that
        detect), ``t_edge`` (time of the permanent detection edge or NaN),
        ``dd`` (the combined decision, bool array), and the indices.

    References
    ----------
    .. [1] {ref_bartys2006}

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.damadics._scoring import score_residual_alarms
    >>> t = np.arange(20.0)
    >>> a = {"F": t >= 12, "X": np.zeros(20, bool)}
    >>> r = score_residual_alarms(a, t, 2, 10, 20)
    >>> r["label"], r["t_edge"]  # X never alarmed: F alone is credited
    ('DM_F', 12.0)

    """
    _check_zones(t_from, t_hor, t_on)
    t = np.asarray(time, dtype=float).ravel()
    names = list(alarms)
    arrs = {k: np.asarray(v, dtype=bool).ravel() for k, v in alarms.items()}
    for k, v in arrs.items():
        if v.shape[0] != t.shape[0]:
            raise ValueError(
                f"alarms[{k!r}] has {v.shape[0]} samples, time has {t.shape[0]}."
            )
    combined = np.zeros(t.shape[0], dtype=bool)
    for v in arrs.values():
        combined |= v
    if decision is None:
        dd = combined
    else:
        dd = np.asarray(decision, dtype=bool).ravel()
        if dd.shape[0] != t.shape[0]:
            raise ValueError(
                f"decision has {dd.shape[0]} samples, time has {t.shape[0]}."
            )
    t_edge = permanent_detection(dd, t, t_from, t_hor, min_duration)
    detected = t_edge is not None
    by = []
    if detected:
        stretch = (t >= t_edge) & (t < t_hor)
        share = {
            k: float(v[stretch].mean()) for k, v in arrs.items()
        }
        by = [k for k in names if share[k] >= min_share]
        if not by:
            by = [max(names, key=share.get)]
    label = detection_label("F" in by, "X" in by) if detected else "ND"
    if detected and label == "ND":
        # Residuals named other than F / X (a custom detector): list them.
        label = "DM_" + ",".join(by)
    row = {
        "detected": detected,
        "label": label,
        "by": ",".join(by) if detected else "",
        "t_edge": np.nan if t_edge is None else t_edge,
        "dd": dd,
    }
    if indices is not None:
        row.update(indices(dd, t, fault_strength, t_on, t_from, t_hor))
    return row
