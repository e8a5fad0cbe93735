"""The compiled evaluator of HistGradientBoostingRegressor trees equals predict."""

import pickle

import numpy as np
import pytest
from sklearn.ensemble import HistGradientBoostingRegressor
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LinearRegression

from gmdh_sklearn.utils import CompiledTrees, compile_trees


@pytest.fixture(autouse=True)
def _one_openmp_thread():
    # the small fits here only contend for a shared machine's cores
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="openmp"):
        yield


def _data(rng, n, p, nan_share):
    X = rng.normal(size=(n, p))
    X[:, 0] = np.round(X[:, 0], 1)  # ties on the thresholds
    X[rng.random(X.shape) < nan_share] = np.nan
    return X


@pytest.mark.parametrize("seed", range(6))
def test_equals_predict_on_random_models_with_nan(seed):
    rng = np.random.default_rng(seed)
    p = int(rng.integers(1, 8))
    X = _data(rng, 800, p, nan_share=0.1 if seed % 2 else 0.0)
    y = np.nansum(np.sin(X), axis=1) + 0.3 * rng.normal(size=800)
    params = {
        "max_iter": int(rng.integers(1, 60)),
        "max_leaf_nodes": int(rng.integers(2, 40)),
        "max_depth": [None, 3][seed % 2],
        "min_samples_leaf": int(rng.integers(1, 30)),
        "learning_rate": float(rng.uniform(0.05, 0.5)),
        "early_stopping": False,
        "random_state": seed,
    }
    model = HistGradientBoostingRegressor(**params).fit(X, y)
    compiled = compile_trees(model)
    # new rows, NaN also in columns that had none in the fit
    X_new = _data(rng, 1500, p, nan_share=0.15)
    X_new[:5] = np.nan
    np.testing.assert_allclose(compiled.predict(X_new), model.predict(X_new),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(compiled.predict(X), model.predict(X),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("loss", ["poisson", "gamma", "absolute_error", "quantile"])
def test_losses_with_other_links(loss):
    rng = np.random.default_rng(1)
    X = rng.normal(size=(600, 3))
    y = np.exp(0.5 * X[:, 0]) + rng.uniform(0.01, 0.1, size=600)
    extra = {"quantile": 0.8} if loss == "quantile" else {}
    model = HistGradientBoostingRegressor(loss=loss, max_iter=30, **extra).fit(X, y)
    np.testing.assert_allclose(compile_trees(model).predict(X), model.predict(X),
                               rtol=1e-12, atol=1e-12)


def test_shapes_pickle_and_bad_input():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(300, 4))
    model = HistGradientBoostingRegressor(max_iter=10).fit(X, X[:, 1])
    compiled = pickle.loads(pickle.dumps(compile_trees(model)))
    assert isinstance(compiled, CompiledTrees)
    assert compiled.predict(X[:0]).shape == (0,)
    assert compiled.predict(X[:1]).shape == (1,)
    np.testing.assert_array_equal(compiled.predict(X[3:4]), model.predict(X[3:4]))
    with pytest.raises(ValueError, match="X has 3 features, but the trees"):
        compiled.predict(X[:, :3])
    with pytest.raises(ValueError, match="X must be 2-D"):
        compiled.predict(X[0])
    with pytest.raises(ValueError, match="infinity"):
        compiled.predict(np.where(X > 2, np.inf, X))
    with pytest.raises(ValueError, match="must be numeric"):
        compiled.predict([["a"] * 4])
    # any array-like: a list of rows, a Fortran-ordered array
    np.testing.assert_array_equal(compiled.predict(X[:5].tolist()),
                                  model.predict(X[:5]))
    np.testing.assert_array_equal(compiled.predict(np.asfortranarray(X)),
                                  model.predict(X))


def test_unsupported_models_raise():
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.integers(0, 4, 300), rng.normal(size=300)])
    cat = HistGradientBoostingRegressor(categorical_features=[0], max_iter=5)
    cat.fit(X, X[:, 1] + X[:, 0])
    with pytest.raises(ValueError, match="categorical features"):
        compile_trees(cat)
    with pytest.raises(ValueError, match="takes a HistGradientBoostingRegressor"):
        compile_trees(LinearRegression().fit(X, X[:, 1]))
    with pytest.raises(NotFittedError):
        compile_trees(HistGradientBoostingRegressor())
