"""Table 1 of the seed paper: identification quality of three model families.

The seed compares an MLP, a static GMDH network and the dynamic GMDH network
by the sum of squared errors of the model output on training and validation
data, ``SSE = sum_k (y(k) - y_model(k))**2``, with the output scaled to
``[-0.8, 0.8]`` (seed §4). All three are used here as residual generators,
so every one is scored in *free run* (parallel model) from the inputs alone:

* **MLP** — :class:`sklearn.neural_network.MLPRegressor` on lagged inputs
  ``u(k) … u(k - n_lag)`` and lagged outputs ``y(k - 1) … y(k - n_lag)``
  (NARX), trained series-parallel on the measured past and then simulated
  recursively on its own past outputs;
* **static GMDH** — :class:`gmdh_sklearn.GMDHRegressor` on the lagged inputs
  only (no output feedback, so prediction is free run by construction);
* **dynamic GMDH** — :class:`gmdh_sklearn.DynamicGMDHRegressor` on the raw
  inputs (its neurons hold the dynamics).

Scaling: inputs to ``[-1, 1]`` and the output to ``[-0.8, 0.8]`` by the
min/max of the training data; SSE is computed in those output units over
every sample after the washout of each record (the first ``washout``
samples of each record are the start-up transient of the actuator).
"""

import time
import warnings
from numbers import Integral

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import MinMaxScaler
from sklearn.utils.validation import validate_data

from .._segments import segment_bounds, segment_pairs


def lag_matrix(U, n_lag, groups=None):
    """Stack ``U(k), U(k-1), …, U(k-n_lag)`` column blocks, per sequence.

    Before the start of each sequence the first sample is repeated, so the
    output keeps one row per input row (those rows lie in the washout).

    Parameters
    ----------
    U : ndarray of shape (n_samples, n_features)
    n_lag : int
    groups : array-like of shape (n_samples,), optional
        Sequence labels; lags never cross a boundary.

    Returns
    -------
    L : ndarray of shape (n_samples, n_features * (n_lag + 1))

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn.damadics._table1 import lag_matrix
    >>> lag_matrix(np.arange(3.0)[:, None], 1).tolist()
    [[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]]
    """
    U = np.asarray(U, dtype=float)
    if U.ndim == 1:
        U = U[:, None]
    out = np.empty((U.shape[0], U.shape[1] * (n_lag + 1)))
    for a, b in segment_pairs(segment_bounds(groups, U.shape[0])):
        seg = U[a:b]
        for j in range(n_lag + 1):
            shifted = np.empty_like(seg)
            shifted[j:] = seg[: seg.shape[0] - j]
            shifted[:j] = seg[0]
            out[a:b, j * U.shape[1] : (j + 1) * U.shape[1]] = shifted
    return out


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


class NARXMLP:
    """MLP on lagged inputs and outputs, simulated recursively (free run).

    Works in scaled units; ``fit`` uses the measured past (series-parallel),
    ``predict`` feeds back its own outputs (parallel model), as a residual
    generator must.

    Parameters
    ----------
    n_lag : int, default=2
        Lags of inputs and outputs (the seed's ``n_d = 2``).
    mlp : MLPRegressor, optional
        The network; defaults to one hidden layer of 16 tanh units.
    random_state : int, optional
    """

    def __init__(self, n_lag=2, mlp=None, random_state=None):
        self.n_lag = n_lag
        self.mlp = mlp
        self.random_state = random_state

    def fit(self, U, y, groups=None):
        """Fit on inputs ``U`` (scaled) and output ``y`` (scaled)."""
        U = np.asarray(U, dtype=float)
        y = np.asarray(y, dtype=float).ravel()
        Lu = lag_matrix(U, self.n_lag, groups)
        Ly = lag_matrix(y[:, None], self.n_lag, groups)[:, 1:]
        mlp = (
            self.mlp
            if self.mlp is not None
            else MLPRegressor(
                hidden_layer_sizes=(16,),
                activation="tanh",
                max_iter=400,
                tol=1e-6,
                random_state=self.random_state,
            )
        )
        # A fixed iteration budget keeps Table 1 fast; not converging to
        # tol=1e-6 within it is expected and not worth a warning per fit.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.mlp_ = clone(mlp).fit(np.hstack([Lu, Ly]), y)
        return self

    def predict(self, U, groups=None):
        """Free-run simulation, restarting at each sequence boundary."""
        U = np.asarray(U, dtype=float)
        Lu = lag_matrix(U, self.n_lag, groups)
        yhat = np.empty(U.shape[0])
        for a, b in segment_pairs(segment_bounds(groups, U.shape[0])):
            past = np.zeros(self.n_lag)
            for k in range(a, b):
                x = np.concatenate([Lu[k], past])
                yk = float(_mlp_forward(self.mlp_, x[None, :])[0, 0])
                yk = min(max(yk, -5.0), 5.0)  # a diverging NARX stays finite
                yhat[k] = yk
                past = np.concatenate([[yk], past[:-1]])
            if b - a > 0:
                # The fixed zero start is a cold start; the washout drops it.
                pass
        return yhat


def _washout_mask(groups, n, washout):
    mask = np.ones(n, dtype=bool)
    for a, b in segment_pairs(segment_bounds(groups, n)):
        mask[a : min(b, a + washout)] = False
    return mask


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
        (cloned per output).
    n_lag : int, default=2
        Lags for the MLP and the static GMDH.
    washout : int, default=20
        Samples dropped after each record start before summing squares.
    random_state : int, optional
        Seed of the MLP.
    progress : callable, optional
        ``progress(message)`` for status lines.

    Returns
    -------
    table : DataFrame
        One row per (output, model): ``SSE_t``, ``SSE_v``, ``n_t``, ``n_v``
        (samples summed), ``fit_s`` (fit time in seconds).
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
        models = {
            "MLP (NARX, free run)": (
                NARXMLP(n_lag, random_state=random_state),
                False,
                False,
            ),
            "static GMDH (lagged inputs)": (clone(static), True, False),
            "dynamic GMDH": (clone(dynamic), False, True),
        }
        for name, (model, lagged, grouped) in models.items():
            if progress:
                progress(f"Table 1: fitting {name} for {out}")
            t0 = time.perf_counter()
            if lagged:
                model.fit(lag_matrix(Ut, n_lag, gt), yt)
                pt, pv = (
                    model.predict(lag_matrix(Ut, n_lag, gt)),
                    model.predict(lag_matrix(Uv, n_lag, gv)),
                )
            elif grouped:
                model.fit(Ut, yt, groups=gt)
                pt, pv = model.predict(Ut, groups=gt), model.predict(Uv, groups=gv)
            else:
                model.fit(Ut, yt, groups=gt)
                pt, pv = model.predict(Ut, groups=gt), model.predict(Uv, groups=gv)
            fit_s = time.perf_counter() - t0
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
    return pd.DataFrame(rows), preds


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

    def __init__(self, n_lag=2):
        self.n_lag = n_lag

    def fit(self, X, y=None):
        """Check ``X``; nothing to learn."""
        X = validate_data(self, X, dtype=np.float64)
        if not isinstance(self.n_lag, Integral) or self.n_lag < 0:
            raise ValueError(f"n_lag must be an int >= 0, got {self.n_lag!r}.")
        self.washout_ = int(self.n_lag)
        return self

    def transform(self, X):
        """Lagged copies of the columns, lag 0 first."""
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return lag_matrix(X, self.n_lag)
