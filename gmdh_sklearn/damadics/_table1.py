"""Table 1 of Mrugalski, Arinton & Korbicz (2003): three model families compared.

The paper compares an MLP, a static GMDH network and the dynamic GMDH network
by the sum of squared errors of the model output on training and validation
data, ``SSE = sum_k (y(k) - y_model(k))**2``, with the output scaled to
``[-0.8, 0.8]``. All three are used here as residual generators, so every one
is scored in *free run* (parallel model) from the inputs alone:

* **MLP** — :class:`NARXMLP`, an :class:`~sklearn.neural_network.MLPRegressor`
  on lagged inputs ``u(k) … u(k - n_lag)`` and lagged outputs
  ``y(k - 1) … y(k - n_lag)`` (NARX), trained series-parallel on the measured
  past and then simulated recursively on its own past outputs;
* **static GMDH** — :class:`gmdh_sklearn.GMDHRegressor` on the lagged inputs
  only (:func:`lag_matrix`; no output feedback, so prediction is free run by
  construction);
* **dynamic GMDH** — :class:`gmdh_sklearn.DynamicGMDHRegressor` on the raw
  inputs (its neurons hold the dynamics).

Scaling: inputs to ``[-1, 1]`` and the output to ``[-0.8, 0.8]`` by the
min/max of the training data; SSE is computed in those output units over
every sample after the washout of each record (the first ``washout``
samples of each record are the start-up transient of the actuator).

{references_mrugalski2003}
"""

import time
import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import pandas as pd
from sklearn.base import (
    BaseEstimator,
    RegressorMixin,
    TransformerMixin,
    _fit_context,
    clone,
)
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import MinMaxScaler
from sklearn.utils._param_validation import HasMethods, Interval, validate_params
from sklearn.utils.validation import check_is_fitted, validate_data

from .._docs import fill_doc, fill_text
from .._segments import check_groups, lag_matrix, segment_bounds, segment_pairs

__doc__ = fill_text(__doc__)


def _mlp_forward(mlp, x):
    """Forward pass of a fitted MLPRegressor on one row (no sklearn checks)."""
    act = {
        "tanh": np.tanh,
        "relu": lambda z: np.maximum(z, 0.0),
        "logistic": lambda z: 1.0 / (1.0 + np.exp(-z)),
        "identity": lambda z: z,
    }[mlp.activation]
    h = x
    for i, (w, b) in enumerate(zip(mlp.coefs_, mlp.intercepts_, strict=True)):
        h = h @ w + b
        if i < len(mlp.coefs_) - 1:
            h = act(h)
    return h


def _check_lag(n_lag, groups, n_samples):
    """A lag shorter than the longest sequence, or a ValueError saying so.

    A row sees its own sequence only: with ``n_lag`` at least the sequence
    length every lag repeats the sequence's first sample.
    """
    longest = int(np.diff(segment_bounds(groups, n_samples)).max(initial=0))
    if n_lag >= longest:
        raise ValueError(
            f"n_lag={n_lag} needs sequences of more than {n_lag} samples, but the "
            f"longest has {longest} sample{'s' if longest != 1 else ''}; pass "
            f"n_lag < {longest} or longer records."
        )


@fill_doc
class NARXMLP(RegressorMixin, BaseEstimator):
    """MLP-NARX: a regressor on lagged inputs and outputs, simulated in free run.

    ``fit`` trains the regressor series-parallel: the regressors of ``y(k)``
    are ``u(k) … u(k - n_lag)`` and the *measured* ``y(k-1) … y(k-n_lag)``.
    ``predict`` is a free-run (parallel-model) simulation that feeds back the
    model's own outputs, starting from zero past outputs at the start of each
    sequence, as a residual generator must. This is the MLP baseline of
    Table 1 of Mrugalski, Arinton & Korbicz (2003) [1]_.

    Parameters
    ----------
    n_lag : int, default=2
        Lags of inputs and outputs (the paper's ``n_d = 2``).
    estimator : regressor, default=None
        The model of the lag features. None: ``MLPRegressor(
        hidden_layer_sizes=(16,), activation="tanh", max_iter=400, tol=1e-6,
        random_state=random_state)``, whose fixed iteration budget makes a
        ``ConvergenceWarning`` expected (it is silenced). Any regressor
        works, e.g. a polynomial ridge pipeline gives a polynomial NARX.
    output_bound : float, default=None
        Clip every simulated output to ``[-output_bound, output_bound]``, so
        that a diverging model stays finite. None: no clip; a simulation
        that diverges (leaves ``divergence_bound_``) is NaN from that step
        to the end of its sequence.
    random_state : int, RandomState instance or None, default=None
        Seed of the default MLP (unused when ``estimator`` is given).

    Attributes
    ----------
    estimator_ : regressor
        The fitted model of the lag features.
    divergence_bound_ : float
        With ``output_bound=None``, a simulated output farther than this
        from the mean training output counts as diverged: ``1e6`` times the
        standard deviation of the training output (``1e6`` if that is 0).
    n_features_in_ : int
        Number of inputs seen during fit.
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Input names, when ``X`` has string column names.

    {references_mrugalski2003}

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.damadics import NARXMLP
    >>> u = np.repeat(np.random.default_rng(0).uniform(-1, 1, 50), 20)
    >>> y = np.zeros_like(u)
    >>> for k in range(1, u.size):
    ...     y[k] = 0.7 * y[k - 1] + 0.3 * u[k]
    >>> model = NARXMLP(n_lag=1, random_state=0).fit(u[:, None], y)
    >>> bool(model.score(u[:, None], y) > 0.95)
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_lag": [Interval(Integral, 0, None, closed="left")],
        "estimator": [HasMethods(["fit", "predict"]), None],
        "output_bound": [Interval(Real, 0, None, closed="neither"), None],
        "random_state": ["random_state"],
    }

    def __init__(
        self, n_lag=2, *, estimator=None, output_bound=None, random_state=None
    ):
        self.n_lag = n_lag
        self.estimator = estimator
        self.output_bound = output_bound
        self.random_state = random_state

    def _features(self, X, y, groups):
        past = lag_matrix(y, self.n_lag, groups=groups)[:, 1:]
        return np.hstack([lag_matrix(X, self.n_lag, groups=groups), past])

    @_fit_context(prefer_skip_nested_validation=False)  # estimator is nested
    def fit(self, X, y, groups=None):
        """Fit the regressor on the lag features of the measured data.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs; rows are time steps.
        y : array-like of shape (n_samples,)
            Measured output.
        groups : array-like of shape (n_samples,), default=None
            Sequence labels (one experiment per contiguous run); lags never
            cross a boundary.

        Returns
        -------
        self : NARXMLP
        """
        X, y = validate_data(self, X, y, y_numeric=True)
        groups = check_groups(groups, X.shape[0])
        _check_lag(self.n_lag, groups, X.shape[0])
        if self.estimator is None:
            model = MLPRegressor(
                hidden_layer_sizes=(16,),
                activation="tanh",
                max_iter=400,
                tol=1e-6,
                random_state=self.random_state,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                self.estimator_ = model.fit(self._features(X, y, groups), y)
        else:
            self.estimator_ = clone(self.estimator).fit(self._features(X, y, groups), y)
        self._y_mean = float(np.mean(y))
        self.divergence_bound_ = 1e6 * (float(np.std(y)) or 1.0)
        return self

    def simulator(self):
        """The free run of :meth:`predict` resumed block by block (the
        protocol of :meth:`gmdh_sklearn.FaultDetector.stream`).

        Returns
        -------
        simulator : object
            ``update(X_block)`` -> the rows of ``predict`` on the whole
            record; ``reset()`` starts a new sequence.
        """
        check_is_fitted(self)
        return _NARXMLPSimulator(self)

    def predict(self, X, groups=None):
        """Free-run simulation, restarting at each sequence boundary.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs; rows are time steps.
        groups : array-like of shape (n_samples,), default=None
            Sequence labels; each sequence starts from zero past outputs.

        Returns
        -------
        y_pred : ndarray of shape (n_samples,)
            Simulated output.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        groups = check_groups(groups, X.shape[0])
        lagged = lag_matrix(X, self.n_lag, groups=groups)
        model = self.estimator_

        def step(row):
            if isinstance(model, MLPRegressor):
                # model.predict's arithmetic without its per-call checks,
                # which would dominate a one-row-per-step loop.
                return _mlp_forward(model, row)[0, 0]
            return np.ravel(model.predict(row))[0]

        bound = self.output_bound
        y_pred = np.full(X.shape[0], np.nan)
        with np.errstate(over="ignore", invalid="ignore"):
            for a, b in segment_pairs(segment_bounds(groups, X.shape[0])):
                past = np.zeros(self.n_lag)
                for k in range(a, b):
                    yk = float(step(np.concatenate([lagged[k], past])[None, :]))
                    if bound is not None:
                        yk = min(max(yk, -bound), bound)
                    elif not abs(yk - self._y_mean) <= self.divergence_bound_:
                        break  # diverged (or NaN): NaN to the end of the sequence
                    y_pred[k] = yk
                    past = np.concatenate([[yk], past[:-1]])
        return y_pred


class _NARXMLPSimulator:
    """:meth:`NARXMLP.predict`'s free run, resumed block by block: the last
    ``n_lag`` input rows of the segment, the fed-back outputs and whether
    the run diverged (NaN to the end of the segment)."""

    def __init__(self, model):
        self.model = model
        self.reset()

    def reset(self):
        self.rows = None
        self.past = np.zeros(self.model.n_lag)
        self.diverged = False
        return self

    def update(self, X):
        model, n_lag = self.model, self.model.n_lag
        X = np.asarray(X, dtype=float)
        h = 0 if self.rows is None else self.rows.shape[0]
        ext = X if self.rows is None else np.concatenate([self.rows, X])
        lagged = lag_matrix(ext, n_lag)[h:]
        if n_lag:
            self.rows = ext[-n_lag:].copy()
        est, bound = model.estimator_, model.output_bound
        y_pred = np.full(X.shape[0], np.nan)
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(X.shape[0]):
                if self.diverged:
                    break
                row = np.concatenate([lagged[k], self.past])[None, :]
                yk = float(_mlp_forward(est, row)[0, 0] if isinstance(
                    est, MLPRegressor) else np.ravel(est.predict(row))[0])
                if bound is not None:
                    yk = min(max(yk, -bound), bound)
                elif not abs(yk - model._y_mean) <= model.divergence_bound_:
                    self.diverged = True
                    break
                y_pred[k] = yk
                self.past = np.concatenate([[yk], self.past[:-1]])
        return y_pred


def _washout_mask(groups, n, washout):
    mask = np.ones(n, dtype=bool)
    for a, b in segment_pairs(segment_bounds(groups, n)):
        mask[a : min(b, a + washout)] = False
    return mask


@validate_params(
    {
        "train": [tuple],
        "valid": [tuple],
        "outputs": [dict],
        "dynamic": [HasMethods(["fit", "predict"])],
        "static": [HasMethods(["fit", "predict"])],
        "n_lag": [Interval(Integral, 0, None, closed="left")],
        "washout": [Interval(Integral, 0, None, closed="left")],
        "random_state": ["random_state"],
        "progress": [callable, None],
        "fitted": [dict, None],
    },
    prefer_skip_nested_validation=False,
)
def table1(
    train,
    valid,
    *,
    outputs,
    dynamic,
    static,
    n_lag=2,
    washout=20,
    random_state=None,
    progress=None,
    fitted=None,
):
    """SSE on training and validation data of MLP, static and dynamic GMDH.

    Parameters
    ----------
    train, valid : tuple (DataFrame, ndarray)
        ``(records, groups)``: fault-free records (columns include every
        model input and output) and their sequence labels.
    outputs : mapping
        ``{output: [inputs]}``, e.g. ``{"F": ["X", "P1", "P2", "T1"]}``.
    dynamic, static : estimator
        Unfitted :class:`DynamicGMDHRegressor` and :class:`GMDHRegressor`
        (cloned per output); give them a ``random_state`` for a
        reproducible table (the static network's split is drawn at random).
    n_lag : int, default=2
        Lags for the MLP and the static GMDH.
    washout : int, default=20
        Samples dropped after each record start before summing squares.
    random_state : int, optional
        Seed of the MLP.
    progress : callable, optional
        ``progress(message)`` for status lines.
    fitted : mapping, default=None
        ``{output: (model, fit_s)}``: a dynamic GMDH network of ``output``
        already fitted on ``train`` (its raw input columns ``outputs[output]``,
        with the training groups) in place of a fit of ``dynamic``, e.g. the
        final refit of a :class:`~gmdh_sklearn.FaultDetector` whose estimator
        has ``dynamic``'s parameters, with the seconds that fit took. The
        network scales its inputs and output by the training min/max itself,
        as the scaling here does, so it is the network a fit of ``dynamic``
        on the scaled data grows; its predictions are scaled like the
        measured output before the SSE.

    Returns
    -------
    table : DataFrame
        One row per (output, model): ``SSE_t``, ``SSE_v``, ``n_t``, ``n_v``
        (samples summed), ``fit_s`` (fit time in seconds).
        ``table.attrs["given_fits"]`` lists the outputs whose dynamic GMDH
        came from ``fitted``.
    predictions : dict
        ``{(output, model): (y_valid_scaled, yhat_valid_scaled)}`` for plots.
    """
    Xt, gt = train
    Xv, gv = valid
    rows, preds = [], {}
    mt = _washout_mask(gt, len(Xt), washout)
    mv = _washout_mask(gv, len(Xv), washout)
    for out, ins in outputs.items():
        xs = MinMaxScaler((-1.0, 1.0)).fit(Xt[ins].to_numpy(float))
        ys = MinMaxScaler((-0.8, 0.8)).fit(Xt[[out]].to_numpy(float))
        Ut, Uv = (
            xs.transform(Xt[ins].to_numpy(float)),
            xs.transform(Xv[ins].to_numpy(float)),
        )
        yt = ys.transform(Xt[[out]].to_numpy(float)).ravel()
        yv = ys.transform(Xv[[out]].to_numpy(float)).ravel()
        models = {  # name: (unfitted model, fitted on lagged inputs?)
            "MLP (NARX, free run)": (
                # The bound keeps a diverging NARX finite (scaled units).
                NARXMLP(n_lag, output_bound=5.0, random_state=random_state),
                False,
            ),
            "static GMDH (lagged inputs)": (clone(static), True),
            "dynamic GMDH": (clone(dynamic), False),
        }
        for name, (model, lagged) in models.items():
            if name == "dynamic GMDH" and fitted is not None and out in fitted:
                if progress:
                    progress(f"Table 1: {name} for {out}: the given fitted network")
                net, fit_s = fitted[out]
                Rt, Rv = Xt[ins].to_numpy(float), Xv[ins].to_numpy(float)
                pt, pv = (
                    ys.transform(np.reshape(net.predict(R, groups=g), (-1, 1)))
                    for R, g in ((Rt, gt), (Rv, gv))
                )
            elif lagged:
                if progress:
                    progress(f"Table 1: fitting {name} for {out}")
                Ft = lag_matrix(Ut, n_lag, groups=gt)
                Fv = lag_matrix(Uv, n_lag, groups=gv)
                t0 = time.perf_counter()
                model.fit(Ft, yt)
                fit_s = time.perf_counter() - t0
                pt, pv = model.predict(Ft), model.predict(Fv)
            else:
                if progress:
                    progress(f"Table 1: fitting {name} for {out}")
                t0 = time.perf_counter()
                model.fit(Ut, yt, groups=gt)
                fit_s = time.perf_counter() - t0
                pt, pv = model.predict(Ut, groups=gt), model.predict(Uv, groups=gv)
            pt, pv = np.asarray(pt, float).ravel(), np.asarray(pv, float).ravel()
            rows.append(
                {
                    "output": out,
                    "model": name,
                    "SSE_t": float(np.sum((yt[mt] - pt[mt]) ** 2)),
                    "SSE_v": float(np.sum((yv[mv] - pv[mv]) ** 2)),
                    "n_t": int(mt.sum()),
                    "n_v": int(mv.sum()),
                    "fit_s": fit_s,
                }
            )
            preds[(out, name)] = (yv, pv)
    table = pd.DataFrame(rows)
    # which dynamic GMDH rows are given fits (their fit_s is that fit's)
    table.attrs["given_fits"] = [o for o in outputs if fitted and o in fitted]
    return table, preds


class LagFeatures(TransformerMixin, BaseEstimator):
    """Stack ``u(k), u(k-1), …, u(k-n_lag)`` of every column (one record).

    A stateless transformer that turns a static regressor into a model on
    lagged inputs (an FIR-type dynamic model without output feedback). The
    first sample is repeated before the start, so the output has one row
    per input row; the first ``n_lag`` rows are a transient (``washout_``).

    Parameters
    ----------
    n_lag : int, default=2

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.damadics._table1 import LagFeatures
    >>> LagFeatures(1).fit_transform(np.arange(3.0)[:, None]).tolist()
    [[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]]
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_lag": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(self, n_lag=2):
        self.n_lag = n_lag

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Check ``X``; nothing to learn."""
        X = validate_data(self, X, dtype=np.float64)
        _check_lag(self.n_lag, None, X.shape[0])
        self.washout_ = int(self.n_lag)
        return self

    def transform(self, X):
        """Lagged copies of the columns, lag 0 first."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return lag_matrix(X, self.n_lag)
