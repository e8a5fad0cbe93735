"""scikit-learn's estimator checks over every estimator of the package.

Other modules' owners append to :data:`ESTIMATORS` (instances with small,
fast settings) and, for checks an estimator cannot pass by design, to
:data:`EXPECTED_FAILED_CHECKS` (``{estimator class name: {check name:
reason}}``). GMDHRegressor passes every check with no expected failure.
"""

import pytest
from sklearn.linear_model import LinearRegression
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.estimator_checks import parametrize_with_checks

from gmdh_sklearn import (
    DynamicGMDHRegressor,
    FaultDetector,
    FaultIsolator,
    GMDHRegressor,
    ResidualGenerator,
)
from gmdh_sklearn.utils.estimator_checks import yield_dynamic_checks

#: Estimator instances under test (fast settings, deterministic).
ESTIMATORS = [
    GMDHRegressor(random_state=0),
    # sklearn's checks fit on 10-30 i.i.d. rows: n_d=1 keeps a neuron at 6
    # parameters (fittable on 10 rows), and alpha=1e-3 keeps the step-shaped
    # targets of some checks from producing a pole exactly at 1 (an
    # integrator, inadmissible, so no neuron would survive).
    DynamicGMDHRegressor(n_d=1, alpha=1e-3),
    # delayed copies of the inputs as layer-1 candidates
    DynamicGMDHRegressor(n_d=1, alpha=1e-3, input_lags=2),
    # the order chosen by the data, the clip widened (issue 19's setting,
    # degree 1 for the checks' 10-30 rows)
    DynamicGMDHRegressor(neuron="narx_linear", n_d="auto", degree=1, headroom=0.25),
    # outputs=None: the last column is the output, the others its inputs. The
    # wrapped model is LinearRegression because the checks fit on 10-30 rows,
    # which cv=5 folds (and fault labels in the checks' y) cut to 2-6 rows:
    # too few for any dynamic network. The detector logic is model-agnostic;
    # tests/test_detector.py runs it with DynamicGMDHRegressor.
    FaultDetector(LinearRegression()),
    # structure selection: candidates fitted on the same folds, one kept
    FaultDetector([LinearRegression(fit_intercept=False), LinearRegression()]),
    ResidualGenerator(LinearRegression()),
    # The checks' rows are i.i.d. samples, not time: one-sample windows and
    # no smoothing make every row its own sample (tests/test_isolator.py
    # checks the windows); a tree instead of the default gradient boosting
    # keeps the ~55 checks under a second. No expected failure.
    FaultIsolator(
        classifier=DecisionTreeClassifier(random_state=0), windows=(1,), smoothing=1
    ),
]

#: Dynamic (time-series) estimators: checked by gmdh_sklearn's own checks.
DYNAMIC_ESTIMATORS = [
    DynamicGMDHRegressor(n_select=4, max_layers=3),
    DynamicGMDHRegressor(n_select=4, max_layers=3, input_lags=3),
    # the system-identification setting (benchmarks/results/sysid.md) at
    # degree 2: at degree 3 the fit on A + A with groups matches the fit on A
    # to 5e-8 only (the rounding of an ill-conditioned Gram summed in another
    # order), not to check_groups_reset's 1e-9
    DynamicGMDHRegressor(
        neuron="narx_linear", n_d="auto", degree=2, headroom=0.25, max_layers=1
    ),
]

_ROWS_ARE_TIME = (
    "rows are time steps: a dynamic model's prediction at row k depends on "
    "the rows before it, so reordering or subsetting the rows changes it"
)

#: ``{class name: {check name: reason}}`` for checks that cannot hold.
EXPECTED_FAILED_CHECKS = {
    "DynamicGMDHRegressor": {
        "check_methods_sample_order_invariance": _ROWS_ARE_TIME,
        "check_methods_subset_invariance": _ROWS_ARE_TIME,
        "check_sample_weight_equivalence_on_dense_data": (
            "rows are time steps: repeating a row inserts time steps into the "
            "sequence (and the check shuffles the rows), which changes the "
            "dynamics; an integer weight only scales that row's equation"
        ),
    },
    "FaultDetector": dict.fromkeys(
        ("check_estimators_dtypes", "check_classifier_data_not_an_array"),
        "y holds fault labels (nonzero = faulty row, excluded from fitting); "
        "this check's y is nonzero on every row, so no fault-free row is left "
        "and fit raises a ValueError by design",
    ),
}


def _expected_failed_checks(estimator):
    return EXPECTED_FAILED_CHECKS.get(type(estimator).__name__, {})


@parametrize_with_checks(ESTIMATORS, expected_failed_checks=_expected_failed_checks)
def test_sklearn_compatible_estimator(estimator, check):
    check(estimator)


def test_gmdh_regressor_has_no_expected_failures():
    assert not _expected_failed_checks(GMDHRegressor())


@pytest.mark.parametrize(
    ("estimator", "check"),
    [pair for est in DYNAMIC_ESTIMATORS for pair in yield_dynamic_checks(est)],
    ids=lambda v: getattr(v, "__name__", type(v).__name__),
)
def test_dynamic_estimator_checks(estimator, check):
    check(type(estimator).__name__, estimator)
