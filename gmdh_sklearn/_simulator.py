"""Stateful free-run simulation of a fitted DynamicGMDHRegressor, block by block.

:class:`DynamicSimulator` (``DynamicGMDHRegressor.simulator()``) holds the
state of every neuron of every network: the last ``max_lag`` rows of each
layer's inputs (the lagged inputs of the input part) and the recursion's
state (fed-back outputs, filter state). The recursions resume from that state
in compiled kernels that perform the batch kernels' operations in their order,
so consecutive blocks give the rows of ``predict`` on the whole record.

The input parts: the filter kinds' go through the kinds' own batch functions
on ``[history | block]``; a NARX neuron's are computed in a compiled step
(monomials, then the product with its weights as the sequence of fused
multiply-adds that OpenBLAS's dgemm kernel performs for a row of a full tile,
checked against BLAS for every neuron when the simulator is made, BLAS on
padded blocks where the check fails). A network whose every neuron is such a
step runs as one compiled call per block (:class:`_CompiledNetwork`).

Where a product goes through BLAS, OpenBLAS computes a matrix's rows past its
last full tile of 4 rows with other kernels (another summation order). The
blocks here are padded to a multiple of 4 rows (or computed as full-tile
rows), as every row of a batch record is except its last ``n_samples % 4``
rows: there the two agree to rounding, bitwise everywhere else. A compiled
network's ``predict`` computes every row as a full tile's
(:mod:`~gmdh_sklearn._network_batch`): bitwise on every row.
"""

import contextlib

import numpy as np
from numba import njit, types
from numba.extending import intrinsic
from scipy.signal import lfilter_zi

from ._dynamic import _INPUT_CLIP, lag_inputs
from ._neurons.filters import (
    OutputFeedbackKind,
    _DynamicKind,
    _feedback_rest,
    _feedback_step,
    _LinearRecursionKind,
)
from ._neurons.increment import (
    IncrementNARXKind,
    _inc_step,
    _input_poly,
    _rest,
)
from ._neurons.kernels import (
    _narx_rest,
    _narx_step,
    _used_columns,
)
from ._neurons.narx import (
    _NARX_BLOCK,
    NARXKind,
    _clipped_columns,
    _input_monomials,
)
from ._neurons.rational import (
    RationalNARXKind,
    _rational_rest,
    _rational_step,
)
from ._synthesis import _single_thread
from ._validation import pow2_unit

__all__ = ["DynamicSimulator", "pad_rows"]

#: Rows of one BLAS micro-kernel tile (OpenBLAS dgemm / dgemv on x86-64).
_TILE = 4
#: Blocks longer than this run under one BLAS thread (as predict does).
_ONE_THREAD_ROWS = 256
_FLOAT_MAX = np.finfo(np.float64).max
#: Blocks up to this many rows run a NARX neuron in one compiled call.
_FUSED_ROWS = 64


def pad_rows(A):
    """``A`` with its last row repeated up to a multiple of 4 rows (at least 4)."""
    n = A.shape[0]
    full = max(_TILE, -(-n // _TILE) * _TILE)
    if full == n:
        return A
    return np.concatenate([A, np.repeat(A[-1:], full - n, axis=0)])


# ---------------------------------------------------------------------------
# recursions resumed from a state (the batch kernels' operations, in order)
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _all_pole_resume(x, den, zi, ok, z, fresh):
    """``_all_pole_filter`` of the columns of ``x`` from state ``z`` (c, order)."""
    n, n_cand = x.shape
    order = den.shape[1] - 1
    pre = np.zeros_like(x)
    for c in range(n_cand):
        if not ok[c]:
            continue
        if fresh:
            for i in range(order):
                z[c, i] = zi[c, i] * x[0, c]
        for k in range(n):
            xn = x[k, c]
            if order == 0:
                pre[k, c] = xn
                continue
            yn = z[c, 0] + 1.0 * xn
            for i in range(order - 1):
                z[c, i] = z[c, i + 1] + xn * 0.0 - yn * den[c, i + 1]
            z[c, order - 1] = xn * 0.0 - yn * den[c, order]
            pre[k, c] = yn
    return pre


@njit(cache=True, nogil=True)
def _feedback_resume(x, coef, term_lags, hist, fresh, n_d):
    """``_feedback_loop`` of ``x`` (c, n) from the histories ``hist`` (c, n_d + 1)."""
    n_cand, n = x.shape
    out = np.empty_like(x)
    for c in range(n_cand):
        if fresh:
            hist[c, :] = _feedback_rest(x[c, 0], coef[c], term_lags)
        for k in range(n):
            out[c, k] = _feedback_step(x[c, k], coef[c], term_lags, hist[c], n_d)
    return out


@njit(cache=True, nogil=True)
def _shift(hist, n_d, y):
    for j in range(n_d - 1, 0, -1):
        hist[j] = hist[j - 1]
    if n_d:
        hist[0] = y


@njit(cache=True, nogil=True)
def _narx_resume(C, y_terms, n_d, lin, lo, hi, hist, fresh):
    """``_narx_loop`` of one neuron from ``hist`` (``hist[j] = y(k-1-j)``)."""
    n = C.shape[0]
    out = np.empty(n)
    if fresh:
        _narx_rest(C, 0, 0, y_terms, hist, lin, lo, hi)
    for k in range(n):
        out[k] = _narx_step(C, k, 0, y_terms, hist, lin, lo, hi)
        _shift(hist, n_d, out[k])
    return out


@njit(cache=True, nogil=True)
def _inc_resume(C, y_terms, n_d, mode, lo, hi, dlo, dhi, hist, fresh):
    """``_inc_loop`` of one neuron from ``hist``."""
    n = C.shape[0]
    out = np.empty(n)
    if fresh:
        hist[:] = _rest(C, 0, 0, y_terms, hist, mode, lo, hi, dlo, dhi)
    for k in range(n):
        out[k] = _inc_step(C, k, 0, y_terms, hist, mode, lo, hi, dlo, dhi)
        _shift(hist, n_d, out[k])
    return out


@njit(cache=True, nogil=True)
def _rational_resume(C, y_terms, n_d, den, lo, hi, hist, fresh):
    """``_rational_loop`` of one neuron from ``hist``."""
    n = C.shape[0]
    out = np.empty(n)
    if fresh:
        _rational_rest(C, 0, 0, y_terms, hist, den, n_d, lo, hi)
    for k in range(n):
        out[k] = _rational_step(C, k, 0, y_terms, hist, den, n_d, lo, hi)
        _shift(hist, n_d, out[k])
    return out


# ---------------------------------------------------------------------------
# one NARX neuron over a few rows, in one compiled call
# ---------------------------------------------------------------------------
@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (the fused multiply-add of BLAS kernels)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True, nogil=True)
def _fma_rows(D, W):
    """``D @ W`` as sequential fused multiply-adds from 0 over the inner index:
    what OpenBLAS's dgemm kernel computes for a row of a full tile (checked
    against BLAS for every neuron before it is used: :func:`_fma_matches`)."""
    n, K = D.shape
    C = np.empty((n, W.shape[1]))
    for i in range(n):
        for j in range(W.shape[1]):
            acc = 0.0
            for k in range(K):
                acc = _fma(D[i, k], W[k, j], acc)
            C[i, j] = acc
    return C


def _fma_matches(W):
    """Whether :func:`_fma_rows` gives the BLAS product's bits for ``W``."""
    rng = np.random.default_rng(0)
    D = rng.uniform(-1.0, 1.0, (16, W.shape[0]))
    return bool(np.array_equal(_fma_rows(D, W), D @ W))


@njit(cache=True, nogil=True)
def _narx_rows(Zl, cols, clip, lo_in, hi_in, h, n, n_d, parent, factor, W,
               y_terms, form, lin, lo, hi, den, mode, dlo, dhi, hist, fresh):
    """Rows ``h .. h + n`` of one NARX neuron (``form`` 0: ``_narx_step``, 1:
    ``_rational_step``, 2: ``_inc_step``) from ``hist``: its inputs clipped
    and lagged as ``_input_monomials`` reads them, the monomials, the input
    part (:func:`_fma_rows`), the recursion; the batch kernels' operations."""
    q = cols.shape[0]
    n_terms = parent.shape[0]
    n_g = W.shape[1]
    r = np.empty(q * (n_d + 1))
    d = np.empty(n_terms + 1)
    C = np.empty((1, 1, n_g))
    out = np.empty(n)
    for i in range(n):
        k = h + i
        for m in range(q):
            for j in range(n_d + 1):
                v = Zl[max(k - j, 0), cols[m]]
                if clip:
                    if v < lo_in[m]:
                        v = lo_in[m]
                    elif v > hi_in[m]:
                        v = hi_in[m]
                r[m * (n_d + 1) + j] = v
        d[n_terms] = 1.0
        for t in range(n_terms):
            d[t] = d[parent[t]] * r[factor[t]]
        for g in range(n_g):
            acc = 0.0
            for t in range(n_terms + 1):
                acc = _fma(d[t], W[t, g], acc)
            C[0, 0, g] = acc
        out[i] = _form_step(C, y_terms, hist, form, lin, den, n_d, mode, lo, hi,
                            dlo, dhi, i == 0 and fresh)
    return out


@njit(cache=True, nogil=True)
def _form_step(C, y_terms, hist, form, lin, den, n_d, mode, lo, hi, dlo, dhi, rest):
    """The next output of a NARX-form neuron (``form`` 0: ``_narx_step``, 1:
    ``_rational_step``, 2: ``_inc_step``) from ``hist``, shifted into it;
    from the rest state for ``C``'s inputs first where ``rest``."""
    if rest:
        if form == 2:
            hist[:] = _rest(C, 0, 0, y_terms, hist, mode, lo, hi, dlo, dhi)
        elif form == 1:
            _rational_rest(C, 0, 0, y_terms, hist, den, n_d, lo, hi)
        else:
            _narx_rest(C, 0, 0, y_terms, hist, lin, lo, hi)
    if form == 2:
        y = _inc_step(C, 0, 0, y_terms, hist, mode, lo, hi, dlo, dhi)
    elif form == 1:
        y = _rational_step(C, 0, 0, y_terms, hist, den, n_d, lo, hi)
    else:
        y = _narx_step(C, 0, 0, y_terms, hist, lin, lo, hi)
    _shift(hist, n_d, y)
    return y


# ---------------------------------------------------------------------------
# a NARX neuron's input part, its operands computed once
# ---------------------------------------------------------------------------
class _InputPart:
    """``kind._input_part(U, starts, coef, q)`` of one neuron on short blocks.

    The weight matrix (or, for the increment kind's own kernel, its weights
    and constants) that ``_input_part`` builds from ``coef`` on every call is
    built here once; the monomials and the product are the same calls.
    Blocks of more than ``_NARX_BLOCK`` rows go through ``_input_part``.
    """

    def __init__(self, kind, coef, q):
        self.kind, self.coef, self.q = kind, coef, q
        u_chain, y_terms, u_pos, y_pos = kind._split(q)
        self.chain, self.n_y = u_chain, y_terms.shape[0]
        n_u = u_chain[0].size + 1
        self.work = np.empty((_NARX_BLOCK, n_u))
        poly = y_pos == self.n_y
        self.own = isinstance(kind, IncrementNARXKind) and not np.any(
            u_pos[~poly] != n_u - 1
        )
        coef = np.where(np.all(np.isfinite(coef), axis=1)[:, None], coef, 0.0)
        if self.own:  # IncrementNARXKind._input_part's _input_poly path
            self.Wt = np.zeros((1, n_u))
            self.Wt[:, u_pos[poly]] = coef[:, poly]
            self.const = np.zeros((1, self.n_y))
            self.const[:, y_pos[~poly]] = coef[:, ~poly]
        else:  # NARXKind._input_part
            W = np.zeros((n_u, 1, self.n_y + 1))
            W[u_pos, :, y_pos] = coef.T
            self.W = W.reshape(n_u, -1)

    def __call__(self, U, starts):
        n = U.shape[0]
        if n > _NARX_BLOCK:
            return self.kind._input_part(U, starts, self.coef, self.q)
        if self.own:
            C = np.empty((n, 1, self.n_y + 1))
            return _input_poly(U, starts, self.kind.n_d, *self.chain, self.Wt,
                               self.const, C)
        D = _input_monomials(U, starts, self.kind.n_d, *self.chain,
                             np.arange(n), self.work)
        C = np.empty((n, self.W.shape[1]))
        np.matmul(D, self.W, out=C)
        return C.reshape(n, 1, -1)


# ---------------------------------------------------------------------------
# one layer: its kept neurons with their state
# ---------------------------------------------------------------------------
class _Layer:
    """The kept neurons of one layer and their state.

    ``update(Zl, h, fresh)`` takes the layer's inputs on ``h`` history rows
    followed by the block (padded), and returns the block's outputs
    ``(n_block, n_neurons)``.
    """

    def __init__(self, kind, layer):
        self.kind = kind
        flat = layer.sources.reshape(-1, 2)
        self.uniq, inv = np.unique(flat, axis=0, return_inverse=True)
        self.combos = inv.reshape(layer.sources.shape[:2]).astype(np.intp)
        self.pairs = [(int(a), int(b)) for a, b in self.uniq]
        self.params = np.asarray(layer.params, dtype=float)
        c = self.params.shape[0]
        if isinstance(kind, _DynamicKind):
            if isinstance(kind, _LinearRecursionKind) and kind.n_d:
                self.den = kind._denominator(self.params)
                self.ok = kind.admissible(self.params)
                self.zi = np.zeros((c, self.den.shape[1] - 1))
                for i in np.flatnonzero(self.ok):
                    self.zi[i] = lfilter_zi(np.ones(1), self.den[i])
                self.state = np.zeros_like(self.zi)
            elif isinstance(kind, OutputFeedbackKind) and kind.n_d:
                self.coef = np.ascontiguousarray(self.params[:, : kind.n_feedback])
                self.state = np.zeros((c, kind.n_d + 1))
            else:
                self.state = None
            self.all_fused = False
            return
        if not isinstance(kind, NARXKind):  # pragma: no cover - registry guard
            raise ValueError(f"no online simulation for neuron kind {kind!r}")
        q = self.combos.shape[1]
        P = kind.n_params(q)
        F = kind._n_flags
        self.q, self.P = q, P
        self.clip = self.params.shape[1] == P + F + 2 * q
        self.y_terms = kind._split(q)[1]
        self.finite = np.all(np.isfinite(self.params[:, :P]), axis=1)
        self.state = np.zeros((c, max(kind.n_d, 1)))
        if isinstance(kind, RationalNARXKind):
            n_num = kind.n_numerator(q)
            ok = kind._den_ok(self.params[:, :P], q)
            self.den = np.ascontiguousarray(
                np.where(ok[:, None], self.params[:, n_num:P], 0.0)
            )
            self.finite = ok
        elif isinstance(kind, IncrementNARXKind):
            self.mode = [round(r) for r in self.params[:, P]]
        n_num = kind.n_numerator(q) if isinstance(kind, RationalNARXKind) else P
        self.parts = [_InputPart(kind, self.params[i : i + 1, :n_num], q)
                      for i in range(c)]
        off = P + F
        self.lo = [np.ascontiguousarray(r[off : off + q]) for r in self.params]
        self.hi = [np.ascontiguousarray(r[off + q :]) for r in self.params]
        self.cols = [np.ascontiguousarray(cb, dtype=np.int64) for cb in self.combos]
        self.fused = [None] * c
        self.all_fused = False
        form = 1 if isinstance(kind, RationalNARXKind) else (
            2 if isinstance(kind, IncrementNARXKind) else 0)
        empty = np.zeros((1, 1))
        for i, part in enumerate(self.parts):
            if part.own or not _fma_matches(part.W):
                continue
            row = self.params[i]
            self.fused[i] = (
                self.cols[i], self.clip, self.lo[i], self.hi[i], kind.n_d,
                *part.chain, part.W, self.y_terms, form,
                bool(form == 0 and row[P] > 0.5), *kind.bounds,
                self.den[i : i + 1] if form == 1 else empty,
                self.mode[i] if form == 2 else 0,
                float(row[P + 1]) if form == 2 else 0.0,
                float(row[P + 2]) if form == 2 else 0.0,
            )
        self.all_fused = all(f is not None for f in self.fused)

    def inputs(self, outputs):
        """The layer's input columns from the outputs of the layers below."""
        n = outputs[0].shape[0]
        Zl = np.empty((n, self.uniq.shape[0]))
        for i, (a, b) in enumerate(self.pairs):
            Zl[:, i] = outputs[a][:, b]
        return Zl

    def update(self, Zl, h, n, fresh):
        kind = self.kind
        segments = np.array([0, Zl.shape[0]], dtype=np.intp)
        if isinstance(kind, _DynamicKind):
            Zu, cu = _used_columns(Zl, self.combos)
            x = kind._fir(Zu, cu, self.params, segments)[h : h + n]
            if self.state is None:  # n_d = 0
                return np.tanh(x)
            if isinstance(kind, OutputFeedbackKind):
                out = _feedback_resume(
                    np.ascontiguousarray(x.T), self.coef, kind._term_lags(),
                    self.state, fresh, kind.n_d,
                )
                return out.T
            pre = _all_pole_resume(
                np.ascontiguousarray(x), self.den, self.zi, self.ok, self.state,
                fresh,
            )
            return np.tanh(pre)
        starts = np.zeros(Zl.shape[0], dtype=np.intp)
        P, q = self.P, self.q
        lo, hi = kind.bounds
        out = np.empty((n, self.combos.shape[0]))
        for i, combo in enumerate(self.combos):
            fused = self.fused[i]
            if fused is not None and n <= _FUSED_ROWS:
                c0, clip, lo_i, hi_i, n_d, *rest = fused
                y = _narx_rows(Zl, c0, clip, lo_i, hi_i, h, n, n_d, *rest,
                               self.state[i], fresh)
                out[:, i] = y if self.finite[i] else np.nan
                continue
            if self.clip:
                U = _clipped_columns(Zl, self.cols[i], self.lo[i], self.hi[i],
                                     np.empty((Zl.shape[0], q)))
            else:
                U = np.ascontiguousarray(Zl[:, combo])
            C = np.ascontiguousarray(self.parts[i](U, starts)[h : h + n])
            hist = self.state[i]
            if isinstance(kind, RationalNARXKind):
                y = _rational_resume(
                    C, self.y_terms, kind.n_d, self.den[i : i + 1], lo, hi, hist,
                    fresh,
                )
            elif isinstance(kind, IncrementNARXKind):
                row = self.params[i]
                y = _inc_resume(
                    C, self.y_terms, kind.n_d, self.mode[i], lo, hi, row[P + 1],
                    row[P + 2], hist, fresh,
                )
            else:
                y = _narx_resume(
                    C, self.y_terms, kind.n_d, bool(self.params[i, P] > 0.5), lo,
                    hi, hist, fresh,
                )
            out[:, i] = y if self.finite[i] else np.nan
        return out


@njit(cache=True, nogil=True)
def _network_rows(Zs, H, seen, src, q, clip, lo_in, hi_in, n_d, parent, factor,
                  n_terms, W, n_g, y_terms, n_y, form, lin, lo, hi, den, mode, dlo,
                  dhi, finite, hist, out_sig):
    """Rows of a network of compiled NARX neurons (:func:`_narx_rows` for
    every neuron in layer order), one row at a time.

    ``H`` holds the last ``n_d + 1`` rows of every signal (the scaled inputs,
    then each neuron's output) as a ring; ``seen`` counts the segment's rows
    before the block (lags reach back to its first row, as the clamped lags
    of the batch kernels). Returns the output signal's rows and ``seen``.
    """
    n, m = Zs.shape
    L = H.shape[0]
    n_neurons = src.shape[0]
    r = np.empty(src.shape[1] * (n_d + 1))
    d = np.empty(parent.shape[1] + 1)
    C = np.empty((1, 1, W.shape[2]))
    out = np.empty(n)
    for row in range(n):
        pos = seen % L
        for c in range(m):
            H[pos, c] = Zs[row, c]
        for i in range(n_neurons):
            for mm in range(q[i]):
                sig = src[i, mm]
                for j in range(n_d + 1):
                    v = H[(seen - min(j, seen)) % L, sig]
                    if clip[i]:
                        if v < lo_in[i, mm]:
                            v = lo_in[i, mm]
                        elif v > hi_in[i, mm]:
                            v = hi_in[i, mm]
                    r[mm * (n_d + 1) + j] = v
            nt = n_terms[i]
            d[nt] = 1.0
            for t in range(nt):
                d[t] = d[parent[i, t]] * r[factor[i, t]]
            # the groups' sums side by side (each the same chain of fused
            # multiply-adds in t): independent chains, not one after another
            ng = n_g[i]
            for g in range(ng):
                C[0, 0, g] = 0.0
            for t in range(nt + 1):
                dt = d[t]
                for g in range(ng):
                    C[0, 0, g] = _fma(dt, W[i, t, g], C[0, 0, g])
            yt = y_terms[i, : n_y[i]]
            hi_ = hist[i]
            dn = den[i : i + 1]
            y = _form_step(C, yt, hi_, form[i], lin[i], dn, n_d, mode[i], lo, hi,
                           dlo[i], dhi[i], seen == 0)
            H[pos, m + i] = y if finite[i] else np.nan
        out[row] = H[pos, out_sig]
        seen += 1
    return out, seen


@njit(cache=True, nogil=True)
def _scaled_rows(X, cols, center, half, bound):
    """``np.clip((X[:, cols] - center) / half, -bound, bound)`` (the
    estimator's ``_scale_X`` of those columns), element by element."""
    Z = np.empty((X.shape[0], cols.shape[0]))
    for k in range(X.shape[0]):
        for j in range(cols.shape[0]):
            z = (X[k, cols[j]] - center[j]) / half[j]
            if z < -bound:
                z = -bound
            elif z > bound:
                z = bound
            Z[k, j] = z
    return Z


@njit(cache=True, nogil=True)
def _unscaled_rows(Y, out_map, y_min, span, lo, width, unit, big):
    """The output map and ``_unscale_target`` of ``Y`` (n, n_outputs) in
    place, element by element in their order."""
    for k in range(Y.shape[0]):
        for j in range(Y.shape[1]):
            o = Y[k, j] * out_map[j, 0] + out_map[j, 1]
            v = (y_min[j] + (o - lo) * span[j] / width) * unit[j]
            if v < -big:
                v = -big
            elif v > big:
                v = big
            Y[k, j] = v
    return Y


@njit(cache=True, nogil=True)
def _columns_rows(A, ins, center, half, bound, H, seen, src, q, clip, lo_in, hi_in,
                  n_d, parent, factor, n_terms, W, n_g, y_terms, n_y, form, lin, lo,
                  hi, den, mode, dlo, dhi, finite, hist, out_sig, out_map, y_min,
                  span, lo_out, width, unit, big):
    """One network's outputs of the columns ``ins`` of ``A``: the scaling of
    :func:`_scaled_rows`, :func:`_network_rows`, the map of
    :func:`_unscaled_rows`, in one call (the same operations)."""
    Z = _scaled_rows(A, ins, center, half, bound)
    out, seen = _network_rows(
        Z, H, seen, src, q, clip, lo_in, hi_in, n_d, parent, factor, n_terms, W,
        n_g, y_terms, n_y, form, lin, lo, hi, den, mode, dlo, dhi, finite, hist,
        out_sig,
    )
    _unscaled_rows(out.reshape(-1, 1), out_map, y_min, span, lo_out, width, unit, big)
    return out, seen


class _CompiledNetwork:
    """A network whose every neuron runs compiled (:func:`_network_rows`):
    its operands padded into arrays, its state the signal ring and the
    neurons' fed-back outputs."""

    def __init__(self, layers, n_inputs, kind):
        neurons, offset = [], [0, n_inputs]
        for layer in layers:
            offset.append(offset[-1] + layer.combos.shape[0])
        for layer in layers:
            for i, combo in enumerate(layer.combos):
                sig = [int(b) if a == 0 else offset[a] + int(b)
                       for a, b in (layer.pairs[c] for c in combo)]
                neurons.append((layer, i, sig))
        N = len(neurons)
        # one past each layer's last neuron (the neurons are in layer order)
        self.layer_end = np.cumsum([la.combos.shape[0] for la in layers],
                                   dtype=np.int64)
        f0 = [layer.fused[i] for layer, i, _ in neurons]
        max_q = max(len(sig) for _, _, sig in neurons)
        max_t = max(f[5].shape[0] for f in f0)
        max_u = max(f[7].shape[0] for f in f0)
        max_g = max(f[7].shape[1] for f in f0)
        max_y = max(f[8].shape[0] for f in f0)
        width = max(f[8].shape[1] for f in f0)
        n_den = max(f[13].shape[1] for f in f0)
        self.src = np.zeros((N, max_q), np.int64)
        self.q = np.zeros(N, np.int64)
        self.clip = np.zeros(N, np.bool_)
        self.lo_in = np.zeros((N, max_q))
        self.hi_in = np.zeros((N, max_q))
        self.parent = np.zeros((N, max_t), np.int64)
        self.factor = np.zeros((N, max_t), np.int64)
        self.n_terms = np.zeros(N, np.int64)
        self.W = np.zeros((N, max_u, max_g))
        self.n_g = np.zeros(N, np.int64)
        self.y_terms = np.full((N, max_y, width), -1, np.int64)
        self.n_y = np.zeros(N, np.int64)
        self.form = np.zeros(N, np.int64)
        self.lin = np.zeros(N, np.bool_)
        self.den = np.zeros((N, n_den))
        self.mode = np.zeros(N, np.int64)
        self.dlo = np.zeros(N)
        self.dhi = np.zeros(N)
        self.finite = np.zeros(N, np.bool_)
        for k, ((layer, i, sig), f) in enumerate(zip(neurons, f0, strict=True)):
            (_, clip, lo_i, hi_i, _, parent, factor, W, yt, form, lin, _, _,
             den, mode, dlo, dhi) = f
            qq = len(sig)
            self.src[k, :qq], self.q[k], self.clip[k] = sig, qq, clip
            if clip:
                self.lo_in[k, :qq], self.hi_in[k, :qq] = lo_i, hi_i
            nt = parent.shape[0]
            self.parent[k, :nt], self.factor[k, :nt] = parent, factor
            self.n_terms[k] = nt
            self.W[k, : W.shape[0], : W.shape[1]], self.n_g[k] = W, W.shape[1]
            self.y_terms[k, : yt.shape[0], : yt.shape[1]], self.n_y[k] = yt, yt.shape[0]
            self.form[k], self.lin[k] = form, lin
            self.den[k, : den.shape[1]] = den[0]
            self.mode[k], self.dlo[k], self.dhi[k] = mode, dlo, dhi
            self.finite[k] = layer.finite[i]
        self.n_d = int(kind.n_d)
        self.bounds = tuple(float(b) for b in kind.bounds)
        self.out_sig = offset[len(layers)]  # neuron 0 of the last layer
        self.H = np.zeros((self.n_d + 1, offset[-1]))
        self.hist = np.zeros((N, max(self.n_d, 1)))
        self.seen = 0

    def update(self, Zs):
        out, self.seen = _network_rows(
            Zs, self.H, self.seen, self.src, self.q, self.clip, self.lo_in,
            self.hi_in, self.n_d, self.parent, self.factor, self.n_terms, self.W,
            self.n_g, self.y_terms, self.n_y, self.form, self.lin, *self.bounds,
            self.den, self.mode, self.dlo, self.dhi, self.finite, self.hist,
            self.out_sig,
        )
        return out


class DynamicSimulator:
    """Free-run simulation of a fitted :class:`DynamicGMDHRegressor`, block by block.

    Made by :meth:`DynamicGMDHRegressor.simulator`. ``update(X_block)`` on
    consecutive blocks of a record (any sizes) gives the rows of
    ``predict`` on the whole record; :meth:`reset` starts a new segment (as
    a change of ``groups``). The state (every neuron's lagged inputs and
    fed-back outputs) is bounded: the cost of a row does not grow with the
    history. Picklable.

    Rows agree bitwise with ``predict``: a network whose every neuron runs
    compiled is predicted by the same arithmetic over the whole record
    (:mod:`~gmdh_sklearn._network_batch`); where a network's input parts go
    through a BLAS product, a record's last ``n_samples % 4`` rows are
    computed by OpenBLAS with another summation order (they agree to
    rounding).

    Parameters
    ----------
    estimator : DynamicGMDHRegressor
        Fitted; not changed.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn import DynamicGMDHRegressor
    >>> u = np.sin(np.arange(400) / 20.0)[:, None]
    >>> y = np.convolve(u[:, 0], [0.5, 0.3, 0.2])[:400]
    >>> model = DynamicGMDHRegressor(n_d=1, max_layers=1, random_state=0).fit(u, y)
    >>> sim = model.simulator()
    >>> parts = [sim.update(u[a:a + 7]) for a in range(0, 400, 7)]
    >>> bool(np.array_equal(np.concatenate(parts), model.predict(u)))
    True
    """

    def __init__(self, estimator):
        est = estimator
        self.n_features_in_ = int(est.n_features_in_)
        self._x_center, self._x_half = est.x_center_, est.x_half_range_
        self._all_columns = np.arange(self._x_center.shape[0])
        self._map = np.asarray(est.output_map_, dtype=float)
        # _unscale_target's operands, computed once (the same values)
        unit = pow2_unit(np.vstack([est.y_min_, est.y_max_]))
        y_min, y_max = est.y_min_ / unit, est.y_max_ / unit
        lo, hi = est.output_range_
        self._unscale = (y_min, y_max - y_min, lo, hi - lo, unit)
        self._y_1d = est._y_1d
        # delayed copies of the scaled inputs (input_lags): the last rows of
        # the segment, as lag_inputs holds a sequence's first value before it
        self._input_lags = int(getattr(est, "input_lags", 0) or 0)
        self._past_inputs = None
        self._networks = [
            [_Layer(est.kind_, la) for la in net.layers] for net in est.networks_
        ]
        # the deepest lag any layer reads
        self._lag = max(int(est.kind_.max_lag), 0)
        self._hist = [[None] * len(layers) for layers in self._networks]
        # a network of compiled neurons runs as one compiled call per block
        self._compiled = [
            _CompiledNetwork(layers, net.n_inputs, est.kind_)
            if all(la.all_fused for la in layers) else None
            for layers, net in zip(self._networks, est.networks_, strict=True)
        ]
        self._all_compiled = all(net is not None for net in self._compiled)
        self.n_seen = 0

    def _scaled(self, X):
        return np.clip((X - self._x_center) / self._x_half, -_INPUT_CLIP, _INPUT_CLIP)

    def _lagged(self, Zs):
        """``lag_inputs`` of the scaled block, continued from the last rows."""
        L = self._input_lags
        if not L:
            return Zs
        past = self._past_inputs
        h = 0 if past is None else past.shape[0]
        ext = Zs if past is None else np.concatenate([past, Zs])
        self._past_inputs = ext[-L:].copy()
        return lag_inputs(ext, L, np.array([0, ext.shape[0]]))[h:]

    def reset(self):
        """Start a new segment (a restart: as a change of ``groups``).

        Returns
        -------
        self : DynamicSimulator
        """
        self._hist = [[None] * len(layers) for layers in self._networks]
        self._past_inputs = None
        for net in self._compiled:
            if net is not None:
                net.seen = 0
        self.n_seen = 0
        return self

    def update_columns(self, A, ins):
        """``update(A[:, ins])`` for one output, in one compiled call where
        the network is compiled (no delayed inputs); the same numbers."""
        net = self._compiled[0] if len(self._compiled) == 1 else None
        if (net is None or self._input_lags or not self._y_1d or A.shape[0] == 0
                or ins.shape[0] != self.n_features_in_):
            return self.update(A[:, ins])
        out, net.seen = _columns_rows(
            A, ins, self._x_center, self._x_half, _INPUT_CLIP, net.H, net.seen,
            net.src, net.q, net.clip, net.lo_in, net.hi_in, net.n_d, net.parent,
            net.factor, net.n_terms, net.W, net.n_g, net.y_terms, net.n_y, net.form,
            net.lin, *net.bounds, net.den, net.mode, net.dlo, net.dhi, net.finite,
            net.hist, net.out_sig, self._map, *self._unscale, _FLOAT_MAX,
        )
        self.n_seen += A.shape[0]
        return out

    def update(self, X):
        """Simulated outputs of the next rows of the record.

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_features)
            The next rows (finite floats, the estimator's columns), in time
            order.

        Returns
        -------
        y : ndarray of shape (n_samples,) or (n_samples, n_outputs)
            The rows of ``predict`` on the whole record.
        """
        X = np.asarray(X, dtype=np.float64)
        n = X.shape[0]
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(
                f"X must have shape (n_samples, {self.n_features_in_}), got "
                f"{X.shape}"
            )
        if n == 0:
            shape = (0,) if self._y_1d else (0, len(self._networks))
            return np.zeros(shape)
        if self._all_compiled:
            Z = self._lagged(_scaled_rows(
                X, self._all_columns, self._x_center, self._x_half, _INPUT_CLIP
            ))
            Y = np.empty((n, len(self._compiled)))
            for j, net in enumerate(self._compiled):
                Y[:, j] = net.update(Z)
            _unscaled_rows(Y, self._map, *self._unscale, _FLOAT_MAX)
            self.n_seen += n
            return Y[:, 0] if self._y_1d else Y
        fresh = self.n_seen == 0
        Zs = self._lagged(self._scaled(X))
        outs = []
        # one BLAS thread as predict (OpenBLAS runs small products on one anyway)
        threads = _single_thread() if n > _ONE_THREAD_ROWS else contextlib.nullcontext()
        with threads, np.errstate(all="ignore"):
            for j, layers in enumerate(self._networks):
                if self._compiled[j] is not None:
                    outs.append(self._compiled[j].update(Zs))
                    continue
                outputs = [Zs]
                for li, layer in enumerate(layers):
                    Zl = layer.inputs(outputs)
                    past = self._hist[j][li]
                    h = 0 if past is None else past.shape[0]
                    ext = Zl if past is None else np.concatenate([past, Zl])
                    # BLAS products get a full tile of rows; the compiled
                    # neurons read the rows as they are
                    whole = layer.all_fused and n <= _FUSED_ROWS
                    outputs.append(layer.update(ext if whole else pad_rows(ext), h, n,
                                                fresh))
                    if self._lag:
                        self._hist[j][li] = ext[-self._lag :].copy()
                outs.append(outputs[-1][:, 0])
        out = np.column_stack(outs)
        out = out * self._map[:, 0] + self._map[:, 1]
        y_min, span, lo, width, unit = self._unscale
        with np.errstate(over="ignore"):
            Y = (y_min + (out - lo) * span / width) * unit
        Y = np.clip(Y, -_FLOAT_MAX, _FLOAT_MAX)
        self.n_seen += n
        return Y[:, 0] if self._y_1d else Y
