"""Increment-form (velocity) polynomial NARX neuron with a bounded increment.

A rate-limited servo (a pneumatic actuator whose rod speed is bounded by the
air flow into and out of its chamber) moves by at most ``dhi`` per sample
opening and ``dlo`` closing, whatever its set point. A polynomial NARX neuron
in *level* form, ``y(k) = P(u(k..k-nd), y(k-1..k-nd))``, must shape that limit
out of its polynomial: fitted on records where large set-point steps are rare,
a cubic extrapolates in them (or falls into an attractor at a bound). In
*increment* form the neuron is ::

    y(k) = clip( y(k-1) + clip(P(phi(k)), dlo, dhi), lo, hi )

with the regressors ``phi(k)`` of
:class:`~gmdh_sklearn._neurons.narx.NARXKind`: the rate limit is
represented exactly by the inner clip (as the level clip to ``[lo, hi]``
represents the saturation of the output), and the polynomial is only needed
where the increment is not limited. ``P`` holds every monomial of the
lagged inputs up to ``degree`` but the fed-back outputs only linearly (see
:meth:`IncrementNARXKind.terms`: a polynomial in them formed attractors at
a bound on new records). ``P`` is fitted by least squares of the measured
increments ``y(k) - y(k-1)`` on ``phi(k)`` (the normal equations of the
level form, one more target column), then refitted without the rows whose
increment lies at the chosen limits (censored: there the increment is the
limit, not the polynomial, and least squares on those rows flattened the
polynomial's gain). The limits are chosen
per candidate among quantiles of the measured increments on the fitted rows,
by the free-run error on those rows: the extreme increments are not the rate
limit when a stick-slip friction makes the rod jump after sticking (the
DAMADICS records driven by DGen), and a limit at the extremes then lets
every large closing step run two to three times too fast.

:class:`IncrementNARXKind` offers the increment form alone
(``neuron="narx_increment"``) or as a third option beside the linear and tanh
level forms of ``"narx_auto"`` on the same monomials (``neuron=
"narx_auto_increment"``), chosen per candidate by the free-run error on the
fitted rows, with the degree choice and the trap probe of
:class:`~gmdh_sklearn._neurons.narx.NARXKind`. The increment form's fits
use a ridge of at least ``_INCREMENT_ALPHA``.
"""

import math

import numpy as np
from numba import njit

from .base import register_kind, ridge_solve
from .kernels import (
    _LINEARISATION_GRID,
    _atanh_target,
    _fmt,
    _pole_info,
    _worst_grid_roots,
    lag_index,
)
from .narx import (
    NARXKind,
    _degree_penalty,
    _narx_degrees,
    _narx_refinement,
)

#: Output forms of a candidate: level form, linear (clipped) or tanh, and
#: the increment form.
LINEAR, TANH, INCREMENT = 0, 1, 2
#: Lower-tail quantiles of the fitted increments tried as the limit ``dlo``
#: (``1 - q`` for ``dhi``): 0 is the extreme; the others leave out a rod's
#: rare jumps after sticking, which are faster than its rate limit.
_LIMIT_QUANTILES = (0.0, 0.002, 0.005, 0.01, 0.02, 0.05)
#: Rows whose measured increment lies within this fraction of the limits'
#: span from a limit are left out of the censored refit.
_CENSOR_BAND = 0.25
#: Smallest relative ridge of the increment form's fits: on records of slow,
#: smooth excitation u(k) and u(k-1) are nearly collinear, and the
#: least-squares split of their large opposite coefficients sent the first
#: increment after a large set-point step the wrong way on new records
#: (DAMADICS X, leave-one-record-out: max error 0.15 of the range at the
#: estimator's alpha=1e-8, 0.06 at 1e-5).
_INCREMENT_ALPHA = 1e-5


@njit(cache=True, nogil=True)
def _inc_step(C, k, c, y_terms, hist, mode, lo, hi, dlo, dhi):
    """One output of form ``mode`` from the input part ``C[k, c]`` and ``hist``."""
    n_y, width = y_terms.shape
    acc = C[k, c, n_y]
    for g in range(n_y):
        prod = C[k, c, g]
        for w in range(width):
            lg = y_terms[g, w]
            if lg >= 0:
                prod *= hist[lg]
        acc += prod
    if mode == 2:
        acc = hist[0] + min(max(acc, dlo), dhi)
    elif mode == 1:
        acc = np.tanh(acc)
    return min(max(acc, lo), hi)


@njit(cache=True, nogil=True)
def _rest(C, a, c, y_terms, hist, mode, lo, hi, dlo, dhi):
    """Rest state for the input held at row ``a``.

    Where every output monomial is one lag (the monomials of
    :meth:`IncrementNARXKind.terms`), the held recursion is affine,
    ``P = p + b y``, and its fixed point is closed-form where the iteration
    converges to it (linear form ``|b| < 1``: ``p / (1 - b)``; increment
    form ``-2 < b < 0`` and ``dlo < 0 < dhi``: ``-p / b``), clipped to
    ``[lo, hi]`` (the clipped map's fixed point then). Otherwise the
    recursion is iterated from 0 as in ``_narx_loop``; the iteration took
    half the time of a free run of a record of 3300 rows.
    """
    n_y, width = y_terms.shape
    single = True
    for g in range(n_y):
        for w in range(1, width):
            if y_terms[g, w] >= 0:
                single = False
    if single and mode != 1:
        p = C[a, c, n_y]
        b = 0.0
        for g in range(n_y):
            b += C[a, c, g]
        if mode == 0 and abs(b) < 1.0:
            return min(max(p / (1.0 - b), lo), hi)
        # (limits of one sign would stop the iteration short of -p / b)
        if mode == 2 and -2.0 < b < 0.0 and dlo < 0.0 < dhi:
            return min(max(-p / b, lo), hi)
    y0 = 0.0
    for _ in range(2000):
        hist[:] = y0
        y1 = _inc_step(C, a, c, y_terms, hist, mode, lo, hi, dlo, dhi)
        done = abs(y1 - y0) < 1e-12
        y0 = y1
        if done:
            break
    return y0


@njit(cache=True, nogil=True)
def _one_lag(y_terms, n_d):
    """Whether the fed-back output is ``y(k-1)`` alone (the kind's terms at
    ``n_d=1``): the step of :func:`_one_lag_step` then."""
    ok = n_d == 1 and y_terms.shape[0] == 1 and y_terms[0, 0] == 0
    for w in range(1, y_terms.shape[1]):
        ok = ok and y_terms[0, w] < 0
    return ok


@njit(cache=True, nogil=True, inline="always")
def _one_lag_step(C, k, c, md, y, lo, hi, dlo, dhi):
    """:func:`_inc_step` with the one fed-back lag ``y`` in a register: the
    same operations in the same order (a quarter of its time: the generic
    step's loops over the monomials and its history in memory set the pace
    of the free runs, a third of a fit)."""
    acc = C[k, c, 1] + C[k, c, 0] * y
    if md == 2:
        acc = y + min(max(acc, dlo), dhi)
    elif md == 1:
        acc = np.tanh(acc)
    return min(max(acc, lo), hi)


@njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _input_poly(U, starts, n_d, parent, factor, Wt, const, C):
    """The input part ``C[k, c]`` of parameter rows ``c`` whose fed-back
    outputs enter alone: ``const[c]`` (their coefficients), then the input
    polynomial ``Wt[c] . D[k]``, ``D[k]`` the input monomials of row ``k``
    (as :func:`~gmdh_sklearn._neurons.narx._input_monomials`).

    One row's monomials stay in L1 for the dot products, which a GEMM
    of the monomials of a block of rows (MB, out of cache) by a few columns
    read back from memory: half the time of a candidate's input part (its
    sums reassociated: equal to rounding).
    """
    n, q = U.shape
    n_terms = parent.shape[0]
    n_c, n_y = const.shape
    r = np.empty(q * (n_d + 1))
    d = np.empty(n_terms + 1)
    d[n_terms] = 1.0
    for k in range(n):
        for m in range(q):
            for j in range(n_d + 1):
                r[m * (n_d + 1) + j] = U[max(k - j, starts[k]), m]
        for t in range(n_terms):
            d[t] = d[parent[t]] * r[factor[t]]
        for c in range(n_c):
            acc = 0.0
            for t in range(n_terms + 1):
                acc += d[t] * Wt[c, t]
            for g in range(n_y):
                C[k, c, g] = const[c, g]
            C[k, c, n_y] = acc
    return C


@njit(cache=True, nogil=True)
def _scalar_runs(C, col, y_terms, seg, mode, lo, hi, dlo, dhi, out):
    """The runs of :func:`_inc_loop` with one fed-back lag, side by side.

    Each run is a chain of dependent operations; stepping every run at
    each row lets the processor overlap the chains (the limit search: 2.4x
    faster for 5 to 10 runs). Each run's operations are those of running it
    alone.
    """
    n_run = col.shape[0]
    hist = np.zeros(1)
    ys = np.empty(n_run)
    for s in range(seg.shape[0] - 1):
        a, b = seg[s], seg[s + 1]
        if b <= a:
            continue
        for j in range(n_run):
            c, md = col[j], mode[j]
            hist[:] = _rest(C, a, c, y_terms, hist, md, lo, hi, dlo[j], dhi[j])
            ys[j] = _inc_step(C, a, c, y_terms, hist, md, lo, hi, dlo[j], dhi[j])
            out[j, a] = ys[j]
        for k in range(a + 1, b):
            for j in range(n_run):
                ys[j] = _one_lag_step(C, k, col[j], mode[j], ys[j], lo, hi, dlo[j],
                                      dhi[j])
                out[j, k] = ys[j]
    return out


@njit(cache=True, nogil=True)
def _inc_loop(C, col, y_terms, seg, n_d, mode, lo, hi, dlo, dhi):
    """Free runs ``j`` of form ``mode[j]`` driven by the input part ``C[:, col[j]]``.

    As :func:`~gmdh_sklearn._neurons.narx._narx_loop` (rest state for
    the held first input at every segment start, output clipped to
    ``[lo, hi]``), with the increment form's limits ``dlo[j], dhi[j]``; the
    column map lets several runs (limits) share one input part.
    """
    n = C.shape[0]
    n_run = col.shape[0]
    out = np.empty((n_run, n))
    hist = np.zeros(max(n_d, 1))
    if _one_lag(y_terms, n_d):
        return _scalar_runs(C, col, y_terms, seg, mode, lo, hi, dlo, dhi, out)
    for j in range(n_run):
        c, md, a_lo, a_hi = col[j], mode[j], dlo[j], dhi[j]
        for s in range(seg.shape[0] - 1):
            a, b = seg[s], seg[s + 1]
            if b <= a:
                continue
            hist[:] = _rest(C, a, c, y_terms, hist, md, lo, hi, a_lo, a_hi)
            for k in range(a, b):
                if k > a and n_d:
                    for i in range(n_d - 1, 0, -1):
                        hist[i] = hist[i - 1]
                    hist[0] = out[j, k - 1]
                out[j, k] = _inc_step(C, k, c, y_terms, hist, md, lo, hi, a_lo, a_hi)
    return out


@njit(cache=True, nogil=True)
def _run_errors(runs, idx, y_on, w_on):
    """``sum_i w_on[i] (runs[j, idx[i]] - y_on[i])^2`` per run ``j`` (inf
    where not finite): one pass, no gathered copy of the runs."""
    err = np.empty(runs.shape[0])
    for j in range(runs.shape[0]):
        acc = 0.0
        for i in range(idx.shape[0]):
            d = runs[j, idx[i]] - y_on[i]
            acc += d * d * w_on[i]
        err[j] = acc if np.isfinite(acc) else np.inf
    return err


@njit(cache=True, nogil=True)
def _inc_forgets(C, col, y_terms, seg, n_d, mode, lo, hi, dlo, dhi, warm, rows,
                 window, tol):
    """The trap probe of :func:`~gmdh_sklearn._neurons.kernels._narx_forgets`
    for the runs of :func:`_inc_loop` (``warm`` is their free run)."""
    n_run = col.shape[0]
    ok = np.ones(n_run, dtype=np.bool_)
    hist = np.zeros(max(n_d, 1))
    scalar = _one_lag(y_terms, n_d)
    for j in range(n_run):
        c, md = col[j], mode[j]
        for r in rows:
            s = np.searchsorted(seg, r, side="right") - 1
            if r + window > seg[s + 1]:
                continue
            if scalar:
                # both starts side by side (as in _scalar_runs)
                y_lo, y_hi = lo, hi
                for k in range(r, r + window):
                    y_lo = _one_lag_step(C, k, c, md, y_lo, lo, hi, dlo[j], dhi[j])
                    y_hi = _one_lag_step(C, k, c, md, y_hi, lo, hi, dlo[j], dhi[j])
                end = warm[j, r + window - 1]
                if not (abs(y_lo - end) <= tol and abs(y_hi - end) <= tol):
                    ok[j] = False
                    break
                continue
            for y0 in (lo, hi):
                hist[:] = y0
                yk = y0
                for k in range(r, r + window):
                    if k > r and n_d:
                        for i in range(n_d - 1, 0, -1):
                            hist[i] = hist[i - 1]
                        hist[0] = yk
                    yk = _inc_step(C, k, c, y_terms, hist, md, lo, hi, dlo[j], dhi[j])
                if not abs(yk - warm[j, r + window - 1]) <= tol:
                    ok[j] = False
                    break
            if not ok[j]:
                break
    return ok


class IncrementNARXKind(NARXKind):
    """Polynomial NARX neuron in increment form, its increment bounded.

    ``y(k) = clip(y(k-1) + clip(P(phi(k)), dlo, dhi), lo, hi)`` with the
    regressors ``phi(k)`` (lagged inputs ``u(k..k-nd)`` and outputs
    ``y(k-1..k-nd)``) and the monomials of :meth:`terms` up to ``degree``
    (the outputs enter linearly). ``P`` is the least-squares fit of the
    measured increment ``y(k) - y(k-1)`` on the fitted rows; ``[dlo, dhi]``
    is chosen per candidate among quantiles of those increments
    (``_LIMIT_QUANTILES``) by the free-run error on the fitted rows, first
    ``dlo`` with ``dhi`` at the largest increment, then ``dhi``; then ``P``
    is refitted without the rows whose increment lies within
    ``_CENSOR_BAND`` of the limits' span from a limit, the limits searched
    again, and both fits compete as two options. ``[lo, hi]`` is
    ``bounds``, the range of the fitted target.

    With ``forms="auto"`` the level forms of ``NARXKind(activation="auto")``
    (linear clipped and tanh, from the same normal equations and the same
    monomials, so the outputs enter them linearly too) compete with
    the increment form per candidate and per degree (``min_degree``), the
    one of lowest free-run error on the fitted rows among those that forget
    a start at either bound being kept, as in ``NARXKind``. Requires
    ``n_d >= 1`` (the increment adds to ``y(k-1)``).

    Each row of ``params`` holds the polynomial's ``n_params(q)``
    coefficients, the form (0 linear, 1 tanh, 2 increment), ``dlo``,
    ``dhi`` and the ranges of the ``q`` inputs on the fitted rows (lower
    bounds, then upper), to which the simulation clips its inputs.

    Parameters
    ----------
    n_d : int, default=1
        Lags of the inputs and fed-back outputs (at least 1).
    degree : int, default=2
        Highest total degree of the monomials (1 to 3).
    forms : {"increment", "auto"}, default="increment"
        The increment form only, or every form chosen per candidate.
    bounds : tuple of two floats, default=(-1.0, 1.0)
        Range the output is clipped to.
    min_degree : int, default=None
        Lowest degree tried per candidate (``degree`` when None).

    Examples
    --------
    >>> from gmdh_sklearn._neurons.increment import IncrementNARXKind
    >>> IncrementNARXKind(n_d=1, degree=2).n_params(2)
    21
    """

    name = "narx_increment"
    #: the form and the increment limits
    _n_flags = 3
    #: the candidates' fits are sequential in the process of their chunk
    row_threads = False

    def __init__(self, n_d=1, degree=2, forms="increment", bounds=(-1.0, 1.0),
                 min_degree=None):
        if forms not in ("increment", "auto"):
            raise ValueError(f"forms must be 'increment' or 'auto', got {forms!r}")
        if int(n_d) < 1:
            raise ValueError(
                f"the increment form adds to y(k-1): n_d must be >= 1, got {n_d!r}"
            )
        super().__init__(n_d, degree=degree, activation="auto", bounds=bounds,
                         min_degree=min_degree)
        self.forms = forms

    def _key(self):
        return (*super()._key(), self.forms)

    def terms(self, q):
        """Monomials as regressor indices, shape (n_terms, degree), -1 pads:
        every monomial of the lagged inputs up to ``degree``, and each
        fed-back output ``y(k-j)`` alone (degree one, no products), for every
        form.

        With the fed-back outputs entering linearly, ``P = p(u) - c^T y`` has
        one equilibrium per input: no polynomial attractor at a bound (a
        trap) that the fitted rows never visit. A polynomial in ``y(k-1)``
        and the inputs formed such traps in the large set-point steps of new
        records (DAMADICS X on random CV steps, free run stuck at the upper
        bound), which the probe on the fitted records does not see; with the
        level forms keeping NARXKind's full polynomial (the increment form
        alone linear in y), X still failed on one held-out record (max
        error 0.12 of the range).
        """
        key = ("terms", q)
        if key not in self._terms_cache:
            full = NARXKind.terms(self, q)
            n_in = q * (self.n_d + 1)
            has_y = (full >= n_in).any(axis=1)
            alone = (full[:, 0] >= n_in) & (full[:, 1:] < 0).all(axis=1)
            self._terms_cache[key] = full[~has_y | alone]
        return self._terms_cache[key]

    def n_terms(self, q):
        # the monomials of the lagged inputs, and each fed-back output alone
        n_in = q * (self.n_d + 1)
        return math.comb(n_in + self.degree, self.degree) - 1 + self.n_d

    def __repr__(self):
        return (
            f"IncrementNARXKind(n_d={self.n_d}, degree={self.degree}, "
            f"forms={self.forms!r}, bounds={self.bounds}, "
            f"min_degree={self.min_degree})"
        )

    def __hash__(self):
        return hash(("narx_increment", *self._key()))

    # -- simulation ----------------------------------------------------------
    def _input_part(self, U, starts, coef, q, Du=None, work=None, out=None):
        """:meth:`NARXKind._input_part` with the fed-back outputs' columns
        set, not multiplied out (:func:`_input_poly`)."""
        u_chain, y_terms, u_pos, y_pos = self._split(q)
        n_y = y_terms.shape[0]
        n_u = u_chain[0].size + 1
        poly = y_pos == n_y
        if np.any(u_pos[~poly] != n_u - 1):  # an output times an input
            return super()._input_part(U, starts, coef, q, Du, work, out)
        k, n = coef.shape[0], U.shape[0]
        coef = np.where(np.all(np.isfinite(coef), axis=1)[:, None], coef, 0.0)
        Wt = np.zeros((k, n_u))
        Wt[:, u_pos[poly]] = coef[:, poly]
        const = np.zeros((k, n_y))
        const[:, y_pos[~poly]] = coef[:, ~poly]
        C = (
            np.empty((n, k, n_y + 1)) if out is None
            else out[: n * k * (n_y + 1)].reshape(n, k, n_y + 1)
        )
        if Du is not None:
            C[:, :, :n_y] = const
            C[:, :, n_y] = Du @ Wt.T
            return C
        return _input_poly(np.ascontiguousarray(U, dtype=float), starts, self.n_d,
                           *u_chain, Wt, const, C)

    def _run_forms(self, C, q, col, mode, dlo, dhi, segments):
        """Free runs (one per entry of ``col``) -> (runs, n)."""
        return _inc_loop(
            C, np.asarray(col, dtype=np.int64), self._split(q)[1],
            np.asarray(segments, dtype=np.int64), self.n_d,
            np.asarray(mode, dtype=np.int64), *self.bounds,
            np.asarray(dlo, dtype=float), np.asarray(dhi, dtype=float),
        )

    def _forgets_forms(self, C, q, col, mode, dlo, dhi, warm, segments):
        return _inc_forgets(
            C, np.asarray(col, dtype=np.int64), self._split(q)[1],
            np.asarray(segments, dtype=np.int64), self.n_d,
            np.asarray(mode, dtype=np.int64), *self.bounds,
            np.asarray(dlo, dtype=float), np.asarray(dhi, dtype=float), warm,
            *self._probe(C.shape[0]),
        )

    # -- fit -----------------------------------------------------------------
    def fit_score(
        self, Z, y, combos, weight, score_weights, segments, alpha, row_stride=1,
        n_threads=1,
    ):
        """As :meth:`NARXKind.fit_score`, every form fitted (``n_threads``
        is accepted and ignored: one thread per chunk)."""
        y = np.asarray(y, dtype=float)
        return self._fit_simulate(
            Z, y, combos, weight, score_weights, segments, alpha, row_stride
        )[:2]

    # NARXKind._fit_simulate with every form's target in the design, the
    # limits searched and the censored refit (_solve_options)
    def _targets(self, f):
        # the measured increment (the first row of a segment has none: it
        # carries no weight, its lag is clamped to itself)
        f.dy = dy = f.y - f.y[lag_index(f.n, f.segments, 1, f.starts)]
        f.forms = [LINEAR, TANH, INCREMENT] if self.forms == "auto" else [INCREMENT]
        y = f.y[f.fit_rows]
        targets = {LINEAR: y, TANH: _atanh_target(y), INCREMENT: dy[f.fit_rows]}
        qs = np.asarray(_LIMIT_QUANTILES)
        f.lows = np.quantile(dy[f.rows], qs)
        f.highs = np.quantile(dy[f.rows], 1.0 - qs)
        return np.column_stack([targets[t] for t in f.forms]) * f.sw[:, None]

    def _options(self, f):
        n_b, n_f = len(f.blocks), len(f.forms)
        # options are degree-major, n_f + 1 per degree: the forms fitted on
        # every row, then the increment form refitted without the rows at
        # its limits (see _censored)
        f.per = per = n_f + 1
        f.mode = mode = np.tile(np.append(f.forms, INCREMENT), n_b).astype(np.int64)
        f.penalty = _degree_penalty(np.repeat(np.arange(n_b), per), n_b)
        f.first = np.flatnonzero(np.arange(mode.size) % per < n_f)
        f.second = np.flatnonzero(np.arange(mode.size) % per == n_f)
        f.inc = np.flatnonzero(mode[f.first] == INCREMENT)
        f.k = mode.size
        f.width = f.P + 3

    def _solve_options(self, f, G, U, alpha):
        P, q, k, n_f = f.P, f.q, f.k, len(f.forms)
        first, second, inc, mode = f.first, f.second, f.inc, f.mode
        inc_alpha = max(alpha, _INCREMENT_ALPHA)
        theta = np.full((k, P), np.nan)
        th1 = np.zeros((first.size, P))
        # the increment form with its own ridge (_INCREMENT_ALPHA)
        f_alpha = [inc_alpha if t == INCREMENT else alpha for t in f.forms]
        for b, idx in enumerate(f.blocks):
            for t in range(n_f):
                th1[b * n_f + t, idx] = ridge_solve(
                    G[np.ix_(idx, idx)][None], G[P + t, idx][None], f_alpha[t]
                )[0]
        theta[first] = th1
        dlo, dhi = np.full(k, f.lows[0]), np.full(k, f.highs[0])
        runs = np.empty((k, f.sim_rows.size))
        C1 = self._input_sim(f, U, th1, "c")
        out1 = self._run_forms(
            C1, q, np.arange(first.size), mode[first], dlo[first], dhi[first],
            f.sim_seg,
        )
        d1, h1 = dlo[first], dhi[first]
        if inc.size:
            self._choose_limits(C1, q, inc, d1, h1, f.lows, f.highs, f.sim_seg,
                                f.on, f.y_on, f.w_on, out1)
        dlo[first], dhi[first] = d1, h1
        runs[first] = out1
        # the increment refitted without the rows at the limits chosen for
        # the full degree: there the measured increment is the limit, not the
        # polynomial, and least squares on them flattens the polynomial's
        # gain towards the limited slope
        lim_lo, lim_hi = d1[inc[-1]], h1[inc[-1]]
        band = _CENSOR_BAND * (lim_hi - lim_lo)
        dy = f.dy[f.fit_rows]
        at = np.flatnonzero((dy <= lim_lo + band) | (dy >= lim_hi - band))
        Gc = G - self._candidate_gram(f, U, at)
        t = f.forms.index(INCREMENT)
        th2 = np.zeros((second.size, P))
        for b, idx in enumerate(f.blocks):
            th2[b, idx] = ridge_solve(
                Gc[np.ix_(idx, idx)][None], Gc[P + t, idx][None], inc_alpha
            )[0]
        theta[second] = th2
        # its own work space: C1 stays in use for the trap probe
        C2 = self._input_sim(f, U, th2, "c2")
        d2 = np.full(second.size, lim_lo)
        h2 = np.full(second.size, lim_hi)
        out2 = self._run_forms(
            C2, q, np.arange(second.size), mode[second], d2, h2, f.sim_seg
        )
        self._choose_limits(C2, q, np.arange(second.size), d2, h2, f.lows, f.highs,
                            f.sim_seg, f.on, f.y_on, f.w_on, out2)
        dlo[second], dhi[second] = d2, h2
        runs[second] = out2
        # non-finite coefficients: the option is void
        runs[~np.all(np.isfinite(theta), axis=1)] = np.nan

        def probe(j):
            # the input part and column of option j
            Cj, cj = (C1, np.searchsorted(first, j)) if j % f.per < n_f else \
                (C2, np.searchsorted(second, j))
            one = np.array([j])
            return self._forgets_forms(Cj, q, np.array([cj]), mode[one], dlo[one],
                                       dhi[one], runs[one], f.sim_seg)[0]

        return np.column_stack([theta, mode.astype(float), dlo, dhi]), runs, probe

    def _choose_limits(self, C, q, inc, dlo, dhi, lows, highs, seg, on, y_on, w_on,
                       out):
        """Set the limits of the increment options ``inc`` (in place, with
        their free runs ``out``): coordinate search over ``lows`` then
        ``highs`` by the free-run error on the rows ``on``.

        Each option's limits are among the tries of either side, and its run
        ``out`` is theirs: that try is not run again (the error of every
        try is :func:`_run_errors` of its run, so the choice, ties to the
        first, is that of running it).
        """
        n_l, n_i = lows.size, inc.size
        idx = np.flatnonzero(on).astype(np.int64)
        for side in (0, 1):
            grid = highs if side else lows
            held = dhi[inc] if side else dlo[inc]
            # the try each option already holds (its run is out[inc])
            cur = np.argmax(grid[None, :] == held[:, None], axis=1)
            new = np.ones((n_i, n_l), dtype=bool)
            new[np.arange(n_i), cur] = grid[cur] != held
            o, t = np.nonzero(new)
            lo_try = lows[t] if side == 0 else dlo[inc][o]
            hi_try = highs[t] if side else dhi[inc][o]
            runs = self._run_forms(C, q, inc[o], np.full(o.size, INCREMENT),
                                   lo_try, hi_try, seg)
            err = np.empty((n_i, n_l))
            err[o, t] = _run_errors(runs, idx, y_on, w_on)
            held_err = _run_errors(out[inc], idx, y_on, w_on)
            kept = ~new
            err[kept] = held_err[np.nonzero(kept)[0]]
            err = np.where(np.isfinite(err), err, np.inf)
            best = np.argmin(err, axis=1)
            (dhi if side else dlo)[inc] = grid[best]
            pos = np.full((n_i, n_l), -1)
            pos[o, t] = np.arange(o.size)
            ran = pos[np.arange(n_i), best]  # -1: the held try, its run kept
            out[inc[ran >= 0]] = runs[ran[ran >= 0]]

    def _fit_error(self, f, runs):
        # the sums of _choose_limits: an option's error is that of its limits
        return _run_errors(runs, np.flatnonzero(f.on).astype(np.int64), f.y_on,
                           f.w_on)

    # -- evaluation and inspection ---------------------------------------------
    def _evaluate_one(self, U, starts, row, P, q, segments):
        coef = row[:, :P]
        C = self._input_part(U, starts, coef, q)
        run = self._run_forms(
            C, q, [0], [round(row[0, P])], [row[0, P + 1]], [row[0, P + 2]], segments,
        )[0]
        return run if np.all(np.isfinite(coef)) else np.nan

    def _q_of(self, n_columns):
        q = 1
        while self.n_params(q) + 3 <= n_columns:
            if self.n_params(q) + 3 + 2 * q == n_columns:
                return q
            if self.n_params(q) + 3 == n_columns:
                return q
            q += 1
        raise ValueError(f"{n_columns} parameter columns fit no increment NARX neuron")

    def poles(self, params):
        """Poles of the fed-back outputs' recursion without its clips.

        The outputs enter linearly: an increment row is the level recursion
        ``y(k) = y(k-1) + P`` (its ``y(k-1)`` coefficient plus one); a tanh
        row is linearised on ``_LINEARISATION_GRID`` (slope ``1 - y*^2``),
        the grid point of the largest pole modulus kept.
        """
        params = np.atleast_2d(np.asarray(params, dtype=float))
        q = self._q_of(params.shape[1])
        P = self.n_params(q)
        terms = self.terms(q)
        n_in = q * (self.n_d + 1)
        a = np.zeros((params.shape[0], self.n_d))
        for j in range(self.n_d):
            t = np.flatnonzero((terms[:, 0] == n_in + j) & (terms[:, 1:] < 0).all(1))
            a[:, j] = params[:, t[0]]
        form = np.round(params[:, P])
        a[form == INCREMENT, 0] += 1.0
        g = _LINEARISATION_GRID
        slope = np.where((form == TANH)[:, None], 1.0 - g[None, :] ** 2, 1.0)
        J = a[:, None, :] * slope[:, :, None]
        return _worst_grid_roots(J)

    def describe(self, params, q):
        params = np.asarray(params, dtype=float).ravel()
        P = self.n_params(q)
        terms = self.terms(q)
        used = np.flatnonzero(params[: terms.shape[0]] != 0)
        form = round(params[P])
        info = {
            "n_params": P,
            "n_d": self.n_d,
            "degree": int((terms[used] >= 0).sum(axis=1).max(initial=0)),
            "form": ("linear", "tanh", "increment")[form],
            "terms_weights": _fmt(params[: P - 1]),
            "bias": float(params[P - 1]),
        }
        if form == INCREMENT:
            info["increment_limits"] = (float(params[P + 1]), float(params[P + 2]))
        info.update(_pole_info(self, params))
        return info


def _increment_factory(forms):
    def make(n_d=1, degree=2, bounds=(-1.0, 1.0), refinement="none"):
        _narx_refinement(refinement)
        low, high = _narx_degrees(degree)
        return IncrementNARXKind(n_d, degree=high, forms=forms, bounds=bounds,
                                 min_degree=low)

    return make


for _name, _forms in (("narx_increment", "increment"), ("narx_auto_increment", "auto")):
    register_kind(
        _name, _increment_factory(_forms), dynamic=True,
        takes=("n_d", "degree", "bounds", "refinement"),
    )
