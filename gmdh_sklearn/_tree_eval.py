"""A compiled evaluator of a fitted ``HistGradientBoostingRegressor``.

scikit-learn's ``predict`` walks the trees one at a time through Python (a
call and an output pass per tree), a fixed cost per call whatever the number
of rows. Here the nodes of all trees are packed once into flat arrays and
one numba loop evaluates every tree for blocks of rows, adding the leaf
values in the order ``predict`` does (baseline, then tree 1, 2, ...), so the
predictions are the same numbers (``benchmarks/results/monitoring.md``).

Rows without NaN take a QuickScorer evaluation (Lucchese et al., "QuickScorer:
a fast algorithm to rank documents with additive ensembles of regression
trees", SIGIR 2015) when no tree has more than 64 leaves: the leaves of a tree
are numbered left to right, an internal node is a bit mask with zeros at the
leaves of its left subtree, and the nodes of all trees are sorted by
threshold per feature. A row clears, feature by feature, the masks of the
nodes whose test ``x <= threshold`` is false (a prefix of the sorted nodes);
the exit leaf of a tree is then the lowest bit left set. Here a block of
32 rows is scored side by side, a few vector instructions per node for the
whole block, so no branch depends on a row's value but the end of each
prefix (portable LLVM vector code, not instructions of one processor). Rows with
NaN (the missing-value routing) and models with larger trees take the walk.

Only numerical features and single-output regression losses are supported;
a model with categorical features raises ``ValueError``.
"""

from dataclasses import dataclass

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from sklearn.utils.validation import check_is_fitted

__all__ = ["CompiledTrees", "compile_trees"]


#: Rows walked through one tree before the next (the tree's nodes stay in
#: the first-level cache while the rows stream by).
_BLOCK = 1024

#: Rows scored side by side by the QuickScorer kernel, a multiple of 16 (the
#: packs of :func:`_feature_and` pair its vectors evenly): more rows share
#: each node's work, but the prefix of nodes a block visits, up to its
#: largest value, grows with it (32 measured faster than 16 and 64).
_LANES = 32

#: Fewer rows than this are walked instead: a block's fixed cost (every
#: lane of every node of its prefixes) is then more than their walks.
_MIN_ROWS = 6

#: Most leaves a tree may have for the QuickScorer (one bit per leaf).
_MAX_LEAVES = 64


@njit(cache=True, nogil=True)
def _exit_leaf(X, i, node, feature, threshold, missing_left, left, right):
    """The leaf row ``i`` of ``X`` reaches from ``node`` (a tree's root)."""
    while feature[node] >= 0:
        v = X[i, feature[node]]
        if v <= threshold[node]:
            node = left[node]
        elif v != v:  # NaN: the side the missing values took in fit
            node = left[node] if missing_left[node] else right[node]
        else:
            node = right[node]
    return node


@njit(cache=True, nogil=True)
def _walk_rows(X, rows, feature, threshold, missing_left, left, right, value,
               roots, baseline, out):
    """``out[i] = baseline + leaf value of row i in tree 1 + ... + in tree T``
    for the rows ``rows`` of ``X`` (a tree for all of them before the next:
    independent walks overlap; the tree's nodes stay in cache).

    ``feature`` is -1 at a leaf; ``left``/``right`` are absolute node indices.
    """
    for i in rows:
        out[i] = baseline
    for t in range(roots.shape[0]):
        for i in rows:
            out[i] += value[_exit_leaf(X, i, roots[t], feature, threshold,
                                       missing_left, left, right)]


@njit(cache=True, nogil=True)
def _walk_trees(X, feature, threshold, missing_left, left, right, value, roots,
                baseline, out):
    """:func:`_walk_rows` of every row, in blocks of ``_BLOCK`` rows."""
    n = X.shape[0]
    for b0 in range(0, n, _BLOCK):
        _walk_rows(X, np.arange(b0, min(n, b0 + _BLOCK)), feature, threshold,
                   missing_left, left, right, value, roots, baseline, out)
    return out


@intrinsic
def _lowest_bit(typingctx, x):
    """Index of the lowest set bit of ``x`` (``x`` is never 0 here)."""
    sig = types.int64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.cttz(args[0], ir.Constant(ir.IntType(1), 1))

    return sig, codegen


#: The i16 units a pack of two vectors of 16 takes, in order: the in-half
#: order of AVX2's ``vpackssdw``, which the compiler then emits without a
#: lane-crossing shuffle (the lanes of ``V`` are rows in that order).
_PACK = (0, 2, 4, 6, 16, 18, 20, 22, 8, 10, 12, 14, 24, 26, 28, 30)

#: Packs (each halving the width) from a 64-bit compare to a mask of bits.
_N_PACKS = {16: 2, 32: 1, 64: 0}


def _lane_rows(bits):
    """The block row of each lane of ``V`` (masks of ``bits`` bits) after the
    packs of :func:`_feature_and`."""
    units = [r for r in range(_LANES) for _ in range(4)]  # a compare: 4 i16
    vecs = [units[16 * i:16 * (i + 1)] for i in range(_LANES // 4)]
    for _ in range(_N_PACKS[bits]):
        vecs = [[(vecs[j] + vecs[j + 1])[k] for k in _PACK]
                for j in range(0, len(vecs), 2)]
    flat = [u for v in vecs for u in v]
    return tuple(flat[bits // 16 * lane] for lane in range(_LANES))


#: ``_lane_rows`` of 16-, 32-, 64-bit masks (row ``itemsize // 4``); an array
#: the compiler takes as constant data (a tuple indexed by a variable
#: becomes a jump table)
_LANE_ROWS = np.array([_lane_rows(16), _lane_rows(32), _lane_rows(64)])


@intrinsic
def _feature_and(typingctx, V, Xb, f, thr, tree, mask, start, end):
    """For the nodes ``k`` in ``start:end`` (of one feature ``f``):
    ``V[tree[k], lane] &= mask[k]`` at the lanes whose row goes right
    (``thr[k] < Xb[f, row]``), as vector compares, packs and one and per
    node; the block's values stay in registers for the whole loop (numba
    neither vectorises the lanes nor keeps them across the stores to V)."""
    sig = types.void(V, Xb, types.intp, thr, tree, mask, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        bits = signature.args[0].dtype.bitwidth
        data = [context.make_array(signature.args[i])(context, builder, args[i]).data
                for i in (0, 1, 3, 4, 5)]
        vdata, xdata, tdata, rdata, mdata = data
        f, start, end = args[2], args[6], args[7]
        intp = start.type
        i32 = ir.IntType(32)
        d4 = ir.VectorType(ir.DoubleType(), 4)
        i64x4 = ir.VectorType(ir.IntType(64), 4)
        i16x16 = ir.VectorType(ir.IntType(16), 16)
        vty = ir.VectorType(ir.IntType(bits), _LANES)

        def splat(value, vtype):
            out = cgutils.get_null_value(vtype)
            for r in range(vtype.count):
                out = builder.insert_element(out, value, ir.Constant(i32, r))
            return out

        def shuffle(a, b, picks):
            mask = ir.Constant(ir.VectorType(i32, len(picks)), list(picks))
            return builder.shuffle_vector(a, b, mask)

        row = builder.gep(xdata, [builder.mul(f, ir.Constant(intp, _LANES))])
        xs = [builder.load(builder.bitcast(
            builder.gep(row, [ir.Constant(intp, 4 * i)]), d4.as_pointer()), align=8)
            for i in range(_LANES // 4)]
        with cgutils.for_range_slice(builder, start, end, ir.Constant(intp, 1)) as (
                k, _):
            th = builder.load(builder.gep(tdata, [k]))
            t = context.cast(builder, builder.load(builder.gep(rdata, [k])),
                             signature.args[4].dtype, types.intp)
            m = builder.load(builder.gep(mdata, [k]))
            ths = splat(th, d4)
            vecs = [builder.bitcast(builder.sext(builder.fcmp_ordered("<", ths, x),
                                                 i64x4), i16x16) for x in xs]
            for _ in range(_N_PACKS[bits]):
                vecs = [shuffle(vecs[j], vecs[j + 1], _PACK)
                        for j in range(0, len(vecs), 2)]
            parts = [builder.bitcast(v, ir.VectorType(ir.IntType(bits), 256 // bits))
                     for v in vecs]
            while len(parts) > 1:
                n = 2 * parts[0].type.count
                parts = [shuffle(parts[j], parts[j + 1], range(n))
                         for j in range(0, len(parts), 2)]
            right = parts[0]
            pv = builder.bitcast(
                builder.gep(vdata, [builder.mul(t, ir.Constant(intp, _LANES))]),
                vty.as_pointer())
            v = builder.load(pv, align=bits // 8)
            keep = builder.or_(splat(m, vty), builder.not_(right))
            builder.store(builder.and_(v, keep), pv, align=bits // 8)
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, nogil=True)
def _score_block(Xb, nb, rows, thr, tree, mask, off, leaf_value, baseline, V,
                 acc, out):
    """QuickScorer of the ``nb`` rows whose features are the columns of
    ``Xb`` (unused lanes -inf: they clear no mask); ``out[rows[r]]`` set."""
    nf = Xb.shape[0]
    n_trees = leaf_value.shape[0]
    V[:, :] = ~np.zeros(1, dtype=V.dtype)[0]
    for f in range(nf):
        # the block's prefix ends at its largest value: past it every
        # node's test is true for every row
        top = Xb[f, 0]
        for r in range(1, nb):
            top = max(top, Xb[f, r])
        start = off[f]
        _feature_and(V, Xb, f, thr, tree, mask, start,
                     start + np.searchsorted(thr[start:off[f + 1]], top))
    # lane l of V is block row rows_of[l] (the order of the packs)
    rows_of = _LANE_ROWS[V.itemsize // 4]
    # four rows at a time, each sum in a register and in tree order: four
    # independent chains of additions hide their latency (every lane: the
    # lanes past nb are unused)
    for lane in range(0, _LANES, 4):
        a0 = a1 = a2 = a3 = baseline
        for t in range(n_trees):
            a0 += leaf_value[t, _lowest_bit(np.uint64(V[t, lane]))]
            a1 += leaf_value[t, _lowest_bit(np.uint64(V[t, lane + 1]))]
            a2 += leaf_value[t, _lowest_bit(np.uint64(V[t, lane + 2]))]
            a3 += leaf_value[t, _lowest_bit(np.uint64(V[t, lane + 3]))]
        acc[rows_of[lane]] = a0
        acc[rows_of[lane + 1]] = a1
        acc[rows_of[lane + 2]] = a2
        acc[rows_of[lane + 3]] = a3
    for r in range(nb):
        out[rows[r]] = acc[r]


@njit(cache=True, nogil=True)
def _quick_rows(X, ok, thr, tree, mask, off, leaf_value, baseline, out):
    """``out[i]`` = QuickScorer sum of row ``i`` for the rows with ``ok[i]``
    but those of a last block of fewer than ``_MIN_ROWS``: returns their
    indices (for the walk). A row with NaN (for which no mask tells the side
    of the missing values) gets ``ok[i] = False`` instead, unless all rows
    are returned (fewer than ``_MIN_ROWS``); infinity is not expected."""
    n, nf = X.shape
    n_ok = 0
    for i in range(n):
        n_ok += ok[i]
    if n_ok < _MIN_ROWS:  # a walk of every row (a one-row update)
        return np.flatnonzero(ok)
    Xb = np.empty((nf, _LANES))
    V = np.empty((leaf_value.shape[0], _LANES), dtype=mask.dtype)
    acc = np.empty(_LANES)
    rows = np.empty(_LANES, dtype=np.int64)
    nb = 0
    for i in range(n):
        if not ok[i]:
            continue
        good = True
        for f in range(nf):
            v = X[i, f]
            Xb[f, nb] = v
            good &= v == v
        if not good:
            ok[i] = False
            continue
        rows[nb] = i
        nb += 1
        if nb == _LANES:
            _score_block(Xb, nb, rows, thr, tree, mask, off, leaf_value, baseline,
                         V, acc, out)
            nb = 0
    if nb < _MIN_ROWS:
        return rows[:nb]
    for f in range(nf):
        for r in range(nb, _LANES):
            Xb[f, r] = -np.inf
    _score_block(Xb, nb, rows, thr, tree, mask, off, leaf_value, baseline, V, acc,
                 out)
    return rows[:0]


@njit(cache=True, nogil=True)
def _quick_trees(X, thr, tree, mask, off, leaf_value, feature, threshold,
                 missing_left, left, right, value, roots, baseline, out):
    """``_walk_trees``' sums: QuickScorer on rows without NaN, the walk on
    the others."""
    ok = np.ones(X.shape[0], dtype=np.bool_)  # rows with NaN: set False there
    rest = _quick_rows(X, ok, thr, tree, mask, off, leaf_value, baseline, out)
    _walk_rows(X, np.flatnonzero(~ok), feature, threshold, missing_left, left,
               right, value, roots, baseline, out)
    _walk_rows(X, rest, feature, threshold, missing_left, left, right, value,
               roots, baseline, out)
    return out


def _quick_arrays(feature, threshold, left, right, value, roots, n_features):
    """The QuickScorer arrays of packed trees (see :class:`CompiledTrees`),
    or ``()`` when a tree has more than 64 leaves."""
    n_trees = roots.shape[0]
    first = np.zeros(feature.shape[0], dtype=np.int64)  # first leaf under a node
    count = np.ones(feature.shape[0], dtype=np.int64)  # leaves under a node
    leaves = []
    for t in range(n_trees):
        order, stack = [], [int(roots[t])]
        tree_leaves = []
        while stack:  # preorder, left child first: leaves come left to right
            node = stack.pop()
            order.append(node)
            if feature[node] < 0:
                first[node] = len(tree_leaves)
                tree_leaves.append(node)
            else:
                stack += [int(right[node]), int(left[node])]
        if len(tree_leaves) > _MAX_LEAVES:
            return ()
        for node in reversed(order):  # children before their parent
            if feature[node] >= 0:
                first[node] = first[left[node]]
                count[node] = count[left[node]] + count[right[node]]
        leaves.append(tree_leaves)
    width = max([len(tl) for tl in leaves], default=1)
    leaf_value = np.zeros((n_trees, width))
    tree_of = np.empty(feature.shape[0], dtype=np.int32)
    for t, tl in enumerate(leaves):
        leaf_value[t, :len(tl)] = value[tl]
        tree_of[roots[t]:roots[t + 1] if t + 1 < n_trees else None] = t
    inner = np.flatnonzero(feature >= 0)
    inner = inner[np.lexsort((threshold[inner], feature[inner]))]
    dtype = np.uint16 if width <= 16 else np.uint32 if width <= 32 else np.uint64
    # a left subtree has at most 63 leaves: its shift never overflows
    one = np.uint64(1)
    size = count[left[inner]].astype(np.uint64)
    lo = first[left[inner]].astype(np.uint64)
    mask = (~(((one << size) - one) << lo)).astype(dtype)  # a tree's leaves: low bits
    return (
        np.ascontiguousarray(threshold[inner], dtype=np.float64),
        tree_of[inner],
        mask,
        np.searchsorted(feature[inner], np.arange(n_features + 1)).astype(np.int64),
        leaf_value,
    )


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
    quick : tuple or None
        The QuickScorer arrays ``(threshold, tree, mask, offsets,
        leaf_value)``: the internal nodes sorted by feature, then threshold
        (``offsets[f]:offsets[f + 1]`` are feature ``f``'s), each node's tree
        and bit mask (zeros at the leaves of its left subtree, leaves
        numbered left to right; uint16/32/64 by the largest tree), and the
        leaf values of every tree left to right. ``()`` when a tree has more
        than 64 leaves (the walk is used); ``None`` for trees compiled by an
        older version (built at the first ``predict``).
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
    quick: tuple | None = None

    def quick_arrays(self):
        """The QuickScorer arrays (:attr:`quick`), built once if missing.

        Returns
        -------
        quick : tuple
            ``()`` when a tree has more than 64 leaves.
        """
        if self.quick is None:
            # a frozen instance: the arrays are a cache of the node fields,
            # not a new value (a pickle from before the field loads with None)
            object.__setattr__(self, "quick", _quick_arrays(
                self.feature, self.threshold, self.left, self.right, self.value,
                self.roots, self.n_features_in_,
            ))
        return self.quick

    def predict(self, X, *, n_threads=1):
        """Predictions of the model on ``X``, equal to its ``predict``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features_in_)
            Numbers; NaN allowed (routed as in the fit).
        n_threads : int, default=1
            Threads the rows are split over (the compiled loops release the
            GIL); the predictions are the same bits for any count. One by
            default: the callers of this package run it inside their own
            threads or processes.

        Returns
        -------
        y : ndarray of shape (n_samples,)
        """
        # the default passes the first test alone (one-row calls)
        if (type(n_threads) is not int or n_threads != 1) and (
                isinstance(n_threads, bool)
                or not isinstance(n_threads, int | np.integer) or n_threads < 1):
            raise ValueError(f"n_threads must be an int >= 1, got {n_threads!r}.")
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
        n = X.shape[0]
        # chunks of whole blocks of rows, at least two blocks each
        parts = min(int(n_threads), n // (2 * _LANES))
        if parts > 1:
            from concurrent.futures import ThreadPoolExecutor

            step = -(-n // (parts * _LANES)) * _LANES
            with ThreadPoolExecutor(parts) as pool:
                list(pool.map(lambda a: self._sums(X[a:a + step], out[a:a + step]),
                              range(0, n, step)))
        else:
            self._sums(X, out)
        return np.exp(out) if self.link == "log" else out

    def _sums(self, X, out):
        """The raw sums of the rows of ``X`` (checked) into ``out``."""
        quick = self.quick_arrays()
        if quick and X.shape[0] >= _MIN_ROWS:
            _quick_trees(
                X, *quick, self.feature, self.threshold, self.missing_left,
                self.left, self.right, self.value, self.roots, self.baseline, out,
            )
        else:
            _walk_trees(
                X, self.feature, self.threshold, self.missing_left, self.left,
                self.right, self.value, self.roots, self.baseline, out,
            )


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
    compiled = CompiledTrees(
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
    compiled.quick_arrays()
    return compiled
