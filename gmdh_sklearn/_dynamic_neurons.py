"""Dynamic neuron kinds: IIR filter + tanh, the two local-feedback neurons, NARX.

Every kind here is *linear in its parameters after the inverse activation*
(eqs. 9, 12 and 13-15 of [1]_; the polynomial NARX kinds at the end of this
module are linear in their parameters before the output bound). With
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
import threading
from itertools import combinations_with_replacement, pairwise
from types import SimpleNamespace

import numpy as np
from numba import njit
from scipy.optimize import least_squares
from scipy.signal import lfilter_zi

from ._docs import fill_doc, fill_text
from ._neurons import NeuronKind, register_kind, ridge_solve

__doc__ = fill_text(__doc__)

#: Bound on |atanh(y)| for targets that touch +-1 (never reached with the
#: estimator's ``output_range``; guards direct kernel users).
_T_MAX = 5.0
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
#: Rows per block of the NARX designs (a block's designs stay in cache).
_NARX_BLOCK = 2048
#: Rows of free run before each scored block in the NARX screening pass
#: (ten times the longest washout measured on the DAMADICS networks).
_SCREEN_WARMUP = 600
#: relative free-run error a lower NARX degree must gain to be kept
_DEGREE_MARGIN = 0.02
#: Restarts, window and tolerance (fraction of the output range) of the
#: NARX trap probe (:func:`_narx_forgets`).
_PROBE_RESTARTS = 100
_PROBE_WINDOW = 120
_PROBE_TOL = 0.02
#: Operating points at which feedback neurons are linearised for stability.
_LINEARISATION_GRID = np.linspace(-0.9, 0.9, 7)


# ---------------------------------------------------------------------------
# segment helpers
# ---------------------------------------------------------------------------
def segment_starts(n_samples, segments):
    """Start row of the segment each row belongs to, shape (n_samples,)."""
    segments = np.asarray(segments, dtype=np.intp)
    lengths = np.diff(segments)
    return np.repeat(segments[:-1], lengths)


def lag_index(n_samples, segments, lag, starts=None):
    """Row index of ``x(k - lag)`` clamped at each segment start.

    Clamping makes the lagged value before a segment start equal to the
    segment's first sample ("at rest at the first input sample").
    """
    if starts is None:
        starts = segment_starts(n_samples, segments)
    return np.maximum(np.arange(n_samples) - lag, starts)


def valid_rows(n_samples, segments, max_lag):
    """Rows whose lags up to ``max_lag`` all lie inside their segment."""
    starts = segment_starts(n_samples, segments)
    return (np.arange(n_samples) - starts) >= max_lag


def _atanh_target(y):
    return np.arctanh(np.clip(y, -np.tanh(_T_MAX), np.tanh(_T_MAX)))


# ---------------------------------------------------------------------------
# compiled recursion for output-feedback neurons
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _feedback_loop(x, coef, term_lags, seg, n_d):
    """Free-run y(k) = tanh(x(k) + sum_f coef_f prod_i y(k - term_lags[f, i])).

    ``x`` is (n_candidates, n_samples), C-contiguous; ``term_lags`` holds
    lags 1..n_d, -1 for an absent factor. Returns the post-activation output
    with the shape of ``x``.
    """
    n_cand = x.shape[0]
    n_terms = term_lags.shape[0]
    width = term_lags.shape[1]
    out = np.empty_like(x)
    hist = np.zeros(n_d + 1)
    for c in range(n_cand):
        for s in range(seg.shape[0] - 1):
            a, b = seg[s], seg[s + 1]
            if b <= a:
                continue
            # rest state for the held first input: iterate until it settles
            x0 = x[c, a]
            y0 = np.tanh(x0)
            for _ in range(20000):
                acc = x0
                for f in range(n_terms):
                    prod = coef[c, f]
                    for i in range(width):
                        if term_lags[f, i] >= 0:
                            prod *= y0
                    acc += prod
                y1 = np.tanh(acc)
                done = abs(y1 - y0) < 1e-14
                y0 = y1
                if done:
                    break
            for j in range(n_d + 1):
                hist[j] = y0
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


def _used_columns(Z, combos):
    """Restrict ``Z`` to the columns ``combos`` reads, and renumber ``combos``.

    The engine hands a kind small chunks of candidates over wide layers; the
    shared Gram matrix and the lagged copies then cover only what the chunk
    needs.
    """
    Z = np.asarray(Z, dtype=float)
    combos = np.asarray(combos, dtype=np.intp)
    used, local = np.unique(combos, return_inverse=True)
    if used.size == Z.shape[1]:
        return Z, combos
    return Z[:, used], local.reshape(combos.shape).astype(np.intp)


def _fmt(values):
    def one(v):
        v = complex(v)
        if abs(v.imag) < 1e-12:
            return f"{v.real:.6g}"
        return f"{v.real:.6g}{v.imag:+.6g}j"

    return "[" + ", ".join(one(v) for v in np.ravel(values)) + "]"


def _pole_info(kind, params):
    """``summary()`` entries for one neuron's (linearised) feedback poles."""
    if not kind.n_d:
        return {"poles": "", "max_pole_modulus": 0.0}
    p = kind.poles(params[None])[0]
    return {"poles": _fmt(p), "max_pole_modulus": float(np.abs(p).max())}


def _max_pole_modulus(kind, params):
    """Largest ``kind.poles`` modulus per candidate; inf where not finite."""
    params = np.atleast_2d(np.asarray(params, dtype=float))
    if kind.n_d == 0:
        return np.zeros(params.shape[0])
    with np.errstate(all="ignore"):
        rho = np.abs(kind.poles(params)).max(axis=1)
    return np.where(np.isfinite(rho), rho, np.inf)


def _companion_roots(coeffs):
    """Roots of ``z^n + c_1 z^(n-1) + ... + c_n`` for each row of ``coeffs``."""
    c, n = coeffs.shape
    C = np.zeros((c, n, n))
    C[:, 0, :] = -coeffs
    if n > 1:
        C[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(C)


def _worst_grid_roots(J):
    """Per candidate, the roots at the grid point of the largest modulus.

    ``J[c, g, j]`` is the derivative of candidate ``c``'s recursion in
    ``y(k-1-j)`` linearised at grid point ``g``; the roots are those of
    ``z^n - J_1 z^(n-1) - ... - J_n``.
    """
    c, n_g, nd = J.shape
    roots = _companion_roots(-J.reshape(c * n_g, nd)).reshape(c, n_g, nd)
    worst = np.abs(roots).max(axis=2).argmax(axis=1)
    return roots[np.arange(c), worst]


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
    >>> from gmdh_sklearn._dynamic_neurons import IIRKind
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
    >>> from gmdh_sklearn._dynamic_neurons import ActivationFeedbackKind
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
    >>> from gmdh_sklearn._dynamic_neurons import OutputFeedbackKind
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
# polynomial NARX neuron
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _narx_step(C, k, c, y_terms, hist, lin, lo, hi):
    """One output ``act(sum_g C[k, c, g] m_g(hist))``, clipped to [lo, hi]."""
    n_y, width = y_terms.shape
    acc = C[k, c, n_y]
    for g in range(n_y):
        prod = C[k, c, g]
        for w in range(width):
            lg = y_terms[g, w]
            if lg >= 0:
                prod *= hist[lg]
        acc += prod
    return min(max(acc if lin else np.tanh(acc), lo), hi)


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
            # rest state for the held first input
            y0 = 0.0
            for _ in range(2000):
                hist[:] = y0
                y1 = _narx_step(C, a, c, y_terms, hist, lin, lo, hi)
                done = abs(y1 - y0) < 1e-12
                y0 = y1
                if done:
                    break
            hist[:] = y0
            for k in range(a, b):
                if k > a and n_d:
                    for j in range(n_d - 1, 0, -1):
                        hist[j] = hist[j - 1]
                    hist[0] = out[c, k - 1]
                out[c, k] = _narx_step(C, k, c, y_terms, hist, lin, lo, hi)
    return out


@njit(cache=True, nogil=True)
def _narx_forgets(C, y_terms, seg, n_d, linear, lo, hi, warm, rows, window, tol):
    """Whether each candidate forgets an initial state at either bound.

    From every row of ``rows`` (whose segment has ``window`` more rows) the
    recursion of :func:`_narx_loop` is restarted with every fed-back output
    at ``lo`` and at ``hi``; a candidate forgets when after ``window`` steps
    each restart is within ``tol`` of the uninterrupted run ``warm`` (c, n).
    A candidate that stays at a bound (an attractor the data never visit:
    a "trapped" free run) does not.
    """
    n_cand = C.shape[1]
    ok = np.ones(n_cand, dtype=np.bool_)
    hist = np.zeros(max(n_d, 1))
    for c in range(n_cand):
        for r in rows:
            s = np.searchsorted(seg, r, side="right") - 1
            if r + window > seg[s + 1]:
                continue
            for y0 in (lo, hi):
                hist[:] = y0
                yk = y0
                for k in range(r, r + window):
                    if k > r and n_d:
                        for j in range(n_d - 1, 0, -1):
                            hist[j] = hist[j - 1]
                        hist[0] = yk
                    yk = _narx_step(C, k, c, y_terms, hist, linear[c], lo, hi)
                if not abs(yk - warm[c, r + window - 1]) <= tol:
                    ok[c] = False
                    break
            if not ok[c]:
                break
    return ok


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
    >>> from gmdh_sklearn._dynamic_neurons import NARXKind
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
for _name, _act in (("narx", "tanh"), ("narx_linear", "linear"), ("narx_auto", "auto")):
    register_kind(
        _name, _narx_factory(_act), dynamic=True,
        takes=("n_d", "degree", "bounds", "refinement", "headroom", "probe_window"),
    )
