"""GMDHRegressor: the static GMDH network (multilayer iterative algorithm)."""

import sys
from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.base import _fit_context
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import (
    _check_sample_weight,
    check_is_fitted,
    validate_data,
)

from ._base import _BaseGMDH, store_params
from ._docs import fill_doc
from ._neurons.static import STATIC_KINDS
from ._synthesis import predict_network
from ._validation import (
    check_spread,
    check_target,
    is_constant,
    r2_score_scaled,
    weighted_mean_std,
)

#: ``p="auto"`` takes 3-input neurons from this many training samples per
#: parameter of such a neuron on (fewer: p=2, whose neurons need fewer).
AUTO_P_SAMPLES_PER_PARAM = 10


@fill_doc
class GMDHRegressor(_BaseGMDH):
    """Static GMDH neural network (Ivakhnenko's multilayer iterative algorithm).

    The multilayer iterative algorithm of Ivakhnenko [1]_, with the
    external criteria, selection and stopping rule described in [2]_.

    The network grows layer by layer. Every candidate neuron reads ``p``
    inputs of the current layer (features, or outputs of the neurons kept in
    the previous layer), is fitted on its own by least squares on a training
    part of the data, and is scored by an external criterion on data it was
    not fitted on. The best ``n_select`` neurons of a layer feed the next
    one; growth stops when a layer no longer improves the best criterion.
    The output is the best neuron of the best layer, and only the neurons
    feeding it are kept.

    Parameters
    ----------
    neuron : {"quadratic", "linear", "linear_cov", "tanh"}, default="quadratic"
        Neuron transfer function. ``"quadratic"`` is Ivakhnenko's polynomial
        ``a0 + a1 u1 + a2 u2 + a3 u1^2 + a4 u2^2 + a5 u1 u2``; ``"linear"``
        drops the second-order terms, ``"linear_cov"`` keeps only the cross
        term; ``"tanh"`` is ``tanh(a0 + a1 u1 + a2 u2)``, fitted on
        ``atanh(y)`` with the target scaled to ``output_range``.
    p : int or "auto", default="auto"
        Inputs per neuron. With fewer layer inputs than ``p`` one neuron takes
        them all (so a single feature works). ``"auto"``: 3 when the
        training part holds at least :data:`AUTO_P_SAMPLES_PER_PARAM` (10)
        samples per parameter of a 3-input neuron (100 for ``"quadratic"``),
        else 2; the value used is ``p_``. Three-input quadratic neurons (10
        terms) are more expressive than Ivakhnenko's two-input ones (the two
        are compared in ``benchmarks/results/static.md``). A layer of ``C(m, 3)`` such
        candidates on long data is first ranked by a fit on a subsample of
        about 2000 training rows; only the best ``2 n_select + 4`` are fitted
        on all rows (see :mod:`gmdh_sklearn._synthesis`, screening).
    validation_fraction : float in (0, 1), default=0.3
        Share of the (weighted) samples forming the selection part on which
        the ``regularity`` criteria score the neurons. Ignored by ``press``.
    shuffle : bool, default=True
        Draw the selection part at random (seeded by ``random_state``) among
        the distinct rows of ``(X, y)``: copies of a row fall in the same
        part, so the fit does not depend on the row order. Otherwise the
        selection part is the last rows.
    criterion : {"regularity", "symmetric_regularity", "press"}, \
            default="regularity"
        External criterion: SSE on the selection part; that plus the SSE of
        the neuron fitted on the selection part measured on the training
        part; or the exact leave-one-out SSE on all data (no split).
    selection : {"constant", "optimal", "soft"}, default="constant"
        ``"constant"`` keeps the ``n_select`` best neurons per layer;
        ``"optimal"`` keeps those within 10 % of the layer's best criterion
        (at most ``n_select``); ``"soft"`` keeps the best one and fills the
        remaining places by binary tournaments.
    n_select : int, default=8
        Neurons kept per layer. A layer holds at most 100 000 candidates
        (``gmdh_sklearn._synthesis.MAX_CANDIDATES``): beyond that, only the
        best neurons of the layer below that fit within the limit feed it,
        with a warning; a first layer beyond it (``C(n_features, p)``) is an
        error.
    max_layers : int, default=6
        Maximum number of layers.
    tol : float, default=1e-3
        A layer counts as an improvement when its best criterion is lower
        than the best so far by more than ``tol`` times the latter.
    alpha : float, default=1e-4
        Ridge term of every neuron's least squares, relative to the mean
        diagonal of its normal equations.
    admix_inputs : bool, default=True
        Re-admit the original features as inputs of every layer (the
        generalised, relaxation variant of GMDH); ``False`` is the classical
        multilayer algorithm where layer ``l > 1`` reads neurons only.
    {n_jobs}
    {verbose}
    random_state : int, RandomState instance or None, default=None
        Seeds the shuffled split and the ``soft`` selection.
    output_range : tuple of two floats, default=(-0.8, 0.8)
        Range the target is scaled to for ``neuron="tanh"``, inside
        ``(-1, 1)`` so that ``atanh`` stays finite (as in §4 of [2]_).

    Attributes
    ----------
    n_features_in_ : int
        Number of features seen during fit.
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Names of features seen during fit (only when X has string column
        names).
    networks_ : list of Network
        One pruned network per output, as plain data (see
        :mod:`gmdh_sklearn._synthesis`).
    network_ : Network
        The network of the first (for 1-D ``y``, the only) output.
    p_ : int
        Inputs per neuron used (``p``, or its ``"auto"`` choice).
    n_outputs_ : int
        Number of output columns.
    kind_ : NeuronKind
        The neuron kind object of ``neuron``.
    n_layers_ : int
        Layers of the first output's pruned network
        (``networks_[j].n_layers`` for output ``j``).
    layer_criteria_ : ndarray
        Best criterion of every layer grown for the first output, in the
        network's working units (standardised target).
    x_mean_, x_std_ : ndarray of shape (n_features_in_,)
        Input standardisation: the network reads ``(X - x_mean_) / x_std_``
        (weighted mean and standard deviation; 1 for a constant feature).
    y_offset_, y_scale_ : ndarray of shape (n_outputs_,)
        Target scaling: the network models ``(y - y_offset_) / y_scale_``
        (mean and standard deviation, or for ``neuron="tanh"`` the
        training range mapped to ``output_range``).

    See Also
    --------
    DynamicGMDHRegressor : GMDH network of dynamic (IIR + tanh) neurons.

    References
    ----------
    .. [1] {ref_ivakhnenko1971}
    .. [2] {ref_mrugalski2003}

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn import GMDHRegressor
    >>> rng = np.random.RandomState(0)
    >>> X = rng.uniform(-1, 1, size=(400, 5))
    >>> y = 1 + X[:, 0] * X[:, 3] - 0.5 * X[:, 3] ** 2
    >>> reg = GMDHRegressor(random_state=0).fit(X, y)
    >>> round(reg.score(X, y), 6)
    1.0
    >>> reg.p_
    3
    >>> two = GMDHRegressor(p=2, random_state=0).fit(X, y)
    >>> two.summary().loc[0, "inputs"]  # the best first-layer neuron
    'x0, x3'
    """

    _parameter_constraints: ClassVar[dict] = {
        **_BaseGMDH._parameter_constraints,
        "neuron": [StrOptions(set(STATIC_KINDS))],
        "p": [Interval(Integral, 1, None, closed="left"), StrOptions({"auto"})],
        "shuffle": ["boolean"],
    }

    def __init__(
        self,
        neuron="quadratic",
        *,
        p="auto",
        validation_fraction=0.3,
        shuffle=True,
        criterion="regularity",
        selection="constant",
        n_select=8,
        max_layers=6,
        tol=1e-3,
        alpha=1e-4,
        admix_inputs=True,
        n_jobs=None,
        verbose=0,
        random_state=None,
        output_range=(-0.8, 0.8),
    ):
        store_params(self, locals())

    def _resolve_p(self, kind, weight):
        if self.p != "auto":
            return int(self.p)
        n_fitted = int(np.count_nonzero(weight > 0))
        return 3 if n_fitted >= AUTO_P_SAMPLES_PER_PARAM * kind.n_params(3) else 2

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y, sample_weight=None):
        """Grow the network on ``X, y``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Training data; NaN and infinite values are rejected.
        y : array-like of shape (n_samples,) or (n_samples, n_outputs)
            Target; one network is grown per output column. Float, int and
            bool targets, 2-D columns and sparse matrices are taken as
            scikit-learn's regressors take them; text is rejected. Any finite
            data whose range float64 can represent fits (the scaling is
            computed free of overflow); a target whose range is below
            ``1e-12`` of its magnitude is constant.
        sample_weight : array-like of shape (n_samples,), default=None
            Non-negative weights of the least squares, the criteria and the
            input scaling. An integer weight is equivalent to repeating the
            sample (a sample and its copies always fall in the same part of
            the split); a zero weight removes it.

        Returns
        -------
        self : GMDHRegressor
            Fitted estimator.
        """
        X, y = validate_data(
            self,
            X,
            y,
            dtype=np.float64,
            accept_sparse=False,
            multi_output=True,
            ensure_min_samples=2,
        )
        y = check_target(y)
        check_spread(X, "X")
        check_spread(y, "y")
        sw = _check_sample_weight(sample_weight, X, ensure_non_negative=True)
        self.kind_ = kind = STATIC_KINDS[self.neuron]()
        self._check_criterion(kind)
        if self.neuron == "tanh":
            out_lo, out_hi = self._check_output_range()
        Y = y.reshape(len(y), -1)
        used = sw > 0
        Yu = Y[used]
        if np.any(is_constant(Yu)):
            raise ValueError(
                "y is constant (for at least one output): a GMDH network "
                "needs a varying target; check the target column, or predict "
                "the constant directly (e.g. sklearn.dummy.DummyRegressor)"
            )
        rng = check_random_state(self.random_state)
        weight, select = self._split_rows(X, Y, sw, rng)

        # statistics free of overflow (1e300) and underflow (1e-300)
        self.x_mean_, x_std = weighted_mean_std(X, sw)
        self.x_std_ = np.where(x_std > 0, x_std, 1.0)
        # in the memory order the kind's kernels read (saves the engine a copy)
        Zs = np.empty(X.shape, order=kind.memory_layout)
        np.subtract(X, self.x_mean_, out=Zs)
        Zs /= self.x_std_
        if self.neuron == "tanh":
            y_min, y_max = Yu.min(axis=0), Yu.max(axis=0)
            self.y_scale_ = (y_max - y_min) / (out_hi - out_lo)
            self.y_offset_ = y_min - out_lo * self.y_scale_
        else:
            self.y_offset_, self.y_scale_ = weighted_mean_std(Y, sw)
        Ys = (Y - self.y_offset_) / self.y_scale_
        self.p_ = self._resolve_p(kind, weight)

        networks = [
            self._grow(Zs, Ys[:, j], kind, weight, select, p=self.p_, random_state=rng)
            for j in range(Ys.shape[1])
        ]
        self._set_network_attributes(networks)
        self.n_outputs_ = Y.shape[1]
        self._y_1d = y.ndim == 1
        return self

    def _split_rows(self, X, Y, sw, rng):
        """Training and selection weights (see :meth:`_BaseGMDH._split`).

        The sequence is the rows of positive weight (a zero weight removes
        a row). With ``shuffle`` the units drawn at random are the distinct
        rows of ``(X, y)``, so that an integer ``sample_weight`` is the same
        as repeating the row; otherwise the selection part is the last rows.
        ``press`` needs no split.
        """
        if self.criterion == "press":
            return sw.copy(), None
        pos = np.flatnonzero(sw > 0)
        units = None
        if self.shuffle:
            units = _row_units(np.column_stack([X[pos], Y[pos]]))
        return self._split(sw, [pos], units=units, rng=rng)

    def predict(self, X):
        """Predict with the pruned network(s).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        y_pred : ndarray of shape (n_samples,) or (n_samples, n_outputs)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        Zs = (X - self.x_mean_) / self.x_std_
        Y = np.column_stack(
            [predict_network(net, self.kind_, Zs) for net in self.networks_]
        )
        with np.errstate(over="ignore"):
            Y = Y * self.y_scale_ + self.y_offset_
        # a target at the end of float64 may be overshot: saturate there
        Y = np.clip(Y, -np.finfo(np.float64).max, np.finfo(np.float64).max)
        return Y[:, 0] if self._y_1d else Y

    def score(self, X, y, sample_weight=None):
        """R² of :meth:`predict` (uniform average over outputs).

        As :meth:`sklearn.base.RegressorMixin.score`, computed on the target
        divided by a power of two of its magnitude so that it does not
        overflow for targets near the ends of the float64 range.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,) or (n_samples, n_outputs)
        {sample_weight_score}

        Returns
        -------
        score : float
        """
        y_pred = self.predict(X)
        return r2_score_scaled(check_target(y), y_pred, sample_weight=sample_weight)


def _row_units(rows):
    """Label of every distinct row, numbered in the byte order of the rows.

    The labels are those of ``np.unique`` over the rows as opaque byte
    strings (memcmp order). When the first 8 bytes of the rows are all
    distinct, as for any continuous first column, they alone decide that
    order: read big-endian, they are integers ordered as memcmp orders the
    bytes, and sorting them is some 10x cheaper than sorting whole rows.
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    lead = rows[:, 0].view(np.uint64)
    if sys.byteorder == "little":
        lead = lead.byteswap()
    distinct, inverse = np.unique(lead, return_inverse=True)
    if len(distinct) == len(rows):
        return inverse.reshape(-1)
    # One opaque item per row: sorting bytes is cheaper than axis=0.
    keys = rows.view(np.dtype((np.void, rows.strides[0]))).ravel()
    return np.unique(keys, return_inverse=True)[1].reshape(-1)
