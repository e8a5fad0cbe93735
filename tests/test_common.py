"""scikit-learn's estimator checks over every estimator of the package.

Other modules' owners append to :data:`ESTIMATORS` (instances with small,
fast settings) and, for checks an estimator cannot pass by design, to
:data:`EXPECTED_FAILED_CHECKS` (``{estimator class name: {check name:
reason}}``). GMDHRegressor passes every check with no expected failure.
"""

from sklearn.utils.estimator_checks import parametrize_with_checks

from gmdh_sklearn import GMDHRegressor

#: Estimator instances under test (fast settings, deterministic).
ESTIMATORS = [
    GMDHRegressor(random_state=0),
]

#: ``{class name: {check name: reason}}`` for checks that cannot hold.
EXPECTED_FAILED_CHECKS = {}


def _expected_failed_checks(estimator):
    return EXPECTED_FAILED_CHECKS.get(type(estimator).__name__, {})


@parametrize_with_checks(ESTIMATORS, expected_failed_checks=_expected_failed_checks)
def test_sklearn_compatible_estimator(estimator, check):
    check(estimator)


def test_gmdh_regressor_has_no_expected_failures():
    assert not _expected_failed_checks(GMDHRegressor())
