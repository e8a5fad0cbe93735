"""Filter neuron kinds: IIR filter + tanh and the two local-feedback neurons.

Every kind here is *linear in its parameters after the inverse activation*
(eqs. 9, 12 and 13-15 of [1]_; the polynomial NARX kinds of
:mod:`gmdh_sklearn._neurons.narx` are linear in their parameters before the
output bound). With
``t(k) = atanh(y(k))`` the equation-error model of one neuron of ``q``
inputs ``u_1..u_q`` is ::

    t(k) = sum_f theta_f F_f(k) + sum_{r, j} v_{r,j} u_r(k - j) + b

where the feedback columns ``F`` are built from the *measured* past of the
target (pre-activation ``t`` for ``iir`` and ``activation_feedback``,
post-activation ``y`` for ``output_feedback``) and are therefore shared by
every candidate of a layer; only the input lags differ. All candidates'
normal equations are thus sub-blocks of ONE Gram matrix of all lagged layer
signals (restricted to the columns the chunk of candidates reads), optional
products of pairs of them, the feedback columns and the bias: it is computed
once per chunk (one BLAS call per row chunk) and sliced per candidate.

The free-run (parallel-model) simulation replaces the measured past by the
neuron's own past: the input part of every candidate at once (the shared
input design times a sparse weight matrix, one GEMM), then a linear
recursion for ``iir`` / ``activation_feedback`` (``scipy.signal.lfilter``,
one call per candidate and sequence) or a compiled loop (numba) over
candidates for ``output_feedback``, whose recursion goes through tanh (and
optional polynomial terms).

Initial state
-------------
At every segment start the neuron is *at rest at the first input sample*:
lagged inputs before the start equal the first sample, and the filter state
is the steady state for that constant input (exact via
:func:`scipy.signal.lfilter_zi` for linear recursions; for ``output_feedback``
the recursion is iterated on the held first input until it settles). This is
causal and depends only on the segment itself, so predictions on a prefix
equal the prefix of the predictions, and separate groups are independent.

Rows whose lags reach before their segment start (the first ``max_lag`` rows
of each segment) carry no equation-error information and get zero weight in
the least-squares fit; they are still simulated. Likewise a zero-weight sample
removes its own equation *and* the equations that read its measured output as
a feedback regressor (the next ``n_d`` rows), but not its inputs, nor its
place in the simulation.

{references_mrugalski2003}
"""

import math
from itertools import combinations_with_replacement

import numpy as np
from numba import njit
from scipy.optimize import least_squares
from scipy.signal import lfilter_zi

from .._docs import fill_doc, fill_text
from .base import NeuronKind, register_kind, ridge_solve
from .kernels import (
    _LINEARISATION_GRID,
    _PROBE_RESTARTS,
    _PROBE_TOL,
    _PROBE_WINDOW,
    _atanh_target,
    _companion_roots,
    _fmt,
    _max_pole_modulus,
    _narx_forgets,
    _pole_info,
    _used_columns,
    _worst_grid_roots,
    lag_index,
    segment_starts,
    valid_rows,
)

__doc__ = fill_text(__doc__)
#: Rows per chunk when accumulating the Gram matrix (bounds memory).
_ROW_CHUNK = 16384
#: Candidates per chunk in the instrumental-variable pass (bounds memory).
_IV_CHUNK = 32
#: Largest weighted design (elements) kept in memory for the IV passes.
_CACHE_ELEMENTS = 1 << 23
#: Instrumental-variable passes after the LS estimate.
_IV_PASSES = 2
#: Slowest pole an output-error refinement may move a neuron to.
_OE_MAX_POLE = 0.99


# ---------------------------------------------------------------------------
# compiled recursion for output-feedback neurons
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _feedback_rest(x0, coef, term_lags):
    """Rest output of an output-feedback neuron for the held input part
    ``x0``: the recursion iterated until it settles (at most 20000 steps)."""
    y0 = np.tanh(x0)
    for _ in range(20000):
        acc = x0
        for f in range(term_lags.shape[0]):
            prod = coef[f]
            for i in range(term_lags.shape[1]):
                if term_lags[f, i] >= 0:
                    prod *= y0
            acc += prod
        y1 = np.tanh(acc)
        done = abs(y1 - y0) < 1e-14
        y0 = y1
        if done:
            break
    return y0


@njit(cache=True, nogil=True)
def _feedback_loop(x, coef, term_lags, seg, n_d):
    """Free-run y(k) = tanh(x(k) + sum_f coef_f prod_i y(k - term_lags[f, i])).

    ``x`` is (n_candidates, n_samples), C-contiguous; ``term_lags`` holds
    lags 1..n_d, -1 for an absent factor. Returns the post-activation output
    with the shape of ``x``.
    """
    n_cand = x.shape[0]
    out = np.empty_like(x)
    hist = np.zeros(n_d + 1)
    for c in range(n_cand):
        for s in range(seg.shape[0] - 1):
            a, b = seg[s], seg[s + 1]
            if b <= a:
                continue
            hist[:] = _feedback_rest(x[c, a], coef[c], term_lags)
            # hist[j] holds y(k - j) for j >= 1 at the top of step k
            for k in range(a, b):
                out[c, k] = _feedback_step(x[c, k], coef[c], term_lags, hist, n_d)
    return out


@njit(cache=True, nogil=True)
def _feedback_step(xk, coef, term_lags, hist, n_d):
    """One output ``tanh(xk + sum_f coef_f prod_i hist[term_lags[f, i]])``;
    shifts it into the history ``hist`` (``hist[j] = y(k - j)``)."""
    acc = xk
    for f in range(term_lags.shape[0]):
        prod = coef[f]
        for i in range(term_lags.shape[1]):
            lg = term_lags[f, i]
            if lg >= 0:
                prod *= hist[lg]
        acc += prod
    yk = np.tanh(acc)
    for j in range(n_d, 1, -1):
        hist[j] = hist[j - 1]
    if n_d >= 1:
        hist[1] = yk
    return yk


# ---------------------------------------------------------------------------
# kinds
# ---------------------------------------------------------------------------
class _DynamicKind(NeuronKind):
    """Shared machinery of the linear-in-parameters dynamic kinds.

    Parameter layout of one neuron of ``q`` inputs (row of ``params``)::

        [theta_1 .. theta_nf,  v_{1,0} .. v_{1,nb}, ..., v_{q,0} .. v_{q,nb},  b]

    ``theta`` are the feedback coefficients (meaning depends on the kind),
    ``v_{r,j}`` weighs input ``r`` at lag ``j``, ``b`` is the bias. With
    ``input_products`` the row also holds, before ``b``, the weights of the
    Ivakhnenko quadratic terms ``u_r(k) u_s(k)`` (``r <= s``, row-major),
    which give the neuron a static polynomial nonlinearity ahead of its
    filter (a Hammerstein part) while it stays linear in its parameters.

    Parameters
    ----------
    n_d : int
        Order of the feedback (number of past outputs / filter states).
    input_products : bool
        Add the quadratic input terms (see above).
    refinement : {"none", "iv"}
        ``"iv"`` follows the least-squares estimate of every candidate by
        two instrumental-variable passes whose instruments are the feedback
        columns of the candidate's own *simulated* output (uncorrelated with
        measurement noise); it is kept for a candidate only when it lowers
        that candidate's simulation error on the fitted rows.
    """

    dynamic = True
    supports_press = False
    #: BLAS and the nogil compiled recursions release the GIL: threads
    #: share the (long) layer inputs instead of copying them to processes
    parallel_prefer = "threads"
    #: feedback columns are built from atanh(y) (True) or from y (False)
    feedback_on_preactivation = True
    #: IV inside the kind, OE by :meth:`refine` on the kept network
    refinements = ("none", "iv", "oe", "iv+oe")
    default_refinement = "iv"
    output_maps = ("affine", "none")
    washout_rule = "poles"

    def __init__(self, n_d=2, refinement="none", input_products=False):
        self.n_d = int(n_d)
        self.refinement = refinement
        self.input_products = bool(input_products)

    # -- structure ---------------------------------------------------------
    @property
    def input_order(self):
        return self.n_d

    @property
    def max_lag(self):
        return max(self.n_d, self.input_order)

    def _term_lags(self):
        """Lags of each feedback term's factors, shape (n_f, degree), -1 pads."""
        return np.arange(1, self.n_d + 1, dtype=np.int64)[:, None]

    @property
    def n_feedback(self):
        return self._term_lags().shape[0]

    def n_products(self, q):
        """Number of quadratic input terms ``u_r(k) u_s(k)``, ``r <= s``."""
        return q * (q + 1) // 2 if self.input_products else 0

    def n_params(self, q):
        return self.n_feedback + q * (self.input_order + 1) + self.n_products(q) + 1

    def chunk_size(self, n_samples, q):
        # One shared Gram serves a whole chunk, so bigger chunks are cheaper;
        # memory is a few (n_samples, chunk) simulation arrays.
        return int(np.clip((1 << 21) // max(1, n_samples), 8, 64))

    def __repr__(self):
        return (
            f"{type(self).__name__}(n_d={self.n_d}, refinement={self.refinement!r}, "
            f"input_products={self.input_products})"
        )

    def __eq__(self, other):
        return type(self) is type(other) and self.__dict__ == other.__dict__

    def __hash__(self):
        return hash((type(self).__name__, *sorted(self.__dict__.items())))

    # -- feedback columns -------------------------------------------------
    def _feedback_sign(self):
        return 1.0

    def _feedback_columns(self, s, segments, starts=None):
        """Feedback regressors from signal ``s`` (n,) or (n, c) -> (..., n_f)."""
        n = s.shape[0]
        if starts is None:
            starts = segment_starts(n, segments)
        lags = {j: s[lag_index(n, segments, j, starts)] for j in range(1, self.n_d + 1)}
        cols = []
        for row in self._term_lags():
            col = self._feedback_sign()
            for lg in row:
                if lg >= 0:
                    col = col * lags[int(lg)]
            cols.append(col)
        if not cols:
            return np.zeros((*s.shape, 0))
        return np.stack(cols, axis=-1)

    def _feedback_signal(self, y):
        """Measured signal the feedback columns are built from."""
        return _atanh_target(y) if self.feedback_on_preactivation else y

    # -- least squares -----------------------------------------------------
    def _candidate_columns(self, m, combos):
        """Columns of the shared design each candidate reads, in param order.

        Shared design layout: ``[Z lags (m * nb1) | products of pairs of Z
        columns at lag 0 (m (m + 1) / 2, with input_products) | F | 1]``.
        """
        c, q = combos.shape
        nb1 = self.input_order + 1
        n_f = self.n_feedback
        n_prod_all = m * (m + 1) // 2 if self.input_products else 0
        base_f = m * nb1 + n_prod_all
        fb = np.broadcast_to(base_f + np.arange(n_f), (c, n_f))
        inp = (combos[:, :, None] * nb1 + np.arange(nb1)).reshape(c, -1)
        parts = [fb, inp]
        if self.input_products:
            tri = np.zeros((m, m), dtype=np.intp)
            tri[np.triu_indices(m)] = np.arange(n_prod_all)
            r, s = np.triu_indices(q)
            lo = np.minimum(combos[:, r], combos[:, s])
            hi = np.maximum(combos[:, r], combos[:, s])
            parts.append(m * nb1 + tri[lo, hi])
        parts.append(np.full((c, 1), base_f + n_f))
        return np.concatenate(parts, axis=1).astype(np.intp)

    def _input_block(self, Z, rows, starts):
        """Input part of the shared design, ``[Z lags | products]``, on rows."""
        m = Z.shape[1]
        nb1 = self.input_order + 1
        blocks = np.empty((rows.size, m, nb1))
        for j in range(nb1):
            idx = np.maximum(rows - j, starts[rows])
            blocks[:, :, j] = Z[idx]
        parts = [blocks.reshape(rows.size, m * nb1)]
        if self.input_products:
            r, s = np.triu_indices(m)
            Zr = Z[rows]
            parts.append(Zr[:, r] * Zr[:, s])
        return np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0]

    def _design_block(self, Z, F, rows, starts, segments):
        """Shared design (see :meth:`_candidate_columns`) on ``rows``."""
        return np.concatenate(
            [self._input_block(Z, rows, starts), F[rows], np.ones((rows.size, 1))],
            axis=1,
        )

    def _gram(self, Z, y, weight, segments):
        n = Z.shape[0]
        starts = segment_starts(n, segments)
        w = weight * valid_rows(n, segments, self.max_lag)
        # an equation reading a zero-weight sample's output as a feedback
        # regressor is as untrusted as that sample: drop it too
        zero = weight <= 0
        for j in range(1, self.n_d + 1):
            w[zero[lag_index(n, segments, j, starts)]] = 0.0
        t = _atanh_target(y)
        F = self._feedback_columns(self._feedback_signal(y), segments, starts)
        nz = np.flatnonzero(w > 0)
        m = Z.shape[1]
        n_cols = m * (self.input_order + 1) + F.shape[1] + 1
        if self.input_products:
            n_cols += m * (m + 1) // 2
        G = np.zeros((n_cols, n_cols))
        g = np.zeros(n_cols)
        # the IV passes need the weighted design again: keep it when small
        keep = self.refinement == "iv" and nz.size * n_cols <= _CACHE_ELEMENTS
        blocks = [] if keep else None
        for a in range(0, nz.size, _ROW_CHUNK):
            rows = nz[a : a + _ROW_CHUNK]
            L = self._design_block(Z, F, rows, starts, segments)
            Lw = L * w[rows, None]
            G += Lw.T @ L
            g += Lw.T @ t[rows]
            if keep:
                blocks.append(Lw)
        return G, g, w, t, F, starts, nz, blocks

    def fit(self, Z, y, combos, weight, segments, alpha):
        Z, combos = _used_columns(Z, combos)
        y = np.asarray(y, dtype=float)
        return self._fit_local(Z, y, combos, weight, segments, alpha)[0]

    def fit_score(self, Z, y, combos, weight, score_weights, segments, alpha):
        # restrict to the chunk's columns once for the fit and the simulation
        Z, combos = _used_columns(Z, combos)
        y = np.asarray(y, dtype=float)
        params, out = self._fit_local(Z, y, combos, weight, segments, alpha)
        if out is None:
            out = self._simulate(Z, combos, params, segments)[1]
        return params, score_weights.T @ np.square(out - y[:, None])

    def _fit_local(self, Z, y, combos, weight, segments, alpha):
        """Parameters, and their free-run output when it was computed anyway."""
        moments = self._gram(Z, y, weight, segments)
        G, g, nz = moments[0], moments[1], moments[6]
        cols = self._candidate_columns(Z.shape[1], combos)
        A = G[cols[:, :, None], cols[:, None, :]]
        params = ridge_solve(A, g[cols], alpha)
        if self.refinement == "iv" and self.n_feedback > 0 and nz.size:
            return self._iv(Z, y, combos, params, moments, cols, segments, alpha)
        return params, None

    def _iv(self, Z, y, combos, params, moments, cols, segments, alpha):
        """Instrumental-variable passes from the LS estimate (see class doc).

        The instruments replace the measured feedback columns by those of the
        candidate's simulated output; the input and bias columns instrument
        themselves, so only the first ``n_f`` rows of each candidate's moment
        matrix change and the rest is read from the shared Gram matrix. A
        second pass, with instruments from the first IV model, removes most
        of what is left of the bias; more passes change little. Each pass's
        estimate replaces the previous one only where it lowers the weighted
        simulation error on the fitted rows.

        Returns the parameters and the free-run output of every candidate.
        """
        w = moments[2]
        params = params.copy()
        pre_all, out = self._simulate(Z, combos, params, segments)
        sse_all = w @ np.square(out - y[:, None])
        idx = np.flatnonzero(self.admissible(params))
        for a0 in range(0, idx.size, _IV_CHUNK):
            cand = idx[a0 : a0 + _IV_CHUNK]
            pre = None if pre_all is None else pre_all[:, cand]
            post, sse = out[:, cand], sse_all[cand]
            for _ in range(_IV_PASSES):
                theta = self._iv_step(
                    Z, combos[cand], cols[cand], pre, post, moments, segments, alpha
                )
                pre_n, post_n = self._simulate(Z, combos[cand], theta, segments)
                sse_n = w @ np.square(post_n - y[:, None])
                better = self.admissible(theta) & (sse_n < sse)
                if not better.any():
                    break
                params[cand[better]] = theta[better]
                out[:, cand[better]] = post_n[:, better]
                post, sse = out[:, cand], np.where(better, sse_n, sse)
                if pre is not None:
                    pre = np.where(better, pre_n, pre)
        return params, out

    def _iv_step(self, Z, combos, ci, pre, post, moments, segments, alpha):
        """One IV estimate for candidates whose simulation is ``pre``/``post``."""
        G, g, w, t, F, starts, nz, blocks = moments
        n = Z.shape[0]
        n_f = self.n_feedback
        nc, P = ci.shape
        sim = pre if self.feedback_on_preactivation else post
        lag_rows = {
            j: lag_index(n, segments, j, starts)[nz] for j in range(1, self.n_d + 1)
        }
        wt = w * t
        cross = np.zeros((nc * n_f, G.shape[0]))
        tb = np.zeros(nc * n_f)
        Fs = np.empty((min(_ROW_CHUNK, nz.size), nc, n_f))
        for i, r0 in enumerate(range(0, nz.size, _ROW_CHUNK)):
            rows = nz[r0 : r0 + _ROW_CHUNK]
            lags = {j: sim[lr[r0 : r0 + _ROW_CHUNK]] for j, lr in lag_rows.items()}
            Fr = Fs[: rows.size]
            for f, term in enumerate(self._term_lags()):
                col = np.full((rows.size, nc), self._feedback_sign())
                for lg in term:
                    if lg >= 0:
                        col *= lags[int(lg)]
                Fr[:, :, f] = col
            Fr2 = Fr.reshape(rows.size, nc * n_f)
            if blocks is not None:
                cross += Fr2.T @ blocks[i]  # blocks hold the weighted design
            else:
                L = self._design_block(Z, F, rows, starts, segments)
                cross += Fr2.T @ (L * w[rows, None])
            tb += Fr2.T @ wt[rows]
        cross = cross.reshape(nc, n_f, -1)
        A = G[ci[:, :, None], ci[:, None, :]]
        A[:, :n_f, :] = np.take_along_axis(
            cross, np.broadcast_to(ci[:, None, :], (nc, n_f, P)), axis=2
        )
        b = g[ci]
        b[:, :n_f] = tb.reshape(nc, n_f)
        return ridge_solve(A, b, alpha)

    # -- simulation --------------------------------------------------------
    def _fir(self, Z, combos, params, segments):
        """Input part ``sum_{r,j} v_{r,j} u_r(k-j) (+ products) + b``, all
        candidates at once: the shared input design times a sparse weight
        matrix, one GEMM per row chunk.
        """
        n, m = Z.shape
        c = combos.shape[0]
        starts = segment_starts(n, segments)
        n_f = self.n_feedback
        cols = self._candidate_columns(m, combos)[:, n_f:-1]
        n_in = m * (self.input_order + 1) + (
            m * (m + 1) // 2 if self.input_products else 0
        )
        W = np.zeros((n_in, c))
        np.add.at(W, (cols, np.arange(c)[:, None]), params[:, n_f:-1])
        x = np.empty((n, c))
        for a in range(0, n, _ROW_CHUNK):
            rows = np.arange(a, min(n, a + _ROW_CHUNK))
            x[rows] = self._input_block(Z, rows, starts) @ W
        x += params[:, -1]
        return x

    def _simulate(self, Z, combos, params, segments):
        """Free-run simulation -> (pre-activation or None, post-activation)."""
        return self._recurse(self._fir(Z, combos, params, segments), params, segments)

    def _recurse(self, x, params, segments):
        """The recursion driven by the input part ``x`` (n, c)."""
        raise NotImplementedError

    def evaluate(self, Z, combos, params, segments):
        Z, combos = _used_columns(Z, combos)
        params = np.asarray(params, dtype=float)
        return self._simulate(Z, combos, params, segments)[1]

    # -- stability ---------------------------------------------------------
    def poles(self, params):
        """Poles of each candidate's (linearised) feedback, shape (c, n_d)."""
        raise NotImplementedError

    def max_pole_modulus(self, params):
        """Largest pole modulus of each candidate (0 without feedback)."""
        return _max_pole_modulus(self, params)

    def admissible(self, params):
        params = np.atleast_2d(np.asarray(params, dtype=float))
        finite = np.all(np.isfinite(params), axis=1)
        safe = np.where(finite[:, None], params, 0.0)
        return finite & (self.max_pole_modulus(safe) < 1.0)

    def settling_steps(self, params, decay):
        """Input lags plus the steps for the slowest pole of ``params`` to
        decay to ``decay``."""
        rho = float(np.max(self.max_pole_modulus(params), initial=0.0))
        if rho <= 0:
            return self.max_lag
        return self.max_lag + math.ceil(math.log(decay) / math.log(rho))

    def refine(self, Z, y, combo, params, weight, segments):
        """Output-error refinement of one neuron (:func:`refine_output_error`)."""
        return refine_output_error(self, Z, y, combo, params, weight, segments)

    def describe(self, params, q):
        params = np.asarray(params, dtype=float).ravel()
        n_f = self.n_feedback
        nb1 = self.input_order + 1
        info = {
            "n_params": self.n_params(q),
            "n_d": self.n_d,
            self._feedback_label: _fmt(params[:n_f]),
            "input_weights": _fmt(params[n_f : n_f + q * nb1]),
            "bias": float(params[-1]),
        }
        if self.input_products:
            start = n_f + q * nb1
            info["product_weights"] = _fmt(params[start : start + self.n_products(q)])
        info.update(_pole_info(self, params))
        return info


class _LinearRecursionKind(_DynamicKind):
    """Kinds whose recursion is linear before tanh: simulated with lfilter."""

    def _denominator(self, params):
        """``[1, a_1, .., a_nd]`` of ``s(k) + a_1 s(k-1) + ... = x(k)``."""
        raise NotImplementedError

    def poles(self, params):
        params = np.atleast_2d(np.asarray(params, dtype=float))
        return _companion_roots(self._denominator(params)[:, 1:])

    def _recurse(self, x, params, segments):
        if self.n_d == 0:
            return x, np.tanh(x)
        den = self._denominator(params)
        ok = self.admissible(params)
        one = np.ones(1)
        zi = np.zeros((den.shape[0], den.shape[1] - 1))
        for c in np.flatnonzero(ok):
            zi[c] = lfilter_zi(one, den[c])
        # lfilter's recursion compiled without the GIL (scipy's lfilter holds
        # it, which serialised the thread backend); same operations, same bits
        pre = _all_pole_filter(
            np.ascontiguousarray(x, dtype=float), den, zi, ok,
            np.asarray(segments, dtype=np.intp),
        )
        # inadmissible candidates are not simulated (never selected): output 0
        return pre, np.tanh(pre)


@njit(cache=True, nogil=True)
def _all_pole_filter(x, den, zi, ok, seg):
    """``lfilter([1], den[c], x[a:b, c], zi=zi[c] * x[a, c])`` per segment.

    The direct form II transposed recursion of ``scipy.signal.lfilter``
    (numerator padded with zeros to the denominator's length), term by term
    in its order, for every admissible candidate ``c``; zeros elsewhere.
    """
    n_cand = x.shape[1]
    order = den.shape[1] - 1
    pre = np.zeros_like(x)
    z = np.empty(max(order, 1))
    for c in range(n_cand):
        if not ok[c]:
            continue
        for s in range(seg.shape[0] - 1):
            a, b = seg[s], seg[s + 1]
            if b <= a:
                continue
            for i in range(order):
                z[i] = zi[c, i] * x[a, c]
            for k in range(a, b):
                xn = x[k, c]
                if order == 0:
                    pre[k, c] = xn
                    continue
                yn = z[0] + 1.0 * xn
                for i in range(order - 1):
                    z[i] = z[i + 1] + xn * 0.0 - yn * den[c, i + 1]
                z[order - 1] = xn * 0.0 - yn * den[c, order]
                pre[k, c] = yn
    return pre


@fill_doc
class IIRKind(_LinearRecursionKind):
    """IIR-filter neuron of [1]_ (eqs. 13-15): the default dynamic kind.

    ``s(k) = -a_1 s(k-1) - ... - a_nd s(k-nd) + sum_r sum_{j=0..nd} v_{r,j}
    u_r(k-j) + b`` and ``y(k) = tanh(s(k))``. Equation error: the filter
    state ``s`` is replaced by the measured ``atanh(y)``. Parameters per
    neuron of ``q`` inputs: ``n_d + q (n_d + 1) + 1``. With ``n_d = 0`` this is
    the static tanh neuron ``tanh(v^T u + b)``.

    {references_mrugalski2003}

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn._neurons.filters import IIRKind
    >>> kind = IIRKind(n_d=1)
    >>> kind.n_params(2)
    6
    """

    name = "iir"
    _feedback_label = "a"

    def _feedback_sign(self):
        return -1.0

    def _denominator(self, params):
        c = params.shape[0]
        return np.concatenate([np.ones((c, 1)), params[:, : self.n_d]], axis=1)


@fill_doc
class ActivationFeedbackKind(_LinearRecursionKind):
    """Neuron with local activation feedback (eq. 9 of [1]_).

    ``phi(k) = sum_r w_r u_r(k) + sum_{j=1..nd} c_j phi(k-j) + b`` and
    ``y(k) = tanh(phi(k))``: the activation (pre-tanh sum) is fed back; the
    inputs enter at lag 0 only, as in eq. 9. Parameters: ``n_d + q + 1``.

    {references_mrugalski2003}

    Examples
    --------
    >>> from gmdh_sklearn._neurons.filters import ActivationFeedbackKind
    >>> ActivationFeedbackKind(n_d=2).n_params(2)
    5
    """

    name = "activation_feedback"
    _feedback_label = "c"

    @property
    def input_order(self):
        return 0

    def _denominator(self, params):
        c = params.shape[0]
        return np.concatenate([np.ones((c, 1)), -params[:, : self.n_d]], axis=1)


@fill_doc
class OutputFeedbackKind(_DynamicKind):
    """Neuron with output feedback (eq. 12 of [1]_), optionally polynomial.

    ``y(k) = tanh( sum_r sum_{j=0..nd} v_{r,j} u_r(k-j) + P(y(k-1), ..,
    y(k-nd)) + b )`` where ``P`` is the linear feedback ``sum_j d_j y(k-j)``
    of eq. 12 (``degree=1``) or, with ``degree=2`` or ``3``, every monomial of
    the fed-back *post-activation* outputs up to that total degree
    (Ivakhnenko-style: squares and cross products). The lagged inputs
    (eq. 12 has lag 0 only) give the neuron an input delay, which a plant
    ``y(k+1) = f(y(k), ..) + u(k)`` needs. Equation error regresses
    ``atanh(y(k))`` on the measured past outputs.

    Stability is first judged on the feedback linearised at every constant
    operating point ``y*`` of a grid over ``[-0.9, 0.9]``: the Jacobian
    ``J_j = (1 - y*^2) dP/dy(k-j)`` (the tanh slope times the feedback
    slope) has all roots of ``1 - J_1 z^-1 - ... - J_nd z^-nd`` strictly
    inside the unit circle at every grid point (a certificate);
    :meth:`poles` reports the grid point with the largest modulus. A
    candidate without the certificate is admitted when an empirical probe
    on the training record shows that its free run forgets starts near
    both output bounds (see :meth:`fit_score`); its washout is then
    measured on the trajectory.

    {references_mrugalski2003}

    Examples
    --------
    >>> from gmdh_sklearn._neurons.filters import OutputFeedbackKind
    >>> OutputFeedbackKind(n_d=2, degree=2).n_params(2)
    12
    """

    name = "output_feedback"
    _feedback_label = "d"
    feedback_on_preactivation = False

    def __init__(self, n_d=2, degree=1, refinement="none", input_products=False):
        super().__init__(n_d=n_d, refinement=refinement, input_products=input_products)
        self.degree = int(degree)

    def __repr__(self):
        return (
            f"OutputFeedbackKind(n_d={self.n_d}, degree={self.degree}, "
            f"refinement={self.refinement!r}, input_products={self.input_products})"
        )

    def _term_lags(self):
        rows = []
        for deg in range(1, self.degree + 1):
            for combo in combinations_with_replacement(range(1, self.n_d + 1), deg):
                rows.append(list(combo) + [-1] * (self.degree - deg))
        if not rows:
            return np.zeros((0, max(self.degree, 1)), dtype=np.int64)
        return np.asarray(rows, dtype=np.int64)

    def _jacobian(self, params):
        """J[c, g, j]: linearised feedback gain at grid point g for lag j+1."""
        lags = self._term_lags()
        y = _LINEARISATION_GRID
        n_f = lags.shape[0]
        D = np.zeros((n_f, y.size, self.n_d))
        for f, row in enumerate(lags):
            present = row[row >= 0]
            deg = present.size
            for j in range(1, self.n_d + 1):
                cnt = int(np.sum(present == j))
                if cnt:
                    D[f, :, j - 1] = cnt * y ** (deg - 1)
        D *= (1.0 - y**2)[None, :, None]
        return np.einsum("cf,fgj->cgj", params[:, :n_f], D)

    def poles(self, params):
        params = np.atleast_2d(np.asarray(params, dtype=float))
        J = self._jacobian(params)
        return _worst_grid_roots(J)

    def describe(self, params, q):
        info = super().describe(params, q)
        info["degree"] = self.degree
        return info

    def admissible(self, params):
        # the tanh bounds every free run: finite coefficients suffice here,
        # :meth:`fit_score` judges the recursion (certificate or probe)
        params = np.atleast_2d(np.asarray(params, dtype=float))
        return np.all(np.isfinite(params), axis=1)

    def _forgets(self, x, params, out, segments):
        """Whether each free run (input part ``x``, output ``out``, both
        (n, c)) forgets starts at +-0.999, by the NARX probe: this recursion
        is a NARX step whose input polynomials are the constant feedback
        coefficients and, for the constant monomial, ``x``."""
        n, c = x.shape
        n_f = self.n_feedback
        C = np.empty((n, c, n_f + 1))
        C[:, :, :n_f] = params[None, :, :n_f]
        C[:, :, n_f] = x
        lags = self._term_lags()
        y_terms = np.where(lags >= 0, lags - 1, -1).astype(np.int64)
        rows = np.arange(0, n, max(1, n // _PROBE_RESTARTS), dtype=np.int64)
        return _narx_forgets(
            C, y_terms, np.asarray(segments, dtype=np.int64), self.n_d,
            np.zeros(c, dtype=np.bool_), -0.999, 0.999,
            np.ascontiguousarray(out.T), rows, _PROBE_WINDOW, 2.0 * _PROBE_TOL,
        )

    def settling_steps(self, params, decay):
        # a neuron admitted by the probe has no pole-based settling time
        rho = float(np.max(self.max_pole_modulus(params), initial=0.0))
        return None if rho >= 1.0 else super().settling_steps(params, decay)

    def fit_score(self, Z, y, combos, weight, score_weights, segments, alpha):
        """As :meth:`NeuronKind.fit_score`; a candidate is admitted when its
        feedback is stable at every grid point (the linearisation
        certificate) or, failing that, when its free run on ``Z`` forgets a
        start near either output bound (:meth:`_forgets`, restarts at 100
        rows): local poles slightly outside the unit circle on the
        grid are harmless where the trajectory never dwells, but an
        attractor the data never visit traps the free run."""
        Z, combos = _used_columns(Z, combos)
        y = np.asarray(y, dtype=float)
        params, out = self._fit_local(Z, y, combos, weight, segments, alpha)
        if out is None:
            out = self._simulate(Z, combos, params, segments)[1]
        sse = score_weights.T @ np.square(out - y[:, None])
        if self.n_d == 0:
            return params, sse
        finite = np.all(np.isfinite(params), axis=1)
        safe = np.where(finite[:, None], params, 0.0)
        certified = finite & (self.max_pole_modulus(safe) < 1.0)
        probe = np.flatnonzero(finite & ~certified)
        ok = certified.copy()
        if probe.size:
            ok[probe] = self._forgets(
                self._fir(Z, combos[probe], safe[probe], segments), safe[probe],
                out[:, probe], segments,
            )
        return params, np.where(ok[None, :], sse, np.inf)

    def _recurse(self, x, params, segments):
        if self.n_d == 0:
            return x, np.tanh(x)
        coef = np.ascontiguousarray(params[:, : self.n_feedback])
        out = _feedback_loop(
            np.ascontiguousarray(x.T),
            coef,
            self._term_lags(),
            np.asarray(segments, dtype=np.int64),
            self.n_d,
        )
        return None, out.T


def refine_output_error(kind, Z, y, combo, params, weight, segments, max_nfev=None):
    """Output-error refinement of one neuron, started from ``params``.

    Minimises ``sum_k weight(k) (y_sim(k; theta) - y(k))^2`` of the free-run
    output with :func:`scipy.optimize.least_squares` (Levenberg-Marquardt,
    finite-difference Jacobian). Output error happily trades a pole creeping
    to the unit circle against a vanishing gain (a near pole-zero
    cancellation that adds nothing but a huge washout), so the search is kept
    to filters whose slowest pole is no slower than ``max(0.99, rho_0)``,
    ``rho_0`` that of the start. The result is returned only when it lowers
    the weighted simulation error; otherwise ``params`` comes back unchanged.

    Returns
    -------
    params : ndarray of shape (n_params,)
    improved : bool
    """
    Z = np.asarray(Z, dtype=float)
    combo = np.asarray(combo, dtype=np.intp)[None, :]
    theta0 = np.asarray(params, dtype=float).ravel()
    w = np.asarray(weight, dtype=float) * valid_rows(Z.shape[0], segments, kind.max_lag)
    rows = np.flatnonzero(w > 0)
    sw = np.sqrt(w[rows])
    if rows.size <= theta0.size or not kind.admissible(theta0[None])[0]:
        return theta0, False
    rho_max = max(_OE_MAX_POLE, float(kind.max_pole_modulus(theta0[None])[0]))
    # the input part is linear in the parameters: build its design once and
    # let each simulation be one matrix-vector product plus the recursion
    Zu, local = _used_columns(Z, combo)
    n_f = kind.n_feedback
    n = Z.shape[0]
    D = kind._input_block(Zu, np.arange(n), segment_starts(n, segments))
    D = D[:, kind._candidate_columns(Zu.shape[1], local)[0, n_f:-1]]

    def allowed(theta):
        return bool(
            np.all(np.isfinite(theta))
            and kind.max_pole_modulus(theta[None])[0] <= rho_max
        )

    def resid(theta):
        if not allowed(theta):
            return np.full(rows.size, 2.0) * sw  # worse than any tanh output
        x = (D @ theta[n_f:-1] + theta[-1])[:, None]
        out = kind._recurse(x, theta[None], segments)[1][:, 0]
        return sw * (out[rows] - y[rows])

    r0 = resid(theta0)
    if max_nfev is None:
        max_nfev = 20 * (theta0.size + 1)
    res = least_squares(resid, theta0, method="lm", x_scale="jac", max_nfev=max_nfev)
    if allowed(res.x) and res.cost * 2 < r0 @ r0:
        return res.x, True
    return theta0, False


# ---------------------------------------------------------------------------
# registry: the ``neuron`` names of DynamicGMDHRegressor
# ---------------------------------------------------------------------------
def _filter_refinement(refinement):
    """The kind-level part of an estimator refinement (IV; OE is
    :meth:`_DynamicKind.refine` on the kept network)."""
    if refinement not in _DynamicKind.refinements:
        raise ValueError(
            f"refinement must be one of {_DynamicKind.refinements} or 'auto', "
            f"got {refinement!r}"
        )
    return "iv" if refinement in ("iv", "iv+oe") else "none"


def _filter_factory(cls, **fixed):
    # ``bounds`` (the estimator's output_range) scales the target of every
    # kind; the filter kinds' tanh needs no clip to it
    def make(n_d=2, refinement="iv", bounds=None, **params):
        return cls(n_d, refinement=_filter_refinement(refinement), **fixed, **params)

    return make


_FILTER_TAKES = ("n_d", "refinement", "bounds")
register_kind("iir", _filter_factory(IIRKind), dynamic=True, takes=_FILTER_TAKES)
register_kind(
    "iir_poly", _filter_factory(IIRKind, input_products=True), dynamic=True,
    takes=_FILTER_TAKES,
)
register_kind(
    "output_feedback", _filter_factory(OutputFeedbackKind, degree=1), dynamic=True,
    takes=_FILTER_TAKES,
)
_poly_feedback_filter = _filter_factory(OutputFeedbackKind)


def _poly_feedback(degree=2, **params):
    if isinstance(degree, (tuple, list)):
        raise ValueError(
            "a degree pair (low, high) chooses the degree of the 'narx' kinds; "
            f"output_feedback_poly takes one int degree, got {degree!r}"
        )
    return _poly_feedback_filter(degree=degree, **params)


register_kind(
    "output_feedback_poly",
    _poly_feedback,
    dynamic=True, takes=(*_FILTER_TAKES, "degree"),
)
register_kind(
    "activation_feedback", _filter_factory(ActivationFeedbackKind), dynamic=True,
    takes=_FILTER_TAKES,
)
