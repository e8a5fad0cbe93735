"""Rational NARX neuron: a polynomial NARX numerator over a positive denominator.

A polynomial NARX neuron (:class:`~gmdh_sklearn._neurons.narx.NARXKind`)
cannot represent a plant whose feedback is a *ratio*, such as example 2 of
Narendra & Parthasarathy [1]_, ``y(k+1) = y(k) y(k-1) (y(k) + 2.5) /
(1 + y(k)^2 + y(k-1)^2) + u(k)``: a polynomial fitted to it on the data
extrapolates badly in the free run. The rational neuron is ::

    y(k) = clip( N(phi(k)) / (1 + D(y(k-1), .., y(k-nd))) )

with ``N`` the NARX polynomial of ``phi = [u_1(k..k-nd), .., u_q(k..k-nd),
y(k-1..k-nd)]`` (the monomials of ``NARXKind``, up to ``degree``, plus a
bias) and a separable quadratic denominator ::

    D = sum_j c_j y(k-j)^2 + e_j y(k-j),    c_j >= 0.

Each term is a shifted square ``c_j (y(k-j) - m_j)^2`` up to a constant that
the normalisation of the denominator absorbs; the estimator scales the target
affinely to ``output_range``, which turns the plant's ``1 + y^2`` into exactly
such a term, hence the linear parts. The fed-back outputs are clipped to
``bounds``, so the smallest value of ``1 + D`` over the box is exact (the sum
of the terms' minima on ``[lo, hi]``): a neuron whose minimum is below
``_DEN_MARGIN`` is not admissible, and every admissible free run is free of
poles, whatever its inputs.

Estimation is linear least squares in the linearised form of Billings & Zhu
[2]_: ``y (1 + D) = N`` is ``y = N - sum_j c_j y z_j^2 - sum_j e_j y z_j``
with the *measured* ``y`` and past outputs ``z_j = y(k-j)``. The extra
regressors read only the measured target, so they are shared by every
candidate of a layer and enter the candidates' normal equations as extra
columns of the same Gram matrix. ``c_j >= 0`` is enforced by an active set:
a term whose ``c_j`` comes out negative is dropped (with its ``e_j``) and the
rest refitted, until every ``c_j`` is non-negative. Per candidate the plain
polynomial (no denominator) and the rational fit are both simulated, and
(as for ``narx_auto``) the one of lower free-run error on the fitted rows is
kept, so the rational neuron never loses to the polynomial on the training
part; the trap probe and the degree choice of ``NARXKind`` apply unchanged.

Under output noise the linearised fit is biased (the noisy ``y`` multiplies
the denominator regressors, so they correlate with the equation error; on
Narendra-Parthasarathy example 2 with noise 0.05 it leaves free-run R² 0.982
below the 0.999 ceiling). ``refinement="oe"`` of the estimator removes it:
:meth:`RationalNARXKind.refine` minimises the free-run error of each kept
rational neuron, the Jacobian by forward sensitivity through the recursion
(:func:`_rational_sensitivity`, one compiled pass per iteration), and the
estimator keeps the refined network only where it lowers the selection
criterion.

References
----------
.. [1] K. S. Narendra and K. Parthasarathy, "Identification and control of
   dynamical systems using neural networks", IEEE Trans. Neural Networks
   1(1), 4-27, 1990.
.. [2] S. A. Billings and Q. M. Zhu, "Rational model identification using an
   extended least-squares algorithm", Int. J. Control 54(3), 529-546, 1991.
"""

import numpy as np
from numba import njit
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from .._segments import bounds_to_ids, lag_matrix
from .base import register_kind, ridge_solve
from .kernels import (
    _LINEARISATION_GRID,
    _fmt,
    _pole_info,
    _worst_grid_roots,
    segment_starts,
    valid_rows,
)
from .narx import (
    NARXKind,
    _degree_penalty,
    _input_monomials,
    _narx_degrees,
)

#: Smallest admissible ``1 + D`` over the box of fed-back outputs: bounds the
#: gain the denominator may add (1 / margin) and keeps the free run pole-free.
_DEN_MARGIN = 0.05
#: Iterations of one output-error refinement (each one free run with its
#: forward sensitivities, :func:`_rational_sensitivity`).
_OE_ITERATIONS = 20
#: Largest number of free parameters an output-error refinement takes on: a
#: one-input neuron of degree 3 has 60 to 130, a two-input one hundreds, whose
#: search would cost more than the whole fit for a marginal gain.
_OE_MAX_FREE = 150
#: Largest output sensitivity |dy / dtheta| of a searched run (outputs and
#: scaled inputs are O(1): beyond it the run is unstable in its parameters).
_OE_MAX_GRADIENT = 1e6


# ---------------------------------------------------------------------------
# compiled free run
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _rational_step(C, k, c, y_terms, hist, den, n_d, lo, hi):
    """One output ``N / (1 + D)`` of candidate ``c`` at row ``k``, clipped.

    ``C[k, c, g]`` is the input polynomial multiplying the output monomial
    ``g`` (as in ``_narx_step``); ``den[c]`` is ``[c_1..c_nd, e_1..e_nd]``.
    """
    n_y, width = y_terms.shape
    acc = C[k, c, n_y]
    for g in range(n_y):
        prod = C[k, c, g]
        for w in range(width):
            lg = y_terms[g, w]
            if lg >= 0:
                prod *= hist[lg]
        acc += prod
    d = 1.0
    for j in range(n_d):
        d += (den[c, j] * hist[j] + den[c, n_d + j]) * hist[j]
    return min(max(acc / d, lo), hi)


@njit(cache=True, nogil=True)
def _rational_rest(C, k, c, y_terms, hist, den, n_d, lo, hi):
    """As :func:`~gmdh_sklearn._neurons.kernels._narx_rest`, for the rational
    step."""
    y0 = 0.0
    for _ in range(2000):
        hist[:] = y0
        y1 = _rational_step(C, k, c, y_terms, hist, den, n_d, lo, hi)
        done = abs(y1 - y0) < 1e-12
        y0 = y1
        if done:
            break
    hist[:] = y0
    return y0


@njit(cache=True, nogil=True)
def _rational_loop(C, y_terms, seg, n_d, den, lo, hi):
    """Free run of every candidate, as ``_narx_loop`` with a denominator.

    Each segment starts at rest: the recursion is iterated on the held first
    input until it settles, then run over the segment; (n_cand, n).
    """
    n, n_cand, _ = C.shape
    out = np.empty((n_cand, n))
    hist = np.zeros(max(n_d, 1))
    for c in range(n_cand):
        for s in range(seg.shape[0] - 1):
            a, b = seg[s], seg[s + 1]
            if b <= a:
                continue
            _rational_rest(C, a, c, y_terms, hist, den, n_d, lo, hi)
            for k in range(a, b):
                if k > a and n_d:
                    for j in range(n_d - 1, 0, -1):
                        hist[j] = hist[j - 1]
                    hist[0] = out[c, k - 1]
                out[c, k] = _rational_step(C, k, c, y_terms, hist, den, n_d, lo, hi)
    return out


@njit(cache=True, nogil=True)
def _rational_forgets(C, y_terms, seg, n_d, den, lo, hi, warm, rows, window, tol):
    """Whether each candidate forgets a start at either bound (the trap probe
    of ``_narx_forgets`` for the rational recursion)."""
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
                    yk = _rational_step(C, k, c, y_terms, hist, den, n_d, lo, hi)
                if not abs(yk - warm[c, r + window - 1]) <= tol:
                    ok[c] = False
                    break
            if not ok[c]:
                break
    return ok


@njit(cache=True, nogil=True)
def _input_part_one(Du, u_pos, y_pos, coef, n_groups):
    """``C[k, 0, g] = sum_{t: y_pos[t] = g} coef[t] Du[k, u_pos[t]]`` for one
    neuron: the input part of ``NARXKind._input_part`` without its GEMM
    (a narrow product that BLAS threads only slow down, called once per
    step of the output-error search)."""
    n = Du.shape[0]
    C = np.zeros((n, 1, n_groups))
    for k in range(n):
        for t in range(coef.shape[0]):
            if coef[t] != 0.0:
                C[k, 0, y_pos[t]] += coef[t] * Du[k, u_pos[t]]
    return C


@njit(cache=True, nogil=True)
def _sensitivity_step(Du, k, u_pos, y_pos, y_terms, num, den, on, n_d, lo, hi,
                      hist, hS, grad):
    """One output of the rational free run and its gradient ``grad``.

    ``grad`` is d y(k) / d [numerator coefficients | c_on | e_on] given the
    gradients ``hS[j]`` of the fed-back outputs ``hist[j] = y(k-1-j)``
    (forward sensitivity: the direct derivative plus the chain through the
    fed-back outputs); zero where the output is clipped. Returns y(k).
    """
    n_y, width = y_terms.shape
    P = num.shape[0]
    Cg = np.zeros(n_y + 1)
    for t in range(P):
        Cg[y_pos[t]] += num[t] * Du[k, u_pos[t]]
    m = np.ones(n_y + 1)
    dm = np.zeros((n_y + 1, max(n_d, 1)))
    for g in range(n_y):
        prod = 1.0
        for w in range(width):
            if y_terms[g, w] >= 0:
                prod *= hist[y_terms[g, w]]
        m[g] = prod
        # product rule over the factors of the monomial
        for w in range(width):
            lg = y_terms[g, w]
            if lg < 0:
                continue
            other = 1.0
            for v in range(width):
                if v != w and y_terms[g, v] >= 0:
                    other *= hist[y_terms[g, v]]
            dm[g, lg] += other
    N = 0.0
    for g in range(n_y + 1):
        N += Cg[g] * m[g]
    d = 1.0
    for j in range(n_d):
        d += (den[j] * hist[j] + den[n_d + j]) * hist[j]
    v = N / d
    grad[:] = 0.0
    if not lo < v < hi:
        return min(max(v, lo), hi)
    for t in range(P):
        grad[t] = Du[k, u_pos[t]] * m[y_pos[t]] / d
    for i in range(on.shape[0]):
        j = on[i]
        grad[P + i] = -v * hist[j] ** 2 / d
        grad[P + on.shape[0] + i] = -v * hist[j] / d
    for j in range(n_d):
        dN = 0.0
        for g in range(n_y):
            dN += Cg[g] * dm[g, j]
        dv = (dN - v * (2 * den[j] * hist[j] + den[n_d + j])) / d
        for f in range(grad.shape[0]):
            grad[f] += dv * hS[j, f]
    return v


@njit(cache=True, nogil=True)
def _rational_sensitivity(Du, u_pos, y_pos, y_terms, num, den, on, seg, n_d, lo, hi):
    """Free run of one rational neuron and its Jacobian, (n,) and (n, n_free).

    The run of :func:`_rational_loop` (at rest at each segment start: the
    rest state and its gradient are iterated together on the held first
    input) with the gradient of every output by forward sensitivity, for
    the output-error search: one pass instead of a run per parameter.
    """
    n = Du.shape[0]
    n_free = num.shape[0] + 2 * on.shape[0]
    out = np.empty(n)
    J = np.zeros((n, n_free))
    hist = np.zeros(max(n_d, 1))
    hS = np.zeros((max(n_d, 1), n_free))
    grad = np.empty(n_free)
    for s in range(seg.shape[0] - 1):
        a, b = seg[s], seg[s + 1]
        if b <= a:
            continue
        y0 = 0.0
        g0 = np.zeros(n_free)
        for _ in range(2000):
            hist[:] = y0
            for j in range(max(n_d, 1)):
                hS[j] = g0
            y1 = _sensitivity_step(Du, a, u_pos, y_pos, y_terms, num, den, on, n_d,
                                   lo, hi, hist, hS, grad)
            done = abs(y1 - y0) < 1e-12
            y0 = y1
            g0[:] = grad
            if done:
                break
        hist[:] = y0
        for j in range(max(n_d, 1)):
            hS[j] = g0
        for k in range(a, b):
            if k > a and n_d:
                for j in range(n_d - 1, 0, -1):
                    hist[j] = hist[j - 1]
                    hS[j] = hS[j - 1]
                hist[0] = out[k - 1]
                hS[0] = J[k - 1]
            out[k] = _sensitivity_step(Du, k, u_pos, y_pos, y_terms, num, den, on,
                                       n_d, lo, hi, hist, hS, grad)
            J[k] = grad
    return out, J


# ---------------------------------------------------------------------------
# denominator helpers
# ---------------------------------------------------------------------------
def denominator_minimum(den, lo, hi):
    """Smallest ``1 + sum_j c_j z_j^2 + e_j z_j`` over ``z`` in ``[lo, hi]^nd``.

    Parameters
    ----------
    den : ndarray of shape (n_candidates, 2 * n_d)
        ``[c_1..c_nd, e_1..e_nd]`` per candidate.
    lo, hi : float
        The box of the (clipped) fed-back outputs.

    Returns
    -------
    minimum : ndarray of shape (n_candidates,)
        Exact: the terms are separable, each minimised on its own interval
        (at the vertex ``-e / 2c`` clipped to it, or at an end).
    """
    den = np.atleast_2d(np.asarray(den, dtype=float))
    n_d = den.shape[1] // 2
    c, e = den[:, :n_d], den[:, n_d:]

    def term(z):
        return (c * z + e) * z

    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(c > 0, np.clip(-e / (2 * c), lo, hi), lo)
    lows = np.minimum(np.minimum(term(lo), term(hi)), term(vertex))
    return 1.0 + lows.sum(axis=1)


def _fit_denominator(G, num_idx, n_num, n_d, alpha):
    """Least squares of the linearised rational model with every ``c_j >= 0``.

    ``G`` is the Gram of ``[numerator design | -y z^2 | -y z | y]``; the
    numerator reads the columns ``num_idx``. A term whose ``c_j`` comes out
    negative is dropped with its ``e_j`` and the others refitted (an active
    set: ``c_j`` only leaves it, so at most ``n_d`` refits). Returns the
    coefficients over the ``n_num + 2 n_d`` columns, zeros where dropped.
    """
    t = n_num + 2 * n_d
    active = np.ones(n_d, dtype=bool)
    theta = np.zeros(t)
    while True:
        on = np.flatnonzero(active)
        idx = np.concatenate([num_idx, n_num + on, n_num + n_d + on])
        sol = ridge_solve(G[np.ix_(idx, idx)][None], G[t, idx][None], alpha)[0]
        c = sol[num_idx.size : num_idx.size + on.size]
        bad = ~(c >= 0)
        if not bad.any():
            break
        active[on[bad]] = False
    theta[idx] = sol
    return theta


# ---------------------------------------------------------------------------
# the kind
# ---------------------------------------------------------------------------
class RationalNARXKind(NARXKind):
    """Rational NARX neuron: ``clip(N(phi) / (1 + D(y(k-1..k-nd))))``.

    ``N`` is the polynomial of :class:`~gmdh_sklearn._neurons.narx.NARXKind`
    (every monomial up to ``degree`` of the lagged inputs and fed-back outputs,
    plus a bias; the output is clipped to ``bounds`` as for its linear unit),
    ``D = sum_j c_j y(k-j)^2 + e_j y(k-j)`` with ``c_j >= 0`` and ``1 + D >=
    _DEN_MARGIN`` on the box of fed-back outputs (see the module docstring for
    the estimation). Per candidate, the plain polynomial (``D = 0``) and the
    rational model are simulated and the one of lower free-run error on the
    fitted rows is kept; with ``min_degree < degree`` every degree is tried
    too, as in ``NARXKind``. Parameters per neuron of ``q`` inputs: the
    ``NARXKind`` count plus ``2 n_d``; each row of ``params`` is ``[N
    coefficients (bias last) | c_1..c_nd | e_1..e_nd | 1.0 | input minima |
    input maxima]`` (the ``1.0`` is ``NARXKind``'s linear-unit flag; the
    simulation clips each input to its fitted range, as ``NARXKind`` does).

    Examples
    --------
    >>> from gmdh_sklearn._neurons.rational import RationalNARXKind
    >>> RationalNARXKind(n_d=1, degree=2).n_params(2)
    23
    """

    name = "narx_rational"
    #: output-error refinement of the kept network (:meth:`refine`)
    refinements = ("none", "oe")
    default_refinement = "none"

    def __init__(self, n_d=1, degree=2, bounds=(-1.0, 1.0), min_degree=None):
        super().__init__(
            n_d, degree=degree, activation="linear", bounds=bounds,
            min_degree=min_degree,
        )

    def __repr__(self):
        return (
            f"RationalNARXKind(n_d={self.n_d}, degree={self.degree}, "
            f"bounds={self.bounds}, min_degree={self.min_degree})"
        )

    def __hash__(self):
        return hash(("narx_rational", *self._key()))

    def n_numerator(self, q):
        """Coefficients of the numerator polynomial (its bias included)."""
        return self.n_terms(q) + 1

    def n_params(self, q):
        return self.n_numerator(q) + 2 * self.n_d

    # -- free run ----------------------------------------------------------
    def _den_ok(self, coef, q):
        """Finite coefficients and ``1 + D >= _DEN_MARGIN`` on the box."""
        coef = np.atleast_2d(coef)
        ok = np.all(np.isfinite(coef), axis=1)
        if self.n_d:
            den = np.where(ok[:, None], coef[:, self.n_numerator(q) :], 0.0)
            ok &= denominator_minimum(den, *self.bounds) >= _DEN_MARGIN
        return ok

    def _run(self, C, coef, linear, q, segments):
        """Free run driven by the input part ``C`` -> (k, n); ``coef`` holds
        the whole rows (numerator, then denominator); NaN for a neuron with
        non-finite coefficients or a denominator that may vanish. ``linear``
        is ignored (the output is always the clipped ratio)."""
        y_terms = self._split(q)[1]
        ok = self._den_ok(coef, q)
        den = np.where(ok[:, None], coef[:, self.n_numerator(q) :], 0.0)
        out = _rational_loop(
            C, y_terms, np.asarray(segments, dtype=np.int64), self.n_d,
            np.ascontiguousarray(den), *self.bounds,
        )
        out[~ok] = np.nan
        return out

    def _forgets(self, C, out, coef, q, segments):
        """Whether each run forgets a start at either bound; ``coef`` as in
        :meth:`_run` (``NARXKind._forgets`` takes the activation flags)."""
        den = np.ascontiguousarray(coef[:, self.n_numerator(q) :])
        return _rational_forgets(
            C, self._split(q)[1], np.asarray(segments, dtype=np.int64), self.n_d,
            den, *self.bounds, out, *self._probe(C.shape[0]),
        )

    def _simulate(self, U, starts, coef, linear, q, segments):
        C = self._input_part(U, starts, coef[:, : self.n_numerator(q)], q)
        return self._run(C, coef, linear, q, segments)

    # -- fit ---------------------------------------------------------------
    # NARXKind._fit_simulate with the denominator columns appended to every
    # candidate's design and two options (polynomial, rational) per degree
    def _targets(self, f):
        """The linearised denominator's regressors ``-y z^2, -y z`` and the
        target ``y``, weighted: they read only the measured output, so they
        are shared by every candidate and ride along as the "targets" of the
        weighted design."""
        Yp = lag_matrix(f.y, self.n_d, groups=bounds_to_ids(f.segments))
        Yp = Yp[f.fit_rows, 1:]
        yf = f.y[f.fit_rows, None]
        return np.column_stack([-yf * Yp**2, -yf * Yp, yf]) * f.sw[:, None]

    def _options(self, f):
        # options, degree-major: (block, rational?) — without feedback there
        # is no denominator, and the rational option is the polynomial
        kinds = (False, True) if self.n_d else (False,)
        f.options = [(b, r) for b in range(len(f.blocks)) for r in kinds]
        f.penalty = _degree_penalty([b for b, _ in f.options], len(f.blocks))
        f.k = len(f.options)
        f.width = f.P + 2 * self.n_d + 1

    def _solve_options(self, f, G, U, alpha):
        P, K = f.P, f.P + 2 * self.n_d
        theta = np.zeros((f.k, K))
        for o, (b, rational) in enumerate(f.options):
            idx = f.blocks[b]
            if rational:
                theta[o] = _fit_denominator(G, idx, P, self.n_d, alpha)
            else:
                theta[o, idx] = ridge_solve(
                    G[np.ix_(idx, idx)][None], G[K, idx][None], alpha
                )[0]
        C = self._input_sim(f, U, theta[:, :P])
        runs = self._run(C, theta, None, f.q, f.sim_seg)

        def probe(j):
            one = slice(j, j + 1)
            return self._forgets(C[:, one], runs[one], theta[one], f.q, f.sim_seg)[0]

        return np.column_stack([theta, np.ones(f.k)]), runs, probe

    def _score(self, f, out, trapped, score_weights):
        scores = super()._score(f, out, trapped, score_weights)
        if scores is not None:
            # a denominator that may vanish (NaN output) is not admissible
            scores[~np.isfinite(scores)] = np.inf
        return scores

    # -- output-error refinement -------------------------------------------
    def refine(self, Z, y, combo, params, weight, segments, max_nfev=None):
        """Output-error refinement of one neuron, started from ``params``.

        Minimises the weighted squared free-run error on the fitted rows
        (:func:`scipy.optimize.least_squares`, trust-region reflective with
        ``c_j >= 0`` as bounds, the Jacobian by forward sensitivity) over the
        numerator and the denominator terms in use; a neuron kept as a
        polynomial, or of more than ``_OE_MAX_FREE`` such parameters, is
        returned unchanged. It removes the bias of the linearised fit
        under output noise: the noisy measured ``y`` multiplies the
        denominator regressors ``-y z_j^2``, so they correlate with the
        equation error. A step whose denominator may vanish on the box is
        scored as the worst bounded output; the search stops after
        ``max_nfev`` iterations (default ``_OE_ITERATIONS``). The result is
        returned only when it lowers the weighted free-run error and its free
        run is not trapped at a bound (the probe of the fit); otherwise
        ``params`` comes back unchanged.

        Returns
        -------
        params : ndarray of shape (n_columns,)
        improved : bool
        """
        Z = np.asarray(Z, dtype=float)
        y = np.asarray(y, dtype=float)
        combo = np.asarray(combo, dtype=np.intp)
        params = np.asarray(params, dtype=float).ravel().copy()
        q = combo.size
        K, P = self.n_params(q), self.n_numerator(q)
        n = Z.shape[0]
        w = np.asarray(weight, dtype=float) * valid_rows(n, segments, self.max_lag)
        rows = np.flatnonzero(w > 0)
        sw = np.sqrt(w[rows])
        theta0 = params[:K]
        if rows.size <= K or not self._den_ok(theta0[None], q)[0]:
            return params, False
        U = Z[:, combo]
        if params.size == K + 1 + 2 * q:
            U = np.clip(U, params[K + 1 : K + 1 + q], params[K + 1 + q :])
        starts = segment_starts(n, segments)
        u_chain, y_terms, u_pos, y_pos = self._split(q)
        n_groups = y_terms.shape[0] + 1
        Du = _input_monomials(np.ascontiguousarray(U), starts, self.n_d, *u_chain)
        # free: the whole numerator and the denominator terms in use; a
        # neuron kept as a polynomial has no linearisation bias to remove
        # (and the polynomial NARX kinds take no OE either)
        on = np.flatnonzero(theta0[P : P + self.n_d] > 0)
        free = np.concatenate(
            [np.arange(P), P + on, P + self.n_d + on]
        ).astype(np.intp)
        if not on.size or free.size > _OE_MAX_FREE:
            return params, False
        if max_nfev is None:
            max_nfev = _OE_ITERATIONS
        lower = np.full(free.size, -np.inf)
        lower[P : P + on.size] = 0.0
        worst = (self.bounds[1] - self.bounds[0]) * sw
        seg = np.asarray(segments, dtype=np.int64)
        on64 = on.astype(np.int64)

        def full(x):
            theta = theta0.copy()
            theta[free] = x
            return theta[None]

        def simulate(theta):
            C = _input_part_one(Du, u_pos, y_pos, theta[0, :P], n_groups)
            return C, self._run(C, theta, None, q, segments)

        last = {}

        def run(x):
            # resid and jac of one point share one sensitivity pass
            if last.get("x") is None or not np.array_equal(last["x"], x):
                theta = full(x)
                ok = bool(self._den_ok(theta, q)[0])
                out = J = None
                if ok:
                    out, J = _rational_sensitivity(
                        Du, u_pos, y_pos, y_terms, theta[0, :P], theta[0, P:],
                        on64, seg, self.n_d, *self.bounds,
                    )
                    # sensitivities that grow without bound (a free run
                    # unstable in its parameters) score as the worst run
                    ok = bool(np.abs(J[rows]).max(initial=0.0) < _OE_MAX_GRADIENT)
                last.update(x=x.copy(), ok=ok, out=out, J=J)
            return last

        def resid(x):
            r = run(x)
            return sw * (r["out"][rows] - y[rows]) if r["ok"] else worst

        def jac(x):
            r = run(x)
            if not r["ok"]:
                return np.zeros((rows.size, free.size))
            return sw[:, None] * r["J"][rows]

        def error(theta):
            out = simulate(theta)[1][0]
            return float(np.sum(w[rows] * (out[rows] - y[rows]) ** 2))

        x0 = np.clip(theta0[free], lower, None)
        # one neuron's search: small products, which BLAS threads on a
        # shared machine slow down by an order of magnitude
        with threadpool_limits(limits=1, user_api="blas"):
            try:
                res = least_squares(
                    resid, x0, jac=jac, method="trf", bounds=(lower, np.inf),
                    x_scale="jac", max_nfev=max_nfev,
                )
            except (ValueError, np.linalg.LinAlgError):  # a degenerate search
                return params, False
        theta = full(res.x)
        if not (self._den_ok(theta, q)[0] and error(theta) < error(theta0[None])):
            return params, False
        # the search sees only the fitted rows' error: a refined neuron that
        # can be trapped at a bound (NARXKind's probe) is not taken
        C, out = simulate(theta)
        if not self._forgets(C, out, theta, q, segments)[0]:
            return params, False
        params[:K] = theta[0]
        return params, True

    # -- stability and summaries -------------------------------------------
    def admissible(self, params):
        params = np.atleast_2d(np.asarray(params, dtype=float))
        q = self._q_of(params.shape[1])
        return self._den_ok(params[:, : self.n_params(q)], q)

    def poles(self, params):
        """Poles of the feedback linearised where every regressor is ``y*``.

        ``d(N / (1 + D)) / dy(k-j) = (N_j (1 + D) - N D_j) / (1 + D)^2`` at
        ``y*`` on the grid over ``[-0.9, 0.9]`` of ``NARXKind.poles``; the
        largest-modulus set over the grid, shape (n_candidates, n_d).
        """
        params = np.atleast_2d(np.asarray(params, dtype=float))
        q = self._q_of(params.shape[1])
        terms = self.terms(q)
        n_t, n_d = terms.shape[0], self.n_d
        n_in = q * (n_d + 1)
        g = _LINEARISATION_GRID
        deg = (terms >= 0).sum(axis=1)
        lower = g[None, :] ** np.maximum(deg - 1, 0)[:, None]
        theta, bias = params[:, :n_t], params[:, n_t]
        cs, es = params[:, n_t + 1 : n_t + 1 + n_d], params[:, n_t + 1 + n_d :][:, :n_d]
        num = theta @ (g[None, :] ** deg[:, None]) + bias[:, None]  # (c, g)
        den = 1.0 + (cs.sum(axis=1)[:, None] * g**2 + es.sum(axis=1)[:, None] * g)
        J = np.empty((params.shape[0], g.size, n_d))
        for j in range(n_d):
            cnt = np.sum(terms == n_in + j, axis=1)
            dnum = theta @ (cnt[:, None] * lower)
            dden = 2 * cs[:, j, None] * g + es[:, j, None]
            J[:, :, j] = (dnum * den - num * dden) / den**2
        return _worst_grid_roots(J)

    def describe(self, params, q):
        params = np.asarray(params, dtype=float).ravel()
        terms = self.terms(q)
        n_num = self.n_numerator(q)
        used = np.flatnonzero(params[: terms.shape[0]] != 0)
        den = params[n_num : n_num + 2 * self.n_d]
        info = {
            "n_params": self.n_params(q),
            "n_d": self.n_d,
            "degree": int((terms[used] >= 0).sum(axis=1).max(initial=0)),
            "activation": "rational" if np.any(den != 0) else "linear",
            "terms_weights": _fmt(params[: n_num - 1]),
            "bias": float(params[n_num - 1]),
            "denominator_c": _fmt(den[: self.n_d]),
            "denominator_e": _fmt(den[self.n_d :]),
            "denominator_min": float(
                denominator_minimum(den[None], *self.bounds)[0]
            ) if self.n_d else 1.0,
        }
        info.update(_pole_info(self, params))
        return info


def _rational_factory(n_d=1, degree=2, bounds=(-1.0, 1.0), refinement="none"):
    # "oe" acts on the kept network (the estimator calls refine()); the IV
    # passes of the filter kinds do not apply
    if refinement not in RationalNARXKind.refinements:
        raise ValueError(
            f"refinement={refinement!r} does not apply to NARX neurons "
            "(plain equation-error least squares, selected on their free "
            "run; narx_rational also takes 'oe'); use refinement='auto', "
            "'none' or 'oe'"
        )
    low, high = _narx_degrees(degree)
    return RationalNARXKind(n_d, degree=high, bounds=bounds, min_degree=low)


register_kind(
    "narx_rational", _rational_factory, dynamic=True,
    takes=("n_d", "degree", "bounds", "refinement"),
)
