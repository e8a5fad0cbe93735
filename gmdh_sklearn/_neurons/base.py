"""Neuron kinds: the contract the synthesis engine works against.

A *neuron kind* describes a family of elementary models of ``q`` inputs: how
to estimate the parameters of many candidate neurons at once, and how to
compute their outputs. Kinds hold configuration only (filter order, output
range, ...), never data, so they pickle small and travel to joblib workers.
Every method is a pure function of its array arguments and is vectorised
over candidates: a candidate is a row of ``combos``, the indices of the layer
inputs (columns of ``Z``) it reads.

The engine (:mod:`gmdh_sklearn._synthesis`) never looks inside a kind; the
kinds live beside this module in :mod:`gmdh_sklearn._neurons` (see its
``__init__`` for which module holds which).

Conventions shared by every method
----------------------------------
Z : ndarray of shape (n_samples, m), float64
    The current layer's input signals (features, or outputs of the
    neurons kept in the previous layer, possibly admixed with features).
y : ndarray of shape (n_samples,), float64
    The target in the network's working units (already scaled by the
    estimator; a tanh kind receives it inside ``output_range``).
combos : ndarray of shape (n_candidates, q), intp
    Column indices of ``Z`` for each candidate neuron.
weight : ndarray of shape (n_samples,), float64
    Non-negative least-squares weights. Zero removes a sample from the
    estimation (the selection part, or a zero ``sample_weight``) but, for
    dynamic kinds, not from the simulation.
segments : ndarray of shape (n_segments + 1,), intp
    Boundaries of independent sequences: sequence ``s`` is the rows
    ``segments[s]:segments[s + 1]``. Dynamic kinds reset their filter state
    at each boundary; static kinds ignore it.
alpha : float
    Ridge term added to the normal equations, relative to their scale, so
    that collinear or constant inputs stay solvable: every kind solves
    ``(G + lambda I) theta = b`` with ``lambda = alpha * trace(G) / k``
    (:func:`ridge_solve`, the one ridge convention of the package).

Registry
--------
Every kind, static or dynamic, is registered under the name the estimators'
``neuron`` parameter takes (:func:`register_kind`), with the estimator
parameters it reads; :func:`make_kind` builds one and rejects a parameter
the kind does not take, so none is silently ignored. The kinds' modules
register themselves on import.
"""

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError

_THREAD_POOLS = {}
_THREAD_POOLS_LOCK = threading.Lock()
# a forked child has the pools but not their threads
os.register_at_fork(after_in_child=_THREAD_POOLS.clear)


def thread_map(func, items, n_threads):
    """``[func(x) for x in items]``, on ``n_threads`` threads when > 1.

    For kernels of large GIL-free numpy work that share their inputs. The
    thread pools live as long as the process: starting two threads for a
    call cost 0.4 ms against 0.1 ms on kept ones
    (``tools/profile_static.py --parts``), some hundred calls per fit. ``func``
    must not call this itself (a pool waiting on its own tasks).
    """
    items = list(items)
    if n_threads <= 1 or len(items) <= 1:
        return [func(x) for x in items]
    size = min(n_threads, len(items))
    with _THREAD_POOLS_LOCK:
        pool = _THREAD_POOLS.get(size)
        if pool is None:
            pool = _THREAD_POOLS[size] = ThreadPoolExecutor(
                size, thread_name_prefix="gmdh-rows"
            )
    return list(pool.map(func, items))


def ridge(G, alpha):
    """``G + lambda I`` with ``lambda = alpha * trace(G) / k + tiny``, stacked.

    ``G`` is ``(c, k, k)``. The ridge is relative to the scale of each
    candidate's normal equations; the ``tiny`` keeps an all-zero Gram (all
    weights zero on a constant column) solvable, with solution 0.
    """
    k = G.shape[-1]
    lam = alpha * np.trace(G, axis1=-2, axis2=-1) / k + np.finfo(float).tiny
    return G + lam[..., None, None] * np.eye(k)


def ridge_solve(G, b, alpha):
    """Solve the stacked ridge systems ``(G + lambda I) theta = b``; never raises.

    Parameters
    ----------
    G : ndarray of shape (c, k, k)
        Normal equations of ``c`` candidates.
    b : ndarray of shape (c, k)
    alpha : float
        Relative ridge term (see :func:`ridge`).

    Returns
    -------
    theta : ndarray of shape (c, k)
        The least-squares solution where ``G + lambda I`` is singular.
    """
    A = ridge(G, alpha)
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except LinAlgError:
        return np.einsum("cij,cj->ci", np.linalg.pinv(A), b)


@dataclass(frozen=True)
class KindSpec:
    """A registered neuron kind: how to build it and what it reads.

    Attributes
    ----------
    name : str
        The ``neuron`` value of the estimator.
    factory : callable
        ``factory(**params)`` returns the kind; it receives exactly the
        parameters named in ``takes``.
    dynamic : bool
        True for kinds of :class:`~gmdh_sklearn.DynamicGMDHRegressor`.
    takes : frozenset of str
        Estimator parameters the kind reads.
    """

    name: str
    factory: object
    dynamic: bool
    takes: frozenset


_REGISTRY = {}


def register_kind(name, factory, *, dynamic, takes=()):
    """Register a neuron kind under ``name`` (see :class:`KindSpec`)."""
    _REGISTRY[name] = KindSpec(name, factory, bool(dynamic), frozenset(takes))
    return factory


def _load_kinds():
    # the kinds' modules register themselves; importing them here keeps the
    # registry complete whichever estimator was imported first
    from . import filters, increment, narx, rational, static  # noqa: F401


def kind_names(dynamic):
    """Registered names of the static (False) or dynamic (True) kinds."""
    _load_kinds()
    return tuple(n for n, spec in _REGISTRY.items() if spec.dynamic == dynamic)


def kind_spec(name, dynamic):
    """The :class:`KindSpec` of ``name``; ValueError for an unknown name."""
    _load_kinds()
    spec = _REGISTRY.get(name)
    if spec is None or spec.dynamic != dynamic:
        raise ValueError(
            f"neuron must be one of {kind_names(dynamic)}, got {name!r}"
        )
    return spec


def make_kind(name, *, dynamic, **params):
    """Build the kind registered as ``name`` from estimator parameters.

    ``params`` maps estimator parameter names to values; ``None`` means
    "not given". A parameter given for a kind that does not take it raises a
    ``ValueError`` naming the parameters the kind takes; the others reach
    the kind's factory (``None`` values as the factory's defaults).
    """
    spec = kind_spec(name, dynamic)
    extra = sorted(
        k for k, v in params.items() if v is not None and k not in spec.takes
    )
    if extra:
        raise ValueError(
            f"neuron={name!r} does not take {', '.join(extra)}; it takes "
            f"{', '.join(sorted(spec.takes)) or 'none of them'} (leave the others "
            "at their default)"
        )
    return spec.factory(
        **{k: v for k, v in params.items() if k in spec.takes and v is not None}
    )


class NeuronKind:
    """Base class of neuron kinds (configuration only, no data).

    Subclasses implement :meth:`n_params`, :meth:`fit` and :meth:`evaluate`;
    the other methods have sensible defaults.
    """

    #: Short name used in summaries and error messages.
    name = "abstract"
    #: True when :meth:`loo_residuals` is exact, i.e. the ``press`` criterion
    #: is available for this kind.
    supports_press = False
    #: True when outputs depend on the past (rows are time steps).
    dynamic = False
    #: joblib backend hint for the engine's candidate chunks: ``"threads"``
    #: when the kernels spend their time in GIL-releasing numpy/BLAS calls
    #: (workers then share the inputs, nothing is copied), ``None`` for
    #: joblib's default (worker processes).
    parallel_prefer = None
    #: Memory order (``"C"`` or ``"F"``) of the layer inputs the engine
    #: hands the kernels; ``"F"`` for kernels that gather whole input
    #: columns, which are then contiguous copies instead of strided walks.
    memory_layout = "C"

    def n_params(self, q):
        """Number of parameters of one neuron of ``q`` inputs."""
        raise NotImplementedError

    def chunk_size(self, n_samples, q):
        """How many candidates of ``q`` inputs one chunk (one task) may hold.

        The engine cuts every layer's candidates into chunks of this size
        (never depending on ``n_jobs``, so results do not either). The
        default bounds a ``(chunk, n_samples, n_params)`` float64 design
        stack to about 16 MB.
        """
        return max(1, min(512, (1 << 21) // max(1, n_samples * self.n_params(q))))

    def screen_stride(self, n_fitted, q):
        """Row stride of a cheap screening fit; 1 (the default) for none.

        A kind whose full fit is costly returns ``s > 1`` and accepts
        ``fit_score(..., row_stride=s)``: the same fit on every ``s``-th
        fitted row, scored on every row. The engine then scores every
        candidate that way first and only a shortlist in full.
        """
        return 1

    def fit(self, Z, y, combos, weight, segments, alpha):
        """Estimate the parameters of every candidate.

        Returns
        -------
        params : ndarray of shape (n_candidates, n_columns)
            One row per candidate. The first ``n_params(q)`` columns are the
            estimated coefficients; a kind may append auxiliary values it
            needs in :meth:`evaluate` (e.g. input bounds). The engine never
            interprets them.
        """
        raise NotImplementedError

    def evaluate(self, Z, combos, params, segments):
        """Outputs of every candidate on every row of ``Z``.

        Static kinds predict row by row; dynamic kinds run a free-run
        (parallel-model) simulation from each segment start.

        Returns
        -------
        outputs : ndarray of shape (n_samples, n_candidates)
        """
        raise NotImplementedError

    def fit_score(self, Z, y, combos, weight, score_weights, segments, alpha):
        """Fit every candidate and score it by weighted squared error.

        The engine calls this for the ``regularity`` criteria. The default
        is :meth:`fit` then :meth:`evaluate`; a kind overrides it only to
        share work between the two (e.g. build the design once).

        Parameters
        ----------
        score_weights : ndarray of shape (n_samples, n_scores)
            Each column weights the squared error ``(y - output)**2`` of one
            score (e.g. the selection part).

        Returns
        -------
        params : ndarray of shape (n_candidates, n_columns), as :meth:`fit`
        sse : ndarray of shape (n_scores, n_candidates)
            ``sse[s, c] = sum_k score_weights[k, s] * (y[k] - out[k, c])**2``;
            non-finite outputs give a non-finite score.
        """
        params = self.fit(Z, y, combos, weight, segments, alpha)
        out = self.evaluate(Z, combos, params, segments)
        return params, score_weights.T @ np.square(out - y[:, None])

    def fit_press(self, Z, y, combos, weight, segments, alpha):
        """Fit every candidate and score it by its PRESS statistic.

        The engine calls this for the ``press`` criterion. The default is
        :meth:`fit` then :meth:`loo_residuals`; a kind overrides it to avoid
        materialising the ``(n_samples, n_candidates)`` residuals.

        Returns
        -------
        params : ndarray of shape (n_candidates, n_columns), as :meth:`fit`
        press : ndarray of shape (n_candidates,)
            ``press[c] = sum_k weight[k] * loo[k, c]**2``.
        """
        params = self.fit(Z, y, combos, weight, segments, alpha)
        loo = self.loo_residuals(Z, y, combos, weight, segments, alpha)
        return params, weight @ np.square(loo)

    #: Estimator-level refinements this kind supports (``"auto"`` resolves
    #: to :attr:`default_refinement`); see ``DynamicGMDHRegressor``.
    refinements = ("none",)
    default_refinement = "none"
    #: Output maps of the estimator this kind supports (``"auto"``: the first).
    output_maps = ("none",)
    #: How the estimator finds the washout: ``"poles"`` (the settling of each
    #: layer's slowest pole, :meth:`settling_steps`) or ``"empirical"`` (the
    #: steps a restart at rest needs to join the warm free run).
    washout_rule = "poles"

    def settling_steps(self, params, decay):
        """Steps until the slowest mode of the neurons ``params`` has decayed
        to ``decay``, plus the input lags (``washout_rule="poles"``); None
        when the poles give no settling time (the washout is then measured
        on the trajectory)."""
        return 0

    def refine(self, Z, y, combo, params, weight, segments):
        """Output-error refinement of one neuron (``"oe"`` in
        :attr:`refinements`); returns ``(params, improved)``."""
        raise NotImplementedError(f"neuron kind {self.name!r} has no refinement")

    def admissible(self, params):
        """Boolean mask of candidates allowed to survive selection.

        The default admits every candidate with finite parameters; dynamic
        kinds also reject neurons whose filter is not strictly stable.
        """
        return np.all(np.isfinite(params), axis=1)

    def loo_residuals(self, Z, y, combos, weight, segments, alpha):
        """Exact leave-one-out residuals (for the ``press`` criterion).

        Returns
        -------
        residuals : ndarray of shape (n_samples, n_candidates)
        """
        raise NotImplementedError(f"neuron kind {self.name!r} has no PRESS")

    def describe(self, params, q):
        """Human-readable facts about one neuron (for ``summary()``).

        Returns a flat dict of scalars or short strings.
        """
        return {"n_params": self.n_params(q)}
