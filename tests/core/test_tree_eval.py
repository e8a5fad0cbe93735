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


def _walk(compiled, X):
    """The plain walk of every row (the evaluator before the QuickScorer)."""
    from gmdh_sklearn._tree_eval import _walk_trees

    X = np.ascontiguousarray(X, dtype=float)
    out = np.empty(X.shape[0])
    c = compiled
    _walk_trees(X, c.feature, c.threshold, c.missing_left, c.left, c.right, c.value,
                c.roots, c.baseline, out)
    return out


@pytest.mark.parametrize(("leaves", "dtype"), [(2, np.uint16), (15, np.uint16),
                                               (31, np.uint32), (64, np.uint64)])
def test_quick_scorer_equals_walk_and_predict_bitwise(leaves, dtype):
    rng = np.random.default_rng(leaves)
    X = _data(rng, 3000, 6, nan_share=0.02)
    y = np.nansum(np.sin(2 * X), axis=1) + 0.3 * rng.normal(size=3000)
    model = HistGradientBoostingRegressor(
        max_iter=30, max_leaf_nodes=leaves, min_samples_leaf=2, early_stopping=False,
        random_state=0,
    ).fit(X, y)
    compiled = compile_trees(model)
    thr, tree, mask, offsets, leaf_value = compiled.quick
    assert tree.max() < compiled.roots.shape[0]
    assert leaf_value.shape == (compiled.roots.shape[0], leaves)
    assert mask.dtype == dtype and thr.shape[0] == (~compiled.is_leaf).sum()
    assert offsets[0] == 0 and offsets[-1] == thr.shape[0]
    # rows on the thresholds exactly (the test x <= threshold sends them left)
    inner = ~compiled.is_leaf
    ties = _data(rng, int(inner.sum()), 6, nan_share=0.0)
    ties[np.arange(ties.shape[0]), compiled.feature[inner]] = compiled.threshold[inner]
    X_new = np.vstack([_data(rng, 1005, 6, nan_share=0.01), ties])
    X_new[7] = np.nan  # a row of NaN inside a block
    # blocks of 32 rows: none, one row, a few rows left to the walk, partial
    # blocks, many
    for n in (0, 1, 5, 6, 7, 8, 31, 32, 33, 37, 39, 40, 71, X_new.shape[0]):
        Z = X_new[:n]
        got = compiled.predict(Z)
        assert np.array_equal(got, _walk(compiled, Z))
        assert n == 0 or np.array_equal(got, model.predict(Z))
    assert np.array_equal(compiled.predict(ties), model.predict(ties))
    # rows split over threads: the same bits
    for n_threads in (2, 3):
        assert np.array_equal(compiled.predict(X_new, n_threads=n_threads),
                              model.predict(X_new))
    for bad in (0, 1.5, True, "2"):
        with pytest.raises(ValueError, match="n_threads must be an int"):
            compiled.predict(X_new, n_threads=bad)


def test_trees_over_64_leaves_walk():
    rng = np.random.default_rng(5)
    X = rng.normal(size=(4000, 3))
    y = np.sin(3 * X[:, 0]) * np.cos(3 * X[:, 1]) + X[:, 2]
    model = HistGradientBoostingRegressor(
        max_iter=5, max_leaf_nodes=100, min_samples_leaf=2, early_stopping=False,
    ).fit(X, y)
    compiled = compile_trees(model)
    assert compiled.is_leaf[: compiled.roots[1]].sum() > 64
    assert compiled.quick == ()
    assert np.array_equal(compiled.predict(X), model.predict(X))


def test_trees_pickled_before_the_quick_scorer_predict_the_same():
    rng = np.random.default_rng(6)
    X = rng.normal(size=(500, 4))
    model = HistGradientBoostingRegressor(max_iter=20).fit(X, X[:, 0] * X[:, 1])
    compiled = compile_trees(model)
    assert pickle.loads(pickle.dumps(compiled)).quick is not None
    # an older pickle: its state has no `quick`, so the class default (None)
    state = {k: v for k, v in vars(compiled).items() if k != "quick"}
    old = CompiledTrees.__new__(CompiledTrees)
    old.__dict__.update(state)
    assert old.quick is None
    assert np.array_equal(old.predict(X), model.predict(X))
    assert old.quick and np.array_equal(old.quick[0], compiled.quick[0])
    assert np.array_equal(pickle.loads(pickle.dumps(old)).predict(X),
                          model.predict(X))
