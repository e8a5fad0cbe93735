"""The compiled evaluation of a running record's rows (ResidualEvaluator's fast path).

:meth:`ResidualEvaluator.update` on a record already running (every state
made by a first block) does, for the statistics, bands and filters of this
package, what its parts do as a dozen small numpy calls per residual, in
two compiled calls: :func:`band_rows` per adaptive band (its features as
:func:`~gmdh_sklearn.evaluation.bands._band_rows`, then the compiled trees)
and :func:`evaluate_rows` (normalisation, statistic, washout, alarm filter,
thresholds). The operations are the parts' own, in their order (the ``exp``
of the band stays numpy's), so the numbers are the same bits; the state is
the parts' own arrays, updated in place, so the general path and pickles
see it as they always did. Anything else (another statistic or band, the
record's first block, which makes the states) goes through the general path.
"""

import numpy as np

from .._tree_eval import _MIN_ROWS, _quick_rows
from .bands import (
    _DRIFT_WINDOW,
    _FLOOR,
    _HISTORY,
    AdaptiveBand,
    ConstantBand,
    _band_rows,
    _compiled_or_none,
)
from .filters import AlarmFilter
from .statistics import CUSUM, EWMA, Instant, ewma_weight

__all__ = ["FastPlan"]

_INSTANT, _EWMA, _CUSUM = 0, 1, 2

#: The layout of a plan's fields (2: the trees carry the QuickScorer arrays).
_LAYOUT = 2


def _band_rows_trees(X, resid, j, ins, o, u_prev, p_prev, z0, z1, z2, z3, lam_s,
                     lam_l, lam_d, links, nums, roots, baseline, raw, finite,
                     quick, thr, tree, mask, off, leaf_value):
    """Features of band ``j`` on the block (state updated in place), then the
    sum of its trees' leaves on every finite row into ``raw[:, j]``.

    The nodes as :func:`pack_nodes` lays them out: ``links[node]`` = (feature
    or -1 at a leaf, left, right), ``nums[node]`` = (threshold, leaf value);
    with ``quick``, blocks of rows take the QuickScorer of the compiled
    trees' :attr:`~gmdh_sklearn.utils.CompiledTrees.quick` arrays (the same
    sums), the few rows left the walk.
    """
    n = X.shape[0]
    p = ins.shape[0]
    U = np.empty((n, p))
    pred = np.empty(n)
    for k in range(n):
        for i in range(p):
            U[k, i] = X[k, ins[i]]
        pred[k] = X[k, o] - resid[k, j]
    F = _band_rows(U, pred, u_prev[0], p_prev[0], False, z0, z1, z2, z3,
                   lam_s, lam_l, lam_d)
    for i in range(p):
        u_prev[0, i] = U[n - 1, i]
    p_prev[0] = pred[n - 1]
    walk = np.empty(n, dtype=np.bool_)
    for k in range(n):
        ok = True
        for c in range(F.shape[1]):
            v = F[k, c]
            if v - v != 0.0:  # NaN or infinity
                ok = False
        finite[k, j] = ok
        walk[k] = ok
        if not ok:
            raw[k, j] = 0.0
    if quick and n >= _MIN_ROWS:
        sums = np.empty(n)
        rest = _quick_rows(F, walk, thr, tree, mask, off, leaf_value, baseline, sums)
        for k in range(n):
            if walk[k]:
                raw[k, j] = sums[k]
        walk[:] = False
        walk[rest] = True
    for k in range(n):
        if not walk[k]:
            continue
        acc = baseline
        for t in range(roots.shape[0]):
            node = roots[t]
            while links[node, 0] >= 0:
                if F[k, links[node, 0]] <= nums[node, 0]:
                    node = links[node, 1]
                else:
                    node = links[node, 2]
            acc += nums[node, 1]
        raw[k, j] = acc


def _evaluate_rows(resid, centers, scales, scale, finite, has_trees, kind, allowance,
                   hi, lo, ez, lam, n_seen, washout, gbuf, sbuf, n_filtered,
                   floor, residual_bands):
    """ResidualEvaluator.update's steps after the bands, row by row.

    ``scale``: ``exp`` of the trees' sums where ``finite`` and
    ``has_trees[j]`` (the local scale is then its maximum with the floor,
    else 1, as :meth:`AdaptiveBand.relative_scale`). ``gbuf`` / ``sbuf``:
    the alarm filter's windows of the last ``min_duration - 1`` statistics
    and ``hold - 1`` persisted values (rows oldest first, shifted in place;
    zeros before the record's first row, which change neither a persisted
    value, 0 until ``min_duration`` rows were filtered (``n_filtered``
    before the block), nor a held maximum of values >= 0). Returns
    statistics, bands, residual alarms, alarms.
    """
    n, m = resid.shape
    g = np.empty((n, m))
    bands = np.empty((n, m))
    res_alarms = np.empty((n, m), dtype=np.bool_)
    alarms = np.empty(n, dtype=np.bool_)
    nd = gbuf.shape[0]
    nh = sbuf.shape[0]
    a1 = lam - 1.0
    for k in range(n):
        wash = n_seen + k < washout
        any_alarm = False
        for j in range(m):
            local = 1.0
            if has_trees[j] and finite[k, j]:
                local = max(scale[k, j], _FLOOR)
            z = (resid[k, j] - centers[j]) / scales[j]
            z = z / local
            evaluable = z - z == 0.0
            if wash:
                z = 0.0
            fin = z - z == 0.0
            zz = z if fin else 0.0
            if kind == _CUSUM:
                hi[j] = max(0.0, hi[j] + zz - allowance[j])
                lo[j] = max(0.0, lo[j] - zz - allowance[j])
                s = max(hi[j], lo[j])
            elif kind == _EWMA:
                yn = ez[j] + lam * zz
                ez[j] = zz * 0.0 - yn * a1
                s = abs(yn)
            else:
                s = abs(zz)
            if not fin:
                s = np.inf
            if wash:
                s = 0.0
            if nd:
                v = s
                for r in range(nd):
                    if gbuf[r, j] < v:
                        v = gbuf[r, j]
                for r in range(nd - 1):
                    gbuf[r, j] = gbuf[r + 1, j]
                gbuf[nd - 1, j] = s
                s = v if n_filtered + k >= nd else 0.0
            if nh:
                v = s
                for r in range(nh):
                    if sbuf[r, j] > v:
                        v = sbuf[r, j]
                for r in range(nh - 1):
                    sbuf[r, j] = sbuf[r + 1, j]
                sbuf[nh - 1, j] = s
                s = v
            if not evaluable:
                s = np.inf
            g[k, j] = s
            alarm = s / floor[j] > 1.0
            res_alarms[k, j] = alarm
            any_alarm = any_alarm or alarm
            bands[k, j] = local * residual_bands[j]
        alarms[k] = any_alarm
    return g, bands, res_alarms, alarms


try:  # compiled when numba is there; without it the fast path is off
    from numba import njit

    _band_rows_trees = njit(cache=True, nogil=True)(_band_rows_trees)
    _evaluate_rows = njit(cache=True, nogil=True)(_evaluate_rows)
    _COMPILED = True
except ImportError:  # pragma: no cover
    _COMPILED = False


def pack_nodes(tr):
    """The nodes of compiled trees ``tr`` with the fields a walk reads
    together side by side (one or two cache lines per node, not five)."""
    links = np.ascontiguousarray(
        np.column_stack([tr.feature, tr.left, tr.right, tr.left]), dtype=np.int32
    )
    nums = np.ascontiguousarray(np.column_stack([tr.threshold, tr.value]))
    return links, nums


def quick_arrays(tr):
    """Whether compiled trees ``tr`` have the QuickScorer arrays, and the
    arrays (empty ones of the kernel's types when not: the same compiled
    kernel takes both)."""
    quick = tr.quick_arrays()
    if quick:
        return (True, *quick)
    return (False, np.zeros(0), np.zeros(0, dtype=np.int32),
            np.zeros(0, dtype=np.uint16), np.zeros(tr.n_features_in_ + 1, np.int64),
            np.zeros((0, 1)))


class FastPlan:
    """What the compiled path needs of one evaluator, built once.

    ``FastPlan.of(evaluator)`` is ``None`` when the evaluator's parts are not
    all ones the compiled path reproduces (then the general path runs).
    """

    @staticmethod
    def of(ev):
        if not _COMPILED:
            return None
        stat = ev.statistic
        kind = {Instant: _INSTANT, EWMA: _EWMA, CUSUM: _CUSUM}.get(type(stat))
        if kind is None or type(ev.alarm_filter) is not AlarmFilter:
            return None
        if getattr(ev, "center_models", None) is not None:  # an adaptive centre
            return None
        bands = ev.band_models
        if bands is not None and not all(
            type(b) in (AdaptiveBand, ConstantBand) for b in bands
        ):
            return None
        plan = FastPlan()
        plan.layout = _LAYOUT
        plan.kind = kind
        m = len(ev.scales)
        plan.allowance = (
            stat._allowance(m) if kind == _CUSUM else np.zeros(m)
        )
        plan.lam = ewma_weight(stat.window) if kind == _EWMA else 0.0
        plan.no_state = np.zeros(m)
        plan.d = int(ev.alarm_filter.min_duration)
        plan.h = int(ev.alarm_filter.hold)
        plan.trees = None
        plan.full = max(plan.d - 1, plan.h - 1)  # rows of full filter windows
        plan.no_rows = np.zeros((0, m))
        plan.has_trees = np.zeros(m, dtype=np.bool_)
        plan.cols = [(int(o), np.asarray(ins, dtype=np.intp)) for o, ins in ev.columns]
        if bands is not None:
            plan.trees = []
            for b in bands:
                if type(b) is ConstantBand:
                    plan.trees.append(None)
                    continue
                cached = getattr(b, "_compiled", None)
                if cached is None or cached[0] is not b.estimator_:
                    est = b.estimator_
                    cached = b._compiled = (est, _compiled_or_none(est))
                tr = cached[1]
                if tr is None or tr.link != "identity":
                    return None
                plan.trees.append(
                    (b.estimator_, tr, *pack_nodes(tr), quick_arrays(tr))
                )
            plan.has_trees[:] = [t is not None for t in plan.trees]
            short, long = _HISTORY
            plan.lams = (ewma_weight(short), ewma_weight(long),
                         ewma_weight(_DRIFT_WINDOW))
        # the parts the plan was read from: a replaced part drops it
        plan.parts = (stat, ev.alarm_filter, bands)
        return plan

    def valid_for(self, ev):
        """Whether the evaluator still has the parts the plan was made of."""
        stat, filt, bands = self.parts
        # a plan pickled with an evaluator by an older version: made again
        if getattr(self, "layout", 1) != _LAYOUT:
            return False
        return (ev.statistic is stat and ev.alarm_filter is filt
                and ev.band_models is bands and filt.min_duration == self.d
                and filt.hold == self.h)

    def run(self, ev, X, resid):
        """The Bunch fields of ``ev.update(X, resid)``, or ``None`` when a
        state is not there yet (the general path makes it)."""
        n, m = resid.shape
        filt = getattr(ev.alarm_filter, "state_", None)
        if filt is None:
            return None
        st = getattr(ev.statistic, "state_", None)
        if st is None:
            return None
        hi = lo = ez = self.no_state
        if self.kind == _CUSUM:
            hi, lo = st
        elif self.kind == _EWMA:
            ez = st
            if ez.ndim != 1:
                return None
        raw = np.zeros((n, m))
        finite = self.no_rows
        states = None
        if self.trees is not None:
            states = []
            for b, t in zip(ev.band_models, self.trees, strict=True):
                s = None if t is None else getattr(b, "state_", None)
                if t is not None and (s is None or t[0] is not b.estimator_):
                    return None  # before the record's first block: general path
                states.append(s)
        # every check passed: from here the states change
        if filt["n"] < self.full:
            # the first rows of a record: windows padded with leading zeros
            # to their full length, the same filtered values for both paths
            for key, size in (("g", self.d - 1), ("s", self.h - 1)):
                part = filt[key]
                if part.shape[0] < size:
                    pad = np.zeros((size - part.shape[0], m))
                    filt[key] = np.vstack([pad, part])
        gbuf = filt["g"] if self.d > 1 else self.no_rows
        sbuf = filt["s"] if self.h > 1 else self.no_rows
        if states is not None:
            finite = np.empty((n, m), dtype=np.bool_)
            for j, (t, s) in enumerate(zip(self.trees, states, strict=True)):
                if t is None:
                    continue
                z = s["ewma"]
                if z[2].ndim == 0 or z[3].ndim == 0:
                    # views: the state stays the band's own arrays
                    z[2], z[3] = z[2].reshape(1), z[3].reshape(1)
                o, ins = self.cols[j]
                _band_rows_trees(
                    X, resid, j, ins, o, s["U"], s["pred"], z[0], z[1], z[2], z[3],
                    *self.lams, t[2], t[3], t[1].roots, t[1].baseline, raw, finite,
                    *t[4],
                )
            # numpy's exp, as the band's relative_scale takes it
            np.exp(raw, out=raw)
        out = _evaluate_rows(
            resid, ev.centers, ev.scales, raw, finite, self.has_trees, self.kind,
            self.allowance, hi, lo, ez, self.lam, ev.n_seen, ev.washout, gbuf, sbuf,
            filt["n"], ev._floor_thresholds(), ev.residual_bands,
        )
        filt["n"] += n
        return out
