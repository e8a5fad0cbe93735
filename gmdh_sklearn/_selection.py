"""Out-of-fold residuals of candidate residual models, and the choice among them.

The detector's cross-validation: the folds of the fault-free rows, every
candidate :class:`~gmdh_sklearn.ResidualGenerator` fitted without each fold
and simulated on it (one joblib task per candidate and fold), and per
residual the candidate with the lowest out-of-fold RMS residual. Uses the
generator's public methods only.
"""

import warnings
from numbers import Integral

import numpy as np
from sklearn.base import clone
from sklearn.model_selection import GroupKFold, KFold, check_cv
from sklearn.utils.parallel import Parallel, delayed

from ._segments import position_in_segment, segment_ids


def frame(X, names, rows=None):
    """Rows of the validated ``X`` with the fitted column names, if any."""
    part = X if rows is None else X[rows]
    if names is None:
        return part
    import pandas as pd

    return pd.DataFrame(part, columns=names, copy=False)


def fold_splits(cv, X, groups, kept):
    """Train/test row positions of the fault-free rows ``kept``, per fold.

    An int ``cv`` makes that many contiguous blocks of the kept rows, or
    whole experiments (``GroupKFold``) when ``groups`` has enough of them;
    a splitter or iterable is applied to all rows and the faulty rows are
    removed from each side.
    """
    n = X.shape[0]
    if isinstance(cv, Integral):
        n_kept = kept.shape[0]
        k = int(cv)
        kept_groups = None if groups is None else groups[kept]
        if kept_groups is not None and np.unique(kept_groups).shape[0] >= k:
            split = GroupKFold(k).split(kept, groups=kept_groups)
        else:
            if n_kept < k:
                raise ValueError(
                    f"cv={k} folds need at least {k} fault-free samples; got "
                    f"n_samples={n_kept}. Pass more data or a smaller cv."
                )
            split = KFold(k).split(kept)
        folds = [(kept[tr], kept[te]) for tr, te in split]
    else:
        is_kept = np.zeros(n, dtype=bool)
        is_kept[kept] = True
        folds = []
        for i, (tr, te) in enumerate(check_cv(cv).split(X, None, groups)):
            tr = np.sort(np.asarray(tr))
            te = np.sort(np.asarray(te))
            for side, idx in (("train", tr), ("test", te)):
                if idx.size and (
                    idx.dtype.kind not in "iu" or idx[0] < 0 or idx[-1] >= n
                ):
                    raise ValueError(
                        f"cv fold {i} has {side} indices outside the data "
                        f"(rows 0..{n - 1}; got {idx[0]}..{idx[-1]}). Pass "
                        "splits of row positions of this X, or a splitter."
                    )
            folds.append((tr[is_kept[tr]], te[is_kept[te]]))
    folds = [(tr, te) for tr, te in folds if tr.size and te.size]
    if not folds:
        raise ValueError(
            "cv produced no fold with both fault-free training and test rows; "
            "pass more fault-free data or another cv."
        )
    return folds


def segment_function(groups):
    """``rows -> segment ids`` of those rows (a restart at gaps and groups)."""
    def segment_of(rows):
        return segment_ids(rows, None if groups is None else groups[rows])

    return segment_of


def fit_fold(generator, X, names, segment_of, train, test, tolerant=False):
    """Fit a clone of the residual generator on ``train`` rows.

    Returns the fitted generator and its residuals on ``test`` rows
    (``None`` for the final refit). ``tolerant``: a ``ValueError`` of the fit
    (a candidate structure that cannot be identified on this fold) is
    returned as ``(None, error)`` instead of raised.
    """
    gen = clone(generator)
    try:
        gen.fit(frame(X, names, train), groups=segment_of(train))
    except ValueError as exc:
        if not tolerant:
            raise
        return None, exc
    if test is None:
        return gen, None
    resid = gen.transform(frame(X, names, test), groups=segment_of(test))
    return gen, np.asarray(resid, dtype=float)


def _usable_candidates(per_candidate):
    """Fold models and concatenated out-of-fold residuals of the candidates
    fitted on every fold: ``({c: [generator per fold]}, {c: residuals})``.

    A candidate whose fit failed on some fold is dropped with a warning;
    with none left, the first candidate's error is raised.
    """
    failed = {
        c: next((i, r) for i, (g, r) in enumerate(folds) if g is None)
        for c, folds in enumerate(per_candidate)
        if any(g is None for g, _ in folds)
    }
    if len(failed) == len(per_candidate):
        raise failed[0][1]
    for c, (i, err) in failed.items():
        warnings.warn(
            f"Candidate estimator[{c}] could not be fitted on cv fold {i} "
            f"({err}); it is not kept for any residual.",
            UserWarning,
            stacklevel=5,
        )
    usable = [c for c in range(len(per_candidate)) if c not in failed]
    return (
        {c: [g for g, _ in per_candidate[c]] for c in usable},
        {c: np.concatenate([r for _, r in per_candidate[c]]) for c in usable},
    )


def fit_candidates(generators, X, names, segment_of, folds, n_jobs):
    """Every candidate on every fold, one pool, one task per pair."""
    n_cand, n_folds = len(generators), len(folds)
    flat = Parallel(n_jobs=n_jobs)(
        delayed(fit_fold)(gen, X, names, segment_of, tr, te, tolerant=n_cand > 1)
        for gen in generators
        for tr, te in folds
    )
    return _usable_candidates(
        [flat[c * n_folds:(c + 1) * n_folds] for c in range(n_cand)]
    )


class HeldOut:
    """The held-out rows of every fold, in fold order, one segment per restart.

    Attributes ``rows`` (positions in ``X``), ``segment`` (ids, distinct
    across folds), ``position`` (index in its segment), ``fold`` (fold
    number) and ``sizes`` (rows per fold).
    """

    def __init__(self, folds, segment_of):
        segs, rows, pos, fold = [], [], [], []
        offset = 0
        for i, (_, test) in enumerate(folds):
            seg = segment_of(test)
            fold.append(np.full(test.shape[0], i))
            segs.append(seg + offset)
            rows.append(test)
            pos.append(position_in_segment(seg))
            offset += int(seg[-1]) + 1
        self.segment = np.concatenate(segs)
        self.rows = np.concatenate(rows)
        self.position = np.concatenate(pos)
        self.fold = np.concatenate(fold)
        self.sizes = [t.shape[0] for _, t in folds]

    def used_after(self, washouts):
        """Mask of the held-out rows past their fold's washout."""
        return self.position >= np.repeat(washouts, self.sizes)


def fold_washouts(fold_generators, labels, choice, washout):
    """Washout of every fold: the largest ``washout_`` of the chosen models.

    ``fold_generators[c][i]`` is candidate ``c`` fitted without fold ``i``;
    residual ``labels[j]`` comes from candidate ``choice[j]``.
    """
    n_folds = len(fold_generators[choice[0]])
    if washout != "auto":
        return [int(washout)] * n_folds
    return [
        max(
            int(getattr(fold_generators[c][i].estimators_[lab], "washout_", 0) or 0)
            for lab, c in zip(labels, choice, strict=True)
        )
        for i in range(n_folds)
    ]


def select_candidates(fold_gens, fold_resid, labels, n_cand, held_out, washout):
    """Per residual, the candidate with the lowest out-of-fold RMS residual.

    Every candidate is scored on the same samples, past the longest of their
    washouts; a candidate not fitted, or whose residuals are not finite,
    never wins; ties go to the first listed.

    Returns
    -------
    errors : ndarray of shape (n_candidates, n_residuals)
    choice : list of int
        The kept candidate of every residual.
    """
    ok = list(fold_gens)
    common = held_out.used_after(np.max(
        [fold_washouts(fold_gens, labels, [c] * len(labels), washout) for c in ok],
        axis=0,
    ))
    errors = np.full((n_cand, len(labels)), np.nan)
    for c in ok:
        errors[c] = (
            np.sqrt(np.mean(fold_resid[c][common] ** 2, axis=0))
            if common.any() else 0.0
        )
    score = np.where(np.isfinite(errors), errors, np.inf)
    choice = [int(c) if c in fold_gens else ok[0] for c in np.argmin(score, axis=0)]
    return errors, choice
