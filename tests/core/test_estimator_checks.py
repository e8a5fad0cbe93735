"""The dynamic-estimator checks pass on DynamicGMDHRegressor and catch faults."""

import numpy as np
import pytest

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn.utils.estimator_checks import (
    check_bounded_output,
    check_causal_prefix,
    check_dynamic_estimator,
    check_groups_reset,
    check_nd0_equals_static,
    check_pickle_roundtrip,
    make_dynamic_data,
    yield_dynamic_checks,
)

# the default iir network is checked in tests/test_common.py; here the
# feedback kind and the refinements
FEEDBACK = DynamicGMDHRegressor(neuron="output_feedback_poly")
REFINED = DynamicGMDHRegressor(n_select=3, refinement="iv+oe")
NARX_KINDS = [
    DynamicGMDHRegressor(neuron=kind, n_select=4)
    for kind in ("narx_auto", "narx_rational", "narx_auto_increment")
]


@pytest.mark.parametrize(
    ("estimator", "check"),
    [
        *yield_dynamic_checks(FEEDBACK),
        # n_d=0 makes a NARX neuron a static polynomial, not GMDHRegressor's
        # tanh neuron: check_nd0_equals_static does not apply
        *(
            (e, c)
            for narx in NARX_KINDS
            for e, c in yield_dynamic_checks(narx)
            if c is not check_nd0_equals_static
        ),
        (REFINED, check_groups_reset),
    ],
    ids=lambda v: v.__name__ if callable(v) and hasattr(v, "__name__") else "",
)
def test_dynamic_checks_pass(estimator, check):
    check(type(estimator).__name__, estimator)


def test_check_dynamic_estimator_runs_all():
    check_dynamic_estimator(DynamicGMDHRegressor(n_select=2, max_layers=1))


def test_make_dynamic_data_is_dynamic():
    X, y = make_dynamic_data(n_samples=300)
    assert X.shape == (300, 3) and y.shape == (300,)
    # the output lags the input: static correlation is weaker than lagged
    lagged = np.corrcoef(X[:-2, 0], y[2:])[0, 1]
    assert lagged > np.corrcoef(X[:, 0], y)[0, 1]


# --------------------------------------------------------------------------
# each check fails on an estimator that violates its property


class LooksAhead(DynamicGMDHRegressor):
    def predict(self, X, groups=None):
        out = super().predict(X, groups)
        return np.convolve(out, np.ones(5) / 5, mode="same")  # reads k+1, k+2


class IgnoresGroups(DynamicGMDHRegressor):
    def predict(self, X, groups=None):
        return super().predict(X)


class Integrator(DynamicGMDHRegressor):
    def predict(self, X, groups=None):
        return np.cumsum(np.asarray(X)[:, 0])


class ForgetsOnPickle(DynamicGMDHRegressor):
    def __getstate__(self):
        state = dict(super().__getstate__())
        state["y_min_"] = state["y_min_"] + 1e-3
        return state


class NotStaticAtZero(DynamicGMDHRegressor):
    def predict(self, X, groups=None):
        return super().predict(X, groups) + 1e-3 * (self.n_d == 0)


@pytest.mark.parametrize(
    ("cls", "check"),
    [
        (LooksAhead, check_causal_prefix),
        (IgnoresGroups, check_groups_reset),
        (Integrator, check_bounded_output),
        (ForgetsOnPickle, check_pickle_roundtrip),
        (NotStaticAtZero, check_nd0_equals_static),
    ],
)
def test_checks_catch_violations(cls, check):
    with pytest.raises(AssertionError):
        check(cls.__name__, cls(n_select=2, max_layers=1))
