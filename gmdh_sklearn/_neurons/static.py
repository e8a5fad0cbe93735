"""Static neuron kinds: linear, linear_cov, quadratic and tanh.

Every static kind is linear in its parameters: a neuron of ``q`` inputs
``u_1..u_q`` computes ``g(d(u) @ theta)`` where ``d(u)`` is a short vector of
monomials (the *design row*) and ``g`` is the identity, or ``tanh`` for the
tanh kind (fitted in the inverse-activation space, seed eq. 15).

Design rows (``q = 2`` shown; the kinds generalise to any ``q``)
-----------------------------------------------------------------
linear      ``1, u1, u2``                              (q + 1 parameters)
linear_cov  ``1, u1, u2, u1*u2``                       (1 + q + q(q-1)/2)
quadratic   ``1, u1, u2, u1^2, u2^2, u1*u2``           (Ivakhnenko's polynomial)
tanh        ``tanh(theta0 + theta1*u1 + theta2*u2)``, fitted on ``atanh(y)``

Input bounds
------------
With ``clip_margin`` (default 0.1) not ``None``, a neuron clips each input to
the range that input had on the neuron's fitting rows (weight > 0), widened
by ``clip_margin`` times that range on each side. Fitting rows are never
changed, but a stack of polynomials cannot blow up on data that falls off
the training support: every neuron is a polynomial on a box. The bounds are
appended to the parameter row: ``params = [theta (n_params), low (q),
high (q)]``.

Kernels
-------
Least squares are the weighted normal equations with a ridge term
``lambda = alpha * trace(G) / k`` (relative to the Gram's scale; the
package's one convention, :func:`~gmdh_sklearn._neurons.ridge_solve`),
solved for a whole chunk of candidates by one batched ``np.linalg.solve``;
collinear or constant inputs never raise ``LinAlgError``.

For polynomial kinds with ``q <= 3`` the Gram matrix of a candidate is made
of weighted moments such as ``sum_k w_k z_ik^a z_jk^b``, computed for every
candidate of a chunk at once (row blocks of :data:`_ROW_BLOCK`) by one of
two kernels: when the chunk's candidates share most of their design terms
(a whole layer over a few dozen inputs), the Gram ``T^T W T`` of the
chunk's distinct terms and the target, one symmetric BLAS product per row
block, of which every candidate's Gram and right-hand side are sub-matrices;
otherwise a few matrix products grouped by the candidates' slot patterns,
with the weights and the target folded into the left factor. The selection
error is then the quadratic form ``SSE = sum s y^2 - 2 theta.r_s +
theta.G_s.theta``, so no per-candidate design matrix is ever built. The
term Gram's row blocks (:func:`_term_block_rows`), its block sum and the
candidates' solves (blocks of :data:`_SOLVE_BLOCK`) run on ``n_threads``
threads, all in a fixed order: a whole layer's screening pass is one such
chunk (:meth:`_Polynomial.fits_in_one_chunk`). Other
cases (four or more inputs, tanh, PRESS) build the ``(c, n, k)`` design
stack.
"""

import itertools
from itertools import combinations

import numpy as np

from .base import NeuronKind, register_kind, thread_map
from .base import ridge as _ridge
from .base import ridge_solve as _ridge_solve

# atanh of values this close to +-1 would dominate the fit; targets of a tanh
# neuron are clipped to this range before the inverse activation.
_TANH_CLIP = 1.0 - 1e-6
# Rows per block when accumulating moments (bounds memory at large n).
_ROW_BLOCK = 4096
# Moment plans per (kind class, q), see _Polynomial._moment_plan.
_PLANS = {}
# Elements of a (candidates x samples x params) design stack per chunk.
_DESIGN_ELEMENTS = 1 << 21
#: The term Gram (see _Polynomial._term_gram_fit) is used while its
#: per-row work, ``(F + 1)^2 / 2`` for ``F`` distinct terms, is at most this
#: many times that of the grouped products: one BLAS call beats the grouped
#: kernel's many products and gathers by about this factor (the two took
#: the same time at a ratio of 4.1 on 2857 rows; the term Gram took 0.66x
#: at 2.45 and 1.44x at 5.75, on 1500-7000 rows x 18-40 inputs).
_TERM_GRAM_RATIO = 4.0
#: Fitted rows a screening pass works on (at most): ranking candidates needs
#: far fewer rows than fitting the kept ones.
_SCREEN_ROWS = 2000
#: Rows per block of :meth:`_Polynomial.evaluate` (its passes stay in cache).
_EVALUATE_BLOCK = 8192
#: Candidates per block of the term Gram's solves (threads share blocks).
_SOLVE_BLOCK = 1024
#: Most distinct design terms of one term Gram (``M`` is 8 MB at this size).
_MAX_TERMS = 1023


def _term_block_rows(n_rows):
    """Rows per block of the term Gram (a function of the rows alone).

    :data:`_ROW_BLOCK` on long data; on fewer rows about a quarter of them
    (a multiple of 512), so that row threads share even a screening pass
    of a few thousand rows. Not fewer than 512: every block adds a Gram of
    the chunk's terms (6 MB for a whole layer over 40 inputs) to the sum.
    """
    quarter = -(-n_rows // 4)
    return int(min(_ROW_BLOCK, max(512, -(-quarter // 512) * 512)))


def _sum_in_order(parts, n, n_threads):
    """``0 + parts[0] + parts[1] + ...`` of ``(n, n)`` matrices, in list order.

    The rows are summed on ``n_threads`` threads, each row in list order:
    bitwise the same sum for any thread count. A whole layer's term Grams
    are megabytes each, and their sum would be serial work otherwise.
    """
    M = np.zeros((n, n))
    step = -(-n // max(1, n_threads))

    def add(rows):
        for part in parts:
            M[rows] += part[rows]

    _map_blocks(add, [slice(a, a + step) for a in range(0, n, step)], n_threads)
    return M


def _map_blocks(func, blocks, n_threads):
    """``[func(b) for b in blocks]``, on ``n_threads`` threads when > 1.

    The block kernels are matrix products and large ufunc passes that
    release the GIL, and threads share the layer inputs without copies.
    """
    return thread_map(func, blocks, n_threads)


def _term_gram_is_cheaper(n_terms, pos, n_cols, groups):
    """Whether a chunk's term Gram costs less than its grouped products.

    The grouped products of a group cost, per row, its left columns (one
    per distinct tuple of the leading slots' columns and request) times the
    chunk's columns; the term Gram costs ``(F + 1)^2 / 2``.
    """
    grouped = 0
    for (lead, _), reqs in groups.items():
        width = 1
        if lead:
            code = pos[:, lead[0]]
            for s in lead[1:]:
                code = code * n_cols + pos[:, s]
            # distinct tuples by a presence table (no sort)
            seen = np.zeros(n_cols ** len(lead), bool)
            seen[code] = True
            width = int(np.count_nonzero(seen))
        grouped += width * len(reqs) * n_cols
    return (n_terms + 1) ** 2 / 2 <= _TERM_GRAM_RATIO * grouped


class _Polynomial(NeuronKind):
    """Shared machinery of the static kinds (subclasses define the terms)."""

    supports_press = True
    # The kernels are large numpy/BLAS calls that release the GIL.
    parallel_prefer = "threads"
    # fit_score(..., n_threads=k) spreads the moment row blocks over k
    # threads, bitwise the same result for every k (see _moment_fit).
    row_threads = True
    # The moment kernels and evaluate gather whole input columns.
    memory_layout = "F"

    def __init__(self, clip_margin=0.1):
        self.clip_margin = clip_margin

    def __repr__(self):
        return f"{type(self).__name__}(clip_margin={self.clip_margin!r})"

    def _terms(self, q):
        """Monomials of the design row, each a tuple of input indices."""
        raise NotImplementedError

    def n_params(self, q):
        return len(self._terms(q))

    def chunk_size(self, n_samples, q):
        if self._moments_ok(q):
            # Each chunk passes once over all its input columns and pays a
            # fixed Python cost: few, large chunks (two or so per layer of
            # ~600 candidates at 100k samples, one per layer at small n).
            return int(np.clip((1 << 25) // max(1, n_samples), 256, 4096))
        return max(1, _DESIGN_ELEMENTS // max(1, n_samples * self.n_params(q)))

    def _moments_ok(self, q):
        return q <= 3

    # The working target and the link: identity except for tanh.
    def _target(self, y):
        return y

    def _link(self, eta):
        return eta

    # -- bounds ------------------------------------------------------------
    def _bounds(self, Z, cols, weight):
        """Per-column clip bounds of ``Z[:, cols]`` from the fitting rows."""
        if self.clip_margin is None:
            return None, None
        fit_rows = Z[weight > 0][:, cols] if np.any(weight > 0) else Z[:, cols]
        lo, hi = fit_rows.min(axis=0), fit_rows.max(axis=0)
        pad = self.clip_margin * (hi - lo)
        return lo - pad, hi + pad

    def _pack(self, coef, combos, pos, lo, hi):
        if lo is None:
            return coef
        return np.hstack([coef, lo[pos], hi[pos]])

    # -- design path -------------------------------------------------------
    def _inputs(self, Z, combos, params=None):
        """``(c, n, q)`` stack of (clipped) inputs."""
        U = np.ascontiguousarray(np.moveaxis(Z[:, combos], 0, 1))
        q, k = combos.shape[1], self.n_params(combos.shape[1])
        if params is not None and params.shape[1] >= k + 2 * q:
            np.clip(
                U, params[:, None, k : k + q], params[:, None, k + q : k + 2 * q], out=U
            )
        return U

    def _design(self, U):
        terms = self._terms(U.shape[2])
        D = np.empty((*U.shape[:2], len(terms)))
        for t, term in enumerate(terms):
            if not term:
                D[:, :, t] = 1.0
            elif len(term) == 1:
                D[:, :, t] = U[:, :, term[0]]
            else:
                np.multiply(U[:, :, term[0]], U[:, :, term[1]], out=D[:, :, t])
        return D

    def _solve_design(self, D, t, weight, alpha):
        Dw = D * weight[None, :, None]
        G = np.matmul(Dw.transpose(0, 2, 1), D)
        b = np.matmul(Dw.transpose(0, 2, 1), t)
        return _ridge_solve(G, b, alpha), G

    def _bounded(self, Z, combos, weight):
        """Bounds of the chunk's columns and the packed-parameter placeholder."""
        cols, pos = np.unique(combos, return_inverse=True)
        lo, hi = self._bounds(Z, cols, weight)
        return cols, pos.reshape(combos.shape), lo, hi

    def fit(self, Z, y, combos, weight, segments, alpha):
        if self._moments_ok(combos.shape[1]):
            return self._moment_fit(Z, y, combos, weight, None, alpha)[0]
        _, pos, lo, hi = self._bounded(Z, combos, weight)
        D = self._design(self._inputs(Z, combos))
        coef, _ = self._solve_design(D, self._target(y), weight, alpha)
        return self._pack(coef, combos, pos, lo, hi)

    def evaluate(self, Z, combos, params, segments):
        q = combos.shape[1]
        terms = self._terms(q)
        k = len(terms)
        bounded = params.shape[1] >= k + 2 * q
        ZT = np.ascontiguousarray(Z.T)
        out = np.empty((len(combos), Z.shape[0]))
        # Row blocks keep the per-term passes in cache; every element is
        # computed by the same operations whatever the blocks.
        for a in range(0, Z.shape[0], _EVALUATE_BLOCK):
            rows = slice(a, a + _EVALUATE_BLOCK)
            # (q, c, n) layout: every input of every candidate is one
            # contiguous row, and the output accumulates term by term.
            U = ZT[:, rows][combos.T]
            if bounded:
                for s in range(q):
                    lo, hi = params[:, k + s, None], params[:, k + q + s, None]
                    np.clip(U[s], lo, hi, out=U[s])
            acc = np.zeros(U.shape[1:])
            tmp = np.empty_like(acc)
            for t, term in enumerate(terms):
                coef = params[:, t, None]
                if not term:
                    acc += coef
                    continue
                if len(term) == 1:
                    np.multiply(U[term[0]], coef, out=tmp)
                else:
                    np.multiply(U[term[0]], U[term[1]], out=tmp)
                    tmp *= coef
                acc += tmp
            out[:, rows] = acc
        return self._link(out).T

    def screen_stride(self, n_fitted, q):
        # Only the 10-term (p >= 3) neurons: their layers hold C(m, 3)
        # candidates, and a full fit of each is what made p=3 costly on long
        # data; p <= 2 layers are cheap enough to score in full.
        if q < 3:
            return 1
        return max(1, n_fitted // _SCREEN_ROWS)

    def fit_score(
        self, Z, y, combos, weight, score_weights, segments, alpha, row_stride=1,
        n_threads=1,
    ):
        if row_stride > 1:
            # the screening pass: fit and score on every row_stride-th row
            every = np.zeros(len(y))
            every[::row_stride] = 1.0
            weight = weight * every
            score_weights = score_weights * every[:, None]
        if self._moments_ok(combos.shape[1]):
            return self._moment_fit(
                Z, y, combos, weight, score_weights, alpha, n_threads
            )
        params = self.fit(Z, y, combos, weight, segments, alpha)
        out = self.evaluate(Z, combos, params, segments)
        return params, score_weights.T @ np.square(out - y[:, None])

    def _loo_batches(self, Z, y, combos, weight, alpha):
        """Leave-one-out residuals, ``(n, c)`` per bounded batch of candidates.

        ``e_loo_i = e_i / (1 - h_ii)`` with ``h_ii = w_i d_i^T (G + lambda
        I)^{-1} d_i``: exact for weighted ridge least squares with a fixed
        lambda (the one of the full fit).
        """
        k = self.n_params(combos.shape[1])
        step = max(1, _DESIGN_ELEMENTS // max(1, Z.shape[0] * k))
        t = self._target(y)
        for start in range(0, len(combos), step):
            D = self._design(self._inputs(Z, combos[start : start + step]))
            coef, G = self._solve_design(D, t, weight, alpha)
            T = np.matmul(D, np.linalg.inv(_ridge(G, alpha)))
            h = weight[None, :] * np.einsum("cnk,cnk->cn", T, D)
            e = t[None, :] - np.matmul(D, coef[:, :, None])[:, :, 0]
            with np.errstate(divide="ignore", invalid="ignore"):
                yield start, (e / (1.0 - h)).T

    def loo_residuals(self, Z, y, combos, weight, segments, alpha):
        out = np.empty((Z.shape[0], len(combos)))
        for start, loo in self._loo_batches(Z, y, combos, weight, alpha):
            out[:, start : start + loo.shape[1]] = loo
        return out

    def fit_press(self, Z, y, combos, weight, segments, alpha):
        q = combos.shape[1]
        if not self._moments_ok(q):
            params = self.fit(Z, y, combos, weight, segments, alpha)
            press = np.empty(len(combos))
            for start, loo in self._loo_batches(Z, y, combos, weight, alpha):
                press[start : start + loo.shape[1]] = weight @ np.square(loo)
            return params, press
        # Moments give theta and G; the leverage h_i = w_i d_i^T A d_i with
        # A = (G + lambda I)^{-1} is a polynomial of the inputs whose
        # coefficient for monomial mu is the sum of A_rs over e_r + e_s = mu,
        # evaluated row by row without a design stack.
        params, G = self._moment_fit(Z, y, combos, weight, None, alpha)
        expo, gram_e, _, _ = self._moment_plan(q)
        k = len(expo)
        coef = params[:, :k]
        A = np.linalg.inv(_ridge(G, alpha))
        mus = sorted(gram_e)
        where = {mu: j for j, mu in enumerate(mus)}
        B = np.zeros((len(combos), len(mus)))
        for r, er in enumerate(expo):
            for c, ec in enumerate(expo):
                B[:, where[tuple(np.add(er, ec).tolist())]] += A[:, r, c]
        rows = np.flatnonzero(weight > 0)
        w, t = weight[rows], self._target(y)[rows]
        ZT = np.ascontiguousarray(Z[rows].T)
        max_p = max(max(mu) for mu in mus)
        step = max(1, _DESIGN_ELEMENTS // max(1, len(rows) * (q * max_p + 4)))
        press = np.empty(len(combos))
        for start in range(0, len(combos), step):
            sub = slice(start, start + step)
            U = ZT[combos[sub].T]  # (q, c, n) fitting rows only
            powers = [[None, U[s]] for s in range(q)]
            for s in range(q):
                for _ in range(2, max_p + 1):
                    powers[s].append(powers[s][-1] * U[s])

            def monomial(mu, powers=powers):
                out = None
                for s, a in enumerate(mu):
                    if a:
                        out = powers[s][a] if out is None else out * powers[s][a]
                return out

            h = np.zeros(U.shape[1:])
            for mu, j in where.items():
                m = monomial(mu)
                h += B[sub, j, None] * (1.0 if m is None else m)
            e = np.broadcast_to(t, h.shape).copy()
            for r, er in enumerate(expo):
                m = monomial(er)
                e -= coef[sub, r, None] * (1.0 if m is None else m)
            with np.errstate(divide="ignore", invalid="ignore"):
                press[sub] = np.square(e / (1.0 - w * h)) @ w
        return params, press

    # -- moment path (q <= 3) ----------------------------------------------
    def _moment_plan(self, q):
        """Which moments a ``q``-input neuron needs, grouped into products.

        Cached per kind and ``q``: design-term exponents, Gram exponents,
        ``{(leading slots, last exponent): {(kind, leading exponents)}}``
        (one matrix product each; moments of one input are shared by every
        slot) and the moments with no input (plain weight sums).
        """
        key = (type(self), q)
        if key not in _PLANS:
            expo = [tuple(term.count(s) for s in range(q)) for term in self._terms(q)]
            gram_e = {tuple(np.add(e1, e2).tolist()) for e1 in expo for e2 in expo}
            requests = [("g", e) for e in sorted(gram_e)]
            requests += [("r", e) for e in sorted(set(expo))]
            groups, scalar_req = {}, []
            for g, e in requests:
                support = tuple(s for s in range(q) if e[s] > 0)
                if not support:
                    scalar_req.append((g, e))
                    continue
                lead = support[:-1]
                lead_e = tuple(e[s] for s in lead)
                groups.setdefault((lead, e[support[-1]]), {})[(g, lead_e)] = None
            _PLANS[key] = (expo, gram_e, groups, scalar_req)
        return _PLANS[key]

    def _gram_map(self, q):
        """Distinct Gram exponents and the ``(k, k)`` index of each entry's."""
        key = (type(self), q, "map")
        if key not in _PLANS:
            expo, gram_e, _, _ = self._moment_plan(q)
            gram_list = sorted(gram_e)
            where = {e: j for j, e in enumerate(gram_list)}
            gram_map = np.array(
                [[where[tuple(np.add(e1, e2).tolist())] for e2 in expo] for e1 in expo]
            )
            _PLANS[key] = (gram_list, gram_map)
        return _PLANS[key]

    def _moment_fit(
        self, Z, y, combos, weight, score_weights, alpha, n_threads=1
    ):
        """Fit (and score) a chunk from weighted moments, no design stack.

        Two kernels give the same moments (up to rounding): the Gram of the
        chunk's distinct design terms (:meth:`_term_gram_fit`, one BLAS
        call per row block) when the chunk's candidates share most of
        their terms, else the grouped products of :meth:`_grouped_fit`,
        which compute only moments of the chunk's own slot patterns. The
        choice depends on the chunk and the rows, never on ``n_threads``.
        Returns ``(params, G)`` without score weights (``G`` the ridge-free
        Gram of every candidate), else ``(params, sse)``.
        """
        cols, pos, plan = self._kernel_plan(combos)
        if plan is not None:
            return self._term_gram_fit(
                Z, y, combos, cols, pos, plan, weight, score_weights, alpha,
                n_threads,
            )
        return self._grouped_fit(
            Z, y, combos, cols, pos, weight, score_weights, alpha, n_threads
        )

    def _kernel_plan(self, combos):
        """``(cols, pos, plan)`` of a chunk: its distinct columns, each slot's
        position among them, and the :meth:`_term_plan` when the term Gram
        is the cheaper kernel (else ``None``: the grouped products)."""
        cols, pos = np.unique(combos, return_inverse=True)
        pos = pos.reshape(combos.shape)
        plan = self._term_plan(pos, len(cols))
        if plan is not None and not _term_gram_is_cheaper(
            len(plan[0]), pos, len(cols), self._moment_plan(combos.shape[1])[2]
        ):
            plan = None
        return cols, pos, plan

    def fits_in_one_chunk(self, combos):
        """Whether ``combos`` are best fitted as one chunk, on row threads.

        True when their distinct design terms are few (at most
        :data:`_MAX_TERMS`) and their term Gram is cheaper than the grouped
        products: one Gram serves every candidate, where chunks would each
        build their own. The engine then passes the whole set (a layer's
        screening pass) in one call with ``n_threads``; a function of
        ``combos`` alone, so the results do not depend on ``n_jobs``.
        """
        if not self._moments_ok(combos.shape[1]):
            return False
        plan = self._kernel_plan(combos)[2]
        return plan is not None and len(plan[0]) <= _MAX_TERMS

    def _term_plan(self, pos, n_cols):
        """Distinct design terms of a chunk, or ``None`` (a term of 3+ inputs).

        A term is coded by the chunk columns it multiplies: ``0`` the
        constant, ``1 + a`` column ``a``, ``1 + C + a * C + b`` the product
        of columns ``a <= b`` (``C = n_cols``). Returns the sorted distinct
        codes and, per candidate and design term, the index of its code.
        """
        terms = self._terms(pos.shape[1])
        if any(len(term) > 2 for term in terms):
            return None
        codes = np.empty((len(pos), len(terms)), np.intp)
        for t, term in enumerate(terms):
            if not term:
                codes[:, t] = 0
            elif len(term) == 1:
                codes[:, t] = 1 + pos[:, term[0]]
            else:
                a, b = pos[:, term[0]], pos[:, term[1]]
                codes[:, t] = 1 + n_cols + np.minimum(a, b) * n_cols + np.maximum(a, b)
        # a presence table instead of np.unique: codes are small integers
        seen = np.zeros(1 + n_cols + n_cols * n_cols, bool)
        seen[codes.ravel()] = True
        ucodes = np.flatnonzero(seen)
        rank = np.cumsum(seen) - 1
        return ucodes, rank[codes]

    def _term_gram_fit(
        self, Z, y, combos, cols, pos, plan, weight, score_weights, alpha,
        n_threads,
    ):
        """:meth:`_moment_fit` from the Gram of the chunk's distinct terms.

        Every Gram entry of a candidate is the weighted inner product of two
        of its design terms, and so every candidate's Gram (and right-hand
        side, and ``sum w t^2``) is a sub-matrix of ``M = T^T W T``, ``T``
        the ``(rows, F + 1)`` matrix of the chunk's ``F`` distinct terms and
        the target. ``M`` is one symmetric rank-k update per row block
        (:func:`_term_block_rows`; ``sqrt(w)`` folded into ``T``), summed in
        block order, so ``n_threads`` changes no bit. ``T`` is built transposed:
        a term is a contiguous row, and gathering rows is a copy where
        gathering columns of a row-major array is a slow strided walk.
        """
        ucodes, idx = plan
        n_cols = len(cols)
        n_f = len(ucodes)
        # Rows of T: [constant?, single columns..., products...] (code order).
        has_one = bool(ucodes[0] == 0)
        single = ucodes[(ucodes >= 1) & (ucodes <= n_cols)] - 1
        pa, pb = np.divmod(ucodes[ucodes > n_cols] - 1 - n_cols, n_cols)
        s0 = int(has_one)
        p0 = s0 + len(single)
        # products grouped by their first column (contiguous in code order)
        starts = np.flatnonzero(np.r_[True, pa[1:] != pa[:-1]]).tolist()
        prod_groups = [
            (p0 + a, p0 + b, pa[a], pb[a:b])
            for a, b in itertools.pairwise([*starts, len(pa)])
        ] if len(pa) else []
        ZT = np.ascontiguousarray(Z[:, cols].T)
        t_all = self._target(y)

        def block_gram(rows, sw, lo, hi, fit_set):
            U = np.take(ZT, rows, axis=1)  # C-ordered (C, rows)
            ranges = (U.min(axis=1), U.max(axis=1)) if fit_set else None
            if lo is not None:
                np.clip(U, lo[:, None], hi[:, None], out=U)
            T = np.empty((n_f + 1, len(rows)))
            if has_one:
                T[0] = 1.0
            T[s0:p0] = U[single]
            # one product per first column: gathering both factors of all
            # products at once makes two large temporaries (slower here)
            for a, b, first, others in prod_groups:
                np.multiply(U[others], U[first], out=T[a:b])
            T[n_f] = t_all[rows]
            T *= sw
            return T @ T.T, ranges

        def gram_sum(w_all, lo, hi, fit_set):
            nz = np.flatnonzero(w_all)
            sw = np.sqrt(w_all[nz])
            step = _term_block_rows(len(nz))
            blocks = [slice(a, a + step) for a in range(0, len(nz), step)]
            parts = _map_blocks(
                lambda b: block_gram(nz[b], sw[b], lo, hi, fit_set), blocks,
                n_threads,
            )
            lo_b = [r[0] for _, r in parts if r is not None]
            hi_b = [r[1] for _, r in parts if r is not None]
            M = _sum_in_order([g for g, _ in parts], n_f + 1, n_threads)
            return M, lo_b, hi_b

        M0, lo_b, hi_b = gram_sum(weight, None, None, True)
        lo = hi = None
        if self.clip_margin is not None and lo_b:
            lo, hi = np.min(lo_b, axis=0), np.max(hi_b, axis=0)
            pad = self.clip_margin * (hi - lo)
            lo, hi = lo - pad, hi + pad
        scored = (
            []
            if score_weights is None
            else [gram_sum(w_s, lo, hi, False)[0] for w_s in score_weights.T]
        )

        def solve(part):
            # a candidate's system and score are its own: blocks of fixed
            # size on threads change no bit
            sub = idx[part]
            flat = sub[:, :, None] * (n_f + 1) + sub[:, None, :]
            G0 = M0.ravel()[flat]
            coef = _ridge_solve(G0, M0[sub, n_f], alpha)
            if score_weights is None:
                return coef, G0
            sse = np.empty((len(scored), len(sub)))
            for j, M in enumerate(scored):
                quad = np.einsum("ck,ckl,cl->c", coef, M.ravel()[flat], coef)
                lin = np.einsum("ck,ck->c", coef, M[sub, n_f])
                # The quadratic form cancels to rounding error near a perfect fit.
                sse[j] = np.maximum(M[n_f, n_f] - 2 * lin + quad, 0.0)
            return coef, sse

        parts = _map_blocks(
            solve,
            [slice(a, a + _SOLVE_BLOCK) for a in range(0, len(combos), _SOLVE_BLOCK)],
            n_threads,
        )
        coef = np.concatenate([c for c, _ in parts])
        params = self._pack(coef, combos, pos, lo, hi)
        if score_weights is None:
            return params, np.concatenate([g for _, g in parts])
        return params, np.concatenate([e for _, e in parts], axis=1)

    def _grouped_fit(
        self, Z, y, combos, cols, pos, weight, score_weights, alpha, n_threads=1
    ):
        """:meth:`_moment_fit` from grouped moment products.

        Every Gram entry of a candidate is a moment ``sum_k w_k prod_s
        u_s,k^e_s`` of its inputs, and so is every right-hand side entry
        (times the target). Moments over the same slots ``S`` (positions in
        the candidate with a non-zero exponent) and the same last exponent
        are one matrix product ``(w * outer of the first slots)^T @ last``
        over the chunk's distinct columns per slot.

        The moments are sums over row blocks of :data:`_ROW_BLOCK` rows,
        added in block order; ``n_threads > 1`` computes the blocks on
        threads (the parallelism of a layer whose candidates fit in one
        chunk) without changing a bit of the result.
        """
        q = combos.shape[1]
        lo = hi = None
        expo, gram_e, groups, scalar_req = self._moment_plan(q)
        wsets = [weight] if score_weights is None else [weight, *score_weights.T]
        n_w = len(wsets)
        t = self._target(y)
        max_p = max(max(e) for e in gram_e)
        # Distinct column tuples taken by the leading slots in this chunk.
        prefix = {}
        for lead, _ in groups:
            if lead not in prefix:
                tup, inv = np.unique(pos[:, lead], axis=0, return_inverse=True)
                prefix[lead] = (tup, inv.reshape(-1))
        # Transposed (columns x rows): the gathers below take whole rows,
        # where taking columns of a row-major array is a slow strided walk.
        ZT = np.ascontiguousarray(Z[:, cols].T)

        def block_moments(wi, w_all, rows, lo, hi):
            """Moments of one row block (and its column ranges on weight set 0)."""
            U = np.take(ZT, rows, axis=1)
            ranges = (U.min(axis=1), U.max(axis=1)) if wi == 0 else None
            if wi > 0 and lo is not None:
                np.clip(U, lo[:, None], hi[:, None], out=U)
            powers = [None, U]
            for _ in range(2, max_p + 1):
                powers.append(powers[-1] * U)
            wt = {"g": w_all[rows]}
            wt["r"] = wt["g"] * t[rows]
            part = {(g, e): wt[g].sum() for g, e in scalar_req}
            gathered = {}
            for (lead, e_last), reqs in groups.items():
                tup = prefix[lead][0]
                width = len(tup)
                L = np.empty((width * len(reqs), len(rows)))
                for f, (g, lead_e) in enumerate(reqs):
                    blk = L[f * width : (f + 1) * width]
                    blk[:] = wt[g]
                    for c, a in enumerate(lead_e):
                        key = (lead, c, a)
                        if key not in gathered:
                            gathered[key] = powers[a][tup[:, c]]
                        blk *= gathered[key]
                # The right factor spans all the chunk's columns: no copy.
                prod = L @ powers[e_last].T
                for f, (g, lead_e) in enumerate(reqs):
                    part[g, lead, lead_e, e_last] = prod[f * width : (f + 1) * width]
            return part, ranges

        acc = {}
        fit_lo, fit_hi = [], []
        for wi, w_all in enumerate(wsets):
            # Only rows with a non-zero weight contribute to this weight set.
            nz = np.flatnonzero(w_all)
            if wi == 1 and self.clip_margin is not None and len(fit_lo):
                # Bounds from the fitting rows (weight set 0, never clipped).
                lo, hi = np.min(fit_lo, axis=0), np.max(fit_hi, axis=0)
                pad = self.clip_margin * (hi - lo)
                lo, hi = lo - pad, hi + pad
            blocks = [nz[a : a + _ROW_BLOCK] for a in range(0, len(nz), _ROW_BLOCK)]
            parts = _map_blocks(
                lambda rows, wi=wi, w_all=w_all, lo=lo, hi=hi: block_moments(
                    wi, w_all, rows, lo, hi
                ),
                blocks,
                n_threads,
            )
            # Blocks are fixed by the data (never by n_threads) and summed in
            # block order: the moments are bitwise the same for any n_threads.
            for part, ranges in parts:
                if ranges is not None:
                    fit_lo.append(ranges[0])
                    fit_hi.append(ranges[1])
                for key, val in part.items():
                    k_acc = (*key, wi)
                    acc[k_acc] = acc.get(k_acc, 0.0) + val

        def moment(g, e, wi):
            support = tuple(s for s in range(q) if e[s] > 0)
            if not support:
                return np.full(len(combos), acc[g, e, wi])
            lead, last = support[:-1], support[-1]
            blk = acc[g, lead, tuple(e[s] for s in lead), e[last], wi]
            return blk[prefix[lead][1], pos[:, last]]

        gram_list, gram_map = self._gram_map(q)

        def gram(wi):
            # each distinct moment once (35 for the 55 entries of q = 3)
            mom = np.empty((len(combos), len(gram_list)))
            for j, e in enumerate(gram_list):
                mom[:, j] = moment("g", e, wi)
            return mom[:, gram_map]

        def rhs(wi):
            return np.column_stack([moment("r", e, wi) for e in expo])

        G0 = gram(0)
        coef = _ridge_solve(G0, rhs(0), alpha)
        if lo is None and self.clip_margin is not None and len(fit_lo):
            lo, hi = np.min(fit_lo, axis=0), np.max(fit_hi, axis=0)
            pad = self.clip_margin * (hi - lo)
            lo, hi = lo - pad, hi + pad
        params = self._pack(coef, combos, pos, lo, hi)
        if score_weights is None:
            return params, G0
        sse = np.empty((n_w - 1, len(combos)))
        for wi in range(1, n_w):
            quad = np.einsum("ck,ckl,cl->c", coef, gram(wi), coef)
            lin = np.einsum("ck,ck->c", coef, rhs(wi))
            yy = wsets[wi] @ np.square(t)
            # The quadratic form cancels to rounding error near a perfect fit.
            sse[wi - 1] = np.maximum(yy - 2 * lin + quad, 0.0)
        return params, sse

    def describe(self, params, q):
        names = [f"u{i + 1}" for i in range(q)]
        terms = self._terms(q)
        coefs = params[: len(terms)]
        parts = []
        for coef, term in zip(coefs, terms, strict=True):
            mono = "*".join(names[i] for i in term)
            for nm in names:
                mono = mono.replace(f"{nm}*{nm}", f"{nm}^2")
            parts.append(f"{coef:+.4g}" + (f"*{mono}" if mono else ""))
        eq = " ".join(parts)
        if self.name == "tanh":
            eq = f"tanh({eq})"
        return {
            "n_params": self.n_params(q),
            "equation": eq,
            "coefficients": tuple(float(c) for c in coefs),
        }


class LinearNeuron(_Polynomial):
    """``y = a0 + sum_i a_i u_i``."""

    name = "linear"

    def _terms(self, q):
        return [(), *((i,) for i in range(q))]


class LinearCovNeuron(_Polynomial):
    """``y = a0 + sum_i a_i u_i + sum_{i<j} a_ij u_i u_j`` (linear + covariance)."""

    name = "linear_cov"

    def _terms(self, q):
        return [(), *((i,) for i in range(q)), *combinations(range(q), 2)]


class QuadraticNeuron(_Polynomial):
    """Ivakhnenko's polynomial: bias, linear, squares and cross products."""

    name = "quadratic"

    def _terms(self, q):
        return [
            (),
            *((i,) for i in range(q)),
            *((i, i) for i in range(q)),
            *combinations(range(q), 2),
        ]


class TanhNeuron(_Polynomial):
    """``y = tanh(a0 + sum_i a_i u_i)``, least squares on ``atanh(y)``.

    The target must lie inside ``(-1, 1)`` (the estimator scales it to
    ``output_range``). Leave-one-out residuals in the activation space are
    not those of the output, so ``press`` is not offered, and the selection
    error is computed on the simulated output (design path).
    """

    name = "tanh"
    supports_press = False

    def _terms(self, q):
        return [(), *((i,) for i in range(q))]

    def _moments_ok(self, q):
        return False

    def _target(self, y):
        return np.arctanh(np.clip(y, -_TANH_CLIP, _TANH_CLIP))

    def _link(self, eta):
        return np.tanh(eta)

    def loo_residuals(self, Z, y, combos, weight, segments, alpha):
        return NeuronKind.loo_residuals(self, Z, y, combos, weight, segments, alpha)

    def fit_press(self, Z, y, combos, weight, segments, alpha):
        return NeuronKind.fit_press(self, Z, y, combos, weight, segments, alpha)


#: Static kinds by name (the ``neuron`` parameter of GMDHRegressor), as
#: registered in :mod:`gmdh_sklearn._neurons` (they take no parameter).
STATIC_KINDS = {
    cls.name: register_kind(cls.name, cls, dynamic=False)
    for cls in (LinearNeuron, LinearCovNeuron, QuadraticNeuron, TanhNeuron)
}
