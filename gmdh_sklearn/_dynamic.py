"""DynamicGMDHRegressor: the dynamic GMDH neural network of Mrugalski et al.

The estimator (scaling, the split in time, one network per output, the
output map, the washout) over the synthesis engine
(:mod:`gmdh_sklearn._synthesis`) and the dynamic neuron kinds of
:mod:`gmdh_sklearn._neurons` (IIR-filter, feedback and polynomial
NARX neurons; described one by one in the README section "Dynamic neuron
kinds"). As in scikit-learn's ``linear_model``, the estimator is thin: the
checks, the scaling, the refinement and output map of a grown network, the
washout and the poles are module-level functions below; the order search of
``n_d="auto"`` is :func:`gmdh_sklearn._structure.search_order`.
"""

import copy
import itertools
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.base import _fit_context
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import (
    _check_sample_weight,
    check_is_fitted,
    validate_data,
)

from ._base import _BaseGMDH, store_params
from ._docs import fill_doc
from ._neurons import kind_names, kind_spec, make_kind
from ._neurons.kernels import valid_rows
from ._segments import segment_bounds
from ._structure import AUTO_ORDERS, probe_window, search_order
from ._synthesis import (
    _single_thread,
    layer_outputs,
    predict_network,
    prune_network,
)
from ._validation import (
    check_spread,
    check_target,
    is_constant,
    pow2_unit,
    r2_score_scaled,
)

#: Scaled inputs are clipped to this magnitude (1e6 training ranges) so that
#: absurd inputs saturate the neurons instead of overflowing to NaN.
_INPUT_CLIP = 1e6
_FLOAT_MAX = np.finfo(np.float64).max
#: The "auto" washout lets each layer's slowest mode decay to this fraction.
_WASHOUT_DECAY = 0.01

#: The dynamic kinds of the registry (:mod:`gmdh_sklearn._neurons`).
NEURONS = kind_names(dynamic=True)
#: ``"auto"``: the kind's own default (``"iv"`` for the filter kinds,
#: ``"none"`` for the NARX kinds, which take no other).
REFINEMENTS = ("auto", "none", "iv", "oe", "iv+oe")
#: ``"auto"``: ``"affine"`` where the kind supports it, else ``"none"``.
OUTPUT_MAPS = ("auto", "affine", "none")
#: Stretches of the output neuron's target tried by the "affine" output map:
#: the scaled target (in ``output_range``) times each, so that the neuron's
#: tanh may reach into the saturation the ``output_range`` margin keeps out.
_MAP_STRETCHES = (1.0, 1.15, 1.3)
#: Relative drop of the selection SSE that one of the output map's first two
#: refits must reach for its full search to be run.
_MAP_PAYS = 0.15


def _washout_of(network, kind):
    """Samples after a start until every layer's slowest mode has decayed
    (None when a layer has no pole-based settling time)."""
    steps = [kind.settling_steps(la.params, _WASHOUT_DECAY) for la in network.layers]
    return None if any(s is None for s in steps) else int(sum(steps))


def _empirical_washout(network, kind, Z, segments, tol, n_starts=8):
    """Samples a cold start needs to join the warm free run, measured on ``Z``.

    For kinds whose linearised poles say little about the decay of the
    actual trajectory (polynomial NARX neurons linearised off the data), the
    network is restarted at rest at ``n_starts`` rows spread over the
    sequences and simulated for one length of ``max(1000, 10 * max_lag)``
    rows; the washout is the largest number of steps until the restarted
    output stays within ``tol`` of the uninterrupted one. A restart that never
    joins gives the whole window.
    """
    warm = predict_network(network, kind, Z, segments)
    seg = np.asarray(segments)
    window = max(1000, 10 * kind.max_lag)
    starts = []  # (row, length); short sequences: restart half-way
    for a, b in itertools.pairwise(seg):
        if b - a > 2 * window:
            starts.extend((int(k), window) for k in (a + window, b - window))
        elif b - a >= 2:
            starts.append((a + (b - a) // 2, b - a - (b - a) // 2))
    starts = starts[:: max(1, len(starts) // n_starts)][:n_starts]
    worst = 0
    for k, length in starts:
        cold = predict_network(network, kind, Z[k : k + length], None)
        off = np.flatnonzero(~(np.abs(cold - warm[k : k + length]) <= tol))
        worst = max(worst, 0 if off.size == 0 else int(off[-1]) + 1)
    return worst + kind.max_lag


@fill_doc
class DynamicGMDHRegressor(_BaseGMDH):
    """Dynamic GMDH neural network: IIR-filter neurons, selected in free run.

    The network of Mrugalski, Arinton & Korbicz [1]_: it grows layer by
    layer from small *dynamic* neurons (an IIR filter followed by tanh, eqs.
    13-15 of [1]_, or a local-feedback neuron, eqs. 9 and 12), or
    polynomial NARX neurons, each fitted on its own by least squares through the
    inverse activation, and each scored on its *simulated* (free-run) output
    over the selection part. Rows of ``X`` are time steps; ``predict`` is a
    free-run simulation from the input columns alone, so the model is a
    residual generator (parallel model), not a one-step-ahead predictor.

    Algorithm (growth, selection, stopping and pruning in
    :mod:`gmdh_sklearn._synthesis`): inputs are scaled to ``[-1, 1]`` by
    their training range, every output to ``output_range``; each sequence
    (``groups``) is split in time, its last ``validation_fraction`` rows
    the selection part (nothing is shuffled). Every ``p``-combination of the
    layer inputs is a candidate neuron, fitted by equation-error least
    squares on the training part (weights ``sample_weight``), simulated over
    the record with its state reset at every sequence start, and scored by
    ``criterion`` on the selection part of that simulation; neurons with a
    pole on or outside the unit circle never survive. Layer ``l > 1`` reads
    the *simulated* outputs kept in layer ``l - 1``. The estimates are
    refined against measurement noise (``refinement``).

    Parameters
    ----------
    n_d : int or "auto", default=2
        Filter order (``n_d`` of [1]_): fed-back past values and input lags
        ``u(k-1) .. u(k-n_d)``; ``0``: static ``tanh(v^T u + b)`` neurons.
        ``"auto"``: chosen by the external criterion: the first layer is
        grown for the orders 1, 2, 3, 4, 5, 6, 8, 10 in turn (with at most
        2500 neuron parameters) until two admissible ones in a row do not
        lower its best selection free-run error; the network takes the order
        of the lowest (``n_d_``, ``order_criteria_``;
        :mod:`gmdh_sklearn._structure`).
    n_select : int, default=8
        Neurons kept per layer (the population size of the selection). A
        layer holds at most 100 000 candidates, as in
        :class:`~gmdh_sklearn.GMDHRegressor` (capped with a warning).
    neuron : {"iir", "iir_poly", "output_feedback", "output_feedback_poly", \
"activation_feedback", "narx", "narx_linear", "narx_auto", "narx_rational", \
"narx_increment", "narx_auto_increment"}, default="iir"
        Dynamic neuron kind, each in full in the README section "Dynamic
        neuron kinds" (code: :mod:`gmdh_sklearn._neurons`). The filter kinds
        (eqs. 9, 12, 13-15 of [1]_): IIR filter then tanh, with quadratic
        input terms (``"iir_poly"``), output or pre-activation feedback. The
        NARX kinds: a polynomial up to ``degree`` of the lagged inputs and
        past outputs through tanh (``"narx"``) or clipped to
        ``output_range`` (``"narx_linear"``), either per candidate
        (``"narx_auto"``), over a positive denominator (``"narx_rational"``),
        in rate-limited increment form (``"narx_increment"``, or per
        candidate with ``"narx_auto"``: ``"narx_auto_increment"``). The
        NARX kinds are fitted by equation-error least squares
        (``refinement`` other than ``"auto"`` / ``"none"``, bar
        ``"narx_rational"``'s ``"oe"``, and ``output_map="affine"`` raise a
        ``ValueError``). The system-identification setting of
        ``benchmarks/results/sysid.md``: ``neuron="narx_linear", n_d="auto",
        degree=3, headroom=0.25, max_layers=1, alpha=1e-6``.
    p : int, default=2
        Inputs per neuron.
    input_lags : int, default=0
        Delayed copies ``x_j(k-1) .. x_j(k-input_lags)`` of every input are
        candidate inputs of layer 1 beside the inputs (each sequence's first
        rows hold its first value): with few inputs, one in particular,
        layer 1 has candidates to choose among and the network pairs to
        combine. ``n_d`` is the order of each neuron's own filter over what
        it reads; the lags are other views of an input (dead times). Past
        outputs are not offered: they are the neurons' own feedback.
    degree : int or (int, int), default=None
        Polynomial degree (1 to 3) of the ``"narx"`` kinds and of the
        fed-back outputs of ``"output_feedback_poly"``; ``None``: 2. A pair
        ``(low, high)`` (``"narx"`` kinds) chooses it per candidate: a lower
        degree where its training free-run error is lower by 2 % or every
        run of degree ``high`` is trapped at an output bound (robust on
        mixed excitation, twice the simulation cost). Other kinds: a
        ``ValueError``.
    selection : {"constant", "optimal", "soft"}, default="constant"
        Selection method (see :mod:`gmdh_sklearn._synthesis`).
    criterion : {"regularity", "symmetric_regularity"}, default="regularity"
        External criterion on the free-run output (see
        :class:`~gmdh_sklearn.GMDHRegressor`); ``"press"`` needs exact
        leave-one-out residuals, which no dynamic neuron has: a
        ``ValueError``.
    validation_fraction : float, default=0.3
        Fraction of each sequence, at its end, that forms the selection part.
    max_layers : int, default=5
        Maximum number of layers.
    tol : float, default=0.0
        Relative improvement of the layer's best criterion below which growth
        stops (eqs. 5-6 of [1]_).
    output_range : tuple of two floats, default=(-0.8, 0.8)
        Range the training target is scaled to, inside ``(-1, 1)`` so that
        ``atanh`` stays finite ((-0.8, 0.8) in §4 of [1]_).
    alpha : float, default=1e-8
        Ridge term relative to the scale of each neuron's normal equations
        (large neurons may need ``1e-6`` to stay admissible in free run).
    admix_inputs : bool, default=False
        Re-admit the original inputs in every layer (generalised GMDH).
    washout : "auto" or int, default="auto"
        Samples after each sequence start that :meth:`score` ignores (the
        cold-start transient). ``"auto"``: the input lags plus the steps for
        the slowest pole to decay to 1 %, summed over layers; for the
        ``"narx"`` kinds (linearised poles say little there), the steps a
        restart at rest needs to join the uninterrupted training free run
        within 1 % of ``output_range`` (largest over a few restarts).
    refinement : {"auto", "none", "iv", "oe", "iv+oe"}, default="auto"
        Remedy for the bias of equation-error LS under output noise (the
        noisy measured past enters the regressors). ``"none"``: plain LS, as
        in [1]_. ``"iv"``: two instrumental-variable passes per candidate,
        instruments from its own simulated output, each kept only where it
        lowers the candidate's training free-run error (cost and gain in
        ``benchmarks/results/dynamic.md``). ``"oe"``: output-error
        refinement (``scipy.optimize.least_squares`` from the LS solution)
        of the pruned network's neurons, layer by layer, on their training
        free-run error, kept only if it lowers the output's selection
        criterion (seconds). ``"iv+oe"``: both. ``"auto"``: the kind's
        default, ``"iv"`` for the filter and feedback kinds, ``"none"`` for
        the ``"narx"`` kinds, which take no other but for
        ``"narx_rational"``'s ``"oe"`` (else a ``ValueError``).
    output_map : {"auto", "affine", "none"}, default="auto"
        ``"affine"``: the output is ``a tanh(.) + b`` of the output neuron,
        so that a plant that is itself tanh of a filter is matched although
        ``output_range`` keeps the target inside tanh's range: the output
        neuron is refitted on the stretched target at the grown depths (all
        of them only where a first refit pays) and kept only if it lowers
        the selection criterion (``_fit_output_map``; effect and cost in
        ``benchmarks/results/dynamic.md``). Not for the
        ``"narx"`` kinds (a ``ValueError``; their output is clipped to the
        range). ``"none"``: the network output of [1]_. ``"auto"``:
        ``"affine"`` where the kind supports it, else ``"none"``.
    headroom : float, default=0.0
        ``"narx"``, ``"narx_linear"`` and ``"narx_auto"`` only (others: a
        ``ValueError`` above 0): the fraction of its training range by which
        the simulated output, and each neuron's inputs, may leave that range
        (each side) before being clipped. ``0``: clipped at the training
        range, a guard against spurious saturated states in transients or
        under faults; extrapolation (test amplitude above training) needs
        some: ``0.25`` in ``benchmarks/results/sysid.md``.
    {n_jobs}
    {verbose}
    random_state : int, RandomState instance or None, default=None
        Seeds the ``"soft"`` selection tournaments.

    Attributes
    ----------
    networks_ : list of Network
        The pruned network of each output column.
    kind_ : NeuronKind
        The neuron kind used.
    n_d_ : int
        The order used (``n_d``, or the one ``n_d="auto"`` chose).
    order_criteria_ : dict
        ``n_d="auto"`` only (else empty): ``{order: criterion}`` of every
        order tried, the best layer-1 criterion summed over outputs.
    n_outputs_ : int
        Number of output columns.
    washout_ : int
        Samples after each sequence start excluded by :meth:`score`
        (the largest over outputs).
    network_ : Network
        The network of the first (for 1-D ``y``, the only) output.
    n_layers_ : int
        Layers of the first output's network (``networks_[j].n_layers``
        for output ``j``), as in :class:`~gmdh_sklearn.GMDHRegressor`.
    layer_criteria_ : ndarray
        Best criterion of every layer grown for the first output.
    poles_ : ndarray of complex of shape (n_neurons, n_d)
        Poles (linearised for feedback kinds) of the kept neurons of all
        outputs, in the row order of :meth:`summary`.
    max_pole_modulus_ : float
        Modulus of the slowest pole of the whole model (< 1: stable).
    output_map_ : ndarray of shape (n_outputs, 2)
        Gain ``a`` and offset ``b`` of each output (``[1, 0]``: no map), in
        the scaled units of ``output_range_``.
    refined_ : list of bool
        Per output, whether the ``"oe"`` refinement was kept.
    x_center_, x_half_range_ : ndarray of shape (n_features,)
        Input scaling: ``(X - x_center_) / x_half_range_`` maps the
        training range to ``[-1, 1]`` (midpoint and half of the range; 1
        for a constant input).
    y_min_, y_max_ : ndarray of shape (n_outputs,)
        Training range of each output (rows with positive weight), mapped
        to ``output_range_``.
    output_range_ : tuple of float
    n_features_in_ : int
    feature_names_in_ : ndarray of str
        Defined when ``X`` has string column names.

    See Also
    --------
    gmdh_sklearn.GMDHRegressor : the static GMDH network.

    {references_mrugalski2003}

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.signal import lfilter
    >>> from gmdh_sklearn import DynamicGMDHRegressor
    >>> rng = np.random.default_rng(0)
    >>> u = np.repeat(rng.uniform(-1, 1, 100), 20)[:, None]
    >>> y = np.tanh(lfilter([0.2, 0.1], [1.0, -0.7], u[:, 0]))
    >>> model = DynamicGMDHRegressor(n_d=1).fit(u, y)
    >>> round(model.score(u, y), 3)
    1.0
    """

    _parameter_constraints: ClassVar[dict] = {
        **_BaseGMDH._parameter_constraints,
        "n_d": [Interval(Integral, 0, None, closed="left"), StrOptions({"auto"})],
        "neuron": [StrOptions(set(NEURONS))],
        "degree": [Interval(Integral, 1, 3, closed="both"), tuple, list, None],
        "washout": [StrOptions({"auto"}), Interval(Integral, 0, None, closed="left")],
        "refinement": [StrOptions(set(REFINEMENTS))],
        "output_map": [StrOptions(set(OUTPUT_MAPS))],
        "headroom": [Interval(Real, 0, None, closed="left")],
        "input_lags": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(
        self,
        n_d=2,
        *,
        n_select=8,
        neuron="iir",
        p=2,
        input_lags=0,
        degree=None,
        selection="constant",
        criterion="regularity",
        validation_fraction=0.3,
        max_layers=5,
        tol=0.0,
        output_range=(-0.8, 0.8),
        alpha=1e-8,
        admix_inputs=False,
        washout="auto",
        refinement="auto",
        output_map="auto",
        headroom=0.0,
        n_jobs=None,
        verbose=0,
        random_state=None,
    ):
        store_params(self, locals())

    def _scale_X(self, X):
        Xs = (X - self.x_center_) / self.x_half_range_
        return np.clip(Xs, -_INPUT_CLIP, _INPUT_CLIP)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y, groups=None, sample_weight=None):
        """Grow one dynamic GMDH network per output column.

        Parameters
        ----------
        {X_signals}
        {y_signals}
            Float, int and bool targets, 2-D columns and sparse matrices are
            taken as scikit-learn's regressors take them; text is rejected. A
            column whose range is below ``1e-12`` of its magnitude is
            constant.
        {groups}
            The tail of every sequence is its share of the selection part.
        sample_weight : array-like of shape (n_samples,), default=None
            Least-squares weights; a zero removes the sample from the fit
            (and from the criterion) but not from the simulation.

        Returns
        -------
        self : DynamicGMDHRegressor
        """
        X, y = validate_data(self, X, y, multi_output=True, dtype=np.float64)
        y = check_target(y)
        check_spread(y, "y")
        n = X.shape[0]
        segments = segment_bounds(groups, n)
        # also rejects negative or all-zero weights with a clear message
        sw = _check_sample_weight(
            sample_weight, X, dtype=np.float64, ensure_non_negative=True
        )
        lo, hi = self._check_output_range()
        self._y_1d = y.ndim == 1
        Y = y.reshape(n, -1)
        self.n_outputs_ = Y.shape[1]

        window = None  # the trap probe's, set from the data below

        def kind_of(n_d):
            return _make_kind(self, n_d, (lo, hi), window)

        auto_order = isinstance(self.n_d, str)
        self.kind_ = kind_of(AUTO_ORDERS[0] if auto_order else self.n_d)
        refinement, output_map = _resolve_options(
            self.kind_, self.neuron, self.refinement, self.output_map
        )
        _check_washout_fits(segments, self.washout)
        n_cols = _check_input_lags(self.input_lags, X.shape[1], segments)
        self._check_criterion(self.kind_)
        train_w, select_w = self._split(
            sw, [np.arange(a, b) for a, b in itertools.pairwise(segments)]
        )

        def check_samples(kind):
            _check_enough_samples(kind, n, segments, train_w, select_w,
                                  min(self.p, n_cols), self.p,
                                  self.validation_fraction)

        check_samples(self.kind_)
        self.x_center_, self.x_half_range_ = _input_scaling(X)
        Xs = lag_inputs(self._scale_X(X), self.input_lags, segments)
        self.y_min_, self.y_max_, Ys = _scale_target(Y, sw, lo, hi)
        self.output_range_ = (lo, hi)

        if "probe_window" in kind_spec(self.neuron, dynamic=True).takes:
            window = probe_window(Xs, Ys, segments, train_w)
            self.kind_ = kind_of(self.kind_.n_d)
        self.order_criteria_ = {}
        if auto_order:
            def layer_criterion(kind):
                check_samples(kind)
                return sum(net.layer_criteria[0] for net in _grow_outputs(
                    self, Xs, Ys, kind, train_w, select_w, segments, max_layers=1))

            self.kind_, self.order_criteria_ = search_order(
                kind_of, layer_criterion, min(self.p, n_cols)
            )
        self.n_d_ = self.kind_.n_d
        grown = _grow_outputs(self, Xs, Ys, self.kind_, train_w, select_w, segments)
        networks, self.refined_, maps = map(list, zip(*(
            _finish_network(net, self.kind_, Xs, Ys[:, j], train_w, select_w,
                            segments, refinement, output_map, self.alpha)
            for j, net in enumerate(grown)), strict=True))
        self.output_map_ = np.array(maps, dtype=float)
        self._set_network_attributes(networks)
        self.washout_ = (
            _auto_washout(networks, self.kind_, Xs, segments, (lo, hi))
            if self.washout == "auto" else int(self.washout)
        )
        self.poles_, self.max_pole_modulus_ = _model_poles(networks, self.kind_)
        return self

    def _simulate(self, X, groups):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        segments = segment_bounds(groups, X.shape[0])
        Xs = lag_inputs(self._scale_X(X), self.input_lags, segments)
        lo, hi = self.output_range_
        from ._network_batch import network_outputs

        out = network_outputs(self, Xs, segments)
        out = out * self.output_map_[:, 0] + self.output_map_[:, 1]
        Y = _unscale_target(out, self.y_min_, self.y_max_, lo, hi)
        return (Y[:, 0] if self._y_1d else Y), segments

    def predict(self, X, groups=None):
        """Free-run simulation of the output(s) from the inputs alone.

        {parameters_X_groups}

        Returns
        -------
        y : ndarray of shape (n_samples,) or (n_samples, n_outputs)
            Simulated output, aligned row for row with ``X``.
        """
        return self._simulate(X, groups)[0]

    def simulator(self):
        """A stateful free run: ``update(X_block)`` over consecutive blocks
        gives the rows of :meth:`predict` on the whole record, at a cost per
        row that does not grow; ``reset()`` starts a new sequence
        (:class:`~gmdh_sklearn._simulator.DynamicSimulator`)."""
        from ._simulator import DynamicSimulator

        check_is_fitted(self)
        return DynamicSimulator(self)

    def score(self, X, y, groups=None, sample_weight=None):
        """R² of the free-run simulation, ignoring ``washout_`` samples per start.

        Parameters
        ----------
        {X_signals}
        {y_signals}
        {groups}
        {sample_weight_score}

        Returns
        -------
        score : float
            :func:`sklearn.metrics.r2_score` on the rows after the washout
            of each sequence (outputs averaged uniformly).
        """
        y_pred, segments = self._simulate(X, groups)
        y, keep = _scored_rows(y, y_pred, segments, self.washout_)
        if sample_weight is not None:
            sample_weight = _check_sample_weight(sample_weight, y_pred)[keep]
        return r2_score_scaled(y[keep], y_pred[keep], sample_weight=sample_weight)


def _grow_outputs(est, Xs, Ys, kind, train_w, select_w, segments, **kw):
    """The grown network of every output column of ``Ys``."""
    return [est._grow(Xs, y, kind, train_w, select_w, segments=segments, **kw)
            for y in Ys.T]


def _make_kind(est, n_d, bounds, window):
    """The estimator's neuron kind of order ``n_d``; the kind says which
    parameters it takes and rejects the others."""
    return make_kind(
        est.neuron, dynamic=True, n_d=n_d, degree=est.degree, bounds=bounds,
        refinement=None if est.refinement == "auto" else est.refinement,
        headroom=est.headroom or None, probe_window=window,
    )


def _resolve_options(kind, neuron, refinement, output_map):
    """The ``refinement`` and ``output_map`` that ``"auto"`` stands for."""
    refinement = kind.default_refinement if refinement == "auto" else refinement
    chosen = kind.output_maps[0] if output_map == "auto" else output_map
    if chosen not in kind.output_maps:
        raise ValueError(
            f"output_map={output_map!r} does not apply to "
            f"neuron={neuron!r} (it takes {kind.output_maps}); use "
            "output_map='auto'"
        )
    return refinement, chosen


#: Most candidate inputs of layer 1 that ``input_lags`` may make (the
#: layer's candidates grow with their number to the power ``p``).
_MAX_LAGGED_INPUTS = 1000


def lag_inputs(Xs, lags, segments):
    """``Xs`` with its columns delayed by 1 .. ``lags`` appended, lag by lag
    (column ``l * m + j`` is ``x_j(k - l)``), each sequence's first rows
    holding its first value (the plant at rest before the record)."""
    if not lags:
        return Xs
    n = Xs.shape[0]
    k = np.arange(n)
    starts = np.repeat(segments[:-1], np.diff(segments))
    return np.hstack([Xs[np.maximum(k - lag, starts)] for lag in range(lags + 1)])


def _check_input_lags(lags, n_features, segments):
    """Number of layer-1 candidate inputs; lags shorter than every sequence."""
    shortest = int(np.diff(segments).min())
    if lags >= shortest:
        raise ValueError(
            f"input_lags={lags} is not shorter than the shortest sequence "
            f"({shortest} samples): every delayed copy would be its first "
            "value there; lower input_lags"
        )
    n_cols = n_features * (lags + 1)
    if n_cols > _MAX_LAGGED_INPUTS:
        raise ValueError(
            f"input_lags={lags} makes {n_cols} candidate inputs of "
            f"{n_features} input(s); at most {_MAX_LAGGED_INPUTS} (layer 1's "
            "candidates grow with their number to the power p): lower "
            "input_lags, or raise n_d for longer memory"
        )
    return n_cols


def _check_washout_fits(segments, washout):
    """An int ``washout`` must leave samples in every sequence."""
    lengths = np.diff(segments)
    if isinstance(washout, Integral) and np.any(lengths <= washout):
        raise ValueError(
            f"a sequence of {int(lengths.min())} samples is not longer than "
            f"washout={washout}; give longer sequences (groups) or a "
            "smaller washout"
        )


def _check_enough_samples(kind, n, segments, train_w, select_w, q, p,
                          validation_fraction):
    """Enough filled training rows for one neuron of ``q`` inputs, and a
    non-empty selection part."""
    k = kind.n_params(q)
    filled = valid_rows(n, segments, kind.max_lag)
    usable = int(np.count_nonzero((train_w > 0) & filled))
    if usable < k or not np.any(select_w > 0):
        raise ValueError(
            f"too few samples: got {n} sample(s), of which {usable} can fit a "
            f"neuron of {k} parameters (n_d={kind.n_d}, p={p}; the first "
            f"{kind.max_lag} rows of every sequence only fill the "
            f"filter, and validation_fraction={validation_fraction} of "
            "each sequence is kept for selection); provide more samples, "
            "lower n_d or p, or lower validation_fraction"
        )


def _input_scaling(X):
    """Midpoint and half range of every column (1 for a constant one)."""
    # halves first: exact, and free of overflow for any finite X
    x_min, x_max = X.min(axis=0) / 2, X.max(axis=0) / 2
    half = x_max - x_min
    return x_max + x_min, np.where(half > 0, half, 1.0)


def _scale_target(Y, sw, lo, hi):
    """Training range of every output and ``Y`` mapped from it to ``(lo, hi)``."""
    # the range of the samples that are fitted (zero weights may mark
    # corrupted measurements)
    y_min, y_max = Y[sw > 0].min(axis=0), Y[sw > 0].max(axis=0)
    if np.any(is_constant(Y, sw)):
        raise ValueError(
            "y is constant (in at least one output column): there is no "
            "dynamics to identify; check the target column"
        )
    # in units of a power of two of |y| (exact): no overflow near 1e308
    unit = pow2_unit(Y)
    Ys = lo + (Y / unit - y_min / unit) * (hi - lo) / (y_max / unit - y_min / unit)
    return y_min, y_max, Ys


def _unscale_target(out, y_min, y_max, lo, hi):
    """The inverse of :func:`_scale_target`: ``(lo, hi)`` back to the range."""
    unit = pow2_unit(np.vstack([y_min, y_max]))  # as in fit
    y_min, y_max = y_min / unit, y_max / unit
    with np.errstate(over="ignore"):  # beyond float64 only past the range
        Y = (y_min + (out - lo) * (y_max - y_min) / (hi - lo)) * unit
    # a target at the end of float64 may be overshot: saturate there
    return np.clip(Y, -_FLOAT_MAX, _FLOAT_MAX)


def _scored_rows(y, y_pred, segments, washout):
    """The checked target, and the rows after every start's washout that
    :meth:`DynamicGMDHRegressor.score` compares."""
    lengths = np.diff(segments)
    if np.any(lengths <= washout):
        raise ValueError(
            f"a sequence of {int(lengths.min())} samples is not longer than "
            f"the washout ({washout} samples after each start, where the "
            "simulation has not forgotten its initial state); score longer "
            "sequences or set washout to a smaller int"
        )
    keep = valid_rows(len(y_pred), segments, washout)
    y = check_target(y)
    if len(y) != len(y_pred):
        raise ValueError(
            f"y has {len(y)} rows but X has {len(y_pred)}; pass the measured "
            "output of the same time steps as X"
        )
    return y, keep


def _finish_network(net, kind, Z, y, train_w, select_w, segments, refinement,
                    output_map, alpha):
    """A grown network after the ``"oe"`` refinement and the output map.

    Returns the network, whether the refinement was kept, and the output
    map's ``(gain, offset)``.
    """
    refined = False
    if refinement in ("oe", "iv+oe"):
        net, refined = _refine_network(net, kind, Z, y, train_w, select_w, segments)
    gain_offset = (1.0, 0.0)
    if output_map == "affine":
        # one BLAS thread, as in the growth: its small solves stall on a
        # second thread that a busy machine does not run at once
        with _single_thread():
            net, gain_offset = _fit_output_map(
                net, kind, Z, y, train_w, select_w, segments, alpha
            )
    return net, refined, gain_offset


def _auto_washout(networks, kind, Z, segments, output_range):
    """The ``washout="auto"`` of a model: the largest over its networks."""
    # 1 % of the output range, as the pole rule's 1 % decay
    tol = _WASHOUT_DECAY * (output_range[1] - output_range[0])
    return max(
        _empirical_washout(net, kind, Z, segments, tol)
        if kind.washout_rule == "empirical"
        or (by_poles := _washout_of(net, kind)) is None
        else by_poles
        for net in networks
    )


def _model_poles(networks, kind):
    """Poles of every kept neuron, in the rows of ``summary()`` (every
    output's neurons, first output first), and the largest pole modulus."""
    poles = np.concatenate([
        np.concatenate(
            [kind.poles(la.params) if kind.n_d else
             np.zeros((la.n_neurons, 0), complex) for la in net.layers],
            axis=0,
        )
        for net in networks
    ])
    largest = max(
        (np.max(kind.max_pole_modulus(la.params), initial=0.0)
         for net in networks for la in net.layers),
        default=0.0,
    )
    return poles, float(largest)

def _refine_network(net, kind, Z, y, train_w, select_w, segments):
    """Output-error refinement of every neuron of a pruned network.

    Neurons are refined layer by layer on their own free-run error over the
    training part, each reading the already refined outputs of the layer
    below. The refined network is kept only when its output's criterion on
    the selection part (weighted SSE) is lower than the original's.
    """
    new = copy.deepcopy(net)
    outputs = [Z]
    any_change = False
    for layer in new.layers:
        flat = layer.sources.reshape(-1, 2)
        uniq, inv = np.unique(flat, axis=0, return_inverse=True)
        Zl = np.column_stack([outputs[a][:, b] for a, b in uniq])
        combos = inv.reshape(layer.sources.shape[:2]).astype(np.intp)
        for ni in range(layer.n_neurons):
            theta, improved = kind.refine(
                Zl, y, combos[ni], layer.params[ni], train_w, segments
            )
            layer.params[ni] = theta
            any_change |= improved
        outputs.append(kind.evaluate(Zl, combos, layer.params, segments))
    if not any_change:
        return net, False

    def crit(network):
        out = layer_outputs(network, kind, Z, segments)[-1][:, 0]
        return float(select_w @ np.square(out - y))

    if crit(new) < crit(net):
        new.grown = []  # the unrefined layers
        return new, True
    return net, False


def _same_layers(a, b):
    """Whether networks ``a`` and ``b`` hold the same neurons."""
    return len(a.layers) == len(b.layers) and all(
        np.array_equal(la.sources, lb.sources) and np.array_equal(la.params, lb.params)
        for la, lb in zip(a.layers, b.layers, strict=True)
    )


def _fit_output_map(net, kind, Z, y, train_w, select_w, segments, alpha):
    """Output neuron refitted with a gain and offset after its activation.

    The scaled target lies in ``output_range`` (inside ``(-1, 1)`` so that
    ``atanh`` is finite), so a plant that is itself ``tanh`` of a filter is
    matched by no neuron's ``tanh``: that needs the target's saturation. The
    output neuron of the network cut at every grown depth (the best neuron
    of that layer) is refitted as every neuron is (LS through the inverse
    activation, plus the kind's refinement) on the stretched target ``c y``
    for each ``c`` of :data:`_MAP_STRETCHES`, each equation weighted by
    ``(1 - (c y)^2)^2``: ``atanh`` amplifies the noise on ``y`` by
    ``1 / (1 - (c y)^2)``, and unweighted LS lets the samples near
    saturation dominate. The gain ``a`` and offset ``b`` of
    ``a tanh(.) + b`` are then the weighted least squares fit of ``y`` on
    the neuron's free-run output over the training part. The depth and
    stretch of lowest selection SSE are kept, and only when that SSE is
    below the unchanged network's. Two refits come first, the output neuron
    of the network as grown at the middle stretch and that of the first
    layer at the largest; the other depths and stretches are tried only
    where one of them lowers the selection SSE by :data:`_MAP_PAYS` or more
    (a saturating target), so a plant that the map barely helps pays for
    two refits.

    Returns
    -------
    net : Network
        The network (without its ``grown`` layers), a new one when a map
        was kept.
    gain_offset : tuple of float
        ``(a, b)``; ``(1.0, 0.0)`` for the unchanged network.
    """
    fit_w = train_w * valid_rows(Z.shape[0], segments, kind.max_lag)
    design_w = np.sqrt(fit_w)

    def gain_offset(o):
        A = np.column_stack([o, np.ones_like(o)]) * design_w[:, None]
        (a, b), *_ = np.linalg.lstsq(A, design_w * y, rcond=None)
        return float(select_w @ np.square(a * o + b - y)), (float(a), float(b))

    unchanged = copy.copy(net)
    unchanged.grown = []
    net_outputs = [Z, *layer_outputs(net, kind, Z, segments)]
    best_crit = float(select_w @ np.square(net_outputs[-1][:, 0] - y))

    def output_neuron_inputs(cut):
        if _same_layers(cut, net):  # the unchanged network's outputs again
            outputs = net_outputs
        else:  # the layers below the output neuron only
            lower = copy.copy(cut)
            lower.layers = cut.layers[:-1]
            outputs = [Z, *layer_outputs(lower, kind, Z, segments)]
        last = cut.layers[-1]
        uniq, inv = np.unique(last.sources.reshape(-1, 2), axis=0, return_inverse=True)
        Zl = np.column_stack([outputs[a][:, b] for a, b in uniq])
        return Zl, inv.reshape(last.sources.shape[:2]).astype(np.intp)[:1]

    # an output-error refined network has no grown layers that match it
    depths = range(1, len(net.grown) + 1)
    cuts = {d: prune_network(net, d) for d in depths} or {len(net.layers): net}
    kept = len(net.layers) if len(net.layers) in cuts else max(cuts)
    # the two ends of the search first: the network as grown at the middle
    # stretch (where the map corrects a gain) and the first layer at the
    # largest (a saturating plant); the rest only where one of them pays
    first = list(dict.fromkeys([
        (kept, _MAP_STRETCHES[len(_MAP_STRETCHES) // 2]),
        (min(cuts), _MAP_STRETCHES[-1]),
    ]))
    trials = first + [(d, c) for d in cuts for c in _MAP_STRETCHES
                      if (d, c) not in first]
    start, inputs = None, {}
    for i, (d, c) in enumerate(trials):
        if i == len(first) and (
            start is None or start[0] > (1.0 - _MAP_PAYS) * best_crit
        ):
            break
        if d not in inputs:
            inputs[d] = output_neuron_inputs(cuts[d])
        Zl, combo = inputs[d]
        # noise on y is amplified by 1 / (1 - t^2) through atanh: weight
        # the equations by its inverse square
        slope = np.clip(1.0 - np.square(c * y), 0.0, None)
        with np.errstate(all="ignore"):
            params = kind.fit(
                Zl, c * y, combo, train_w * np.square(slope), segments, alpha
            )
            if not kind.admissible(params)[0]:
                continue
            o = kind.evaluate(Zl, combo, params, segments)[:, 0]
        crit, ab = gain_offset(o)
        if np.isfinite(crit) and (start is None or crit < start[0]):
            start = (crit, ab, params, cuts[d])
    if start is None:
        return unchanged, (1.0, 0.0)
    crit, (a, b), params, cut = start
    if not crit < best_crit:
        return unchanged, (1.0, 0.0)
    new = copy.deepcopy(cut)
    new.layers[-1].params = np.asarray(params, dtype=float).reshape(1, -1)
    return new, (a, b)
