"""Pieces every dynamic kind shares: sequences, poles, the NARX step.

The filter kinds (:mod:`~gmdh_sklearn._neurons.filters`), the NARX kinds
(:mod:`~gmdh_sklearn._neurons.narx`) and their increment and rational forms
import from here and from :mod:`~gmdh_sklearn._neurons.base` only, never from
one another's modules except to subclass ``NARXKind``: the segment helpers
(at rest at each sequence's first sample), the target's inverse activation,
the summary and pole helpers, and the compiled NARX step with the trap probe
that the NARX and output-feedback kinds run on their free runs.
"""

import numpy as np
from numba import njit

#: Bound on |atanh(y)| for targets that touch +-1 (never reached with the
#: estimator's ``output_range``; guards direct kernel users).
_T_MAX = 5.0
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


# ---------------------------------------------------------------------------
# the NARX step and the trap probe (NARX and output-feedback kinds)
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
def _narx_rest(C, k, c, y_terms, hist, lin, lo, hi):
    """Rest state of candidate ``c`` for the inputs held at row ``k``: its
    output iterated to a fixed point (at most 2000 steps); ``hist`` is left
    filled with it. The start of every NARX free run, batch or online."""
    y0 = 0.0
    for _ in range(2000):
        hist[:] = y0
        y1 = _narx_step(C, k, c, y_terms, hist, lin, lo, hi)
        done = abs(y1 - y0) < 1e-12
        y0 = y1
        if done:
            break
    hist[:] = y0
    return y0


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
