"""Per-residual models and structure selection by cross-validation.

``ResidualGenerator(estimator={name: model})`` and
``FaultDetector(estimator=[candidate, ...])``.
"""

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from sklearn import config_context
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import PolynomialFeatures
from test_detector import FirstOrderOE, plant  # same directory (rootdir sys.path)

from gmdh_sklearn import FaultDetector, ResidualGenerator

OUTPUTS = {"y_dyn": ["u1", "u2"], "y_sq": ["u1", "u2"]}
NOISE = 0.02


def square_plant(n, seed):
    """``y_dyn``: a first-order filter of the inputs (FirstOrderOE's class);
    ``y_sq``: a static square (a quadratic pipeline's class)."""
    df = plant(n, seed, noise=NOISE)
    rng = np.random.default_rng(seed + 7)
    out = pd.DataFrame({"u1": df["u1"], "u2": df["u2"], "y_dyn": df["y1"]})
    out["y_sq"] = df["u1"] ** 2 - 0.5 * df["u2"] + NOISE * rng.normal(size=n)
    return out


def quadratic():
    return make_pipeline(PolynomialFeatures(2), LinearRegression())


@pytest.fixture(scope="module")
def data():
    return square_plant(3000, seed=3), np.repeat(np.arange(6), 500)


@pytest.fixture(scope="module")
def selected(data):
    X, groups = data
    det = FaultDetector([FirstOrderOE(), quadratic()], OUTPUTS, cv=3)
    return det.fit(X, groups=groups)


def test_each_residual_keeps_the_candidate_of_its_plant(selected):
    assert selected.selected_ == {"y_dyn": 0, "y_sq": 1}
    err = selected.candidate_errors_
    assert err.shape == (2, 2)
    # the right structure simulates at the noise level, the wrong one not
    assert err[0, 0] < 1.5 * NOISE and err[1, 1] < 1.5 * NOISE
    assert err[1, 0] > 3 * err[0, 0] and err[0, 1] > 3 * err[1, 1]
    models = selected.generator_.estimators_
    assert isinstance(models["y_dyn"], FirstOrderOE)
    assert models["y_sq"].steps[0][0] == "polynomialfeatures"
    # the refit holds the kept candidates, per residual
    assert set(selected.generator_.estimator) == {"y_dyn", "y_sq"}


def test_selection_equals_the_per_residual_detector(data, selected):
    """Selection changes nothing but the choice: the detector given the kept
    models as a dict has the same folds, residuals and thresholds."""
    X, groups = data
    direct = FaultDetector(
        {"y_dyn": FirstOrderOE(), "y_sq": quadratic()}, OUTPUTS, cv=3
    ).fit(X, groups=groups)
    assert_allclose(direct.residual_bands_, selected.residual_bands_, rtol=1e-12)
    assert_allclose(direct.scales_, selected.scales_, rtol=1e-12)
    assert_array_equal(
        np.isnan(direct.oof_residuals_), np.isnan(selected.oof_residuals_)
    )
    assert_allclose(
        np.nan_to_num(direct.oof_residuals_), np.nan_to_num(selected.oof_residuals_),
        rtol=1e-12, atol=1e-14,
    )
    assert direct.washout_ == selected.washout_ == 40
    assert_array_equal(direct.predict(X), selected.predict(X))
    assert direct.selected_ == {"y_dyn": 0, "y_sq": 0}


def test_one_candidate_is_the_plain_detector(data):
    X, groups = data
    single = FaultDetector(FirstOrderOE(), OUTPUTS, cv=3).fit(X, groups=groups)
    listed = FaultDetector([FirstOrderOE()], OUTPUTS, cv=3).fit(X, groups=groups)
    assert_array_equal(single.residual_bands_, listed.residual_bands_)
    assert single.candidate_errors_.shape == (1, 2)
    assert single.selected_ == listed.selected_ == {"y_dyn": 0, "y_sq": 0}
    # every residual kept the same candidate: the refit holds it as given
    assert isinstance(listed.generator_.estimator, FirstOrderOE)


class _NaNModel(LinearRegression):
    """Fits, then simulates to nan (a diverged model)."""

    def predict(self, X):
        return np.full(np.shape(X)[0], np.nan)


def test_a_candidate_that_simulates_to_nan_never_wins(data):
    X, groups = data
    det = FaultDetector([_NaNModel(), quadratic()], OUTPUTS, cv=3)
    det.fit(X, groups=groups)
    assert det.selected_ == {"y_dyn": 1, "y_sq": 1}
    assert np.isnan(det.candidate_errors_[0]).all()
    assert np.isfinite(det.residual_bands_).all()


@pytest.mark.parametrize(
    "estimator, match",
    [
        ([], "empty list"),
        ([LinearRegression(), "linear"], r"estimator\[1\] is 'linear'"),
        ([ResidualGenerator(LinearRegression(), OUTPUTS)], r"estimator\[0\]"),
        ({"y_dyn": LinearRegression()}, r"missing: \['y_sq'\]"),
        (
            {"y_dyn": LinearRegression(), "y_sq": LinearRegression(),
             "y_other": LinearRegression()},
            r"unknown: \['y_other'\]",
        ),
        ({"y_dyn": LinearRegression(), "y_sq": "linear"}, r"not a regressor"),
    ],
)
def test_bad_candidates_and_per_residual_models(data, estimator, match):
    X, groups = data
    with pytest.raises(ValueError, match=match):
        FaultDetector(estimator, OUTPUTS, cv=3).fit(X, groups=groups)


def test_residual_generator_per_residual_models(data):
    X, groups = data
    gen = ResidualGenerator(
        {"y_dyn": FirstOrderOE(), "y_sq": quadratic()}, OUTPUTS
    ).fit(X, groups=groups)
    dyn = ResidualGenerator(FirstOrderOE(), {"y_dyn": OUTPUTS["y_dyn"]}).fit(
        X, groups=groups
    )
    sq = ResidualGenerator(quadratic(), {"y_sq": OUTPUTS["y_sq"]}).fit(X)
    r = gen.transform(X, groups=groups)
    assert_allclose(r[:, 0], dyn.transform(X, groups=groups)[:, 0])
    assert_allclose(r[:, 1], sq.transform(X)[:, 0])
    assert gen.get_feature_names_out().tolist() == ["residual_y_dyn", "residual_y_sq"]
    assert gen.washout_ == 40
    with pytest.raises(ValueError, match="missing"):
        ResidualGenerator({"y_dyn": FirstOrderOE()}, OUTPUTS).fit(X)


def test_residual_generator_routes_groups_per_residual(data):
    X, groups = data
    legacy = ResidualGenerator(
        {"y_dyn": FirstOrderOE(), "y_sq": quadratic()}, OUTPUTS
    ).fit(X, groups=groups)
    with config_context(enable_metadata_routing=True):
        oe = FirstOrderOE().set_fit_request(groups=True).set_predict_request(
            groups=True
        )
        gen = ResidualGenerator({"y_dyn": oe, "y_sq": quadratic()}, OUTPUTS)
        gen.fit(X, groups=groups)
        routed = gen.transform(X, groups=groups)
    assert_allclose(routed, legacy.transform(X, groups=groups))


def test_nested_params_of_a_dict_or_list_raise_a_clear_error():
    det = FaultDetector([FirstOrderOE(), quadratic()], OUTPUTS)
    with pytest.raises(ValueError, match="list of candidate models"):
        det.set_params(estimator__washout=3)
    gen = ResidualGenerator({"y_dyn": FirstOrderOE(), "y_sq": quadratic()}, OUTPUTS)
    with pytest.raises(ValueError, match="dict of per-residual models"):
        gen.set_params(estimator__washout=3)
    # whole lists are parameters like any other (a grid over candidate sets)
    det.set_params(estimator=[FirstOrderOE(washout=3)])
    assert det.estimator[0].washout == 3
    single = FaultDetector(FirstOrderOE(), OUTPUTS).set_params(estimator__washout=5)
    assert single.estimator.washout == 5


class _Unfittable(LinearRegression):
    """Raises the ValueError of a structure that cannot be identified."""

    def fit(self, X, y, **kw):
        raise ValueError("no admissible neuron in layer 1")


def test_a_candidate_that_cannot_be_fitted_is_dropped_with_a_warning(data):
    X, groups = data
    with pytest.warns(UserWarning, match=r"estimator\[0\] could not be fitted"):
        det = FaultDetector([_Unfittable(), quadratic()], OUTPUTS, cv=3)
        det.fit(X, groups=groups)
    assert det.selected_ == {"y_dyn": 1, "y_sq": 1}
    assert np.isnan(det.candidate_errors_[0]).all()
    alone = FaultDetector(quadratic(), OUTPUTS, cv=3).fit(X, groups=groups)
    assert_array_equal(det.residual_bands_, alone.residual_bands_)
    # no candidate left, or a single estimator: its own error
    with pytest.raises(ValueError, match="no admissible neuron"):
        FaultDetector([_Unfittable(), _Unfittable()], OUTPUTS, cv=3).fit(X)
    with pytest.raises(ValueError, match="no admissible neuron"):
        FaultDetector(_Unfittable(), OUTPUTS, cv=3).fit(X)
