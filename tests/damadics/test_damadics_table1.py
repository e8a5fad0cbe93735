"""Table 1's baselines: NARXMLP (MLP-NARX in free run), LagFeatures, lag_matrix."""

import numpy as np
import pytest
from sklearn.linear_model import LinearRegression, Ridge
from sklearn.utils.estimator_checks import parametrize_with_checks

from gmdh_sklearn._segments import lag_matrix
from gmdh_sklearn.damadics import NARXMLP, LagFeatures

_ROWS_ARE_TIME = (
    "rows are time steps: the output at row k depends on the rows before it "
    "(lags, free run), so reordering or subsetting the rows changes it"
)
_EXPECTED = {
    "check_methods_sample_order_invariance": _ROWS_ARE_TIME,
    "check_methods_subset_invariance": _ROWS_ARE_TIME,
}


def _expected_failed(estimator):
    return _EXPECTED


# Ridge keeps the checks fast; the default MLP runs them in the slow test below.
@parametrize_with_checks(
    [NARXMLP(n_lag=1, estimator=Ridge()), LagFeatures(2)],
    expected_failed_checks=_expected_failed,
)
def test_sklearn_compatible(estimator, check):
    check(estimator)


@pytest.mark.slow
def test_default_mlp_passes_sklearn_checks():
    from sklearn.utils.estimator_checks import check_estimator

    results = check_estimator(
        NARXMLP(n_lag=1, random_state=0),
        expected_failed_checks=_EXPECTED,
        on_fail=None,
    )
    assert [r["check_name"] for r in results if r["status"] == "failed"] == []


def _arx(u, a=0.7, b=0.3):
    y = np.zeros_like(u)
    for k in range(1, u.size):
        y[k] = a * y[k - 1] + b * u[k]
    return y


def _steps(n_steps, seed=0):
    u = np.repeat(np.random.default_rng(seed).uniform(-0.5, 0.5, n_steps), 20)
    u[:20] = 0.0  # at rest at the start: the zero initial past is exact
    return u


def test_free_run_reproduces_an_arx_system_exactly():
    # y(k) = 0.7 y(k-1) + 0.3 u(k) is linear in the NARX regressors, so a
    # linear regression recovers it and the free run equals the system.
    u = _steps(50)
    y = _arx(u)
    model = NARXMLP(n_lag=1, estimator=LinearRegression()).fit(u[:, None], y)
    np.testing.assert_allclose(model.estimator_.coef_, [0.3, 0.0, 0.7], atol=1e-10)
    u_new = _steps(30, seed=1)
    np.testing.assert_allclose(model.predict(u_new[:, None]), _arx(u_new), atol=1e-9)


@pytest.mark.slow
def test_default_mlp_tracks_the_arx_system():
    u = _steps(100)
    y = _arx(u)
    yhat = NARXMLP(n_lag=1, random_state=0).fit(u[:, None], y).predict(u[:, None])
    assert yhat.shape == y.shape
    assert np.sqrt(np.mean((yhat[10:] - y[10:]) ** 2)) < 0.1 * np.std(y)


@pytest.mark.slow
def test_each_sequence_restarts_from_zero_past():
    u = _steps(40)
    y = _arx(u)
    groups = np.repeat([0, 1], [300, 500])
    model = NARXMLP(n_lag=2, estimator=LinearRegression()).fit(u[:, None], y)
    joint = model.predict(u[:, None], groups=groups)
    apart = np.r_[model.predict(u[:300, None]), model.predict(u[300:, None])]
    np.testing.assert_array_equal(joint, apart)
    with pytest.raises(ValueError, match="groups"):
        model.predict(u[:, None], groups=groups[:-1])


@pytest.mark.slow
def test_a_diverging_model_is_nan_or_bounded():
    u = np.r_[0.0, np.ones(59)]
    y = _arx(u, a=1.5)  # unstable: the free run grows by 1.5 per step
    unbounded = NARXMLP(n_lag=1, estimator=LinearRegression()).fit(u[:, None], y)
    assert unbounded.divergence_bound_ == pytest.approx(1e6 * np.std(y))
    pred = unbounded.predict(np.ones((3000, 1)))
    assert np.isnan(pred).any()
    first_nan = int(np.argmax(np.isnan(pred)))
    assert first_nan > 60
    assert np.all(np.isfinite(pred[:first_nan])) and np.all(np.isnan(pred[first_nan:]))
    # the last finite step lies within the bound, the next would leave it
    last = abs(pred[first_nan - 1] - np.mean(y))
    assert unbounded.divergence_bound_ / 1.5 < last <= unbounded.divergence_bound_
    bounded = unbounded.set_params(output_bound=10.0)
    pred = bounded.predict(np.ones((3000, 1)))
    assert np.all(np.abs(pred) <= 10.0) and pred[-1] == 10.0


def test_lag_matrix_blocks_and_short_segments():
    U = np.arange(10.0).reshape(5, 2)
    np.testing.assert_array_equal(lag_matrix(U, 0), U)
    L = lag_matrix(U, 3, groups=[0, 0, 1, 1, 1])
    # block j = lag j of both columns; a segment shorter than the lag
    # repeats its first row
    np.testing.assert_array_equal(L[:2, 6:], [[0, 1], [0, 1]])
    np.testing.assert_array_equal(L[2:, 2:4], [[4, 5], [4, 5], [6, 7]])
    with pytest.raises(ValueError, match="n_lag must be an int >= 0"):
        lag_matrix(U, -1)
    np.testing.assert_array_equal(LagFeatures(3).fit_transform(U), lag_matrix(U, 3))
