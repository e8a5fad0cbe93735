"""Polynomial NARX neuron kinds: ``"narx"``, ``"narx_linear"``, ``"narx_auto"``.

A NARX neuron of order ``n_d`` reads the lags 0 .. ``n_d`` of its inputs and
its own past outputs ``y(k-1) .. y(k-n_d)``, and is a polynomial of degree
``degree`` in them through a bounded unit (tanh, or a linear unit clipped to
the output range). It is fitted by equation-error least squares on the
measured past and selected, as every kind, on its free run; a free run that
stays trapped at an output bound is inadmissible (the trap probe of
:mod:`gmdh_sklearn._neurons.kernels`). :class:`NARXKind` is the base of the
increment (:mod:`~gmdh_sklearn._neurons.increment`) and rational
(:mod:`~gmdh_sklearn._neurons.rational`) forms.
"""

import math
import threading
from itertools import combinations_with_replacement, pairwise
from types import SimpleNamespace

import numpy as np
from numba import njit

from .base import NeuronKind, register_kind, ridge_solve
from .kernels import (
    _LINEARISATION_GRID,
    _PROBE_RESTARTS,
    _PROBE_TOL,
    _PROBE_WINDOW,
    _atanh_target,
    _fmt,
    _max_pole_modulus,
    _narx_forgets,
    _narx_rest,
    _narx_step,
    _pole_info,
    _worst_grid_roots,
    lag_index,
    segment_starts,
    valid_rows,
)

#: Rows per block of the NARX designs (a block's designs stay in cache).
_NARX_BLOCK = 2048
#: Rows of free run before each scored block in the NARX screening pass
#: (ten times the longest washout measured on the DAMADICS networks).
_SCREEN_WARMUP = 600
#: relative free-run error a lower NARX degree must gain to be kept
_DEGREE_MARGIN = 0.02


@njit(cache=True, nogil=True)
def _narx_loop(C, y_terms, seg, n_d, linear, lo, hi):
    """Free-run y(k) = act(sum_g C[k, c, g] m_g(y(k-1), .., y(k-n_d))).

    The NARX polynomial is grouped by its monomials ``m_g`` of the fed-back
    outputs: ``C[k, c, g]`` is the polynomial in the inputs that multiplies
    ``m_g`` (computed outside the loop, one GEMM), ``y_terms`` lists the lags
    (0-based: 0 is ``y(k-1)``, -1 pads) of each ``m_g`` and the last column
    of ``C`` multiplies 1. The outputs start at rest (iterated on the held
    first input); ``act`` is tanh, or the identity where ``linear[c]``, and
    the output is clipped to [lo, hi], the range it was fitted on.
    """
    n, n_cand, _ = C.shape
    out = np.empty((n_cand, n))
    hist = np.zeros(max(n_d, 1))
    for c in range(n_cand):
        lin = linear[c]
        for s in range(seg.shape[0] - 1):
            a, b = seg[s], seg[s + 1]
            if b <= a:
                continue
            _narx_rest(C, a, c, y_terms, hist, lin, lo, hi)  # the held first input
            for k in range(a, b):
                if k > a and n_d:
                    for j in range(n_d - 1, 0, -1):
                        hist[j] = hist[j - 1]
                    hist[0] = out[c, k - 1]
                out[c, k] = _narx_step(C, k, c, y_terms, hist, lin, lo, hi)
    return out


@njit(cache=True, nogil=True)
def _monomial_design(R, terms):
    """``[prod_i R[:, terms[t, i]] for t] + [1]``: monomials, (n, T + 1)."""
    n = R.shape[0]
    n_terms, width = terms.shape
    Phi = np.empty((n, n_terms + 1))
    for k in range(n):
        for t in range(n_terms):
            prod = 1.0
            for w in range(width):
                if terms[t, w] >= 0:
                    prod *= R[k, terms[t, w]]
            Phi[k, t] = prod
        Phi[k, n_terms] = 1.0
    return Phi


@njit(cache=True, nogil=True)
def _input_monomials(U, starts, n_d, parent, factor, rows=None, out=None):
    """Monomials of the lagged inputs ``u_i(k - j)`` (input-major), + [1].

    ``U`` is (n, q); lags are clamped at each row's segment start
    (``starts``); regressor ``i * (n_d + 1) + j`` is ``u_i(k - j)``.
    Monomial ``t`` is monomial ``parent[t]`` (the last column, 1, for
    degree one) times regressor ``factor[t]``: one product per entry.
    Computed on ``rows`` (default: all), one output row each, into ``out``
    when given (its first rows; a work buffer reused over the blocks of a
    fit: a fresh block of a few MB per call was page-faulted in anew each
    time, about a third of the kernel's cost).
    """
    n, q = U.shape
    n_out = n if rows is None else rows.shape[0]
    n_terms = parent.shape[0]
    r = np.empty(q * (n_d + 1))
    D = np.empty((n_out, n_terms + 1)) if out is None else out[:n_out]
    for i in range(n_out):
        k = i if rows is None else rows[i]
        for m in range(q):
            for j in range(n_d + 1):
                r[m * (n_d + 1) + j] = U[max(k - j, starts[k]), m]
        D[i, n_terms] = 1.0
        for t in range(n_terms):
            D[i, t] = D[i, parent[t]] * r[factor[t]]
    return D


@njit(cache=True, nogil=True)
def _clipped_columns(Z, cols, lo, hi, out):
    """``out[:, j] = clip(Z[:, cols[j]], lo[j], hi[j])`` (NaN stays NaN).

    One pass over the rows, where ``np.take`` and ``np.clip`` with
    per-column bounds took two slow ones (a tenth of a screening fit).
    """
    for k in range(Z.shape[0]):
        for j in range(cols.shape[0]):
            v = Z[k, cols[j]]
            if v < lo[j]:
                v = lo[j]
            elif v > hi[j]:
                v = hi[j]
            out[k, j] = v
    return out


@njit(cache=True, nogil=True)
def _product_design(Du, du_rows, Dy, dy_rows, u_pos, y_pos, sw, targets, out=None):
    """``[sw_i Du[du_rows_i, u_pos[t]] Dy[dy_rows_i, y_pos[t]] | targets]``.

    The weighted design with the (already weighted) targets appended, so
    that one symmetric rank-k update gives the normal equations and their
    right-hand sides. Written into the first rows of ``out`` when given (a
    reused work buffer, as in :func:`_input_monomials`).
    """
    n_terms = u_pos.shape[0]
    n_t = targets.shape[1]
    if out is None:
        Phi = np.empty((du_rows.shape[0], n_terms + n_t))
    else:
        Phi = out[: du_rows.shape[0]]
    for i in range(du_rows.shape[0]):
        a, b = du_rows[i], dy_rows[i]
        for t in range(n_terms):
            Phi[i, t] = sw[i] * Du[a, u_pos[t]] * Dy[b, y_pos[t]]
        for t in range(n_t):
            Phi[i, n_terms + t] = targets[i, t]
    return Phi


_WORKSPACE = threading.local()
#: Largest work array (elements) a thread keeps between calls (16 MB): the
#: memory held after a fit stays bounded on very long records.
_WORKSPACE_MAX = 1 << 21


def _workspace(name, shape):
    """A work array of ``shape`` kept per thread between calls.

    The NARX fit builds its designs block by block in a few MB of work
    space. Allocated per call, that space was mapped and page-faulted in
    anew every time (the allocator returns blocks of this size to the
    system), which cost about as much as filling it. The caller uses it
    before its next call from the same thread. Arrays larger than
    :data:`_WORKSPACE_MAX` are allocated per call and not kept.
    """
    if math.prod(shape) > _WORKSPACE_MAX:
        return np.empty(shape)
    cache = getattr(_WORKSPACE, "arrays", None)
    if cache is None:
        cache = _WORKSPACE.arrays = {}
    buf = cache.get(name)
    if buf is None or buf.shape != shape:
        buf = cache[name] = np.empty(shape)
    return buf


def _warmup_windows(scored, segments, warmup):
    """Rows of every scored block with up to ``warmup`` rows before it.

    Blocks of one segment closer than ``warmup`` merge into one window; a
    window never crosses a segment start. Returns the rows (increasing) and
    the window boundaries as segments of the sub-array.
    """
    seg = np.asarray(segments, dtype=np.intp)
    windows = []
    for a, b in pairwise(seg):
        edge = np.diff(np.concatenate([[0], scored[a:b].astype(np.int8), [0]]))
        for s0, e0 in zip(
            np.flatnonzero(edge == 1) + a, np.flatnonzero(edge == -1) + a, strict=True
        ):
            w0 = max(s0 - warmup, a)
            if windows and windows[-1][0] >= a and w0 <= windows[-1][1]:
                windows[-1][1] = e0
            else:
                windows.append([w0, e0])
    if not windows:
        return np.zeros(0, dtype=np.intp), np.zeros(1, dtype=np.int64)
    rows = np.concatenate([np.arange(w0, e0) for w0, e0 in windows])
    lengths = [e0 - w0 for w0, e0 in windows]
    return rows, np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def _degree_penalty(block, n_blocks):
    """Factor on the choice error of options of block (degree) ``block``: a
    lower degree than the last block wins only by ``_DEGREE_MARGIN``."""
    low = np.asarray(block) < n_blocks - 1
    return np.where(low, 1.0 / (1.0 - _DEGREE_MARGIN), 1.0)


def _pick_option(err, penalty, probe):
    """``(option, trapped)``: the option of lowest ``err * penalty`` for
    which ``probe(option)`` (it forgets a start at the bounds), probed
    lazily, best first; the best one, trapped, when none does."""
    err = np.where(np.isfinite(err), err * penalty, np.inf)
    order = np.argsort(err, kind="stable")
    for j in order:
        if not np.isfinite(err[j]):
            break
        if probe(j):
            return j, False
    return order[0], True


class NARXKind(NeuronKind):
    """Polynomial NARX neuron: a polynomial of lagged inputs *and* own outputs.

    ``y(k) = act( P(u_1(k..k-nd), .., u_q(k..k-nd), y(k-1..k-nd)) )`` where ``P`` holds
    every monomial of the regressors up to total ``degree`` (Ivakhnenko's polynomial
    extended to the fed-back outputs, cross terms ``u_r(k-i) y(k-j)`` included) plus a
    bias, and ``act`` is tanh (``activation="tanh"``, fitted through ``atanh``) or the
    identity clipped to ``bounds`` (``"linear"``: a saturating linear unit; the
    estimator passes its ``output_range``, the range the training target spans, so a
    plant output that saturates is modelled by the clip), or either, chosen per
    candidate (``"auto"``: both are fitted from the same normal equations, and the one
    with the lower free-run error on the *fitted* rows is kept, so the selection part
    stays external). Unlike ``iir`` / ``iir_poly``, whose nonlinearity acts on the
    inputs ahead of a linear filter, the recursion itself is nonlinear and
    input-dependent, so it can express a state-dependent lag, hysteresis and saturation
    (a NARX model, like an MLP fed with past outputs). Fitted by equation-error least
    squares on the measured past (series-parallel), scored by the engine on the free-run
    simulation (parallel model); the bounded activation keeps every simulation finite,
    and candidates whose free run drifts or oscillates lose the selection. Parameters
    per neuron of ``q`` inputs: ``C(q (nd + 1) + nd + degree, degree)``; each row of
    ``params`` ends with one more column, 1.0 for the linear unit and 0.0 for tanh,
    and (from :meth:`fit`) the minimum and maximum of each of the ``q`` inputs over
    the fitted rows: the simulation clips each input to that range, the guard the
    static polynomial kinds use too, so that a polynomial of degree 3 is never
    extrapolated far off its support (an input beyond the range, e.g. in a start-up
    transient or under a fault, freezes the neuron at its edge rather than driving
    it into a spurious, saturated state).

    With ``min_degree < degree`` every degree from ``min_degree`` to
    ``degree`` is fitted too (the monomials of a lower degree are a prefix of
    the design, so each is a sub-block of the same normal equations); the
    full degree is kept unless every free run of it is trapped at a bound
    (see below), and then the next lower degree is simulated and probed
    (its activation chosen as for ``"auto"``): a degree-3 polynomial fitted
    on records dominated by steady operation can extrapolate into a trap in
    the few large transients, where degree 2 often simulates sanely.

    The output of either activation is clipped to ``bounds`` (the range of
    the fitted target), so the fed-back outputs never leave the support the
    polynomial was fitted on. A candidate whose free run does not forget a
    start at either bound within ``probe_window`` steps (restarts at 100
    rows; an attractor at the bound traps the free run after a transient;
    the estimator sets the window to the settling of the data,
    :func:`~gmdh_sklearn._structure.probe_window`, so that a slow or
    integrating plant is not mistaken for a trap)
    is not admissible (infinite criterion): kept as a mere last choice it
    was still read by the next layer's neurons, and its trap showed in their
    free run on new records. On long records the engine
    screens candidates first (:meth:`screen_stride`, :meth:`fit_score`
    with ``row_stride``) and fits a shortlist in full. The free run itself
    groups the polynomial by the monomials of the fed-back outputs: their
    input-polynomial coefficients are one GEMM over the record and only a
    short polynomial in ``y(k-1..k-nd)`` is evaluated per step.

    Stability is judged on the feedback linearised at operating points
    where every regressor equals ``y*`` for ``y*`` on a grid over
    ``[-0.9, 0.9]`` (as for :class:`OutputFeedbackKind`); it sets the
    washout, while admissibility only requires finite coefficients.

    Examples
    --------
    >>> from gmdh_sklearn._neurons.narx import NARXKind
    >>> NARXKind(n_d=1, degree=2).n_params(2)
    21
    """

    name = "narx"
    dynamic = True
    supports_press = False
    #: equation-error LS on the tiny noise of the fitted records is what the
    #: free-run selection scores: no IV / OE, and the output is clipped to
    #: the fitted range instead of mapped
    refinements = ("none",)
    default_refinement = "none"
    output_maps = ("none",)
    #: linearised poles say little about a polynomial recursion's decay
    washout_rule = "empirical"
    #: the kernels are nogil numba loops and BLAS calls: threads share the
    #: layer inputs instead of copying them to worker processes
    parallel_prefer = "threads"

    def __init__(
        self, n_d=1, degree=2, activation="tanh", bounds=(-1.0, 1.0),
        min_degree=None, headroom=0.0, probe_window=_PROBE_WINDOW,
    ):
        if activation not in ("tanh", "linear", "auto"):
            raise ValueError(
                f"activation must be 'tanh', 'linear' or 'auto', got {activation!r}"
            )
        self.n_d = int(n_d)
        self.degree = int(degree)
        self.min_degree = self.degree if min_degree is None else int(min_degree)
        if not 1 <= self.min_degree <= self.degree:
            raise ValueError(
                f"min_degree must be in [1, degree={self.degree}], got {min_degree!r}"
            )
        self.activation = activation
        if not (np.isfinite(headroom) and headroom >= 0):
            raise ValueError(f"headroom must be a float >= 0, got {headroom!r}")
        self.headroom = float(headroom)
        self.probe_window = int(probe_window)
        # the clip: the fitted output range widened by the headroom
        lo, hi = float(bounds[0]), float(bounds[1])
        wide = self.headroom * (hi - lo)
        self.bounds = (lo - wide, hi + wide) if wide else (lo, hi)
        self._terms_cache = {}

    #: parameter columns between a row's coefficients and its input ranges
    #: (the activation flag)
    _n_flags = 1

    def _key(self):
        return (self.n_d, self.degree, self.min_degree, self.activation, self.bounds,
                self.headroom, self.probe_window)

    def __repr__(self):
        return (
            f"NARXKind(n_d={self.n_d}, degree={self.degree}, "
            f"activation={self.activation!r}, bounds={self.bounds}, "
            f"min_degree={self.min_degree}"
            + (f", headroom={self.headroom})" if self.headroom else ")")
        )

    def __eq__(self, other):
        return type(self) is type(other) and self._key() == other._key()

    def __hash__(self):
        return hash(("narx", *self._key()))

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_terms_cache"] = {}
        return state

    @property
    def max_lag(self):
        return self.n_d

    @property
    def n_feedback(self):
        return self.n_d

    def n_regressors(self, q):
        return q * (self.n_d + 1) + self.n_d

    def terms(self, q):
        """Monomials as regressor indices, shape (n_terms, degree), -1 pads."""
        if q not in self._terms_cache:
            m = self.n_regressors(q)
            rows = [
                list(c) + [-1] * (self.degree - d)
                for d in range(1, self.degree + 1)
                for c in combinations_with_replacement(range(m), d)
            ]
            self._terms_cache[q] = np.asarray(rows, dtype=np.int64).reshape(
                -1, max(self.degree, 1)
            )
        return self._terms_cache[q]

    def n_terms(self, q):
        """Number of rows of :meth:`terms`, counted without building them
        (a too-large neuron is rejected at once, not after listing millions
        of monomials)."""
        return math.comb(self.n_regressors(q) + self.degree, self.degree) - 1

    def n_params(self, q):
        return self.n_terms(q) + 1

    def chunk_size(self, n_samples, q):
        # candidates are fitted one by one (tens of ms each on long records):
        # small chunks balance the threads; memory is a few designs per chunk
        return int(np.clip((1 << 23) // max(1, n_samples * self.n_params(q)), 2, 64))

    # -- design ------------------------------------------------------------
    def _split(self, q):
        """The monomials split into an input part times an output part.

        Every monomial of ``[u lags | y lags]`` is a monomial of the input
        lags (``u_chain = (parent, factor)``, see :func:`_input_monomials`)
        times one of the fed-back outputs (``y_terms``, lags 0-based, -1
        pads); ``u_pos[t]`` / ``y_pos[t]`` are
        the columns of term ``t`` (the bias last) in the two monomial
        designs, whose last column is the constant 1.
        """
        key = ("split", q)
        if key not in self._terms_cache:
            n_in = q * (self.n_d + 1)
            width = max(self.degree, 1)
            u_list, y_list, u_pos, y_pos = {}, {}, [], []
            for row in self.terms(q):
                u = tuple(int(i) for i in row if 0 <= i < n_in)
                v = tuple(int(i) - n_in for i in row if i >= n_in)
                u_pos.append(u_list.setdefault(u, len(u_list)) if u else -1)
                y_pos.append(y_list.setdefault(v, len(y_list)) if v else -1)

            def table(d):
                rows = [list(k) + [-1] * (width - len(k)) for k in d]
                return np.asarray(rows, dtype=np.int64).reshape(-1, width)

            n_u, n_y = len(u_list), len(y_list)
            u_pos = np.array([n_u if i < 0 else i for i in u_pos] + [n_u], np.intp)
            y_pos = np.array([n_y if i < 0 else i for i in y_pos] + [n_y], np.intp)
            # every monomial's prefix is a monomial too (the constant for
            # degree one): the input design is built by one product each
            parent = np.array([u_list.get(u[:-1], n_u) for u in u_list], np.int64)
            factor = np.array([u[-1] for u in u_list], np.int64)
            self._terms_cache[key] = (
                (parent, factor), table(y_list), u_pos, y_pos
            )
        return self._terms_cache[key]

    def _output_monomials(self, y, segments, y_terms, starts=None, rows=None):
        """Monomials of the measured past outputs (lags clamped), + [1], on
        ``rows`` (default: all)."""
        n = y.shape[0]
        if starts is None:
            starts = segment_starts(n, segments)
        # gathers with the clamped lag index: the values of lag_matrix, which
        # rebuilt the segment bounds from labels on every call (a fit calls
        # this once per chunk of candidates)
        rows = np.arange(n) if rows is None else rows
        Y = np.empty((rows.size, self.n_d))
        for j in range(1, self.n_d + 1):
            Y[:, j - 1] = y[np.maximum(rows - j, starts[rows])]
        return _monomial_design(Y, y_terms)

    def _input_part(self, U, starts, coef, q, Du=None, work=None, out=None):
        """``C[k, c, g]``: the input polynomial multiplying output monomial g.

        One GEMM of the input monomials (``Du``, or built block by block, in
        cache, in the buffer ``work`` of at least ``min(n, _NARX_BLOCK)``
        rows when given) over the record for every parameter row of ``coef``;
        into the flat buffer ``out`` (at least ``n * k * (n_y + 1)``
        elements) when given.
        """
        u_chain, y_terms, u_pos, y_pos = self._split(q)
        k = coef.shape[0]
        n = U.shape[0]
        finite = np.all(np.isfinite(coef), axis=1)
        n_u = u_chain[0].size + 1
        W = np.zeros((n_u, k, y_terms.shape[0] + 1))
        W[u_pos, :, y_pos] = np.where(finite[:, None], coef, 0.0).T
        W = W.reshape(n_u, -1)
        if Du is not None:
            return (Du @ W).reshape(n, k, -1)
        C = (
            np.empty((n, W.shape[1])) if out is None
            else out[: n * W.shape[1]].reshape(n, W.shape[1])
        )
        if work is None:
            work = np.empty((min(n, _NARX_BLOCK), n_u))
        for a in range(0, n, _NARX_BLOCK):
            b = min(n, a + _NARX_BLOCK)
            D = _input_monomials(
                U, starts, self.n_d, *u_chain, np.arange(a, b), work
            )
            np.matmul(D, W, out=C[a:b])
        return C.reshape(n, k, -1)

    def _run(self, C, coef, linear, q, segments):
        """Free run driven by the input part ``C`` -> (k, n); NaN where the
        coefficients are not finite."""
        y_terms = self._split(q)[1]
        seg = np.asarray(segments, dtype=np.int64)
        linear = np.asarray(linear, dtype=np.bool_)
        out = _narx_loop(C, y_terms, seg, self.n_d, linear, *self.bounds)
        out[~np.all(np.isfinite(coef), axis=1)] = np.nan
        return out

    def _forgets(self, C, out, linear, q, segments):
        """Whether each run forgets a start at either bound (:func:`_narx_forgets`)."""
        return _narx_forgets(
            C, self._split(q)[1], np.asarray(segments, dtype=np.int64), self.n_d,
            np.asarray(linear, dtype=np.bool_), *self.bounds, out,
            *self._probe(C.shape[0]),
        )

    def _probe(self, n):
        """Restart rows, window and tolerance of the trap probe on ``n`` rows
        (the window: ``probe_window``, the data's settling)."""
        lo, hi = self.bounds
        rows = np.arange(0, n, max(1, n // _PROBE_RESTARTS), dtype=np.int64)
        return rows, self.probe_window, _PROBE_TOL * (hi - lo)

    def _simulate(self, U, starts, coef, linear, q, segments):
        """Free run of parameter rows ``coef`` on the (clipped) inputs ``U``.

        The input part of every group of the polynomial is a GEMM of the
        input monomials over the record (:meth:`_input_part`); only the
        recursion in the fed-back outputs is a loop.
        """
        C = self._input_part(U, starts, coef, q)
        return self._run(C, coef, linear, q, segments)

    def fit(self, Z, y, combos, weight, segments, alpha):
        return self._fit_simulate(Z, y, combos, weight, None, segments, alpha)[0]

    def screen_stride(self, n_fitted, q):
        """Row stride of the screening fit: about 25 fitted rows per parameter
        and at least 2000 rows (1 when the data are too few to subsample)."""
        return max(1, n_fitted // max(2000, 25 * self.n_params(q)))

    def fit_score(
        self, Z, y, combos, weight, score_weights, segments, alpha, row_stride=1
    ):
        """As :meth:`NeuronKind.fit_score`, with a cheap screening mode.

        ``row_stride > 1`` screens: the normal equations use every
        ``row_stride``-th fitted row only, and the free run covers only each
        scored block of rows with the ``_SCREEN_WARMUP`` rows before it
        (started at rest there: a run that forgets its start within the
        warm-up scores as the full one); the activation of ``"auto"`` is
        chosen on those warm-up rows.
        """
        y = np.asarray(y, dtype=float)
        return self._fit_simulate(
            Z, y, combos, weight, score_weights, segments, alpha, row_stride
        )[:2]

    def _fit_simulate(
        self, Z, y, combos, weight, score_weights, segments, alpha, row_stride=1
    ):
        """Parameters, their scores (or None) and the free run (or None).

        The template of every NARX kind's fit: per candidate, one Gram of the
        weighted design with the kind's targets appended
        (:meth:`_candidate_gram`), the options solved and simulated from it
        (:meth:`_solve_options`, the hook of the subclasses), one option
        picked (:func:`_pick_option`) and the picked runs scored
        (:meth:`_score`).
        """
        f = self._prepare_rows(Z, y, combos, weight, score_weights, segments,
                               row_stride)
        f.Tw = np.ascontiguousarray(self._targets(f))
        self._options(f)
        c, q, k = f.c, f.q, f.k
        params = np.empty((c, k, f.width + 2 * q))
        out = np.empty((c, k, f.sim_rows.size))
        pick = np.zeros(c, dtype=np.intp)
        trapped = np.zeros(c, dtype=bool)
        # work buffer of the clipped inputs, reused by every candidate
        work_z = _workspace("z", (f.n, q))
        for i, combo in enumerate(f.combos):
            # fitted on the clipped inputs it will be simulated with
            U = _clipped_columns(f.Z, combo, f.ranges[i, :q], f.ranges[i, q:], work_z)
            G = self._candidate_gram(f, U)
            coef, out[i], probe = self._solve_options(f, G, U, alpha)
            params[i] = np.column_stack([coef, np.tile(f.ranges[i], (k, 1))])
            # the option of lowest free-run error on the fitted rows (the
            # selection part stays external) among those that forget a
            # start at the bounds, a lower degree only where it is lower by
            # _DEGREE_MARGIN (near-ties went to the lower degree and lost on
            # the selection part)
            pick[i], trapped[i] = _pick_option(
                self._fit_error(f, out[i]), f.penalty, probe
            )
        sel = np.arange(c)
        params, out = params[sel, pick], out[sel, pick].T
        scores = self._score(f, out, trapped, score_weights)
        return params, scores, None if f.screen else out

    def _prepare_rows(self, Z, y, combos, weight, score_weights, segments,
                      row_stride):
        """The rows of a fit, shared by every candidate: a namespace.

        Fitted rows (every ``row_stride``-th when screening) and their
        weights' roots ``sw``, simulated rows ``sim_rows`` (the screening
        windows) and their segments, the rows ``on`` of the option choice,
        the degree blocks of the options, the output monomials ``Dy`` of the
        fitted rows and every candidate's input ranges.
        """
        f = SimpleNamespace()
        f.Z = Z = np.asarray(Z, dtype=float)
        f.y = y = np.asarray(y, dtype=float)
        f.combos = combos = np.asarray(combos, dtype=np.intp)
        f.segments = segments
        f.n = n = Z.shape[0]
        f.c, f.q = c, q = combos.shape
        f.starts = starts = segment_starts(n, segments)
        w = np.asarray(weight, dtype=float) * valid_rows(n, segments, self.max_lag)
        zero = np.asarray(weight) <= 0
        for j in range(1, self.n_d + 1):
            w[zero[lag_index(n, segments, j, starts)]] = 0.0
        f.rows = rows = np.flatnonzero(w > 0)
        f.screen = screen = row_stride > 1 and score_weights is not None
        # contiguous: numba kernels compile slow generic loops for strided
        # ('A' layout) arrays (about 3x slower designs)
        f.fit_rows = fit_rows = (
            np.ascontiguousarray(rows[:: int(row_stride)]) if screen else rows
        )
        if screen:
            sim_rows, sim_seg = _warmup_windows(
                score_weights.any(axis=1), segments, _SCREEN_WARMUP
            )
        else:
            sim_rows, sim_seg = np.arange(n), np.asarray(segments, dtype=np.int64)
        f.sim_rows, f.sim_seg = sim_rows, sim_seg
        f.sim_starts = segment_starts(sim_rows.size, sim_seg)
        f.sw = np.sqrt(w[fit_rows])
        f.u_chain, f.y_terms, f.u_pos, f.y_pos = self._split(q)
        f.P = f.u_pos.size
        # every (degree, form) option is a sub-block of one Gram: the
        # monomials of degree <= d are a prefix of terms(q), the bias last
        deg_of = (self.terms(q) >= 0).sum(axis=1)
        # (the screening fit ranks by the full degree only)
        f.blocks = [
            np.append(np.flatnonzero(deg_of <= d), f.P - 1)
            for d in range(self.degree if screen else self.min_degree, self.degree + 1)
        ]
        # on the fitted rows only (a screening fit reads one in row_stride)
        f.Dy = self._output_monomials(y, segments, f.y_terms, starts, fit_rows)
        # each input's range over the fitted rows, per column read (a copy
        # per candidate of every fitted row cost more than the minima)
        cols, pos = np.unique(combos, return_inverse=True)
        fitted = Z[rows][:, cols]
        pos = pos.reshape(c, q)
        f.ranges = np.concatenate(
            [fitted.min(axis=0)[pos], fitted.max(axis=0)[pos]], axis=1
        )
        if self.headroom:
            wide = self.headroom * (f.ranges[:, q:] - f.ranges[:, :q])
            f.ranges = f.ranges + np.concatenate([-wide, wide], axis=1)
        on = w[sim_rows] > 0
        if not on.any():  # no fitted row in the screened window
            on = (
                np.ones(sim_rows.size, dtype=bool)
                if score_weights is None
                else score_weights[sim_rows].any(axis=1)
            )
        f.on, f.y_on, f.w_on = on, y[sim_rows][on], w[sim_rows][on]
        return f

    def _targets(self, f):
        """Weighted targets appended to the design: the linear unit's
        (column 0) and, through atanh, tanh's."""
        f.acts = {"linear": [0], "tanh": [1], "auto": [0, 1]}[self.activation]
        y = f.y[f.fit_rows]
        return np.column_stack([y, _atanh_target(y)])[:, f.acts] * f.sw[:, None]

    def _options(self, f):
        """Options of a candidate (``f.k``), their degree penalty and the
        width of a parameter row before the input ranges (``f.width``)."""
        options = [(b, a) for b in range(len(f.blocks)) for a in range(len(f.acts))]
        f.linear = np.array([f.acts[a] == 0 for _, a in options])
        f.penalty = _degree_penalty([b for b, _ in options], len(f.blocks))
        f.k = len(options)
        f.width = f.P + 1

    def _candidate_gram(self, f, U, pos=None):
        """Gram of one candidate's weighted design and targets ``[Phi | Tw]``
        over the fitted rows at positions ``pos`` of ``f.fit_rows`` (all).

        The input monomials are built block by block, once for the normal
        equations and once for the free run: a block stays in cache, the
        whole design (tens of MB on long records, one per candidate) did
        not, and cost more than building it twice.
        """
        width = f.P + f.Tw.shape[1]
        work_u = _workspace("u", (_NARX_BLOCK, f.u_chain[0].size + 1))
        work_p = _workspace("p", (_NARX_BLOCK, width))
        G = np.zeros((width, width))
        n_pos = f.fit_rows.size if pos is None else pos.size
        for a in range(0, n_pos, _NARX_BLOCK):
            p = slice(a, min(n_pos, a + _NARX_BLOCK)) if pos is None \
                else pos[a : a + _NARX_BLOCK]
            r = f.fit_rows[p]
            Ps = _product_design(
                _input_monomials(U, f.starts, self.n_d,
                                 *f.u_chain, r, work_u),
                np.arange(r.size), f.Dy,
                np.arange(a, a + r.size) if pos is None else p,
                f.u_pos, f.y_pos, f.sw[p], f.Tw[p], work_p,
            )
            G += Ps.T @ Ps
        return G

    def _solve_options(self, f, G, U, alpha):
        """Every option's coefficients from the Gram ``G``, their free runs
        and the trap probe: ``(coef, runs, probe)``, ``coef`` the parameter
        rows before the input ranges, ``probe(j)`` whether option ``j``
        forgets a start at the bounds."""
        P, k, n_a = f.P, f.k, len(f.acts)
        theta = np.zeros((k, P))
        for b, idx in enumerate(f.blocks):
            A = np.broadcast_to(G[np.ix_(idx, idx)], (n_a, idx.size, idx.size))
            # options are ordered degree-major: rows b * n_a .. + n_a
            theta[b * n_a : (b + 1) * n_a, idx] = ridge_solve(A, G[P:, idx], alpha)
        C = self._input_sim(f, U, theta)
        runs = self._run(C, theta, f.linear, f.q, f.sim_seg)

        def probe(j):
            one = slice(j, j + 1)
            return self._forgets(C[:, one], runs[one], f.linear[one], f.q, f.sim_seg)[0]

        return np.column_stack([theta, f.linear.astype(float)]), runs, probe

    def _input_sim(self, f, U, coef, name="c"):
        """The input part (:meth:`_input_part`) of parameter rows ``coef`` on
        the simulated rows, built block by block in the per-thread work
        space ``name`` (valid until the next call with that name)."""
        n_y = f.y_terms.shape[0] + 1
        return self._input_part(
            U if f.sim_rows.size == f.n else U[f.sim_rows], f.sim_starts, coef, f.q,
            work=_workspace("u", (_NARX_BLOCK, f.u_chain[0].size + 1)),
            out=_workspace(name, (f.sim_rows.size * coef.shape[0] * n_y,)),
        )

    def _fit_error(self, f, runs):
        """Weighted squared free-run error of each run on the fitted rows
        (the options' choice)."""
        return np.square(runs[:, f.on] - f.y_on) @ f.w_on

    def _score(self, f, out, trapped, score_weights):
        """Scores of the picked runs ``out`` (rows, candidates) or None."""
        if score_weights is None:
            return None
        resid = np.square(out - f.y[f.sim_rows, None])
        scores = score_weights[f.sim_rows].T @ resid
        # a free run that can be trapped at a bound (an attractor the data
        # never visit) is not admissible
        scores[:, trapped] = np.inf
        return scores

    def evaluate(self, Z, combos, params, segments):
        Z = np.asarray(Z, dtype=float)
        combos = np.asarray(combos, dtype=np.intp)
        params = np.atleast_2d(np.asarray(params, dtype=float))
        n = Z.shape[0]
        q = combos.shape[1]
        P = self.n_params(q)
        starts = segment_starts(n, segments)
        F = self._n_flags
        clip = params.shape[1] == P + F + 2 * q
        out = np.empty((n, combos.shape[0]))
        for i, combo in enumerate(combos):
            U = Z[:, combo]
            if clip:
                U = np.clip(U, params[i, P + F : P + F + q], params[i, P + F + q :])
            out[:, i] = self._evaluate_one(
                np.ascontiguousarray(U), starts, params[i : i + 1], P, q, segments
            )
        return out

    def _evaluate_one(self, U, starts, row, P, q, segments):
        """Free run of the neuron of parameter row ``row`` (1, width), its
        ``P`` coefficients first, on its clipped inputs ``U``."""
        return self._simulate(U, starts, row[:, :P], row[:, P] > 0.5, q, segments)[0]

    # -- stability ---------------------------------------------------------
    def _q_of(self, n_columns):
        # coefficients, the activation flag, optionally the input ranges
        q = 1
        while self.n_params(q) + 1 < n_columns:
            if self.n_params(q) + 1 + 2 * q == n_columns:
                return q
            q += 1
        if self.n_params(q) + 1 != n_columns:
            raise ValueError(f"{n_columns} parameter columns fit no NARX neuron")
        return q

    def poles(self, params):
        params = np.atleast_2d(np.asarray(params, dtype=float))
        q = self._q_of(params.shape[1])
        terms = self.terms(q)
        n_in = q * (self.n_d + 1)
        g = _LINEARISATION_GRID
        # d(monomial)/d y(k-j) at r = y* everywhere: count * y*^(deg-1)
        present = terms >= 0
        deg = present.sum(axis=1)
        D = np.zeros((terms.shape[0], g.size, self.n_d))
        for j in range(self.n_d):
            cnt = np.sum(terms == n_in + j, axis=1)
            D[:, :, j] = cnt[:, None] * g[None, :] ** np.maximum(deg - 1, 0)[:, None]
        J = np.einsum("ct,tgj->cgj", params[:, : terms.shape[0]], D)
        tanh = params[:, terms.shape[0] + 1] <= 0.5
        J[tanh] *= (1.0 - g**2)[None, :, None]
        return _worst_grid_roots(J)

    def max_pole_modulus(self, params):
        """Largest modulus of the linearised feedback's poles (0 without feedback)."""
        return _max_pole_modulus(self, params)

    def admissible(self, params):
        params = np.atleast_2d(np.asarray(params, dtype=float))
        return np.all(np.isfinite(params), axis=1)

    def describe(self, params, q):
        params = np.asarray(params, dtype=float).ravel()
        terms = self.terms(q)
        used = np.flatnonzero(params[: terms.shape[0]] != 0)
        info = {
            "n_params": self.n_params(q),
            "n_d": self.n_d,
            # the degree chosen for this neuron (see min_degree)
            "degree": int((terms[used] >= 0).sum(axis=1).max(initial=0)),
            "activation": "linear" if params[self.n_params(q)] > 0.5 else "tanh",
            "terms_weights": _fmt(params[: self.n_params(q) - 1]),
            "bias": float(params[self.n_params(q) - 1]),
        }
        info.update(_pole_info(self, params))
        return info


def _narx_degrees(degree):
    """``(min_degree, degree)`` of an int degree or a ``(low, high)`` pair."""
    if isinstance(degree, (tuple, list)):
        if len(degree) != 2 or not all(
            isinstance(d, (int, np.integer)) and not isinstance(d, bool)
            for d in degree
        ):
            raise ValueError(
                f"degree must be an int or a pair (low, high) of ints, got {degree!r}"
            )
        low, high = (int(d) for d in degree)
        if not 1 <= low <= high <= 3:
            raise ValueError(
                f"degree=(low, high) needs 1 <= low <= high <= 3, got {degree!r}"
            )
        return low, high
    return int(degree), int(degree)


def _narx_refinement(refinement):
    """Reject a refinement of a NARX neuron (only ``"none"`` applies)."""
    if refinement != "none":
        raise ValueError(
            f"refinement={refinement!r} does not apply to NARX neurons "
            "(plain equation-error least squares, selected on their free "
            "run); use refinement='auto' or 'none'"
        )


def _narx_factory(activation):
    def make(n_d=1, degree=2, bounds=(-1.0, 1.0), refinement="none", headroom=0.0,
             probe_window=_PROBE_WINDOW):
        _narx_refinement(refinement)
        # a pair chooses the degree per candidate: a degree-3 polynomial
        # extrapolates wildly in transients the fitted rows hold few of,
        # where degree 2 may simulate sanely
        low, high = _narx_degrees(degree)
        return NARXKind(n_d, degree=high, activation=activation, bounds=bounds,
                        min_degree=low, headroom=headroom,
                        probe_window=probe_window)

    return make
for _name, _act in (("narx", "tanh"), ("narx_linear", "linear"), ("narx_auto", "auto")):
    register_kind(
        _name, _narx_factory(_act), dynamic=True,
        takes=("n_d", "degree", "bounds", "refinement", "headroom", "probe_window"),
    )
