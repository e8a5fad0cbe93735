"""Batch free run of a network of compiled NARX neurons, block by block.

``predict`` of a network whose every neuron passed the simulator's fused
check (:class:`~gmdh_sklearn._simulator._CompiledNetwork`) runs here in one
compiled call instead of a GEMM per neuron and block. For a block of rows,
layer after layer, each neuron's input part is computed for all rows of the
block side by side (the lagged inputs, the monomials, then each group's
chain of fused multiply-adds in the order OpenBLAS's dgemm kernel sums a
row of a full tile, the terms whose weight is zero left out: adding their
zero products to a finite sum changes no bit), then its recursion over the
block from its state (the batch kernels' ``_narx_resume`` and its forms).

The rows are those of the compiled online simulator, row for row; against
the GEMM path they are the same bits except a record's last
``n_samples % 4`` rows, which OpenBLAS computes with another summation
order (the two agree to rounding there).
"""

import contextlib
import weakref

import numpy as np
from numba import njit

from ._simulator import (
    DynamicSimulator,
    _fma,
    _inc_resume,
    _narx_resume,
    _rational_resume,
)
from ._synthesis import predict_network

__all__ = ["BatchNetwork", "network_outputs"]

#: The batch networks of each fitted estimator, beside it (not in its
#: ``__dict__``: predict leaves the estimator as it was, and pickles
#: stay as they were), rebuilt when it is refitted.
_PLANS = weakref.WeakKeyDictionary()

#: Rows per block: long runs of the rows' loops (each row of a neuron's
#: monomials and sums is one vectorised pass), the block in the second-level
#: cache (256 rows: 10 % faster than 64 on the benchmark's networks).
_BLOCK = 256


@njit(cache=True, nogil=True)
def _resume(C, y_terms, n_d, form, lin, den, mode, lo, hi, dlo, dhi, hist, fresh):
    """The recursion of one NARX-form neuron over the rows of ``C`` from its
    state (``form`` 0: ``_narx_step``, 1: ``_rational_step``, 2: ``_inc_step``)."""
    if form == 2:
        return _inc_resume(C, y_terms, n_d, mode, lo, hi, dlo, dhi, hist, fresh)
    if form == 1:
        return _rational_resume(C, y_terms, n_d, den, lo, hi, hist, fresh)
    return _narx_resume(C, y_terms, n_d, lin, lo, hi, hist, fresh)


@njit(cache=True, nogil=True)
def _network_batch(Zs, seg, layer_end, src, q, clip, lo_in, hi_in, n_d, parent,
                   factor, n_terms, nz_t, nz_n, W, n_g, y_terms, n_y, form, lin, lo,
                   hi, den, mode, dlo, dhi, finite, out_sig):
    """The output signal ``out_sig`` of the network on every row of ``Zs``
    (scaled inputs), restarted at rest at every segment of ``seg``."""
    n, m = Zs.shape
    N = src.shape[0]
    S = np.empty((m + N, n))
    for k in range(n):
        for c in range(m):
            S[c, k] = Zs[k, c]
    L = n_d + 1
    r = np.empty((src.shape[1] * L, _BLOCK))
    d = np.empty((parent.shape[1] + 1, _BLOCK))
    acc = np.empty((W.shape[2], _BLOCK))
    C = np.zeros((_BLOCK, 1, W.shape[2]))
    hist = np.zeros((N, max(n_d, 1)))
    for s in range(seg.shape[0] - 1):
        a, b = seg[s], seg[s + 1]
        for k0 in range(a, b, _BLOCK):
            nb = min(_BLOCK, b - k0)
            i0 = 0
            for li in range(layer_end.shape[0]):
                i1 = layer_end[li]
                for i in range(i0, i1):
                    for mm in range(q[i]):
                        sig = src[i, mm]
                        lo_v, hi_v = lo_in[i, mm], hi_in[i, mm]
                        for j in range(L):
                            row = mm * L + j
                            for ii in range(nb):
                                kk = max(k0 + ii - j, a)
                                v = S[sig, kk]
                                if clip[i]:
                                    if v < lo_v:
                                        v = lo_v
                                    elif v > hi_v:
                                        v = hi_v
                                r[row, ii] = v
                    nt = n_terms[i]
                    for ii in range(nb):
                        d[nt, ii] = 1.0
                    for t in range(nt):
                        dt, dp, rf = d[t], d[parent[i, t]], r[factor[i, t]]
                        for ii in range(nb):
                            dt[ii] = dp[ii] * rf[ii]
                    ng = n_g[i]
                    for g in range(ng):
                        ag = acc[g]
                        for ii in range(nb):
                            ag[ii] = 0.0
                        for e in range(nz_n[i, g]):
                            t = nz_t[i, g, e]
                            w = W[i, t, g]
                            dt = d[t]
                            for ii in range(nb):
                                ag[ii] = _fma(dt[ii], w, ag[ii])
                    for ii in range(nb):
                        for g in range(ng):
                            C[ii, 0, g] = acc[g, ii]
                    y = _resume(C[:nb], y_terms[i, : n_y[i]], n_d, form[i], lin[i],
                                den[i : i + 1], mode[i], lo, hi, dlo[i], dhi[i],
                                hist[i], k0 == a)
                    for ii in range(nb):
                        S[m + i, k0 + ii] = y[ii] if finite[i] else np.nan
                i0 = i1
    return S[out_sig].copy()


class BatchNetwork:
    """``predict`` of one compiled network over whole records.

    Parameters
    ----------
    net : _CompiledNetwork
        The network's operands (its state is not used or changed).
    """

    def __init__(self, net):
        self.net = net
        N, max_u, max_g = net.W.shape
        nz_t = np.zeros((N, max_g, max_u), np.int64)
        nz_n = np.zeros((N, max_g), np.int64)
        for i in range(N):
            for g in range(net.n_g[i]):
                t = np.flatnonzero(net.W[i, : net.n_terms[i] + 1, g] != 0.0)
                nz_t[i, g, : t.size], nz_n[i, g] = t, t.size
        self.nz_t, self.nz_n = nz_t, nz_n

    def predict(self, Zs, segments):
        """The network's output on the scaled inputs ``Zs`` (n, n_inputs)."""
        net = self.net
        return _network_batch(
            np.ascontiguousarray(Zs, dtype=np.float64),
            np.asarray(segments, dtype=np.int64), net.layer_end, net.src, net.q,
            net.clip, net.lo_in, net.hi_in, net.n_d, net.parent, net.factor,
            net.n_terms, self.nz_t, self.nz_n, net.W, net.n_g, net.y_terms,
            net.n_y, net.form, net.lin, *net.bounds, net.den, net.mode, net.dlo,
            net.dhi, net.finite, net.out_sig,
        )


def network_outputs(est, Xs, segments):
    """``predict_network`` of every network of a fitted
    ``DynamicGMDHRegressor`` on its scaled inputs ``Xs``, (n, n_outputs);
    compiled networks run in :class:`BatchNetwork`, the others as before."""
    try:
        cached = _PLANS.get(est)
    except TypeError:  # a subclass that is not hashable: built for this call
        cached = None
    if cached is None or cached[0] is not est.networks_:
        compiled = DynamicSimulator(est)._compiled
        plans = [None if net is None else BatchNetwork(net) for net in compiled]
        cached = (est.networks_, plans)
        with contextlib.suppress(TypeError):
            _PLANS[est] = cached
    return np.column_stack([
        predict_network(net, est.kind_, Xs, segments) if plan is None
        else plan.predict(Xs, segments)
        for net, plan in zip(est.networks_, cached[1], strict=True)
    ])
