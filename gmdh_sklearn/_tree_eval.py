"""A compiled evaluator of a fitted ``HistGradientBoostingRegressor``.

scikit-learn's ``predict`` walks the trees one at a time through Python (a
call and an output pass per tree), a fixed cost per call whatever the number
of rows. Here the node arrays of all trees are packed once into flat arrays
and one numba loop walks every tree for blocks of rows, adding the leaf
values in the order ``predict`` does (baseline, then tree 1, 2, ...), so the
predictions are the same numbers (``benchmarks/results/monitoring.md``).

Only numerical features and single-output regression losses are supported;
a model with categorical features raises ``ValueError``.
"""

from dataclasses import dataclass

import numpy as np
from sklearn.utils.validation import check_is_fitted

__all__ = ["CompiledTrees", "compile_trees"]


#: Rows walked through one tree before the next (the tree's nodes stay in
#: the first-level cache while the rows stream by).
_BLOCK = 1024


def _walk_trees(X, feature, threshold, missing_left, left, right, value, roots,
                baseline, out):
    """``out[i] = baseline + leaf value of row i in tree 1 + ... + in tree T``.

    ``feature`` is -1 at a leaf; ``left``/``right`` are absolute node indices.
    """
    n = X.shape[0]
    for b0 in range(0, n, _BLOCK):
        b1 = min(n, b0 + _BLOCK)
        for i in range(b0, b1):
            out[i] = baseline
        for t in range(roots.shape[0]):
            root = roots[t]
            for i in range(b0, b1):
                node = root
                while feature[node] >= 0:
                    v = X[i, feature[node]]
                    if v <= threshold[node]:
                        node = left[node]
                    elif v != v:  # NaN: the side the missing values took in fit
                        node = left[node] if missing_left[node] else right[node]
                    else:
                        node = right[node]
                out[i] += value[node]
    return out


try:  # compiled when numba is there, plain (slow) otherwise
    from numba import njit

    _walk_trees = njit(cache=True, nogil=True)(_walk_trees)
except ImportError:  # pragma: no cover
    pass


@dataclass(frozen=True)
class CompiledTrees:
    """The packed trees of one fitted ``HistGradientBoostingRegressor``.

    Build it with :func:`compile_trees`; it pickles (plain arrays).

    Attributes
    ----------
    feature, threshold, missing_left, left, right, is_leaf, value : ndarray
        Node fields of all trees, tree after tree; ``feature`` is -1 at a
        leaf, ``left``/``right`` index the packed nodes.
    roots : ndarray of int64
        First node of every tree.
    baseline : float
        The model's baseline prediction (raw scale).
    link : str
        ``"identity"`` or ``"log"`` (the inverse link applied to the sum).
    n_features_in_ : int
    """

    feature: np.ndarray
    threshold: np.ndarray
    missing_left: np.ndarray
    left: np.ndarray
    right: np.ndarray
    is_leaf: np.ndarray
    value: np.ndarray
    roots: np.ndarray
    baseline: float
    link: str
    n_features_in_: int

    def predict(self, X):
        """Predictions of the model on ``X``, equal to its ``predict``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features_in_)
            Numbers; NaN allowed (routed as in the fit).

        Returns
        -------
        y : ndarray of shape (n_samples,)
        """
        # a light check (not check_array): one row must cost microseconds, as
        # the online band calls it for every new sample
        try:
            X = np.ascontiguousarray(X, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                "X must be numeric (a 2-D array of numbers, NaN allowed)."
            ) from None
        if X.ndim != 2:
            raise ValueError(
                f"X must be 2-D (n_samples, {self.n_features_in_}); got shape "
                f"{X.shape}. Reshape one sample with X.reshape(1, -1)."
            )
        if X.shape[1] != self.n_features_in_:
            raise ValueError(
                f"X has {X.shape[1]} features, but the trees were fitted with "
                f"{self.n_features_in_}."
            )
        if np.isinf(X).any():
            raise ValueError("X contains infinity; the trees take numbers or NaN.")
        out = np.empty(X.shape[0])
        _walk_trees(
            X, self.feature, self.threshold, self.missing_left, self.left,
            self.right, self.value, self.roots, self.baseline, out,
        )
        return np.exp(out) if self.link == "log" else out


#: Losses whose inverse link this evaluator applies.
_LINKS = {"squared_error": "identity", "absolute_error": "identity",
          "quantile": "identity", "gamma": "log", "poisson": "log"}


def compile_trees(model):
    """Pack a fitted ``HistGradientBoostingRegressor`` for :class:`CompiledTrees`.

    Parameters
    ----------
    model : HistGradientBoostingRegressor
        Fitted, numerical features only.

    Returns
    -------
    compiled : CompiledTrees
        ``compiled.predict(X)`` equals ``model.predict(X)``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.ensemble import HistGradientBoostingRegressor
    >>> from gmdh_sklearn.utils import compile_trees
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(500, 3))
    >>> model = HistGradientBoostingRegressor(max_iter=20).fit(X, X[:, 0] ** 2)
    >>> bool(np.array_equal(compile_trees(model).predict(X), model.predict(X)))
    True
    """
    from sklearn.ensemble import HistGradientBoostingRegressor

    if not isinstance(model, HistGradientBoostingRegressor):
        raise ValueError(
            f"compile_trees takes a HistGradientBoostingRegressor, got "
            f"{type(model).__name__}."
        )
    check_is_fitted(model)
    categorical = getattr(model, "is_categorical_", None)
    if categorical is not None and np.any(categorical):
        raise ValueError(
            "the model has categorical features (is_categorical_); the compiled "
            "evaluator handles numerical features only: use model.predict."
        )
    link = _LINKS.get(model.loss if isinstance(model.loss, str) else None)
    if link is None:
        raise ValueError(
            f"loss={model.loss!r} is not supported by the compiled evaluator "
            f"(supported: {', '.join(_LINKS)})."
        )
    nodes = [p.nodes for it in model._predictors for p in it]
    sizes = np.array([n.shape[0] for n in nodes], dtype=np.int64)
    roots = np.r_[0, np.cumsum(sizes)[:-1]].astype(np.int64)
    if nodes:
        packed = np.concatenate(nodes)
    else:  # no iteration: the baseline alone
        from sklearn.ensemble._hist_gradient_boosting.common import (
            PREDICTOR_RECORD_DTYPE,
        )

        packed = np.zeros(0, dtype=PREDICTOR_RECORD_DTYPE)
    is_leaf = packed["is_leaf"].astype(np.bool_)
    # children as absolute indices into the packed nodes
    offset = np.repeat(roots, sizes)
    return CompiledTrees(
        feature=np.where(is_leaf, -1, packed["feature_idx"]).astype(np.int64),
        threshold=np.ascontiguousarray(packed["num_threshold"], dtype=np.float64),
        missing_left=np.ascontiguousarray(packed["missing_go_to_left"],
                                          dtype=np.bool_),
        left=packed["left"].astype(np.int64) + offset,
        right=packed["right"].astype(np.int64) + offset,
        is_leaf=is_leaf,
        value=np.ascontiguousarray(packed["value"], dtype=np.float64),
        roots=roots,
        baseline=float(np.ravel(model._baseline_prediction)[0]),
        link=link,
        n_features_in_=int(model.n_features_in_),
    )
