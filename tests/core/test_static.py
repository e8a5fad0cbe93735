"""GMDHRegressor: known answers, sklearn integration, bad input, properties."""

import pickle

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.base import clone
from sklearn.datasets import make_friedman1
from sklearn.model_selection import GridSearchCV, KFold, cross_validate
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from gmdh_sklearn import GMDHRegressor


def _ivakhnenko(X, a=3, b=7):
    u, v = X[:, a], X[:, b]
    return 1 + 2 * u - v + 0.5 * u**2 - 1.5 * v**2 + 3 * u * v


@pytest.fixture(scope="module")
def friedman():
    X, y = make_friedman1(n_samples=1000, n_features=10, noise=1.0, random_state=0)
    return X[:700], y[:700], X[700:], y[700:]


def test_known_ivakhnenko_polynomial_is_recovered():
    rng = np.random.RandomState(0)
    X = rng.uniform(-1, 1, size=(800, 10))
    y = _ivakhnenko(X)
    # Ivakhnenko's two-input polynomial is exactly one p=2 neuron
    reg = GMDHRegressor(p=2, random_state=0).fit(X[:600], y[:600])
    assert reg.score(X[600:], y[600:]) > 0.999
    out = reg.network_.layers[-1]
    np.testing.assert_array_equal(out.sources[0], [[0, 3], [0, 7]])
    table = reg.summary()
    assert table.iloc[-1]["inputs"] == "x3, x7"
    assert reg.n_layers_ == 1


def test_friedman_accuracy(friedman):
    Xtr, ytr, Xte, yte = friedman
    assert GMDHRegressor(random_state=0).fit(Xtr, ytr).score(Xte, yte) > 0.85
    # the documented high-accuracy setting (see benchmarks/results/static.md)
    reg = GMDHRegressor(p=3, n_select=8, max_layers=6, alpha=1e-4, random_state=0)
    assert reg.fit(Xtr, ytr).score(Xte, yte) > 0.88


@pytest.mark.parametrize("neuron", ["linear", "linear_cov", "quadratic", "tanh"])
@pytest.mark.parametrize("criterion", ["regularity", "symmetric_regularity", "press"])
def test_every_neuron_and_criterion_fits(friedman, neuron, criterion):
    Xtr, ytr, Xte, yte = friedman
    reg = GMDHRegressor(neuron, criterion=criterion, max_layers=4, random_state=0)
    if neuron == "tanh" and criterion == "press":
        with pytest.raises(ValueError, match="press"):
            reg.fit(Xtr, ytr)
        return
    reg.fit(Xtr, ytr)
    floor = {"quadratic": 0.8, "tanh": 0.7}.get(neuron, 0.6)
    assert reg.score(Xte, yte) > floor
    assert reg.summary()["kind"].eq(neuron).all()


def test_tanh_output_stays_in_scaled_range(friedman):
    Xtr, ytr, Xte, _ = friedman
    reg = GMDHRegressor("tanh", output_range=(-0.5, 0.5), random_state=0)
    pred = reg.fit(Xtr, ytr).predict(Xte * 10)  # far outside the training box
    span = ytr.max() - ytr.min()
    assert np.all(np.isfinite(pred))
    assert pred.min() >= ytr.min() - span and pred.max() <= ytr.max() + span


@pytest.mark.parametrize("selection", ["constant", "optimal", "soft"])
def test_selection_methods(friedman, selection):
    Xtr, ytr, Xte, yte = friedman
    reg = GMDHRegressor(selection=selection, n_select=6, random_state=0)
    assert reg.fit(Xtr, ytr).score(Xte, yte) > 0.75
    again = GMDHRegressor(selection=selection, n_select=6, random_state=0)
    np.testing.assert_array_equal(again.fit(Xtr, ytr).predict(Xte), reg.predict(Xte))


def test_admix_inputs_changes_the_network(friedman):
    Xtr, ytr, _, _ = friedman
    mia = GMDHRegressor(admix_inputs=False, random_state=0).fit(Xtr, ytr)
    for layer in mia.network_.layers[1:]:
        assert np.all(layer.sources[:, :, 0] > 0)  # neurons only
    mix = GMDHRegressor(admix_inputs=True, random_state=0).fit(Xtr, ytr)
    assert any(np.any(ly.sources[:, :, 0] == 0) for ly in mix.network_.layers[1:])


def test_fitted_attributes_and_summary(friedman):
    Xtr, ytr, _, _ = friedman
    cols = [f"f{i}" for i in range(10)]
    reg = GMDHRegressor(random_state=0).fit(pd.DataFrame(Xtr, columns=cols), ytr)
    assert reg.n_features_in_ == 10
    assert list(reg.feature_names_in_) == cols
    assert reg.n_layers_ == reg.network_.n_layers
    assert len(reg.layer_criteria_) >= reg.n_layers_
    table = reg.summary()
    assert list(table.columns[:6]) == [
        "layer", "neuron", "inputs", "kind", "criterion", "n_params"
    ]
    assert {"equation", "coefficients"} <= set(table.columns)
    assert len(table) == sum(ly.n_neurons for ly in reg.network_.layers)
    names = set(cols) | set(table["neuron"])
    for inputs in table["inputs"]:
        assert set(inputs.split(", ")) <= names
    assert table["n_params"].eq({2: 6, 3: 10}[reg.p_]).all()
    assert table.iloc[-1]["layer"] == reg.n_layers_


def test_multi_output(friedman):
    Xtr, ytr, Xte, _yte = friedman
    Y = np.column_stack([ytr, -2 * ytr + 1])
    reg = GMDHRegressor(random_state=0).fit(Xtr, Y)
    pred = reg.predict(Xte)
    assert pred.shape == (len(Xte), 2)
    np.testing.assert_allclose(pred[:, 1], -2 * pred[:, 0] + 1, rtol=1e-6, atol=1e-6)
    assert len(reg.networks_) == 2 and set(reg.summary()["output"]) == {0, 1}


@pytest.mark.slow
def test_sklearn_integration(friedman):
    Xtr, ytr, Xte, _yte = friedman
    pipe = make_pipeline(StandardScaler(), GMDHRegressor(max_layers=3, random_state=0))
    grid = GridSearchCV(pipe, {"gmdhregressor__n_select": [3, 6]}, cv=3).fit(Xtr, ytr)
    assert grid.best_score_ > 0.7
    cv = cross_validate(GMDHRegressor(random_state=0), Xtr, ytr, cv=KFold(3))
    assert np.all(cv["test_score"] > 0.7)
    reg = GMDHRegressor(random_state=0).fit(Xtr, ytr)
    clone_pred = clone(reg).fit(Xtr, ytr).predict(Xte)
    np.testing.assert_array_equal(clone_pred, reg.predict(Xte))
    back = pickle.loads(pickle.dumps(reg))
    np.testing.assert_array_equal(back.predict(Xte), reg.predict(Xte))


def test_n_jobs_gives_identical_model(friedman):
    Xtr, ytr, Xte, _ = friedman
    X = np.hstack([Xtr, Xtr**2, Xtr[:, :5] ** 3])  # 25 inputs -> several chunks
    a = GMDHRegressor(max_layers=3, random_state=0).fit(X, ytr)
    b = GMDHRegressor(max_layers=3, random_state=0, n_jobs=2).fit(X, ytr)
    Xt = np.hstack([Xte, Xte**2, Xte[:, :5] ** 3])
    np.testing.assert_array_equal(a.predict(Xt), b.predict(Xt))


def test_verbose_prints_a_line_per_layer(friedman, capsys):
    Xtr, ytr, _, _ = friedman
    reg = GMDHRegressor(verbose=1, max_layers=3, random_state=0).fit(Xtr, ytr)
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(reg.network_.history)
    assert all("candidates" in ln and "kept" in ln and " s" in ln for ln in lines)


def test_collinear_and_constant_features(friedman):
    Xtr, ytr, Xte, yte = friedman
    X = np.column_stack([Xtr, Xtr[:, 0], 2 * Xtr[:, 1], np.ones(len(Xtr))])
    Xt = np.column_stack([Xte, Xte[:, 0], 2 * Xte[:, 1], np.ones(len(Xte))])
    reg = GMDHRegressor(random_state=0).fit(X, ytr)
    assert reg.score(Xt, yte) > 0.8


def test_single_feature():
    x = np.linspace(-1, 1, 60)[:, None]
    y = np.sin(2 * x[:, 0])
    reg = GMDHRegressor(random_state=0).fit(x, y)
    assert reg.score(x, y) > 0.99


def test_inputs_are_not_modified(friedman):
    Xtr, ytr, Xte, _ = friedman
    X, y, Xt = Xtr.copy(), ytr.copy(), Xte.copy()
    reg = GMDHRegressor(random_state=0).fit(X, y)
    reg.predict(Xt)
    np.testing.assert_array_equal(X, Xtr)
    np.testing.assert_array_equal(y, ytr)
    np.testing.assert_array_equal(Xt, Xte)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda X, y: (np.where(X > 0.9, np.nan, X), y), "NaN"),
        (lambda X, y: (np.where(X > 0.9, np.inf, X), y), "infinity"),
        (lambda X, y: (X[:1], y[:1]), "1 sample"),
        (lambda X, y: (X[:6], y[:6]), "parameters"),
        (lambda X, y: (X, np.full_like(y, 3.0)), "y is constant"),
        (lambda X, y: (X, np.r_[y[:-1], np.nan]), "NaN"),
    ],
    ids=["nan", "inf", "one-sample", "too-few", "constant-y", "nan-y"],
)
def test_bad_input_raises_value_error(friedman, change, message):
    Xtr, ytr, _, _ = friedman
    X, y = change(Xtr, ytr)
    with pytest.raises(ValueError, match=message):
        GMDHRegressor(random_state=0).fit(X, y)


def test_too_few_samples_message_names_the_fix():
    rng = np.random.RandomState(0)
    X, y = rng.normal(size=(6, 3)), rng.normal(size=6)
    with pytest.raises(ValueError, match="provide more samples, lower p"):
        GMDHRegressor().fit(X, y)
    GMDHRegressor("linear").fit(X, y)  # 3 parameters fit on 4 rows


def test_mismatched_features_at_predict(friedman):
    Xtr, ytr, Xte, _ = friedman
    reg = GMDHRegressor(random_state=0).fit(Xtr, ytr)
    with pytest.raises(ValueError, match="features"):
        reg.predict(Xte[:, :5])


@pytest.mark.parametrize(
    "params",
    [
        {"neuron": "cubic"},
        {"p": 0},
        {"validation_fraction": 1.0},
        {"criterion": "aic"},
        {"selection": "best"},
        {"n_select": 0},
        {"max_layers": 0},
        {"tol": -1.0},
        {"alpha": -1e-3},
        {"neuron": "tanh", "output_range": (0.9, -0.9)},
        {"neuron": "tanh", "output_range": (-1.0, 1.0)},
        {"neuron": "tanh", "output_range": ("a", "b")},
    ],
)
def test_bad_parameters_raise_value_error(friedman, params):
    Xtr, ytr, _, _ = friedman
    with pytest.raises(ValueError):
        GMDHRegressor(**params).fit(Xtr, ytr)


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(
    data=st.data(),
    n=st.integers(2, 40),
    m=st.integers(1, 4),
    neuron=st.sampled_from(["linear", "linear_cov", "quadratic", "tanh"]),
    criterion=st.sampled_from(["regularity", "symmetric_regularity", "press"]),
)
def test_property_fit_predict_on_odd_data(data, n, m, neuron, criterion):
    X = data.draw(arrays(np.float64, (n, m), elements=finite))
    y = data.draw(arrays(np.float64, (n,), elements=finite))
    sw = data.draw(
        st.none() | arrays(np.float64, (n,), elements=st.sampled_from([0, 0.5, 1, 7]))
    )
    reg = GMDHRegressor(neuron, criterion=criterion, max_layers=3, random_state=0)
    X0, y0, sw0 = X.copy(), y.copy(), None if sw is None else sw.copy()
    try:
        reg.fit(X, y, sample_weight=sw)
    except ValueError as exc:
        # only the documented refusals are allowed
        assert any(
            key in str(exc).lower()
            for key in (
                "parameters", "y is constant", "press", "selection part",
                "sample weights",
            )
        ), str(exc)
        return
    finally:
        np.testing.assert_array_equal(X, X0)
        np.testing.assert_array_equal(y, y0)
        if sw is not None:
            np.testing.assert_array_equal(sw, sw0)
    pred = reg.predict(X)
    assert pred.shape == (n,)
    assert np.all(np.isfinite(pred))


def test_sample_weight_integer_equals_repetition_and_zero_equals_removal(friedman):
    Xtr, ytr, Xte, _ = friedman
    X, y = Xtr[:300], ytr[:300]
    sw = np.random.RandomState(0).randint(0, 4, size=300)
    weighted = GMDHRegressor(random_state=0).fit(X, y, sample_weight=sw)
    repeated = GMDHRegressor(random_state=0).fit(X.repeat(sw, axis=0), y.repeat(sw))
    np.testing.assert_allclose(weighted.predict(Xte), repeated.predict(Xte),
                               rtol=1e-7, atol=1e-9)
    assert weighted.n_layers_ == repeated.n_layers_


def test_split_does_not_depend_on_row_order(friedman):
    Xtr, ytr, Xte, _ = friedman
    perm = np.random.RandomState(1).permutation(len(ytr))
    a = GMDHRegressor(random_state=0).fit(Xtr, ytr)
    b = GMDHRegressor(random_state=0).fit(Xtr[perm], ytr[perm])
    np.testing.assert_allclose(a.predict(Xte), b.predict(Xte), rtol=1e-7, atol=1e-9)


def test_split_takes_validation_fraction_of_the_weight():
    reg = GMDHRegressor(validation_fraction=0.25, random_state=0)
    X = np.random.RandomState(0).normal(size=(200, 2))
    sw = np.r_[np.ones(100), 3 * np.ones(100)]
    weight, select = reg._split_rows(X, X[:, :1], sw, np.random.RandomState(0))
    assert np.all((weight > 0) ^ (select > 0))
    np.testing.assert_allclose(weight + select, sw)
    assert select.sum() == pytest.approx(0.25 * sw.sum(), abs=3)
    tail = GMDHRegressor(shuffle=False)._split_rows(X, X[:, :1], np.ones(200), None)[1]
    np.testing.assert_array_equal(np.flatnonzero(tail), np.arange(140, 200))


def test_bad_sample_weight(friedman):
    Xtr, ytr, _, _ = friedman
    with pytest.raises(ValueError, match="Negative"):
        GMDHRegressor().fit(Xtr, ytr, sample_weight=-np.ones(len(ytr)))
    with pytest.raises(ValueError):
        GMDHRegressor().fit(Xtr, ytr, sample_weight=np.ones(3))


def test_row_units_are_the_byte_order_labels_of_distinct_rows():
    # the split's units: np.unique over the rows as byte strings, by the
    # first 8 bytes alone when those are distinct, by whole rows otherwise
    from gmdh_sklearn._static import _row_units

    def by_bytes(rows):
        rows = np.ascontiguousarray(rows)
        keys = rows.view(np.dtype((np.void, rows.strides[0]))).ravel()
        return np.unique(keys, return_inverse=True)[1].reshape(-1)

    rng = np.random.RandomState(0)
    continuous = rng.normal(size=(500, 4)) * np.array([1e-3, 1.0, 1e3, 1e9])
    continuous[::7, 0] *= -1  # sign bits in the leading bytes
    ties = continuous.copy()
    ties[:, 0] = rng.randint(0, 3, size=500)  # first column decides nothing
    ties[250:] = ties[:250]  # and every row has a copy
    signed_zero = continuous.copy()
    signed_zero[:2, 0] = [0.0, -0.0]  # equal numbers, different bytes
    for rows in (continuous, ties, signed_zero):
        np.testing.assert_array_equal(_row_units(rows), by_bytes(rows))
    units = _row_units(ties)
    np.testing.assert_array_equal(units[:250], units[250:])
    assert units.max() == 249
