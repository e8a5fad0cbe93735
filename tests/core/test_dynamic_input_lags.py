"""Delayed copies of the inputs as layer-1 candidates (``input_lags``)."""

import numpy as np
import pandas as pd
import pytest
from scipy.signal import lfilter

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._dynamic import lag_inputs
from gmdh_sklearn.utils import aprbs


def _dead_time_plant(n=4000, seed=0, delay=6):
    """One input; a first-order filter of the input ``delay`` steps back,
    through a saturation: a dead time no order-1 neuron reads."""
    rng = np.random.default_rng(seed)
    u = aprbs(n, rng, hold=(3, 30))
    x = lfilter([0.3], [1, -0.7], np.r_[np.zeros(delay), u[:-delay]])
    return u[:, None], np.tanh(x) + 0.01 * rng.standard_normal(n)


def test_lag_inputs_columns_and_sequence_starts():
    X = np.arange(12.0).reshape(6, 2)
    Z = lag_inputs(X, 2, np.array([0, 4, 6]))
    assert Z.shape == (6, 6)
    np.testing.assert_array_equal(Z[:, :2], X)
    # x_j(k-1): each sequence starts at its first row (at rest)
    np.testing.assert_array_equal(Z[:, 2], [0, 0, 2, 4, 8, 8])
    np.testing.assert_array_equal(Z[:, 5], [1, 1, 1, 3, 9, 9])
    assert lag_inputs(X, 0, np.array([0, 6])) is X


def test_lags_let_a_low_order_network_read_a_dead_time():
    X, y = _dead_time_plant()
    X_new, y_new = _dead_time_plant(seed=1)
    plain = DynamicGMDHRegressor(n_d=1).fit(X, y)
    lagged = DynamicGMDHRegressor(n_d=1, input_lags=6).fit(X, y)
    assert plain.score(X_new, y_new) < 0.9
    assert lagged.score(X_new, y_new) > 0.99
    # the kept neurons read the delayed copies, named by their lag
    assert lagged.summary()["inputs"].str.contains(r"x0\(k-[1-6]\)").any()


def test_lags_respect_groups_and_names():
    X, y = _dead_time_plant(n=1200)
    groups = np.repeat([0, 1], 600)
    df = pd.DataFrame(X, columns=["u"])
    model = DynamicGMDHRegressor(n_d=1, input_lags=3).fit(df, y, groups=groups)
    whole = model.predict(df, groups=groups)
    # a new sequence starts at rest: it is simulated as a record of its own
    np.testing.assert_array_equal(whole[600:], model.predict(df.iloc[600:]))
    names = model._input_names()
    assert names == ["u", "u(k-1)", "u(k-2)", "u(k-3)"]
    assert model.n_features_in_ == 1


def test_input_lags_are_checked():
    X, y = _dead_time_plant(n=300)
    with pytest.raises(ValueError, match="not shorter than the shortest sequence"):
        DynamicGMDHRegressor(input_lags=300).fit(X, y)
    with pytest.raises(ValueError, match="candidate inputs"):
        DynamicGMDHRegressor(input_lags=200).fit(np.tile(X, (1, 6)), y)
    with pytest.raises(ValueError, match="input_lags"):
        DynamicGMDHRegressor(input_lags=-1).fit(X, y)
