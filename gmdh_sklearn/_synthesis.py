"""GMDH network synthesis: layer growth, external criteria, selection, pruning.

This module is the engine shared by every GMDH estimator of the package. It
is generic over neuron kinds (:class:`gmdh_sklearn._neurons.NeuronKind`):
it never looks inside a kind, it only calls ``kind.n_params``,
``kind.chunk_size``, ``kind.screen_stride``, ``kind.fit_score``,
``kind.fit_press``, ``kind.fit``, ``kind.evaluate`` and
``kind.admissible`` (and reads the ``kind.parallel_prefer`` hint) with
the array conventions documented in :mod:`gmdh_sklearn._neurons`.
Scaling, the train/selection split and multi-output are the estimator's
job; the engine sees one target in working units.

API
---
``grow_network(Z, y, kind, *, train_weight, select_mask=None, segments=None,
criterion="regularity", selection="constant", n_select=10, p=2,
max_layers=10, tol=0.0, alpha=1e-8, admix_inputs=False, selection_tol=0.1,
n_jobs=None, random_state=None, verbose=0) -> Network``
    Grow, select, stop and prune (multilayer iterative algorithm, §2 of [1]_).
``predict_network(network, kind, Z, segments=None) -> ndarray (n_samples,)``
    Output of the network's output neuron, evaluating the kept neurons
    layer by layer.
``layer_outputs(network, kind, Z, segments=None) -> list of ndarray``
    Outputs of every kept neuron, one ``(n_samples, n_neurons)`` array per
    layer (the last layer holds only the output neuron).

``Network`` (plain data, picklable)
    ``layers`` : list of :class:`Layer`, the *pruned* network, layer 1 first.
    Each ``Layer`` has ``sources`` (int array ``(n_neurons, q, 2)``: for every
    neuron input a pair ``(layer, index)``; ``layer == 0`` is column ``index``
    of the original input ``Z``, ``layer == l >= 1`` is neuron ``index`` of
    ``network.layers[l - 1]``), ``params`` (``(n_neurons, n_columns)``, rows
    as returned by ``kind.fit``: the first ``kind.n_params(q)`` columns are
    the coefficients, any further ones are the kind's own, e.g. input
    bounds) and ``criteria`` (``(n_neurons,)``, each neuron's external
    criterion). The last layer holds exactly one neuron, the output neuron.
    ``layer_criteria`` : best criterion ``Q_min(l)`` of every layer grown,
    including the final layer that failed to improve (so it may be one longer
    than ``layers``). ``history`` : one dict per grown layer (``layer,
    n_inputs, n_candidates, n_kept, best_criterion, time``). ``n_inputs``,
    ``criterion``.

Algorithm (one layer)
---------------------
1. Layer inputs: layer 1 reads the columns of ``Z``. Layer ``l > 1`` reads
   the outputs of the neurons kept in layer ``l - 1``, followed, when
   ``admix_inputs`` is true, by the columns of ``Z`` again (the generalised,
   relaxation variant of GMDH).
2. Candidates: every ``q``-combination of the ``m_l`` layer inputs with
   ``q = min(p, m_l)`` (one neuron takes all inputs when there are fewer
   than ``p``). With ``admix_inputs``, combinations made only of original
   inputs are skipped in layers ``l > 1``: they are identical to layer-1
   candidates already scored.
3. Each chunk of candidates is fitted at once by the kind (weighted least
   squares with the weight ``train_weight``) and scored by the external
   criterion ``Q`` (lower is better):

   * ``"regularity"`` (§4 of [1]_): ``Q = sum_k s_k (y_k - yhat_k)^2`` with
     ``s = select_mask`` (the selection part, weights allowed) and ``yhat``
     the output of the neuron fitted with weights ``w = train_weight``.
     For dynamic kinds ``yhat`` is the free-run simulation.
   * ``"symmetric_regularity"``: ``Q = sum_k s_k (y_k - yhat^A_k)^2 +
     sum_k w_k (y_k - yhat^B_k)^2`` where ``yhat^A`` is fitted with weights
     ``w`` and ``yhat^B`` with weights ``s``; the neuron keeps the
     parameters fitted on ``w``.
   * ``"press"``: ``Q = sum_k w_k e_(k)^2``, the exact leave-one-out
     residual ``e_(k) = e_k / (1 - h_kk)`` of the fit on ``w`` (hat matrix
     diagonal ``h``); no split, ``select_mask`` is ignored. Only for kinds
     with ``supports_press``.

   A candidate that is not ``kind.admissible`` or whose ``Q`` is not finite
   gets ``Q = inf`` and never survives selection.

   Screening: when the kind offers a cheap approximate fit
   (``kind.screen_stride(n_fitted, q) > 1``, e.g. the polynomial NARX
   neurons on long records) and a layer has more than
   ``shortlist_size(n_select) = 2 n_select + 4`` candidates, every candidate
   is first scored by ``kind.fit_score(..., row_stride=s)`` (fitted on every
   ``s``-th row) with the selection-part SSE; only the ``shortlist_size``
   best are then fitted and scored in full as above, the others get
   ``Q = inf``. Not used with ``press``.
4. Selection among admissible candidates (ties broken by candidate order):

   * ``"constant"``: the ``n_select`` candidates with the lowest ``Q``.
   * ``"optimal"`` (variable-size population): every candidate with
     ``Q <= Q_min * (1 + selection_tol)`` (``Q_min`` the layer's best),
     capped at the ``n_select`` best.
   * ``"soft"``: the layer's best neuron is always kept (elitism); each of
     the remaining ``n_select - 1`` places goes to the winner of a binary
     tournament: two distinct candidates drawn uniformly from those not yet
     kept, the lower ``Q`` wins. Draws use ``random_state``.

   Kept neurons are ordered best first.

Stopping (eqs. 5-6 of [1]_): ``Q_min(l)`` is the layer's best criterion. Layer
``l`` improves when ``Q_min(l) < Q_best - tol * |Q_best| - 1e-9 * sum(s y^2)``
where ``Q_best`` is the best ``Q_min`` so far (the last term treats criteria
within rounding error or ridge bias of an exact fit as equal; ``s`` is the
scoring weight). Growth stops at the first layer that does not improve (or has no
admissible candidate), or after ``max_layers``. The output neuron is the
best neuron of the last improving layer, and pruning keeps only the neurons
that feed it (Fig. 3 of [1]_).

Cost guard: the candidate count of a layer is known before it is built
(:func:`n_candidates`). Layer 1 holding more than :data:`MAX_CANDIDATES`
(100 000) raises a ``ValueError`` (lower ``p`` or select features); a
later layer that would exceed it is fed only by the best neurons of the
layer below that keep it within the limit, with a ``UserWarning`` naming
the fix (lower ``n_select`` or ``p``).

Parallelism: candidates are cut into chunks of ``kind.chunk_size(n, q)``
(a function of the data shape, never of ``n_jobs``); chunks go through
``joblib.Parallel`` and run with BLAS limited to one thread
(``threadpoolctl``), so the result is identical for every ``n_jobs`` and
backend (e.g. ``joblib.parallel_config("dask")``). ``kind.parallel_prefer``
(``"threads"`` or ``None`` for joblib's default, processes) is passed to
``joblib.Parallel(prefer=...)``; a backend chosen by the caller wins.
Workers return only ``(params, Q)``. A screening pass of a static kind
(``kind.dynamic`` false) gets only its row subsample (rows ``::stride``,
taken once per layer; the criteria equal ``row_stride=stride`` on all rows):
as one chunk on the kind's row threads when the kind says the layer
``fits_in_one_chunk`` (one Gram of the layer's distinct terms), else in
worker processes, two tasks per worker, or in this process when it is too
small to pay for them. Pools are opened once per network (:class:`_Pools`).
On long records the kept neurons are evaluated in :data:`_EVALUATE_PARTS`
parts (row ranges of a static kind, groups of neurons of a dynamic one),
each on the columns it reads (the outputs do not depend on the split). The
layer inputs are built in ``kind.memory_layout`` order.

Parameters are not validated here: the estimators do it once
(:class:`gmdh_sklearn._base._BaseGMDH`) and the engine trusts them.

{references_mrugalski2003}
"""

import itertools
import math
import time
import warnings
from contextlib import ExitStack
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
from joblib import Parallel, cpu_count, delayed, effective_n_jobs
from sklearn.utils import check_random_state
from threadpoolctl import ThreadpoolController

from ._docs import fill_text
from ._neurons import thread_map

__doc__ = fill_text(__doc__)

CRITERIA = ("regularity", "symmetric_regularity", "press")
SELECTIONS = ("constant", "optimal", "soft")

_MAX_CHUNK = 512
#: Kept neurons x rows from which their evaluation is split (see _evaluate).
_PARALLEL_ELEMENTS = 1 << 20
_EVALUATE_PARTS = 4
#: joblib backend of a static kind's screening pass on its row subsample
#: (see _screen).
_STATIC_SCREEN_PREFER = "processes"
#: Candidates x rows of a static screening pass below which it runs in this
#: process: worker processes cost tens of milliseconds per call, more than
#: they save on such a pass (the first layer of the 100k x 20 case, 1140
#: candidates x 2858 rows: 20 ms here, 34 ms in two workers;
#: ``tools/profile_static.py --parts``).
_SCREEN_POOL_ELEMENTS = 1 << 23
#: Candidates beyond ``2 * n_select`` that a screened layer scores in full.
_SHORTLIST_MARGIN = 4
_TOURNAMENT_SIZE = 2
#: Most candidate neurons of one layer. Layer 1 beyond it is an error (lower
#: ``p`` or select features first); a later layer is capped with a warning by
#: feeding it only the best neurons of the layer below (lower ``n_select``).
MAX_CANDIDATES = 100_000


@dataclass
class Layer:
    """Kept neurons of one layer (see the module docstring)."""

    sources: np.ndarray
    params: np.ndarray
    criteria: np.ndarray

    @property
    def n_neurons(self):
        return self.sources.shape[0]


@dataclass
class Network:
    """A pruned GMDH network as plain data (see the module docstring)."""

    layers: list
    layer_criteria: np.ndarray
    n_inputs: int
    criterion: str
    history: list = field(default_factory=list)
    #: The unpruned kept neurons of every layer up to the output layer, for
    #: a caller that revisits the choice of the output (an estimator may
    #: drop them once fitted).
    grown: list = field(default_factory=list, repr=False)

    @property
    def n_layers(self):
        return len(self.layers)

    @property
    def output_criterion(self):
        return float(self.layers[-1].criteria[0])


# --------------------------------------------------------------------------
# candidates, chunks, scoring


def candidate_combos(m, p, n_neurons=None):
    """All ``min(p, m)``-combinations of ``range(m)`` as an int array.

    With ``n_neurons`` given, inputs ``>= n_neurons`` are original features
    and combinations made only of them are dropped.
    """
    q = min(p, m)
    flat = itertools.chain.from_iterable(combinations(range(m), q))
    combos = np.fromiter(flat, dtype=np.intp, count=math.comb(m, q) * q)
    combos = combos.reshape(-1, q)
    if n_neurons is not None and n_neurons < m:
        combos = combos[combos[:, 0] < n_neurons]
    return combos


def n_candidates(n_neurons, m, p, admix_inputs):
    """Candidates of a layer fed by ``n_neurons`` neurons (and ``m`` features
    when ``admix_inputs``), as :func:`candidate_combos` would enumerate them."""
    total = n_neurons + (m if admix_inputs else 0)
    q = min(p, total)
    return math.comb(total, q) - (math.comb(m, q) if admix_inputs else 0)


def _inputs_within_limit(n_kept, m, p, admix_inputs, layer, n_select):
    """How many of the ``n_kept`` best neurons may feed layer ``layer``."""
    wanted = n_candidates(n_kept, m, p, admix_inputs)
    if wanted <= MAX_CANDIDATES:
        return n_kept
    lo, hi = 0, n_kept  # the count grows with the neurons: bisect
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if n_candidates(mid, m, p, admix_inputs) <= MAX_CANDIDATES:
            lo = mid
        else:
            hi = mid - 1
    what = (
        f"only the best {lo} of the {n_kept} neurons kept in layer {layer - 1} "
        "feed it"
        if lo
        else "growth stops here"
    )
    warnings.warn(
        f"layer {layer} would hold {wanted:,} candidate neurons (n_select="
        f"{n_select}, p={p}), more than the limit of {MAX_CANDIDATES:,}: {what}. "
        "Lower n_select or p to grow the network uncapped.",
        UserWarning,
        stacklevel=4,
    )
    return lo


def _chunks(combos, kind, n_samples):
    size = int(np.clip(kind.chunk_size(n_samples, combos.shape[1]), 1, _MAX_CHUNK))
    return [combos[i : i + size] for i in range(0, len(combos), size)]


def _evaluate(pools, kind, Z, combos, params, segments, out):
    """Write the outputs of the kept neurons into ``out``, in parallel parts.

    Each neuron's output depends on its own inputs and parameters only, so
    neither the split nor handing a part only the columns it reads changes
    them. On long records (at least :data:`_PARALLEL_ELEMENTS` neuron-rows)
    the work goes to :data:`_EVALUATE_PARTS` tasks of large GIL-free numpy
    work. A kind with ``row_threads`` (static: rows are independent) gets
    row ranges, on its threads like its fits, each writing its rows of
    ``out``; otherwise groups of neurons go through the joblib pool and
    come back (a worker process cannot write into ``out``).
    """
    long = Z.shape[0] * len(combos) >= _PARALLEL_ELEMENTS
    by_rows = not kind.dynamic and getattr(kind, "row_threads", False)
    size = Z.shape[0] if by_rows else len(combos)
    bounds = np.linspace(0, size, min(_EVALUATE_PARTS if long else 1, size) + 1)
    parts = [slice(a, b) for a, b in itertools.pairwise(bounds.round().astype(int))]
    if len(parts) == 1:
        parts = [slice(None)]
    whole = slice(None)
    if by_rows:

        def write(rows):
            out[rows] = _evaluate_part(kind, Z, combos, params, segments, rows, whole)

        workers = _row_threads(pools.n_jobs) if len(parts) > 1 else 1
        thread_map(write, parts, workers)
        return
    outs = pools.get(getattr(kind, "parallel_prefer", None))(
        delayed(_evaluate_part)(kind, Z, combos, params, segments, whole, neurons)
        for neurons in parts
    )
    for neurons, part in zip(parts, outs, strict=True):
        out[:, neurons] = part


def _evaluate_part(kind, Z, combos, params, segments, rows, neurons):
    combos, params = combos[neurons], params[neurons]
    cols, pos = np.unique(combos, return_inverse=True)
    if rows != slice(None):
        Z = Z[rows]
        segments = np.unique(np.clip(segments, rows.start, rows.stop)) - rows.start
    with _single_thread(), np.errstate(all="ignore"):
        return kind.evaluate(Z[:, cols], pos.reshape(combos.shape), params, segments)


class _LayerInputs:
    """The input arrays of the layers above the first: ``[outputs, features?]``.

    Layer ``l + 1``'s inputs are written while layer ``l``'s are read. In
    ``"F"`` order two arrays serve every layer, allocated once with room
    for ``n_out`` outputs and the features copied in once; a layer of
    ``n_prev`` outputs is the contiguous view of the last columns. A
    column range of a ``"C"`` array is not contiguous: one array per layer.
    """

    def __init__(self, n_samples, n_out, features, order):
        self._n_samples, self._n_out = n_samples, n_out
        self._features, self._order = features, order
        self._arrays, self._turn = [], 0

    def _new(self, n_out):
        n_feat = 0 if self._features is None else self._features.shape[1]
        array = np.empty((self._n_samples, n_out + n_feat), order=self._order)
        if n_feat:
            array[:, n_out:] = self._features
        return array

    def next(self, n_prev):
        """Inputs of the next layer; its first ``n_prev`` columns to be written."""
        if self._order != "F":
            return self._new(n_prev)
        if len(self._arrays) < 2:
            self._arrays.append(self._new(self._n_out))
        array = self._arrays[self._turn % len(self._arrays)]
        self._turn += 1
        return array[:, self._n_out - n_prev :]


_CONTROLLER = []


def _single_thread():
    """Limit BLAS to one thread (the controller is built once per process:
    scanning the loaded libraries costs milliseconds, limiting microseconds).
    """
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")


def _score_chunk(
    kind, Z, y, combos, weight, select, segments, alpha, criterion, stride=1,
    threads=1,
):
    """Parameters and external criterion of a chunk of candidates.

    ``stride > 1`` is the screening pass: the kind fits on every
    ``stride``-th row only and the criterion is the selection-part SSE.
    ``threads > 1`` (only for a kind with ``row_threads``) lets the kind
    spread the rows of a regularity fit over that many threads.
    """
    more = {"n_threads": threads} if threads > 1 else {}
    with _single_thread(), np.errstate(all="ignore"):
        if stride > 1:
            params, sse = kind.fit_score(
                Z, y, combos, weight, select[:, None], segments, alpha,
                row_stride=stride,
            )
            crit = sse[0]
        elif criterion == "regularity":
            params, sse = kind.fit_score(
                Z, y, combos, weight, select[:, None], segments, alpha, **more
            )
            crit = sse[0]
        elif criterion == "symmetric_regularity":
            params, sse_a = kind.fit_score(
                Z, y, combos, weight, select[:, None], segments, alpha, **more
            )
            _, sse_b = kind.fit_score(
                Z, y, combos, select, weight[:, None], segments, alpha, **more
            )
            crit = sse_a[0] + sse_b[0]
        else:  # press
            params, crit = kind.fit_press(Z, y, combos, weight, segments, alpha)
        ok = np.asarray(kind.admissible(params), dtype=bool) & np.isfinite(crit)
    return params, np.where(ok, crit, np.inf)



def _no_admissible_message(kind, params, crit):
    """Why no layer-1 candidate is admissible, counted per reason, and the fix."""
    with np.errstate(all="ignore"):
        finite = np.all(np.isfinite(params), axis=1)
        allowed = np.asarray(kind.admissible(params), dtype=bool)
    n_nan = int(np.count_nonzero(~finite))
    n_unstable = int(np.count_nonzero(finite & ~allowed))
    n_trapped = int(np.count_nonzero(finite & allowed & ~np.isfinite(crit)))
    reasons = []
    if n_nan:
        reasons.append(
            f"{n_nan} with non-finite parameters (extreme or collinear inputs: "
            "check the inputs, increase alpha)"
        )
    if n_unstable:
        reasons.append(
            f"{n_unstable} unstable (a pole on or outside the unit circle: lower "
            "n_d, or use neuron='narx_linear', whose clipped free run is bounded)"
        )
    if n_trapped:
        reasons.append(
            f"{n_trapped} whose free run is trapped at an output bound or not "
            "finite (it never rejoins the data after a start at a bound: lower "
            "degree, use neuron='narx_linear', or widen output_range)"
        )
    return (
        f"no admissible {kind.name!r} neuron in layer 1 of "
        f"{len(crit)} fitted candidates: " + "; ".join(reasons)
    )


def _full_fit(
    parallel, n_jobs, kind, Z, y, chunks, weight, select, segments, alpha, criterion
):
    """``(params, Q)`` of every chunk, in chunk order.

    A screened layer's shortlist is often one chunk, which chunk
    parallelism would run on one worker. A kind with ``row_threads`` then
    fits it in this process with the rows spread over the workers as
    threads: the kind sums its row blocks in a fixed order, so the result
    does not depend on ``n_jobs`` (cutting the shortlist into smaller
    chunks instead would change the models in the last digits).
    """
    workers = 1
    if len(chunks) == 1 and getattr(kind, "row_threads", False):
        workers = _row_threads(n_jobs)
    if workers > 1:
        return [
            _score_chunk(
                kind, Z, y, chunks[0], weight, select, segments, alpha, criterion,
                threads=workers,
            )
        ]
    return parallel(
        delayed(_score_chunk)(
            kind, Z, y, chunk, weight, select, segments, alpha, criterion
        )
        for chunk in chunks
    )


def _row_threads(n_jobs):
    """Threads for a kind's row blocks: ``n_jobs``, at most the CPU count."""
    workers = effective_n_jobs(n_jobs)
    # cpu_count() reads the cgroup files (about 0.4 ms): only when it matters
    return min(workers, cpu_count()) if workers > 1 else 1


def shortlist_size(n_select):
    """Candidates a screened layer scores in full (see the module docstring)."""
    return 2 * n_select + _SHORTLIST_MARGIN


def _score_chunks(kind, Z, y, chunks, weight, select, segments, alpha, stride):
    """Screening criteria of several chunks (one task), in chunk order."""
    return np.concatenate(
        [
            _score_chunk(
                kind, Z, y, c, weight, select, segments, alpha, "regularity", stride
            )[1]
            for c in chunks
        ]
    )


class _Pools:
    """The joblib pools of one network's growth, by backend hint.

    Each is opened on first use and kept for every layer: entering a
    ``Parallel`` context costs tens of milliseconds with worker processes
    (four small tasks: 22 ms against 10 ms in an open one,
    ``tools/profile_static.py --parts``), several times per layer
    otherwise.
    """

    def __init__(self, n_jobs, stack):
        self.n_jobs = n_jobs
        self._stack = stack
        self._open = {}

    def get(self, prefer):
        if prefer not in self._open:
            self._open[prefer] = self._stack.enter_context(
                Parallel(n_jobs=self.n_jobs, prefer=prefer)
            )
        return self._open[prefer]


def _screen(
    pools, kind, Z, y, combos, weight, select, segments, alpha, criterion,
    n_train, n_select,
):
    """Indices of the candidates to score in full, in candidate order.

    A static kind's screening fit on every ``stride``-th row is a fit on
    those rows alone (rows are independent), so the engine hands the kind
    just that subsample, taken once per layer: a few thousand rows. When
    the kind ``fits_in_one_chunk`` the whole layer (a layer over a few
    dozen inputs: one Gram of its distinct terms serves every candidate),
    it is one call on the kind's row threads. Otherwise the chunks go to
    worker processes, not threads: on so few rows the grouped kernels are
    thousands of small numpy calls that hold the GIL between them, and with
    threads ``n_jobs=2`` was slower than ``n_jobs=1``
    (``benchmarks/results/static.md``). The criteria are those of
    ``kind.fit_score(..., row_stride=stride)`` on all rows. A dynamic kind
    needs the whole record (lags, simulation) and screens it with
    ``row_stride`` and its own backend hint.
    """
    everyone = np.arange(len(combos))
    stride = kind.screen_stride(n_train, combos.shape[1])
    keep = shortlist_size(n_select)
    if stride <= 1 or criterion == "press" or len(combos) <= keep:
        return everyone
    chunks = _chunks(combos, kind, len(y))
    prefer = getattr(kind, "parallel_prefer", None)
    if not kind.dynamic:
        rows = slice(None, None, stride)
        Z, y, weight, select = Z[rows], y[rows], weight[rows], select[rows]
        segments, stride = np.array([0, len(y)], np.intp), 1
        prefer = _STATIC_SCREEN_PREFER
    if not kind.dynamic and getattr(kind, "row_threads", False) and (
        kind.fits_in_one_chunk(combos)
    ):
        # one Gram for the whole layer, its row blocks on threads
        crit = _score_chunk(
            kind, Z, y, combos, weight, select, segments, alpha, "regularity",
            threads=_row_threads(pools.n_jobs),
        )[1]
    elif not kind.dynamic and len(combos) * len(y) < _SCREEN_POOL_ELEMENTS:
        # sending the work to workers would cost more than it saves
        crit = _score_chunks(
            kind, Z, y, chunks, weight, select, segments, alpha, stride
        )
    else:
        # a few tasks per worker: the grouping never changes the criteria
        n_tasks = min(len(chunks), 2 * effective_n_jobs(pools.n_jobs))
        bounds = np.linspace(0, len(chunks), n_tasks + 1).round().astype(int)
        crit = np.concatenate(
            pools.get(prefer)(
                delayed(_score_chunks)(
                    kind, Z, y, chunks[a:b], weight, select, segments, alpha,
                    stride,
                )
                for a, b in itertools.pairwise(bounds)
            )
        )
    finite = np.flatnonzero(np.isfinite(crit))
    if finite.size == 0:
        return everyone
    best = finite[np.argsort(crit[finite], kind="stable")[:keep]]
    return np.sort(best)


def select_neurons(crit, selection, n_select, rng, selection_tol=0.1):
    """Indices of the kept candidates, best first (see module docstring)."""
    finite = np.flatnonzero(np.isfinite(crit))
    order = finite[np.argsort(crit[finite], kind="stable")]
    if selection == "constant":
        return order[:n_select]
    if selection == "optimal":
        q_min = crit[order[0]]
        within = crit[order] <= q_min + selection_tol * abs(q_min)
        return order[within][:n_select]
    # soft: elitist binary tournaments without replacement
    kept = [order[0]]
    pool = list(order[1:])  # sorted by criterion: lowest position wins
    while len(kept) < n_select and pool:
        size = min(_TOURNAMENT_SIZE, len(pool))
        drawn = rng.choice(len(pool), size=size, replace=False)
        kept.append(pool.pop(int(drawn.min())))
    kept = np.asarray(kept, dtype=np.intp)
    return kept[np.argsort(crit[kept], kind="stable")]


# --------------------------------------------------------------------------
# growth


def grow_network(
    Z,
    y,
    kind,
    *,
    train_weight,
    select_mask=None,
    segments=None,
    criterion="regularity",
    selection="constant",
    n_select=10,
    p=2,
    max_layers=10,
    tol=0.0,
    alpha=1e-8,
    admix_inputs=False,
    selection_tol=0.1,
    n_jobs=None,
    random_state=None,
    verbose=0,
):
    """Synthesise a GMDH network (see the module docstring for the algorithm).

    Parameters
    ----------
    Z : array-like of shape (n_samples, n_inputs)
        Network inputs in working units (already scaled).
    y : array-like of shape (n_samples,)
        Target in working units.
    kind : NeuronKind
    train_weight : array-like of shape (n_samples,)
        Least-squares weights (0 on the selection part and on samples left
        out; ``sample_weight`` folded in).
    select_mask : array-like of shape (n_samples,), default=None
        Boolean mask or non-negative weights of the selection part. Required
        by the regularity criteria, ignored by ``press``.
    segments : array-like of int, default=None
        Sequence boundaries passed through to the kind; ``None`` means one
        sequence ``[0, n_samples]``.
    criterion, selection, n_select, p, max_layers, tol, alpha, admix_inputs,
    selection_tol : see the module docstring.
    n_jobs : int, default=None
        Number of joblib workers over candidate chunks.
    random_state : int, RandomState or None
        Seeds the ``soft`` tournaments.
    verbose : int
        Print one line per layer when > 0.

    Returns
    -------
    network : Network

    Notes
    -----
    The parameters are taken as validated: the estimators check them once
    (``_parameter_constraints``, :class:`gmdh_sklearn._base._BaseGMDH`),
    including that ``criterion="press"`` is used only with a kind that
    ``supports_press``. What is checked here depends on the data: the
    shapes, an empty selection part, too few samples for a neuron, a layer
    without an admissible neuron.
    """
    Z = np.asarray(Z, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if Z.ndim != 2 or Z.shape[1] < 1:
        raise ValueError(f"Z must be 2-D with at least one column, got {Z.shape}")
    n, m = Z.shape
    if y.shape != (n,):
        raise ValueError(f"y must have shape ({n},), got {y.shape}")
    weight = np.asarray(train_weight, dtype=np.float64)
    if criterion == "press":
        select = np.zeros(n)
    else:
        select = np.asarray(select_mask, dtype=np.float64)
        if not np.any(select > 0):
            raise ValueError(
                "the selection part is empty: increase validation_fraction, "
                "provide more samples, or use criterion='press'"
            )
    segments = (
        np.array([0, n], dtype=np.intp)
        if segments is None
        else np.asarray(segments, dtype=np.intp)
    )
    rng = check_random_state(random_state)
    # Criteria this close are equal: an exact fit (Q ~ 0, up to rounding and
    # the ridge term's bias) must not be "improved" by noise in the digits.
    floor = 1e-9 * float((weight if criterion == "press" else select) @ y**2)
    n_train = int(np.count_nonzero(weight > 0))
    n_select = int(n_select)

    grown = []  # unpruned kept neurons of every grown layer
    layer_criteria, history = [], []
    best, best_layer = np.inf, 0
    next_inputs, n_prev = None, 0
    feature_refs = np.stack([np.zeros(m, np.intp), np.arange(m)], axis=1)
    # The kind says whether its kernels release the GIL (threads then share
    # the layer inputs instead of copying them to worker processes); a
    # joblib backend set by the caller (e.g. dask) wins over the hint.
    prefer = getattr(kind, "parallel_prefer", None)
    order = getattr(kind, "memory_layout", "C")
    Z = np.asarray(Z, order=order)
    buffers = _LayerInputs(n, n_select, Z if admix_inputs else None, order)
    with ExitStack() as stack, _single_thread():
        pools = _Pools(n_jobs, stack)
        parallel = pools.get(prefer)
        for layer in range(1, int(max_layers) + 1):
            t0 = time.perf_counter()
            if layer == 1:
                n_first = n_candidates(m, m, p, admix_inputs=False)  # the features
                if n_first > MAX_CANDIDATES:
                    raise ValueError(
                        f"layer 1 would hold {n_first:,} candidate "
                        f"neurons (every {p}-combination of {m} features), more "
                        f"than the limit of {MAX_CANDIDATES:,}; lower p, or select "
                        "fewer features first"
                    )
                refs, Zl, combos = feature_refs, Z, candidate_combos(m, p)
            else:
                refs = np.stack(
                    [np.full(n_prev, layer - 1, np.intp), np.arange(n_prev)], axis=1
                )
                if admix_inputs:
                    refs = np.concatenate([refs, feature_refs])
                Zl = next_inputs
                combos = candidate_combos(
                    len(refs), p, n_prev if admix_inputs else None
                )
            k = kind.n_params(combos.shape[1])
            if n_train < k:
                if layer == 1:
                    raise ValueError(
                        f"a {kind.name!r} neuron of {combos.shape[1]} inputs has "
                        f"{k} parameters but only {n_train} samples are used "
                        "for fitting; provide more samples, lower p, choose a "
                        "neuron with fewer parameters, or lower "
                        "validation_fraction"
                    )
                break
            cand = _screen(
                pools, kind, Zl, y, combos, weight, select, segments, alpha,
                criterion, n_train, n_select,
            )
            results = _full_fit(
                parallel, n_jobs, kind, Zl, y, _chunks(combos[cand], kind, n),
                weight, select, segments, alpha, criterion,
            )
            params_c = np.concatenate([r[0] for r in results])
            params = np.full((len(combos), params_c.shape[1]), np.nan)
            params[cand] = params_c
            crit = np.full(len(combos), np.inf)
            crit[cand] = np.concatenate([r[1] for r in results])
            if not np.any(np.isfinite(crit)):
                if layer == 1:
                    raise ValueError(
                        _no_admissible_message(kind, params[cand], crit[cand])
                    )
                break
            kept = select_neurons(crit, selection, n_select, rng, selection_tol)
            q_min = float(crit[kept[0]])
            layer_criteria.append(q_min)
            grown.append(Layer(refs[combos[kept]], params[kept], crit[kept]))
            improved = not np.isfinite(best) or q_min < best - tol * abs(best) - floor
            history.append(
                {
                    "layer": layer,
                    "n_inputs": len(refs),
                    "n_candidates": len(combos),
                    "n_kept": len(kept),
                    "best_criterion": q_min,
                    "time": time.perf_counter() - t0,
                }
            )
            if verbose:
                h = history[-1]
                print(
                    f"[GMDH] layer {layer}: {h['n_candidates']} candidates, "
                    f"{h['n_kept']} kept, best {criterion} {q_min:.6g}, "
                    f"{h['time']:.3f} s" + ("" if improved else " (no improvement)")
                )
            if not improved:
                break
            best, best_layer = q_min, layer
            if layer < max_layers:
                # the next layer's size is known before it is built: cap it
                n_prev = _inputs_within_limit(
                    len(kept), m, p, admix_inputs, layer + 1, n_select
                )
                if n_prev == 0:
                    break
                kept = kept[:n_prev]  # best first
                next_inputs = buffers.next(n_prev)
                _evaluate(
                    pools, kind, Zl, combos[kept], params[kept], segments,
                    out=next_inputs[:, :n_prev],
                )
    return Network(
        layers=_prune(grown[:best_layer]),
        layer_criteria=np.asarray(layer_criteria),
        n_inputs=m,
        criterion=criterion,
        history=history,
        grown=grown[:best_layer],
    )


def prune_network(network, n_layers):
    """The network whose output is the best neuron of layer ``n_layers``."""
    return Network(
        layers=_prune(network.grown[:n_layers]),
        layer_criteria=network.layer_criteria,
        n_inputs=network.n_inputs,
        criterion=network.criterion,
        history=network.history,
    )


def _prune(layers):
    """Keep only the neurons feeding neuron 0 of the last layer."""
    needed = [set() for _ in layers]
    needed[-1].add(0)
    for li in range(len(layers) - 1, -1, -1):
        for j in needed[li]:
            for src_layer, idx in layers[li].sources[j]:
                if src_layer >= 1:
                    needed[src_layer - 1].add(int(idx))
    pruned, maps = [], []
    for li, layer in enumerate(layers):
        keep = np.array(sorted(needed[li]), dtype=np.intp)
        maps.append({int(old): new for new, old in enumerate(keep)})
        sources = layer.sources[keep].copy()
        for pos in np.ndindex(sources.shape[:2]):
            src_layer = sources[pos][0]
            if src_layer >= 1:
                sources[pos][1] = maps[src_layer - 1][int(sources[pos][1])]
        pruned.append(Layer(sources, layer.params[keep], layer.criteria[keep]))
    return pruned


# --------------------------------------------------------------------------
# prediction


def layer_outputs(network, kind, Z, segments=None):
    """Outputs of the kept neurons, one ``(n_samples, n_neurons)`` per layer."""
    Z = np.asarray(Z, dtype=np.float64)
    if Z.ndim != 2 or Z.shape[1] != network.n_inputs:
        raise ValueError(
            f"Z must have shape (n_samples, {network.n_inputs}), got {Z.shape}"
        )
    if segments is None:
        segments = np.array([0, Z.shape[0]], dtype=np.intp)
    outputs = [Z]
    # one BLAS thread, as in the fit's evaluation: the per-neuron GEMMs are
    # small, and a second thread that the scheduler of a busy machine does
    # not run at once stalls every call (the output does not depend on it)
    with _single_thread(), np.errstate(all="ignore"):
        for layer in network.layers:
            flat = layer.sources.reshape(-1, 2)
            uniq, inv = np.unique(flat, axis=0, return_inverse=True)
            Zl = np.column_stack([outputs[a][:, b] for a, b in uniq])
            combos = inv.reshape(layer.sources.shape[:2]).astype(np.intp)
            outputs.append(kind.evaluate(Zl, combos, layer.params, segments))
    return outputs[1:]


def predict_network(network, kind, Z, segments=None):
    """Output of the network's output neuron, shape ``(n_samples,)``."""
    return layer_outputs(network, kind, Z, segments)[-1][:, 0]
