"""The structure chosen by the data (n_d="auto") and the clip's headroom."""

import numpy as np
import pytest
from scipy.signal import lfilter

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._structure import choose_order
from gmdh_sklearn.utils import aprbs


def _third_order_plant(n=4000, seed=0, amplitude=1.0):
    rng = np.random.default_rng(seed)
    u = amplitude * aprbs(n, rng, hold=(3, 30))
    # poles 0.9, 0.8 +- 0.3j: a third-order plant no lower order matches
    den = np.poly([0.9, 0.8 + 0.3j, 0.8 - 0.3j]).real
    y = lfilter([0.0, 0.05, 0.03, 0.01], den, u)
    return u[:, None], y + 1e-4 * rng.standard_normal(n)


def test_auto_order_finds_the_plant_order():
    X, y = _third_order_plant()
    model = DynamicGMDHRegressor(n_d="auto", neuron="narx_linear", degree=1).fit(X, y)
    crit = model.order_criteria_
    assert model.n_d_ >= 3 and model.kind_.n_d == model.n_d_
    # orders 1 and 2 cannot simulate it; the search went past the best by
    # the patience and stopped
    assert crit[model.n_d_] < 0.01 * min(crit[1], crit[2])
    assert list(crit)[:3] == [1, 2, 3] and len(crit) <= model.n_d_ + 2
    assert model.score(X, y) > 0.999
    fixed = DynamicGMDHRegressor(n_d=model.n_d_, neuron="narx_linear", degree=1)
    np.testing.assert_allclose(fixed.fit(X, y).predict(X), model.predict(X))
    assert fixed.order_criteria_ == {} and fixed.n_d_ == model.n_d_


def test_choose_order_stops_after_patience_and_raises_when_nothing_fits():
    seen = []

    def crit(n_d):
        seen.append(n_d)
        return {1: 5.0, 2: 3.0, 3: 4.0, 4: 4.5}.get(n_d, 1.0)

    assert choose_order(crit, orders=(1, 2, 3, 4, 5, 6)) == (
        2, {1: 5.0, 2: 3.0, 3: 4.0, 4: 4.5}
    )
    assert seen == [1, 2, 3, 4]

    def gaps(n_d):  # orders 3 and 4 have no admissible neuron
        if n_d in (3, 4):
            raise ValueError("no admissible neuron")
        return {1: 5.0, 2: 3.0, 5: 2.0, 6: np.inf}.get(n_d, 2.5)

    # the orders without an admissible network do not end the search
    assert choose_order(gaps, orders=(1, 2, 3, 4, 5, 6, 8, 10, 12)) == (
        5, {1: 5.0, 2: 3.0, 3: np.inf, 4: np.inf, 5: 2.0, 6: np.inf, 8: 2.5, 10: 2.5}
    )

    def none_fits(n_d):
        raise ValueError(f"no admissible neuron at {n_d}")

    with pytest.raises(ValueError, match="no admissible neuron at 1"):
        choose_order(none_fits, orders=(1, 2, 3))


def test_headroom_lets_the_free_run_extrapolate():
    """Fitted on half the amplitude, simulated on the full one: the clip at
    the training range caps the output, the headroom does not."""
    X, y = _third_order_plant(amplitude=0.5)
    X_new, y_new = _third_order_plant(seed=1)
    err = {}
    for headroom in (0.0, 1.0):
        model = DynamicGMDHRegressor(
            n_d=3, neuron="narx_linear", degree=1, headroom=headroom
        ).fit(X, y)
        err[headroom] = np.sqrt(np.mean((model.predict(X_new) - y_new) ** 2))
        if headroom == 0.0:
            assert model.predict(X_new).max() <= y.max() + 1e-9
    assert err[1.0] < 0.1 * np.std(y_new) and err[1.0] < 0.3 * err[0.0]


def test_headroom_is_for_the_narx_kinds_only():
    X, y = _third_order_plant(n=600)
    with pytest.raises(ValueError, match="does not take headroom"):
        DynamicGMDHRegressor(neuron="iir", headroom=0.1).fit(X, y)
    with pytest.raises(ValueError, match="headroom"):
        DynamicGMDHRegressor(neuron="narx", headroom=-0.1).fit(X, y)
