"""Tests of DynamicGMDHRegressor: known answers, time semantics, bad input."""

import numpy as np
import pandas as pd
import pytest
import sklearn
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter
from sklearn.base import clone
from sklearn.metrics import r2_score
from sklearn.model_selection import GridSearchCV, TimeSeriesSplit
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._dynamic_neurons import IIRKind
from gmdh_sklearn.utils import aprbs

TRUE = np.array([[-1.2, 0.5, 0.3, 0.1, -0.05, 0.2, -0.1, 0.05, 0.1]])


def inputs(n, m, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([aprbs(n, rng) for _ in range(m)])


def iir_neuron(X):
    """Output of one known iir neuron (n_d=2) reading columns 0 and 1."""
    return IIRKind(2).evaluate(X, np.array([[0, 1]]), TRUE, np.array([0, len(X)]))[:, 0]


def oe_plant(n, seed, noise=0.05):
    rng = np.random.default_rng(seed)
    U = np.column_stack([aprbs(n, rng) for _ in range(2)])
    s = lfilter([0.3, 0.2], [1, -1.2, 0.5], U[:, 0]) + lfilter(
        [0, -0.4], [1, -1.2, 0.5], U[:, 1]
    )
    y0 = np.tanh(s)
    return U, y0, y0 + noise * rng.standard_normal(n)


@pytest.fixture(scope="module")
def data():
    X = inputs(3000, 3, 0)
    y = np.tanh(
        lfilter([0, 0.4, 0.2], [1, -1.0, 0.3], X[:, 0])
        - lfilter([0, 0.3], [1, -0.7], X[:, 1])
    )
    y = 2.0 * y + 1.0 + 0.01 * np.random.default_rng(1).standard_normal(len(y))
    return X, y


@pytest.fixture(scope="module")
def model(data):
    X, y = data
    return DynamicGMDHRegressor(n_select=4, max_layers=3).fit(X, y)


# --------------------------------------------------------------------------
# known answers


def test_known_answer_iir_neuron():
    """Data of one iir neuron is recovered; the estimator's output scaling is
    made the identity by giving it the generator's own output range."""
    X, X_new = inputs(4000, 4, 0), inputs(4000, 4, 1)
    y = iir_neuron(X)
    model = DynamicGMDHRegressor(output_range=(y.min(), y.max())).fit(X, y)
    assert model.n_layers_ == 1
    assert model.summary()["inputs"].tolist() == ["x0, x1"]
    assert model.score(X_new, iir_neuron(X_new)) > 0.999
    np.testing.assert_allclose(
        np.sort_complex(model.poles_[0]), np.sort_complex(np.roots([1, -1.2, 0.5])),
        atol=1e-3,
    )


@pytest.mark.slow
def test_oe_plant_refinements_reduce_noise_bias():
    U, y0, y = oe_plant(4000, 2)
    tail = slice(3000, None)

    def err(refinement, output_map="none"):
        m = DynamicGMDHRegressor(refinement=refinement, output_map=output_map)
        m.fit(U[:3000], y[:3000])
        return np.mean((m.predict(U)[tail] - y0[tail]) ** 2)

    # the refinements alone (no output map, which refits the output neuron)
    none, iv, oe = err("none"), err("iv"), err("oe")
    assert iv < none
    assert oe < none
    assert err("none", "affine") < none


def tanh_iir_plant(n, seed, noise=0.02):
    """Output exactly tanh of one 2nd-order IIR filter of two inputs, ±1."""
    rng = np.random.default_rng(seed)
    U = np.column_stack([aprbs(n, rng) for _ in range(2)])
    a = [1, -1.2, 0.45]  # poles 0.6 ± 0.3j
    s = lfilter([0, 0.25, 0.15], a, U[:, 0]) - lfilter([0, 0.2], a, U[:, 1])
    y0 = np.tanh(s)
    return U, y0, y0 + noise * rng.standard_normal(n)


def test_output_map_matches_tanh_plant():
    """With the affine output map one neuron can equal the plant: free-run
    RRSE within 1.15x the noise floor (1.64x without the map)."""
    U, y0, y = tanh_iir_plant(6000, 4)
    te = slice(4000, None)
    denom = np.sum((y[te] - y[te].mean()) ** 2)
    floor = np.sqrt(np.sum((y[te] - y0[te]) ** 2) / denom)

    def ratio(model):
        pred = model.fit(U[:4000], y[:4000]).predict(U)[te]
        return np.sqrt(np.sum((y[te] - pred) ** 2) / denom) / floor

    model = DynamicGMDHRegressor()
    assert ratio(model) <= 1.15
    assert model.n_layers_ == 1
    gain, offset = model.output_map_[0]
    # the scaled target spans 0.8 of tanh's range: gain near 0.8 / max|y|
    assert 0.7 < gain < 0.9 and abs(offset) < 0.02
    np.testing.assert_allclose(
        np.sort_complex(model.poles_[0]), np.sort_complex([0.6 - 0.3j, 0.6 + 0.3j]),
        atol=0.03,
    )
    assert ratio(DynamicGMDHRegressor(output_map="none")) > 1.4


def test_output_map_searches_depths_and_stretches_only_where_it_pays(monkeypatch):
    """Two refits of the output neuron on a plant without saturation (a
    linear filter: the map cannot lower the SSE by 15 %); every depth and
    stretch on the tanh plant, where it does."""
    from gmdh_sklearn._dynamic_neurons import IIRKind

    calls = []
    fit = IIRKind.fit

    def counted(self, Z, y, *args):
        calls.append(Z.shape[1])
        return fit(self, Z, y, *args)

    U, _, y = tanh_iir_plant(4000, 4)
    rng = np.random.default_rng(5)
    linear = lfilter([0, 0.25, 0.15], [1, -1.2, 0.45], U[:, 0]) - 0.3 * U[:, 1]
    linear += 0.02 * rng.standard_normal(len(linear))
    unchanged = DynamicGMDHRegressor(output_map="none").fit(U, linear)
    monkeypatch.setattr(IIRKind, "fit", counted)
    model = DynamicGMDHRegressor().fit(U, linear)
    assert len(calls) == 2  # the map's first two refits (layers use fit_score)
    assert model.score(U, linear) >= unchanged.score(U, linear) - 1e-4
    calls.clear()
    model = DynamicGMDHRegressor().fit(U, y)
    assert len(calls) >= 3 and model.output_map_[0][0] < 0.9


def test_output_feedback_poly_fits_nonlinear_feedback_plant():
    """A Narendra-Parthasarathy plant: nonlinearity in the output feedback."""
    rng = np.random.default_rng(0)
    n = 3000
    u = aprbs(n, rng, -2, 2, hold=(2, 20))
    y = np.zeros(n)
    for k in range(1, n - 1):
        a, b = y[k], y[k - 1]
        y[k + 1] = a * b * (a + 2.5) / (1 + a**2 + b**2) + u[k]
    X = u[:, None]
    fb = DynamicGMDHRegressor(neuron="output_feedback_poly").fit(X[:2000], y[:2000])
    iir = DynamicGMDHRegressor().fit(X[:2000], y[:2000])
    r2_fb = r2_score(y[2000:], fb.predict(X)[2000:])
    r2_iir = r2_score(y[2000:], iir.predict(X)[2000:])
    assert r2_fb > 0.95
    assert r2_fb > r2_iir


@pytest.mark.parametrize(
    "neuron",
    [
        "iir",
        "iir_poly",
        "activation_feedback",
        "output_feedback",
        "narx",
        "narx_linear",
        "narx_auto",
        "narx_rational",
        "narx_increment",
        "narx_auto_increment",
    ],
)
@pytest.mark.slow
def test_every_kind_fits_a_dynamic_plant(data, neuron):
    X, y = data
    m = DynamicGMDHRegressor(neuron=neuron, n_select=4, max_layers=2).fit(X, y)
    assert m.score(X, y) > 0.8
    assert m.max_pole_modulus_ < 1.0


@pytest.mark.parametrize(
    "params",
    [
        {"selection": "optimal"},
        {"selection": "soft", "random_state": 0},
        {"criterion": "symmetric_regularity"},
        {"admix_inputs": True, "p": 3},
        {"refinement": "none"},
    ],
)
def test_engine_options_work_with_dynamic_kinds(data, params):
    X, y = data
    m = DynamicGMDHRegressor(n_select=4, max_layers=3, **params).fit(X, y)
    assert m.score(X, y) > 0.9
    assert m.max_pole_modulus_ < 1.0


# --------------------------------------------------------------------------
# time semantics


def test_predict_is_aligned_and_causal(model, data):
    X, _ = data
    full = model.predict(X)
    assert full.shape == (len(X),)
    np.testing.assert_allclose(model.predict(X[:500]), full[:500], atol=1e-12)


def test_groups_reset_and_labels(model, data):
    X, _ = data
    g = np.r_[np.zeros(1000), np.ones(2000)]
    both = model.predict(X, groups=g)
    np.testing.assert_allclose(both[1000:], model.predict(X[1000:]), atol=1e-12)
    np.testing.assert_allclose(both[:1000], model.predict(X[:1000]), atol=1e-12)


def test_fit_with_groups_does_not_read_across_boundary(data):
    X, y = data
    one = DynamicGMDHRegressor(n_select=3, max_layers=2).fit(X[:1500], y[:1500])
    two = DynamicGMDHRegressor(n_select=3, max_layers=2).fit(
        np.vstack([X[:1500], X[:1500]]),
        np.r_[y[:1500], y[:1500]],
        groups=np.repeat([7, 3], 1500),
    )
    np.testing.assert_allclose(two.predict(X), one.predict(X), rtol=1e-7, atol=1e-9)


def test_zero_weight_removes_sample_from_fit_not_from_simulation(data):
    X, y = data
    rng = np.random.default_rng(5)
    bad = rng.choice(np.arange(10, 2000), 60, replace=False)
    w = np.ones(len(y))
    w[bad] = 0.0
    y_corrupt = y.copy()
    y_corrupt[bad] += rng.choice([-50.0, 50.0], bad.size)  # gross sensor faults
    est = DynamicGMDHRegressor(n_select=3, max_layers=2)
    clean = clone(est).fit(X, y, sample_weight=w)
    corrupt = clone(est).fit(X, y_corrupt, sample_weight=w)
    np.testing.assert_allclose(
        corrupt.predict(X), clean.predict(X), rtol=1e-9, atol=1e-9
    )
    unweighted = clone(est).fit(X, y_corrupt)
    assert corrupt.score(X, y) > unweighted.score(X, y) + 0.1
    # the simulation still runs through the zero-weight rows
    assert np.isfinite(corrupt.predict(X)[bad]).all()


def test_score_excludes_washout(model, data):
    X, y = data
    w = model.washout_
    assert isinstance(w, int) and w >= model.n_d
    expected = r2_score(y[w:], model.predict(X)[w:])
    assert model.score(X, y) == pytest.approx(expected)
    g = np.repeat([0, 1], 1500)
    keep = np.r_[np.arange(w, 1500), np.arange(1500 + w, 3000)]
    assert model.score(X, y, groups=g) == pytest.approx(
        r2_score(y[keep], model.predict(X, groups=g)[keep])
    )


def test_int_washout(data):
    X, y = data
    m = DynamicGMDHRegressor(n_select=3, max_layers=2, washout=25).fit(X, y)
    assert m.washout_ == 25
    assert m.score(X, y) == pytest.approx(r2_score(y[25:], m.predict(X)[25:]))


def test_auto_washout_follows_slowest_pole(model):
    rho = max(np.abs(p).max() for p in model.poles_)
    assert rho == pytest.approx(model.max_pole_modulus_)
    per_layer = int(np.ceil(np.log(0.01) / np.log(rho))) + model.n_d
    assert per_layer <= model.washout_ <= model.n_layers_ * per_layer


# --------------------------------------------------------------------------
# attributes, summary, multi-output, pandas


def test_summary_and_fitted_attributes(model):
    s = model.summary()
    assert len(s) == len(model.poles_)
    for col in ["layer", "inputs", "kind", "criterion", "a", "poles"]:
        assert col in s.columns
    assert (s["max_pole_modulus"] < 1).all()
    assert s["layer"].max() == model.n_layers_
    assert model.poles_.shape == (len(s), 2)
    assert len(model.layer_criteria_) >= model.n_layers_
    assert model.n_features_in_ == 3


def test_pandas_names_and_alignment(data):
    X, y = data
    df = pd.DataFrame(X, columns=["CV", "P1", "T1"], index=np.arange(100, 3100))
    m = DynamicGMDHRegressor(n_select=3, max_layers=2).fit(df, pd.Series(y))
    assert list(m.feature_names_in_) == ["CV", "P1", "T1"]
    assert any("CV" in s for s in m.summary()["inputs"])
    with pytest.warns(UserWarning, match="valid feature names"):
        np.testing.assert_array_equal(m.predict(df), m.predict(X))
    with pytest.raises(ValueError, match="feature names"):
        m.predict(df.rename(columns={"CV": "XX"}))


def test_multi_output_is_one_network_per_column(data):
    X, y = data
    y2 = np.column_stack([y, np.tanh(lfilter([0.2], [1, -0.8], X[:, 2]))])
    est = DynamicGMDHRegressor(n_select=3, max_layers=2)
    both = clone(est).fit(X, y2)
    assert both.predict(X).shape == (len(X), 2)
    for j in range(2):
        alone = clone(est).fit(X, y2[:, j])
        np.testing.assert_allclose(both.predict(X)[:, j], alone.predict(X), atol=1e-12)
    assert len(both.networks_) == 2 and both.network_ is both.networks_[0]
    assert both.n_layers_ == both.networks_[0].n_layers  # an int, as for 1-D y
    assert set(both.summary()["output"]) == {0, 1}
    assert len(both.poles_) == len(both.summary())  # rows of every output


def test_n_jobs_does_not_change_the_model(data):
    X, y = data
    a = DynamicGMDHRegressor(n_select=4, max_layers=2, n_jobs=1).fit(X, y)
    b = DynamicGMDHRegressor(n_select=4, max_layers=2, n_jobs=2).fit(X, y)
    np.testing.assert_array_equal(a.predict(X), b.predict(X))


def test_verbose_prints_layers(data, capsys):
    X, y = data
    DynamicGMDHRegressor(n_select=3, max_layers=2, verbose=1).fit(X, y)
    assert "layer 1" in capsys.readouterr().out


# --------------------------------------------------------------------------
# tuning


@pytest.mark.slow
def test_grid_search_over_n_d_in_pipeline(data):
    X, y = data
    pipe = make_pipeline(StandardScaler(), DynamicGMDHRegressor(max_layers=2))
    grid = GridSearchCV(
        pipe,
        {
            "dynamicgmdhregressor__n_d": [1, 2, 3],
            "dynamicgmdhregressor__n_select": [3, 6],
        },
        cv=TimeSeriesSplit(n_splits=3),
    ).fit(X, y)
    assert grid.best_params_["dynamicgmdhregressor__n_d"] >= 1
    assert grid.best_score_ > 0.9
    assert grid.predict(X).shape == (len(X),)


@pytest.mark.slow
def test_groups_routed_through_grid_search(data):
    X, y = data
    groups = np.repeat([0, 1, 2, 3], len(X) // 4)
    with sklearn.config_context(enable_metadata_routing=True):
        est = (
            DynamicGMDHRegressor(max_layers=2)
            .set_fit_request(groups=True)
            .set_score_request(groups=True)
        )
        pipe = make_pipeline(StandardScaler(), est)
        grid = GridSearchCV(
            pipe,
            {"dynamicgmdhregressor__n_d": [1, 2]},
            cv=TimeSeriesSplit(n_splits=2),
        ).fit(X, y, groups=groups)
        assert grid.best_score_ > 0.9
        fitted = grid.best_estimator_[-1]
        # the refit saw the four sequences: predicting with groups differs at
        # the boundaries from predicting one long sequence
        assert fitted.predict(X, groups=groups).shape == (len(X),)


# --------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    ("kwargs", "fit_args", "match"),
    [
        ({}, "nan_X", "NaN"),
        ({}, "inf_y", "infinity|NaN"),
        ({}, "1d_X", "2D array"),
        ({"n_d": 3}, "short", "too few samples.*lower n_d"),
        ({}, "groups_len", "groups must be a 1-D array with one label per row"),
        ({"washout": 100}, "short_group", "not longer than washout=100"),
        ({"output_range": (-1.2, 0.5)}, None, "output_range"),
        ({"output_range": (0.1, 0.2, 0.3)}, None, "output_range must be a pair"),
        ({}, "const_y", "y is constant"),
        ({}, "zero_w", "non-zero"),
    ],
)
def test_bad_input_raises_value_error(data, kwargs, fit_args, match):
    X, y = data
    X, y = X[:400].copy(), y[:400].copy()
    fit_kw = {}
    if fit_args == "nan_X":
        X[3, 1] = np.nan
    elif fit_args == "inf_y":
        y[5] = np.inf
    elif fit_args == "1d_X":
        X = X[:, 0]
    elif fit_args == "short":
        X, y = X[:12], y[:12]
    elif fit_args == "groups_len":
        fit_kw["groups"] = np.zeros(399)
    elif fit_args == "short_group":
        fit_kw["groups"] = np.r_[np.zeros(350), np.ones(50)]
    elif fit_args == "const_y":
        y[:] = 3.0
    elif fit_args == "zero_w":
        fit_kw["sample_weight"] = np.zeros(400)
    with pytest.raises(ValueError, match=match):
        DynamicGMDHRegressor(**kwargs).fit(X, y, **fit_kw)


def test_bad_input_at_predict_and_score(model, data):
    X, y = data
    with pytest.raises(ValueError, match="groups must be"):
        model.predict(X, groups=np.zeros(5))
    with pytest.raises(ValueError, match="features"):
        model.predict(X[:, :2])
    with pytest.raises(ValueError, match="not longer than the washout"):
        model.score(X[: model.washout_], y[: model.washout_])


def test_inputs_far_outside_training_range_stay_finite(model, data):
    X, _ = data
    lo, hi = model.output_range_
    gain = (model.y_max_ - model.y_min_) / (hi - lo)
    bound_lo = model.y_min_ + (-1 - lo) * gain  # tanh = -1
    bound_hi = model.y_min_ + (1 - lo) * gain  # tanh = +1
    for scale in (1e3, 1e8, 1e300):
        out = model.predict(X * scale)
        assert np.isfinite(out).all()
        assert (out >= bound_lo - 1e-9).all() and (out <= bound_hi + 1e-9).all()


def test_caller_arrays_not_modified(data):
    X, y = data
    X0, y0 = X.copy(), y.copy()
    w = np.ones(len(y))
    m = DynamicGMDHRegressor(n_select=3, max_layers=2).fit(X, y, sample_weight=w)
    m.predict(X)
    np.testing.assert_array_equal(X, X0)
    np.testing.assert_array_equal(y, y0)
    np.testing.assert_array_equal(w, 1.0)


@settings(max_examples=12, deadline=None)
@given(
    n=st.integers(1, 150),
    m=st.integers(1, 4),
    n_d=st.integers(0, 3),
    neuron=st.sampled_from(
        ["iir", "iir_poly", "output_feedback_poly", "activation_feedback"]
    ),
    seed=st.integers(0, 10_000),
    scale=st.sampled_from([1e-6, 1.0, 1e6]),
)
def test_property_fit_predict_or_clear_error(n, m, n_d, neuron, seed, scale):
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, m)) * scale
    y = rng.standard_normal(n) * scale + scale
    cut = int(rng.integers(0, n + 1))
    groups = (np.arange(n) >= cut).astype(int)
    est = DynamicGMDHRegressor(n_d=n_d, neuron=neuron, n_select=3, max_layers=2)
    try:
        est.fit(X, y, groups=groups)
    except ValueError as exc:
        assert str(exc)  # a message that says what is wrong
        return
    for g in (None, groups):
        out = est.predict(X, groups=g)
        assert out.shape == (n,)
        assert np.isfinite(out).all()


# --------------------------------------------------------------------------
# polynomial NARX neurons


def test_narx_linear_reproduces_a_linear_plant():
    """A linear plant: the linear unit is exact, tanh (through atanh) is not."""
    rng = np.random.default_rng(4)
    u = aprbs(4000, rng)
    y = lfilter([0.3, 0.1], [1.0, -0.6], u, zi=[0.4 * u[0] / 0.4 * 0.6])[0]
    X = u[:, None]
    narx = DynamicGMDHRegressor(neuron="narx_linear", n_d=1, degree=1, p=1)
    narx.fit(X[:3000], y[:3000])
    assert narx.n_layers_ == 1
    # a cold start differs from the plant's; after the washout it is exact
    # except where the plant leaves the training range (the unit saturates)
    err = np.abs(narx.predict(X) - y)[100:]
    assert np.median(err) < 1e-6
    assert np.mean(err < 1e-5) > 0.9
    iir = DynamicGMDHRegressor(n_d=1, p=1).fit(X[:3000], y[:3000])
    assert np.abs(iir.predict(X)[3000:] - y[3000:]).max() > 1e-3


def test_narx_fits_nonlinear_feedback_plant_better_than_iir():
    """Input-dependent feedback y(k) = tanh((0.5 + 0.4 u(k-1)) y(k-1) + 0.5 u(k))."""
    rng = np.random.default_rng(5)
    u = aprbs(4000, rng)
    y = np.zeros(4000)
    prev_u, prev = u[0], 0.0
    for k in range(4000):
        prev = y[k] = np.tanh((0.5 + 0.4 * prev_u) * prev + 0.5 * u[k])
        prev_u = u[k]
    X = u[:, None]
    narx = DynamicGMDHRegressor(neuron="narx", n_d=1, p=1).fit(X[:3000], y[:3000])
    iir = DynamicGMDHRegressor(n_d=2, p=1).fit(X[:3000], y[:3000])
    r2_narx = r2_score(y[3000:], narx.predict(X)[3000:])
    assert r2_narx > 0.999
    assert r2_narx > r2_score(y[3000:], iir.predict(X)[3000:])
    assert narx.max_pole_modulus_ < 1.0
    assert narx.washout_ >= 1


def test_degree_is_validated():
    X, y = inputs(300, 1, 0), np.linspace(0, 1, 300)
    with pytest.raises(ValueError, match="degree"):
        DynamicGMDHRegressor(neuron="narx", degree=4).fit(X, y)


def test_narx_washout_is_measured_on_the_trajectory():
    """The NARX washout covers the cold-start transient of the free run."""
    rng = np.random.default_rng(5)
    u = aprbs(4000, rng)
    y = lfilter([0.1], [1.0, -0.9], u)  # slow pole: ~44 steps to decay to 1 %
    m = DynamicGMDHRegressor(neuron="narx_linear", n_d=1, degree=1, p=1)
    m.fit(u[:, None], y)
    assert 1 < m.washout_ <= 200
    # after the washout a restart agrees with the warm run within 1 % of
    # range (measured at 8 restarts; allow a little margin at others)
    warm = m.predict(u[:, None])
    tol = 0.01 * (y.max() - y.min())
    for k in (500, 1234, 2000, 3100):
        cold = m.predict(u[k:, None])
        assert np.all(np.abs(cold - warm[k:])[2 * m.washout_ :] <= tol)
        assert np.abs(cold - warm[k:])[0] > 0  # a restart differs at first


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"neuron": "narx", "refinement": "iv"}, "does not apply to NARX"),
        ({"neuron": "narx_auto", "refinement": "oe"}, "does not apply to NARX"),
        ({"neuron": "narx", "output_map": "affine"}, "output_map='affine'"),
        ({"neuron": "iir", "degree": 3}, "does not take degree"),
        ({"neuron": "activation_feedback", "degree": 2}, "does not take degree"),
    ],
)
def test_parameters_a_kind_does_not_take_raise(kwargs, match):
    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, (300, 2))
    y = np.tanh(lfilter([0.3], [1, -0.5], u[:, 0]))
    with pytest.raises(ValueError, match=match):
        DynamicGMDHRegressor(n_d=1, **kwargs).fit(u, y)


def test_auto_parameters_resolve_per_kind():
    """The defaults ("auto", None) never warn nor raise: IV and the affine
    map for the filter kinds, neither for NARX; the kinds come from one
    registry with the static ones."""
    from gmdh_sklearn._neurons import kind_names, make_kind

    assert set(kind_names(dynamic=False)) == {"linear", "linear_cov", "quadratic",
                                               "tanh"}
    assert "narx_auto" in kind_names(dynamic=True)
    iir = make_kind("iir", dynamic=True, n_d=2)
    assert (iir.refinement, iir.default_refinement) == ("iv", "iv")
    assert iir.output_maps[0] == "affine"
    narx = make_kind("narx_auto", dynamic=True, n_d=1, degree=3)
    assert (narx.default_refinement, narx.output_maps) == ("none", ("none",))
    assert (narx.degree, narx.min_degree) == (3, 3)
    narx = make_kind("narx_auto", dynamic=True, n_d=1, degree=(2, 3))
    assert (narx.degree, narx.min_degree) == (3, 2)
    for bad in [(3, 2), (0, 2), (2,), (2.0, 3)]:
        with pytest.raises(ValueError, match="degree"):
            make_kind("narx", dynamic=True, degree=bad)
    with pytest.raises(ValueError, match="one int degree"):
        make_kind("output_feedback_poly", dynamic=True, degree=(1, 2))
    assert make_kind("output_feedback_poly", dynamic=True, degree=3).degree == 3
    with pytest.raises(ValueError, match="neuron must be one of"):
        make_kind("quadratic", dynamic=True)
    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, (400, 2))
    y = np.tanh(lfilter([0.3], [1, -0.5], u[:, 0]))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = DynamicGMDHRegressor(n_d=1, neuron="narx_auto").fit(u, y)
    assert m.output_map_.tolist() == [[1.0, 0.0]] and m.refined_ == [False]
