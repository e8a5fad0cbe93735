"""ResidualGenerator: models of measured outputs, named residual columns."""

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context, clone
from sklearn.utils._param_validation import HasMethods
from sklearn.utils.metadata_routing import (
    MetadataRouter,
    MethodMapping,
    _routing_enabled,
    get_routing_for_object,
    process_routing,
)
from sklearn.utils.parallel import Parallel, delayed
from sklearn.utils.validation import (
    _check_feature_names_in,
    check_is_fitted,
    validate_data,
)

from ._base import store_params
from ._docs import fill_doc
from ._segments import check_groups, ids_to_bounds, segment_pairs

__all__ = ["ResidualGenerator"]


def _default_estimator():
    from ._dynamic import DynamicGMDHRegressor

    return DynamicGMDHRegressor()


#: Rows from which the residuals of a record's models run on two threads.
_THREAD_ROWS = 8192
_POOL = []
_POOL_LOCK = threading.Lock()
# a forked child has the pool but not its threads
os.register_at_fork(after_in_child=_POOL.clear)


def _networks_only(models):
    """Whether every model is a dynamic GMDH network: their prediction is one
    BLAS thread's and GIL-free kernels', so the bits do not depend on the
    thread that runs it."""
    from ._dynamic import DynamicGMDHRegressor

    return all(type(m) is DynamicGMDHRegressor for m in models)


def _thread_pool():
    with _POOL_LOCK:
        if not _POOL:
            _POOL.append(ThreadPoolExecutor(2, thread_name_prefix="gmdh-resid"))
        return _POOL[0]


def side_by_side(fn, n_jobs, n_rows, gil_free):
    """``fn(j)`` for ``j < n_jobs``: on two threads where the jobs are
    ``gil_free`` (compiled kernels whose bits do not depend on the thread),
    more than one, on a long record and called from the main thread (not
    from a worker already in parallel); in order otherwise."""
    if (gil_free and n_jobs > 1 and n_rows >= _THREAD_ROWS
            and threading.current_thread() is threading.main_thread()):
        list(_thread_pool().map(fn, range(n_jobs)))
    else:
        for j in range(n_jobs):
            fn(j)


def _accepts(estimator, method, param):
    """Whether ``estimator.<method>`` takes ``param``, by its metadata request.

    With metadata routing disabled sklearn still records which metadata a
    method accepts (request value ``None``); a model that accepts ``groups``
    receives them, so that it restarts its state at every segment.
    """
    try:
        requests = getattr(get_routing_for_object(estimator), method).requests
    except AttributeError:  # pragma: no cover - objects without a request
        return False
    return param in requests


def _fit_one(model, X, y, groups, routed):
    """Fit ``model``; return it with the wall-clock seconds its fit took."""
    t0 = time.perf_counter()
    if routed is not None:
        model.fit(X, y, **routed)
    elif groups is not None and _accepts(model, "fit", "groups"):
        model.fit(X, y, groups=groups)
    else:
        model.fit(X, y)
    return model, time.perf_counter() - t0


def _predict_one(model, X, groups, routed):
    """Free-run prediction restarted at every segment of ``groups``.

    A model that does not take ``groups`` is called once per segment,
    which resets any internal state the same way.
    """
    n = X.shape[0]
    if routed is not None:
        pred = model.predict(X, **routed)
    elif groups is None:
        pred = model.predict(X)
    elif _accepts(model, "predict", "groups"):
        pred = model.predict(X, groups=groups)
    else:
        pieces = [
            np.ravel(model.predict(X[a:b])) for a, b in segment_pairs(
                ids_to_bounds(groups)
            )
        ]
        pred = np.concatenate(pieces) if pieces else np.zeros(0)
    pred = np.asarray(pred, dtype=float)
    if pred.ndim == 2 and pred.shape[1] == 1:
        pred = pred[:, 0]
    if pred.shape != (n,):
        raise ValueError(
            f"The estimator's predict returned shape {pred.shape} for {n} rows; "
            "a residual generator needs one prediction per row (a single-output "
            "regressor)."
        )
    return pred


def _column_index(key, names, named):
    """Position of column ``key`` among ``names`` (a name when ``named``, the
    columns of a DataFrame; an int otherwise)."""
    if named:
        if isinstance(key, str) and key in names:
            return names.index(key)
        raise ValueError(
            f"outputs refers to column {key!r}, which is not a column of X "
            f"(columns: {names}). Fix `outputs` or pass an X that has it."
        )
    if isinstance(key, Integral) and not isinstance(key, bool):
        p = len(names)
        if -p <= key < p:
            return int(key) % p
        raise ValueError(
            f"outputs refers to column {key}, but X has {p} columns "
            f"(positions 0..{p - 1}). Fix `outputs` or pass an X that has it."
        )
    raise ValueError(
        f"outputs refers to column {key!r}, but X has no column names (it "
        "is not a DataFrame with string column names): use integer column "
        "positions, or pass X as a DataFrame."
    )

def resolve_outputs(spec, names, named):
    """``[(name, output position, [input positions])]`` of every residual of
    the ``outputs`` specification ``spec`` over the columns ``names``."""
    p = len(names)
    if spec is None:
        # the last column, by name for a DataFrame, by position otherwise
        spec = [names[-1] if named else p - 1]
    elif isinstance(spec, (str, Integral)):
        spec = [spec]
    triples = []
    if isinstance(spec, dict):
        if not spec:
            raise ValueError("outputs is an empty dict; name at least one output.")
        for key, ins in spec.items():
            # {name: (output, [inputs])} names the residual; a tuple of
            # input names is just the inputs of the output ``key``
            labelled = (
                isinstance(ins, tuple)
                and len(ins) == 2
                and isinstance(ins[1], (list, tuple))
            )
            if labelled:
                out, ins = ins
                label = str(key)
            else:
                out = key
                label = None
            o = _column_index(out, names, named)
            if isinstance(ins, (str, Integral)):
                ins = [ins]
            if not isinstance(ins, (list, tuple)):
                raise ValueError(
                    f"outputs[{key!r}] is {ins!r}: give the input columns of "
                    "that output as a list (e.g. {'F': ['X', 'P1']}), or a "
                    "named residual as (output, [inputs])."
                )
            i = [_column_index(c, names, named) for c in ins]
            if not i:
                raise ValueError(
                    f"output {names[o]!r} has no input columns; list at least "
                    f"one input in outputs[{key!r}]."
                )
            if o in i:
                raise ValueError(
                    f"output {names[o]!r} is listed among its own inputs; "
                    f"remove it from outputs[{key!r}]."
                )
            if len(set(i)) != len(i):
                raise ValueError(
                    f"outputs[{key!r}] lists an input twice; list each once."
                )
            triples.append((names[o] if label is None else label, o, i))
    else:
        if not isinstance(spec, (list, tuple)):
            raise ValueError(
                f"outputs is {spec!r}: pass a dict {{output: [inputs]}}, a "
                "list of output columns, one output column, or None."
            )
        outs = [_column_index(c, names, named) for c in spec]
        if not outs:
            raise ValueError("outputs is empty; name at least one output.")
        ins = [c for c in range(p) if c not in outs]
        if not ins:
            raise ValueError(
                f"outputs lists every column of X ({p} column(s)); leave at "
                "least one input column, or map outputs to inputs with a dict."
            )
        triples = [(names[o], o, ins) for o in outs]
    labels = [t[0] for t in triples]
    if len(set(labels)) != len(labels):
        raise ValueError(
            "outputs names a residual twice; give each residual its own name "
            "(e.g. {'F_a': ('F', [...]), 'F_b': ('F', [...])})."
        )
    return triples


class _EstimatorParamsMixin:
    """``set_params`` that explains why ``estimator__<name>`` cannot reach a
    dict (per residual) or list (candidates) of models."""

    def set_params(self, **params):
        """Set the parameters of this object (scikit-learn's ``set_params``).

        With ``estimator`` a dict or list of models, ``estimator__<name>``
        has no single model to reach: set ``estimator`` to new models.

        Parameters
        ----------
        **params : dict
            Parameters by name.

        Returns
        -------
        self : object
        """
        held = params.get("estimator", getattr(self, "estimator", None))
        nested = sorted(k for k in params if k.startswith("estimator__"))
        if nested and isinstance(held, (dict, list)):
            kind = "dict of per-residual models" if isinstance(held, dict) else (
                "list of candidate models"
            )
            raise ValueError(
                f"estimator is a {kind}, so {nested} has no single model to "
                "set; pass estimator=[...] / {...} with the models configured "
                "(e.g. a grid over whole lists of candidates)."
            )
        return super().set_params(**params)


@fill_doc
class _ResidualColumnsMixin:
    """``fit_transform`` and column names of a transformer into residuals.

    For :class:`ResidualGenerator` and the detector built on it: both fit on
    ``(X, y, groups)``, transform into one column per residual and name the
    columns in ``_feature_names_out``.
    """

    def fit_transform(self, X, y=None, groups=None):
        """Fit, then return the residuals of ``X`` (``groups`` used in both).

        Parameters
        ----------
        {X_signals}
        y : array-like of shape (n_samples,), default=None
            Passed to ``fit``: fault labels for a detector, ignored by a
            residual generator.
        {groups}

        Returns
        -------
        residuals : ndarray of shape (n_samples, n_residuals)
        """
        return self.fit(X, y, groups=groups).transform(X, groups=groups)

    def get_feature_names_out(self, input_features=None):
        """Names of the residual columns, ``residual_<name>``.

        Parameters
        ----------
        {input_features}

        Returns
        -------
        feature_names_out : ndarray of str objects
        """
        return self._feature_names_out(input_features)


@fill_doc
class ResidualGenerator(
    _EstimatorParamsMixin, _ResidualColumnsMixin, TransformerMixin, BaseEstimator
):
    """Models of measured outputs from their inputs; returns named residuals.

    One clone of ``estimator`` per residual models a measured output from
    its input columns; ``transform`` returns ``r = measured - model``
    (a free-run simulation for a dynamic model), one named column per
    residual. Two residuals may model the same output from different inputs
    (structured residuals for fault isolation).

    Parameters
    ----------
    estimator : regressor, dict or None, default=None
        Cloned once per residual. ``None`` means ``DynamicGMDHRegressor()``.
        A dict ``{residual name: regressor}`` gives each residual its own
        model (e.g. a different network structure per output); its keys must
        be exactly the residual names of ``outputs``.
        ``groups`` (experiment labels) reach its ``fit`` / ``predict`` by
        scikit-learn's metadata routing: with routing enabled, as the
        estimator requests them (``set_fit_request(groups=True)``); with
        routing disabled, whenever the estimator's metadata request lists
        ``groups`` as accepted. A model that does not take ``groups`` is
        simulated once per segment (a restart at every change of label).
    outputs : dict, list, str, int or None, default=None
        Which columns of ``X`` are measured outputs, and the inputs of each
        model:

        - ``dict`` ``{output: [input, ...]}``, e.g. the structure of [1]_
          ``{"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]}``;
          the residual is named after the output;
        - ``dict`` ``{name: (output, [input, ...])}``: a *named* residual,
          so that one output may have several models, e.g.
          ``{"F_a": ("F", ["X", "P1"]), "F_b": ("F", ["X", "T1"])}``;
        - list of outputs (or one output): each modelled from all the columns
          that are not outputs;
        - ``None``: the last column is the output, all others its inputs.

        Columns are names for a DataFrame ``X`` with string column names, and
        integer positions otherwise. Residual columns are named
        ``residual_<name>`` (``residual_x3`` for column 3 of an array).
    n_jobs : int, default=None
        Models fitted in parallel with joblib.

    Attributes
    ----------
    estimators_ : dict
        Residual name -> fitted model.
    outputs_ : dict
        Residual name -> list of its model's input columns.
    measured_ : dict
        Residual name -> the measured output column it compares with.
    columns_ : dict
        Residual name -> ``(output position, [input positions])`` in ``X``.
    fit_times_ : dict
        Residual name -> wall-clock seconds of its model's ``fit`` (measured
        where it ran, inside its joblib worker with ``n_jobs``).
    n_features_in_ : int
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Column names of ``X`` if it was a DataFrame with string names.

    {references_mrugalski2003}

    Examples
    --------
    >>> import numpy as np
    >>> import pandas as pd
    >>> from sklearn.linear_model import LinearRegression
    >>> from gmdh_sklearn import ResidualGenerator
    >>> rng = np.random.default_rng(0)
    >>> X = pd.DataFrame(rng.normal(size=(200, 2)), columns=["u1", "u2"])
    >>> X["y"] = X["u1"] - 2 * X["u2"]
    >>> gen = ResidualGenerator(LinearRegression()).fit(X)
    >>> gen.get_feature_names_out().tolist()
    ['residual_y']
    >>> bool(np.abs(gen.transform(X)).max() < 1e-9)
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "estimator": [HasMethods(["fit", "predict"]), dict, None],
        "outputs": [dict, list, tuple, str, Integral, None],
        "n_jobs": [Integral, None],
    }
    # the generator itself consumes groups: it restarts models that do not
    __metadata_request__fit: ClassVar[dict] = {"groups": True}
    __metadata_request__transform: ClassVar[dict] = {"groups": True}

    def __init__(self, estimator=None, outputs=None, *, n_jobs=None):
        store_params(self, locals())

    # ---------------------------------------------------------- columns
    def _column_names(self):
        if hasattr(self, "feature_names_in_"):
            return [str(c) for c in self.feature_names_in_]
        return [f"x{i}" for i in range(self.n_features_in_)]

    def _resolve_outputs(self):
        """``[(name, output position, [input positions])]`` of every residual."""
        return resolve_outputs(
            self.outputs, self._column_names(), hasattr(self, "feature_names_in_")
        )

    # ------------------------------------------------------ estimators
    def _estimators_by_label(self, labels):
        """``{residual name: unfitted estimator}`` for the residuals ``labels``."""
        estimator = self.estimator
        if not isinstance(estimator, dict):
            estimator = _default_estimator() if estimator is None else estimator
            return dict.fromkeys(labels, estimator)
        keys = [str(k) for k in estimator]
        missing = [lab for lab in labels if lab not in keys]
        extra = [k for k in keys if k not in labels]
        if missing or extra:
            raise ValueError(
                f"estimator is a dict keyed by residual name, but its keys "
                f"{keys} do not match the residuals {list(labels)} (missing: "
                f"{missing}, unknown: {extra}). Give exactly one model per "
                "residual name of `outputs`."
            )
        by_label = {str(k): v for k, v in estimator.items()}
        for lab, est in by_label.items():
            if not (hasattr(est, "fit") and hasattr(est, "predict")):
                raise ValueError(
                    f"estimator[{lab!r}] is {est!r}, which is not a regressor "
                    "(it needs fit and predict); pass a scikit-learn regressor."
                )
        return {lab: by_label[lab] for lab in labels}

    def plan(self, columns):
        """The residuals that ``fit`` would build on such columns, unfitted.

        Resolves ``outputs`` and ``estimator`` without any data: a wrong
        mapping raises here the ``ValueError`` that ``fit`` would raise.

        Parameters
        ----------
        columns : int or list of str
            The number of columns of an array ``X``, or the column names of
            a DataFrame ``X``.

        Returns
        -------
        plan : dict
            Residual name -> ``(output position, [input positions], unfitted
            model)``, in residual order.
        """
        probe = clone(self)
        if isinstance(columns, Integral):
            probe.n_features_in_ = int(columns)
        else:
            probe.feature_names_in_ = np.asarray(
                [str(c) for c in columns], dtype=object
            )
            probe.n_features_in_ = len(probe.feature_names_in_)
        triples = probe._resolve_outputs()
        models = probe._estimators_by_label([t[0] for t in triples])
        return {lab: (o, list(ins), models[lab]) for lab, o, ins in triples}

    def with_n_jobs(self, n_jobs):
        """An unfitted clone whose models take ``n_jobs`` where they accept
        ``n_jobs`` and leave it at ``None`` (an explicit choice wins).

        No fitted model depends on ``n_jobs``; a caller that runs the
        generator alone on the machine hands it its workers this way.

        Parameters
        ----------
        n_jobs : int or None

        Returns
        -------
        generator : ResidualGenerator
        """
        def set_jobs(est):
            params = est.get_params(deep=False) if hasattr(est, "get_params") else {}
            if n_jobs is None or "n_jobs" not in params or params["n_jobs"] is not None:
                return est
            return clone(est).set_params(n_jobs=n_jobs)

        gen = clone(self)
        if isinstance(self.estimator, dict):
            gen.estimator = {k: set_jobs(v) for k, v in self.estimator.items()}
        elif self.estimator is not None:
            gen.estimator = set_jobs(self.estimator)
        return gen

    # ------------------------------------------------------- routing
    def get_metadata_routing(self):
        """Metadata routing: ``groups`` of ``fit`` / ``predict`` / ``transform``
        go to the wrapped estimator's ``fit`` / ``predict``.

        Returns
        -------
        routing : MetadataRouter
        """
        router = MetadataRouter(owner=self).add_self_request(self)
        for key, estimator in self._routed_estimators().items():
            router.add(
                **{key: estimator},
                method_mapping=MethodMapping()
                .add(caller="fit", callee="fit")
                .add(caller="transform", callee="predict"),
            )
        return router

    def _routed_estimators(self):
        """Routing names of the wrapped estimators: ``estimator``, or
        ``estimator_<residual name>`` for a dict of them."""
        if isinstance(self.estimator, dict):
            return {f"estimator_{k}": v for k, v in self.estimator.items()}
        estimator = _default_estimator() if self.estimator is None else self.estimator
        return {"estimator": estimator}

    def _routed(self, method, groups, label):
        """Routed params of residual ``label``'s model method, or ``None``
        (then :func:`_predict_one` / :func:`_fit_one` pass ``groups`` when the
        model accepts them, or restart it once per segment).

        With routing enabled and the estimator's ``groups`` request set
        (``set_fit_request(groups=...)``), sklearn's ``process_routing``
        decides; otherwise the estimator gets ``groups`` when its metadata
        request accepts them.
        """
        if self.estimator is None or not _routing_enabled():
            return None
        callee = "fit" if method == "fit" else "predict"
        key = f"estimator_{label}" if isinstance(self.estimator, dict) else "estimator"
        routing = get_routing_for_object(self._routed_estimators()[key])
        if (
            not isinstance(routing, MetadataRouter)
            and getattr(routing, callee).requests.get("groups") is None
        ):
            return None
        params = {} if groups is None else {"groups": groups}
        routed = dict(process_routing(self, method, **params)[key][callee])
        # a router (a Pipeline) whose steps take no groups: restarted once
        # per segment
        return routed if "groups" in routed or groups is None else None

    # ------------------------------------------------------------ fit
    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y=None, groups=None):
        """Fit one model per residual.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs and measured outputs, rows in time order.
        y : None
            Ignored (the outputs are columns of ``X``).
        groups : array-like of shape (n_samples,), default=None
            Experiment labels: models restart at every change.

        Returns
        -------
        self : ResidualGenerator
        """
        X = validate_data(self, X, reset=True, dtype=np.float64, ensure_min_features=2)
        groups = check_groups(groups, X.shape[0])
        triples = self._resolve_outputs()
        labels = [t[0] for t in triples]
        models = self._estimators_by_label(labels)
        fitted = Parallel(n_jobs=self.n_jobs)(
            delayed(_fit_one)(
                clone(models[label]), X[:, ins], X[:, o], groups,
                self._routed("fit", groups, label),
            )
            for label, o, ins in triples
        )
        names = self._column_names()
        self._triples = triples
        self.columns_ = {label: (o, list(ins)) for label, o, ins in triples}
        self.estimators_ = dict(zip(labels, [m for m, _ in fitted], strict=True))
        self.fit_times_ = dict(zip(labels, [s for _, s in fitted], strict=True))
        self.outputs_ = {label: [names[i] for i in ins] for label, _, ins in triples}
        self.measured_ = {label: names[o] for label, o, _ in triples}
        return self

    @property
    def washout_(self):
        """Largest ``washout_`` of the fitted models (0 if they have none)."""
        check_is_fitted(self, "estimators_")
        values = [getattr(m, "washout_", 0) or 0 for m in self.estimators_.values()]
        return int(max(values)) if values else 0

    def transform(self, X, groups=None):
        """Residuals ``measured - model``, one column per residual.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Columns as in ``fit``.
        groups : array-like of shape (n_samples,), default=None
            Experiment labels; models restart at every change.

        Returns
        -------
        residuals : ndarray of shape (n_samples, n_residuals)
            Columns ``get_feature_names_out()``; a DataFrame with ``X``'s
            index after ``set_output(transform="pandas")``.
        """
        check_is_fitted(self, "estimators_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        groups = check_groups(groups, X.shape[0])
        return self._residuals(X, groups)

    def _residuals(self, X, groups):
        """Residuals of validated ``X`` with validated segment labels."""
        resid = np.empty((X.shape[0], len(self._triples)))
        if X.shape[0] == 0:
            return resid
        def one(j):
            label, o, ins = self._triples[j]
            model = self.estimators_[label]
            routed = self._routed("transform", groups, label)
            resid[:, j] = X[:, o] - _predict_one(model, X[:, ins], groups, routed)

        models = [self.estimators_[label] for label, _, _ in self._triples]
        if not _networks_only(models):
            side_by_side(one, len(models), X.shape[0], gil_free=False)
            return resid
        # one BLAS thread for both (a limit set and restored per thread
        # would race): the networks' own limit, held across the threads
        from sklearn import config_context, get_config

        from ._synthesis import _single_thread

        config = get_config()  # thread-local: the caller's, in the workers

        def in_config(j):
            with config_context(**config):
                one(j)

        with _single_thread():
            side_by_side(in_config, len(models), X.shape[0], gil_free=True)
        return resid

    def _feature_names_out(self, input_features):
        check_is_fitted(self, "estimators_")
        _check_feature_names_in(self, input_features)
        return np.asarray(
            [f"residual_{name}" for name in self.outputs_], dtype=object
        )

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = False
        tags.input_tags.allow_nan = False
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags
