"""FaultDetector: cross-validated, per-residual alarm thresholds on residuals."""

import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.base import (
    BaseEstimator,
    OutlierMixin,
    TransformerMixin,
    _fit_context,
    clone,
)
from sklearn.model_selection import GroupKFold, KFold, check_cv
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.parallel import Parallel, delayed
from sklearn.utils.validation import (
    check_is_fitted,
    column_or_1d,
    validate_data,
)

from . import _bands
from ._base import store_params
from ._docs import fill_doc
from ._residuals import ResidualGenerator, _EstimatorParamsMixin, _ResidualColumnsMixin
from ._segments import check_groups, position_in_segment, segment_ids
from ._thresholds import (
    calibrate_joint,
    evaluate_residuals,
    persistent_scores,
    robust_scale,
)

__all__ = ["FaultDetector"]


def _frame(X, names, rows=None):
    """Rows of the validated ``X`` with the fitted column names, if any."""
    part = X if rows is None else X[rows]
    if names is None:
        return part
    import pandas as pd

    return pd.DataFrame(part, columns=names, copy=False)


def _fit_fold(generator, X, names, segment_of, train, test, tolerant=False):
    """Fit a clone of the residual generator on ``train`` rows.

    Returns the fitted generator and the residuals on ``test`` rows (``None``
    for the final refit). ``tolerant``: a ``ValueError`` of the fit (one
    candidate structure that cannot be identified on this fold) is returned
    as ``(None, error)`` instead of raised.
    """
    gen = clone(generator)
    try:
        gen.fit(_frame(X, names, train), groups=segment_of(train))
    except ValueError as exc:
        if not tolerant:
            raise
        return None, exc
    if test is None:
        return gen, None
    resid = gen._residuals(X[test], segment_of(test))
    return gen, resid


def _usable_candidates(per_candidate):
    """Fold models and concatenated out-of-fold residuals of the candidates
    fitted on every fold: ``({c: [generator per fold]}, {c: residuals})``.

    A candidate whose fit failed on some fold (``(None, error)`` from
    :func:`_fit_fold`) is dropped with a warning; with none left, the first
    candidate's error is raised.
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
            stacklevel=4,
        )
    usable = [c for c in range(len(per_candidate)) if c not in failed]
    return (
        {c: [g for g, _ in per_candidate[c]] for c in usable},
        {c: np.concatenate([r for _, r in per_candidate[c]]) for c in usable},
    )


def _fold_washouts(fold_generators, labels, choice, washout):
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


@fill_doc
class FaultDetector(
    _EstimatorParamsMixin,
    _ResidualColumnsMixin,
    OutlierMixin,
    TransformerMixin,
    BaseEstimator,
):
    """Residual-based fault detector with cross-validated per-residual thresholds.

    A :class:`ResidualGenerator` (one clone of ``estimator`` per residual)
    models each measured output from its input columns on fault-free data;
    the residual ``r_j = y_j - model_j(inputs)`` stays inside a band while
    the plant is healthy, a fault pushes it out. The detector holds the
    cross-validation, the calibration, the residual evaluation and the alarms.

    Fitting (fault-free data, optionally with labelled faulty rows removed),
    one cross-validation pass and one refit, nothing fitted twice:

    1. **Out-of-fold residuals.** For every fold of ``cv`` the generator is
       fitted on the other folds and simulated on the held-out fold. A
       model's residuals on its own training data are too small, a threshold
       taken from them raises false alarms in operation; the out-of-fold
       ones are honest.
    2. **Scale.** ``scales_[j]``: a robust scale of the out-of-fold
       residuals of residual ``j`` after the washout (``scale="mad"``:
       1.4826 * MAD); ``z_j = (r_j - centers_[j]) / scales_[j]``.
    3. **Evaluation** (``statistic``): ``"instant"`` ``|z_j|`` (no centring);
       ``"ewma"`` the absolute exponentially weighted mean of ``z_j`` over an
       effective ``window``; ``"cusum"`` the two-sided CUSUM of ``z_j`` with
       allowance ``drift`` (Basseville & Nikiforov 1993). The accumulating
       statistics see a small persistent shift (a sensor bias) that no single
       sample shows, at the same false-alarm rate.
    4. **Filters.** Zero during ``washout`` samples after every start, then
       persistence (minimum over ``min_alarm_duration`` samples) and hold
       (maximum over ``alarm_hold`` samples): exactly what alarms.
    5. **Joint per-residual calibration** of that *filtered* statistic, out
       of fold: each residual's value is mapped to its rank among its own
       calibration values, the split-conformal rank ``k = ceil((n + 1)(1 -
       false_alarm_rate))`` is taken of the largest rank over the
       residuals, and each residual's threshold is its own value at that
       common rank. The whole detector (any residual alarming) then meets
       ``false_alarm_rate`` per sample (``calibration="quantile"``) or per
       window of ``block_length`` samples (``"block_max"``; valid with
       autocorrelated residuals), and one residual's tail never sets
       another's band. Multiplied by ``threshold_scale``.
    6. **Refit** the generator on all fault-free data, after the folds (see
       ``n_jobs``).

    Parameters
    ----------
    estimator : regressor, dict, list or ResidualGenerator, default=None
        Model of one output from its inputs, cloned once per residual (and
        per fold); ``None`` means ``DynamicGMDHRegressor()``. A dict
        ``{residual name: regressor}`` gives each residual its own model.
        A **list of candidates** (regressors or such dicts) selects the
        structure by cross-validation: every candidate is fitted on every
        fold, and each residual keeps the candidate with the lowest
        out-of-fold RMS residual (``candidate_errors_``; ties to the first
        listed). Its out-of-fold residuals calibrate the thresholds and its
        refit is ``generator_``'s model of that residual; a structure that
        fits the training records but simulates badly on a held-out one
        (e.g. trapped in a saturated state) is not kept. A candidate whose
        fit raises a ``ValueError`` on some fold (a structure that cannot be
        identified there) is dropped with a warning. Or a whole unfitted
        :class:`ResidualGenerator` (then ``outputs`` must be ``None``). A
        fitted attribute ``washout_`` of the models gives the samples to
        ignore after each start.
    outputs : dict, list, str, int or None, default=None
        Which columns of ``X`` are measured outputs and the inputs of each
        model, as :class:`ResidualGenerator`'s ``outputs``: ``{output:
        [inputs]}``, named residuals ``{name: (output, [inputs])}``, a list of
        outputs (inputs: all other columns), or ``None`` (the last column is
        the output). Residual columns are named ``residual_<name>``.
    cv : int, cross-validation generator or iterable, default=5
        Folds for the out-of-fold residuals. An int ``k`` makes ``k``
        contiguous blocks of the fault-free rows (never shuffled: rows are
        time), or, when ``groups`` holds at least ``k`` experiments,
        ``GroupKFold(k)`` over the experiments. A splitter or an iterable of
        ``(train, test)`` row positions is applied to all rows of ``X`` and
        the faulty rows are then removed from each side.
    false_alarm_rate : float in (0, 0.5), default=0.01
        Target false-alarm probability of the whole detector: per sample
        (``"quantile"``) or per window of ``block_length`` samples
        (``"block_max"``).
    calibration : {"quantile", "block_max"}, default="quantile"
        Threshold estimator, see above.
    block_length : int, default=100
        Window length (samples) of the block-maximum calibration; incomplete
        windows at the end of a held-out segment are not used.
    statistic : {"instant", "ewma", "cusum"}, default="instant"
        Residual evaluation, see above. ``"instant"`` is the test of [1]_;
        the benchmark (:func:`gmdh_sklearn.damadics.benchmark_detector`)
        selects its own by measurement, see its report.
    band : {"constant", "adaptive"}, default="constant"
        ``"constant"``: one band per residual. ``"adaptive"``: a band that
        follows the operating point: each residual is divided by a model of
        its local scale (a gradient-boosted regressor of the log of its
        smoothed magnitude on the model's inputs, their change and the
        model's prediction, never the measured output), cross-fitted over
        the folds so that the normalised out-of-fold residuals stay honest,
        then calibrated as above. The band at each sample is
        :meth:`bands`.
    window : int >= 1, default=30
        Effective window (samples) of the EWMA (weight ``2 / (window +
        1)``).
    drift : float >= 0, default=0.5
        CUSUM allowance in units of the residual scale (half the smallest
        shift, in scales, to detect quickly).
    threshold_scale : float > 0, default=1.0
        Multiplier of the calibrated thresholds (a grid-searchable
        sensitivity knob: < 1 detects earlier and raises more false alarms).
    min_alarm_duration : int >= 1, default=1
        Consecutive exceedances needed before an alarm (on-delay).
    alarm_hold : int >= 1, default=1
        Samples an alarm is held after its last (persistent) exceedance
        (off-delay); 1 = no hold. Calibrated with the rest, so a hold does
        not raise the calibrated rate.
    washout : "auto" or int >= 0, default="auto"
        Samples after each start (of ``X``, of each group) excluded from
        calibration and never alarmed. ``"auto"``: the generator's
        ``washout_`` (the largest of its models', 0 if none).
    scale : {"mad", "std"} or None, default="mad"
        Scale of each residual: 1.4826 * median absolute deviation, standard
        deviation, or none (raw residuals).
    n_jobs : int, default=None
        Folds fitted in parallel with joblib; the final refit follows them,
        its models fitted one after another, each with ``n_jobs`` as its own
        ``n_jobs`` when the estimator takes that parameter and leaves it at
        ``None``.

    Attributes
    ----------
    generator_ : ResidualGenerator
        Refit on all fault-free data (with a list of candidates, its
        ``estimator`` is the dict of the candidates kept per residual, or the
        kept candidate itself when every residual kept the same one).
    candidate_errors_ : ndarray of shape (n_candidates, n_residuals)
        Out-of-fold RMS residual of every candidate (one row for a single
        estimator), after the washout of the candidates' fold models.
    selected_ : dict
        Residual name -> position in ``estimator`` of the candidate kept
        (0 for a single estimator).
    estimators_ : dict
        Residual name -> fitted model (``generator_.estimators_``).
    outputs_ : dict
        Residual name -> list of input names.
    scales_, centers_ : ndarray of shape (n_residuals,)
        Residual scales and centres (zero for ``"instant"`` with a constant
        band).
    scale_models_ : list of regressors or None
        The local-scale model of each residual (``band="adaptive"``).
    calibrated_thresholds_ : ndarray of shape (n_residuals,)
        Out-of-fold thresholds on each residual's filtered statistic (units
        of its scale) before ``threshold_scale``.
    statistic_thresholds_ : ndarray of shape (n_residuals,)
        ``threshold_scale * calibrated_thresholds_``.
    thresholds_ : ndarray of shape (n_residuals,)
        ``statistic_thresholds_ * scales_``: the band of each residual's
        statistic in the residual's own unit (for ``"instant"`` residual
        ``j`` fires when ``|r_j| > thresholds_[j]``, persistently).
    offset_ : float
        ``-1.0``; ``decision_function = score_samples - offset_``.
    washout_ : int
        Washout used at prediction time.
    oof_residuals_ : ndarray of shape (n_samples, n_residuals)
        Out-of-fold residuals aligned with the rows of the training ``X``;
        ``nan`` where a row was not used (faulty, or in no test fold).
    oof_statistics_ : ndarray of shape (n_samples, n_residuals)
        Out-of-fold filtered statistics (``nan`` likewise and in the washout).
    oof_scores_ : ndarray of shape (n_samples,)
        ``max_j oof_statistics_[:, j] / calibrated_thresholds_[j]``.
    calibration_ : dict
        ``method``, ``statistic``, ``n_scores`` (samples or windows that set
        every threshold), ``n_samples`` (out-of-fold samples after the
        washout), ``rank``, ``common_rank``, ``false_alarm_rate``,
        ``block_length``, ``exact`` (``False``: too few windows or samples
        for the rate, a warning was raised), ``n_folds``, ``n_fault_free``,
        ``per_residual`` (name -> threshold and values used).
    n_features_in_ : int
    feature_names_in_ : ndarray of shape (n_features_in_,)

    See Also
    --------
    ResidualGenerator : the residuals alone.
    gmdh_sklearn.metrics.detection_indices : DAMADICS indices of a decision.

    Notes
    -----
    Rows are time steps. ``groups`` marks separate experiments: models
    restart and every statistic and filter resets at every change of
    group. Rows removed as faulty (``y != 0``) split the record too.

    ``score_samples`` is ``-max_j f_j / statistic_thresholds_[j]`` of the
    filtered statistics ``f_j``, so ``predict`` alarms exactly where
    ``decision_function < 0`` and where some residual alarms in
    ``predict_residual_alarms``.

    {references_mrugalski2003}

    Examples
    --------
    >>> import numpy as np
    >>> import pandas as pd
    >>> from sklearn.linear_model import LinearRegression
    >>> from gmdh_sklearn import FaultDetector
    >>> rng = np.random.default_rng(0)
    >>> u = rng.normal(size=(2000, 2))
    >>> y = u @ [1.0, -0.5] + 0.1 * rng.normal(size=2000)
    >>> X = pd.DataFrame({"u1": u[:, 0], "u2": u[:, 1], "y": y})
    >>> det = FaultDetector(LinearRegression(), outputs=["y"]).fit(X)
    >>> X_fault = X.copy()
    >>> X_fault.loc[1000:, "y"] += 1.0                 # sensor bias at t=1000
    >>> alarms = det.predict(X_fault) == -1
    >>> bool(alarms[:1000].mean() < 0.03), bool(alarms[1000:].mean() > 0.9)
    (True, True)
    >>> det.get_feature_names_out().tolist()
    ['residual_y']
    """

    _parameter_constraints: ClassVar[dict] = {
        "estimator": [
            HasMethods(["fit", "predict"]),
            HasMethods(["fit", "transform", "get_feature_names_out"]),
            dict,
            list,
            None,
        ],
        "outputs": [dict, list, tuple, str, Integral, None],
        "cv": ["cv_object"],
        "false_alarm_rate": [Interval(Real, 0, 0.5, closed="neither")],
        "calibration": [StrOptions({"quantile", "block_max"})],
        "block_length": [Interval(Integral, 1, None, closed="left")],
        "statistic": [StrOptions({"instant", "ewma", "cusum"})],
        "band": [StrOptions({"constant", "adaptive"})],
        "window": [Interval(Integral, 1, None, closed="left")],
        "drift": [Interval(Real, 0, None, closed="left")],
        "threshold_scale": [Interval(Real, 0, None, closed="neither")],
        "min_alarm_duration": [Interval(Integral, 1, None, closed="left")],
        "alarm_hold": [Interval(Integral, 1, None, closed="left")],
        "washout": [StrOptions({"auto"}), Interval(Integral, 0, None, closed="left")],
        "scale": [StrOptions({"mad", "std"}), None],
        "n_jobs": [Integral, None],
    }

    def __init__(
        self,
        estimator=None,
        outputs=None,
        *,
        cv=5,
        false_alarm_rate=0.01,
        calibration="quantile",
        block_length=100,
        statistic="instant",
        band="constant",
        window=30,
        drift=0.5,
        threshold_scale=1.0,
        min_alarm_duration=1,
        alarm_hold=1,
        washout="auto",
        scale="mad",
        n_jobs=None,
    ):
        store_params(self, locals())

    # ------------------------------------------------------------------ fit
    def _generators(self):
        """One unfitted ResidualGenerator per candidate structure."""
        if isinstance(self.estimator, ResidualGenerator):
            if self.outputs is not None:
                raise ValueError(
                    "estimator is a ResidualGenerator, which holds its own "
                    "outputs; pass outputs=None to FaultDetector."
                )
            return [self.estimator]
        if not isinstance(self.estimator, list):
            return [ResidualGenerator(self.estimator, self.outputs)]
        if not self.estimator:
            raise ValueError(
                "estimator is an empty list; list at least one candidate model "
                "(or pass a single regressor)."
            )
        for i, cand in enumerate(self.estimator):
            ok = isinstance(cand, dict) or (
                hasattr(cand, "fit") and hasattr(cand, "predict")
                and not isinstance(cand, ResidualGenerator)
            )
            if not ok:
                raise ValueError(
                    f"estimator[{i}] is {cand!r}: a list of candidates holds "
                    "regressors or dicts {residual name: regressor}; pass "
                    "outputs to the FaultDetector itself."
                )
        return [ResidualGenerator(c, self.outputs) for c in self.estimator]

    def _validate_y(self, y, n):
        fault_free = np.ones(n, dtype=bool)
        if y is None:
            return fault_free
        labels = column_or_1d(np.asarray(y), warn=False)
        if labels.shape[0] != n:
            raise ValueError(
                f"y (fault labels) has {labels.shape[0]} entries but X has {n} "
                "rows; pass one label per row of X (0 = fault-free, nonzero = "
                "faulty), or y=None."
            )
        try:
            if labels.dtype.kind not in "biufO":
                raise TypeError
            labels = labels.astype(float)
        except (TypeError, ValueError):
            raise ValueError(
                f"Unknown label type: y (fault labels) must be numeric or "
                f"boolean; got dtype {labels.dtype}. Use 0 for fault-free "
                "rows, nonzero for faulty ones."
            ) from None
        if not np.all(np.isfinite(labels)):
            raise ValueError("y (fault labels) contains NaN or infinity.")
        fault_free = labels == 0
        if not fault_free.any():
            raise ValueError(
                "y marks every row as faulty (nonzero); the detector needs "
                "fault-free rows (y == 0) to fit and calibrate."
            )
        return fault_free

    def _splits(self, X, groups, kept):
        """Train/test row positions of the fault-free rows, per fold."""
        n = X.shape[0]
        if isinstance(self.cv, Integral):
            n_kept = kept.shape[0]
            k = int(self.cv)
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
            cv = check_cv(self.cv)
            folds = []
            for i, (tr, te) in enumerate(cv.split(X, None, groups)):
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

    @_fit_context(
        # the wrapped estimator is user-supplied: let it validate its own params
        prefer_skip_nested_validation=False
    )
    def fit(self, X, y=None, groups=None):
        """Fit the residual generator and calibrate the alarm thresholds.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs and measured outputs, rows in time order, from the
            fault-free process (or with faulty rows labelled in ``y``).
        y : array-like of shape (n_samples,), default=None
            Optional fault labels or strengths: rows with ``y != 0`` are
            excluded from fitting and calibration (the record is split there).
        groups : array-like of shape (n_samples,), default=None
            Experiment labels (a restart at every change). With ``cv`` an int
            and at least ``cv`` experiments, folds are whole experiments.

        Returns
        -------
        self : FaultDetector
            Fitted detector.
        """
        X = validate_data(
            self, X, reset=True, dtype=np.float64, ensure_min_features=2
        )
        n = X.shape[0]
        if isinstance(self.cv, Integral) and n < self.cv:
            raise ValueError(
                f"cv={self.cv} folds need at least {self.cv} samples; got "
                f"n_samples={n}. Pass more data or a smaller cv."
            )
        names = (
            [str(c) for c in self.feature_names_in_]
            if hasattr(self, "feature_names_in_")
            else None
        )
        generators = self._generators()
        # resolve the outputs and the per-residual models before any fit, so
        # that a wrong mapping fails fast
        for generator in generators:
            probe = clone(generator)
            probe.n_features_in_ = self.n_features_in_
            if names is not None:
                probe.feature_names_in_ = np.asarray(names, dtype=object)
            labels = [t[0] for t in probe._resolve_outputs()]
            probe._estimators_by_label(labels)

        fault_free = self._validate_y(y, n)
        groups = check_groups(groups, n)
        kept = np.flatnonzero(fault_free)
        folds = self._splits(X, groups, kept)

        def segment_of(rows):
            return segment_ids(rows, None if groups is None else groups[rows])

        # every candidate on every fold: one pool, one task per pair
        n_cand, n_folds = len(generators), len(folds)
        flat = Parallel(n_jobs=self.n_jobs)(
            delayed(_fit_fold)(gen, X, names, segment_of, tr, te, tolerant=n_cand > 1)
            for gen in generators
            for tr, te in folds
        )
        fold_gens, fold_resid = _usable_candidates(
            [flat[c * n_folds:(c + 1) * n_folds] for c in range(n_cand)]
        )

        # held-out rows of every fold, one segment per restart
        segs, rows, pos_all, fold_all = [], [], [], []
        seg_offset = 0
        for i, (_, test) in enumerate(folds):
            fold_all.append(np.full(test.shape[0], i))
            seg = segment_of(test)
            segs.append(seg + seg_offset)
            rows.append(test)
            pos_all.append(position_in_segment(seg))
            seg_offset += int(seg[-1]) + 1
        segment = np.concatenate(segs)
        rows = np.concatenate(rows)
        pos = np.concatenate(pos_all)
        fold = np.concatenate(fold_all)
        sizes = [t.shape[0] for _, t in folds]

        def used_after(washouts):
            return pos >= np.repeat(washouts, sizes)

        labels = list(next(iter(fold_gens.values()))[0].outputs_)
        choice = self._select(fold_gens, fold_resid, labels, n_cand, used_after)
        resid = np.column_stack(
            [fold_resid[c][:, j] for j, c in enumerate(choice)]
        )
        washouts = _fold_washouts(fold_gens, labels, choice, self.washout)
        used = used_after(washouts)
        if not used.any():
            raise ValueError(
                f"No calibration samples: every held-out segment (longest "
                f"{int(pos.max()) + 1} samples) is shorter than the washout "
                f"({max(washouts)} samples). Pass longer fault-free records, "
                "fewer folds (cv), or a smaller washout."
            )

        if len(set(choice)) == 1:
            chosen = generators[choice[0]]
        else:
            chosen = ResidualGenerator(
                {
                    lab: generators[c]._estimators_by_label(labels)[lab]
                    for lab, c in zip(labels, choice, strict=True)
                },
                generators[0].outputs,
                n_jobs=generators[0].n_jobs,
            )
        # The refit alone, after the folds, each model with the workers as
        # its own n_jobs: beside a fold (one more task of the same pool) each
        # of its models ran serially on a shared machine, and the fit times
        # it reports (generator_.fit_times_) were those of no call a user
        # makes. No fitted model depends on n_jobs. One task of the same
        # pool, so that it runs in a worker that has fitted a fold (compiled
        # kernels already loaded, as in a user's session after a first fit).
        final = Parallel(n_jobs=self.n_jobs)(
            [delayed(_fit_fold)(
                chosen._with_n_jobs(self.n_jobs), X, names, segment_of, kept, None,
            )]
        )[0][0]

        local = None
        self.scale_models_ = None
        if self.band == "adaptive":
            local, self.scale_models_ = self._fit_bands(
                X[rows], resid, segment, used, fold, final
            )
        stats, thresholds, info = self._calibrate(resid, segment, used, local)
        shortest = self._shortest_segment(segment[used])
        if self.statistic == "ewma" and self.window > shortest:
            warnings.warn(
                f"window={self.window} is longer than the shortest held-out "
                f"segment after the washout ({shortest} samples); the EWMA "
                "there never reaches its steady state. Pass a smaller window "
                "or longer records.",
                UserWarning,
                stacklevel=3,
            )
        self._check_failed_groups(resid, used, rows, groups, list(final.outputs_))

        thresholds = np.where(np.isfinite(thresholds), thresholds, 0.0)
        self.generator_ = final
        self.estimators_ = final.estimators_
        self.outputs_ = final.outputs_
        self.washout_ = final.washout_ if self.washout == "auto" else int(self.washout)
        self.calibrated_thresholds_ = thresholds
        self.statistic_thresholds_ = self.threshold_scale * thresholds
        self.thresholds_ = self.statistic_thresholds_ * self.scales_
        self.offset_ = -1.0
        m = resid.shape[1]
        self.oof_residuals_ = np.full((n, m), np.nan)
        self.oof_residuals_[rows] = resid
        self.oof_statistics_ = np.full((n, m), np.nan)
        self.oof_statistics_[rows[used]] = stats[used]
        self.oof_scores_ = np.full(n, np.nan)
        self.oof_scores_[rows[used]] = np.max(
            self._ratio(stats[used], thresholds), axis=1
        )
        info.update(
            statistic=self.statistic,
            n_samples=int(used.sum()),
            n_folds=len(folds),
            n_fault_free=int(kept.shape[0]),
            per_residual={
                name: {
                    "threshold": float(t),
                    "n_windows" if self.calibration == "block_max" else "n_samples":
                    info["n_scores"],
                }
                for name, t in zip(final.outputs_, thresholds, strict=True)
            },
        )
        if self.statistic == "ewma":
            info["window"] = int(self.window)
        if self.statistic == "cusum":
            info["drift"] = float(self.drift)
        self.calibration_ = info
        return self

    def _select(self, fold_gens, fold_resid, labels, n_cand, used_after):
        """Per residual, the candidate with the lowest out-of-fold RMS.

        Sets ``candidate_errors_`` and ``selected_``; returns the choice, one
        candidate position per residual. Every candidate is scored on the
        same samples, past the longest of their washouts.
        """
        ok = list(fold_gens)
        common = used_after(np.max(
            [_fold_washouts(fold_gens, labels, [c] * len(labels), self.washout)
             for c in ok], axis=0,
        ))
        errors = np.full((n_cand, len(labels)), np.nan)
        for c in ok:
            errors[c] = (
                np.sqrt(np.mean(fold_resid[c][common] ** 2, axis=0))
                if common.any() else 0.0
            )
        self.candidate_errors_ = errors
        # nan (not fitted, or simulated to nan/inf) never wins
        score = np.where(np.isfinite(errors), errors, np.inf)
        choice = [
            int(c) if c in fold_gens else ok[0] for c in np.argmin(score, axis=0)
        ]
        self.selected_ = dict(zip(labels, choice, strict=True))
        return choice

    def _fit_bands(self, X, resid, segment, used, fold, generator):
        """Cross-fitted relative local scales and the final scale models.

        One scale model per residual and fold (fitted on the other folds,
        predicting the held-out one) and one per residual on all folds: all
        of them fitted in parallel (``n_jobs``).
        """
        local = np.ones_like(resid)
        scales = robust_scale(resid[used], self.scale)
        center = np.median(resid[used], axis=0)
        seg, folds = segment[used], fold[used]
        feats, targets, tasks = [], [], []
        for j, (_, o, ins) in enumerate(generator._triples):
            feat = _bands.scale_features(X[:, ins], X[:, o] - resid[:, j], segment)
            feats.append(feat[used])
            targets.append(resid[used, j] - center[j])
            tasks += [(j, f) for f in np.unique(folds) if not np.all(folds == f)]
            tasks.append((j, None))
        fitted = Parallel(n_jobs=self.n_jobs)(
            delayed(_bands.fit_scale_model)(
                feats[j][rows], targets[j][rows], seg[rows], scales[j]
            )
            for j, f in tasks
            for rows in [slice(None) if f is None else folds != f]
        )
        models = [None] * len(feats)
        for (j, f), model in zip(tasks, fitted, strict=True):
            if f is None:
                models[j] = model
                continue
            test = np.flatnonzero(used)[folds == f]
            local[test, j] = _bands.relative_scale(model, feats[j][folds == f])
        return local, models

    def _local_scale(self, X, resid, segment):
        """Relative local scale of every residual at every sample."""
        if self.scale_models_ is None:
            return None
        local = np.ones_like(resid)
        for j, (_, o, ins) in enumerate(self.generator_._triples):
            feat = _bands.scale_features(X[:, ins], X[:, o] - resid[:, j], segment)
            local[:, j] = _bands.relative_scale(self.scale_models_[j], feat)
        return local

    def _calibrate(self, resid, segment, used, local=None):
        """Scales, centres and per-residual thresholds from out-of-fold residuals.

        ``used`` marks the samples past each held-out segment's washout.
        Returns the filtered statistics, the thresholds and the info dict
        (the caller warns and stores).
        """
        self.scales_ = robust_scale(resid[used], self.scale)
        if self.statistic == "instant" and self.band == "constant":
            self.centers_ = np.zeros(resid.shape[1])
        else:
            self.centers_ = np.median(resid[used], axis=0)
        # the per-fold washout: zero the statistic where each fold washes out
        stats = self._filtered(resid, segment, wash_mask=~used, local=local)
        thresholds, info = calibrate_joint(
            stats[used],
            segment[used],
            false_alarm_rate=self.false_alarm_rate,
            method=self.calibration,
            block_length=self.block_length,
        )
        if info["n_scores"] == 0:
            raise ValueError(
                f"No complete window of block_length={self.block_length} samples "
                "in any held-out segment after the washout; pass a smaller "
                "block_length, fewer folds (cv), or longer records."
            )
        if not info["exact"]:
            # never silently the largest value: say so, and how to fix it
            unit = "windows" if self.calibration == "block_max" else "samples"
            need = info["rank"]
            warnings.warn(
                f"Only {info['n_scores']} out-of-fold calibration {unit}: "
                f"false_alarm_rate={self.false_alarm_rate} needs at least "
                f"{need} (rank {need}); the thresholds are the largest "
                f"out-of-fold values (guaranteed rate only "
                f"1/{info['n_scores'] + 1}). Pass more or longer fault-free "
                "records, a larger false_alarm_rate"
                + (", or a smaller block_length" if unit == "windows" else "")
                + ".",
                UserWarning,
                stacklevel=4,  # past _calibrate, fit and _fit_context
            )
        return stats, thresholds, info

    @staticmethod
    def _shortest_segment(segment):
        if segment.size == 0:
            return 0
        return int(np.bincount(np.unique(segment, return_inverse=True)[1]).min())

    def _check_failed_groups(self, resid, used, rows, groups, names):
        """Warn when one experiment's out-of-fold residuals dwarf the others'.

        A model that fails on one held-out record (e.g. trapped in a
        saturated state) would otherwise silently widen that residual's band.
        """
        if groups is None:
            return
        g = groups[rows][used]
        labels = np.unique(g)
        if labels.shape[0] < 3:
            return
        r = np.abs(resid[used])
        for j, name in enumerate(names):
            peak = np.array([np.max(r[g == lab, j]) for lab in labels])
            typical = np.median(peak)
            bad = labels[peak > 5 * typical] if typical > 0 else labels[:0]
            if bad.size:
                warnings.warn(
                    f"Out of fold, residual {name!r} peaks at "
                    f"{float(peak.max()):.3g} on experiment(s) {bad.tolist()}, "
                    f"more than 5x the median peak over experiments "
                    f"({float(typical):.3g}): the model fails there and those "
                    "records set its threshold. Check those records, identify on "
                    "data that covers them, or leave them out.",
                    UserWarning,
                    stacklevel=4,
                )

    # ------------------------------------------------------ the statistic
    def _filtered(self, resid, segment, wash_mask=None, local=None):
        """Filtered per-residual statistic of raw residuals (what alarms)."""
        z = (resid - self.centers_) / self.scales_
        if local is not None:
            z = z / local
        if wash_mask is not None:
            # fit: per-fold washouts, given as a mask
            z = np.where(wash_mask[:, None], 0.0, z)
            washout = 0
        else:
            washout = self.washout_
        g = evaluate_residuals(
            z,
            segment,
            statistic=self.statistic,
            window=self.window,
            drift=self.drift,
            washout=washout,
        )
        if wash_mask is not None:
            g[wash_mask] = 0.0
        return persistent_scores(
            g,
            segment,
            washout=washout,
            min_duration=self.min_alarm_duration,
            hold=self.alarm_hold,
        )

    @staticmethod
    def _ratio(stats, thresholds):
        tiny = np.finfo(float).tiny
        return stats / np.maximum(thresholds, tiny)

    # ---------------------------------------------------------- prediction
    def _residuals(self, X, groups):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        groups = check_groups(groups, X.shape[0])
        segment = (
            np.zeros(X.shape[0], dtype=np.intp)
            if groups is None
            else segment_ids(groups=groups)
        )
        return self.generator_._residuals(X, segment), segment, X

    def _statistics(self, X, groups):
        resid, segment, X = self._residuals(X, groups)
        local = self._local_scale(X, resid, segment)
        return self._filtered(resid, segment, local=local)

    def monitor(self, X, groups=None):
        """Residuals, statistics, bands and alarms of ``X`` in one pass.

        The models are simulated once; every other output of the detector is
        derived from that one simulation (``transform``, ``evaluate``,
        ``bands``, ``predict_residual_alarms`` and ``predict`` would each
        simulate again). Use it to watch a record.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            The record to watch: inputs and measured outputs, the columns of
            ``fit``, rows in time order.
        groups : array-like of shape (n_samples,), default=None
            Experiment labels; models, statistics and filters restart at
            every change.

        Returns
        -------
        result : Bunch
            ``residuals`` (n_samples, n_residuals): as :meth:`transform`;
            ``statistics``: as :meth:`evaluate`; ``bands``: as
            :meth:`bands`; ``residual_alarms`` (bool): as
            :meth:`predict_residual_alarms` (an array); ``alarms`` (bool,
            n_samples): ``predict(X) == -1``.

        Examples
        --------
        >>> import numpy as np
        >>> from sklearn.linear_model import LinearRegression
        >>> from gmdh_sklearn import FaultDetector
        >>> rng = np.random.default_rng(0)
        >>> u = rng.normal(size=(1000, 1))
        >>> X = np.column_stack([u, 2 * u[:, 0] + 0.1 * rng.normal(size=1000)])
        >>> det = FaultDetector(LinearRegression()).fit(X)
        >>> out = det.monitor(X)
        >>> out.residuals.shape, out.alarms.shape
        ((1000, 1), (1000,))
        >>> bool(np.array_equal(out.alarms, det.predict(X) == -1))
        True
        """
        from sklearn.utils import Bunch

        resid, segment, X = self._residuals(X, groups)
        local = self._local_scale(X, resid, segment)
        stats = self._filtered(resid, segment, local=local)
        residual_alarms = self._ratio(stats, self.statistic_thresholds_) > 1.0
        bands = (
            np.broadcast_to(self.thresholds_, resid.shape).copy()
            if local is None
            else local * self.thresholds_
        )
        return Bunch(
            residuals=resid,
            statistics=stats,
            bands=bands,
            residual_alarms=residual_alarms,
            alarms=residual_alarms.any(axis=1),
        )

    def bands(self, X, groups=None):
        """Band of every residual's statistic at every sample, in its unit.

        Constant (``thresholds_``) for ``band="constant"``; with
        ``band="adaptive"`` ``thresholds_`` times the predicted local scale
        (relative to the global one) at each sample.

        {parameters_X_groups}

        Returns
        -------
        bands : ndarray of shape (n_samples, n_residuals)
        """
        return self.monitor(X, groups).bands

    def transform(self, X, groups=None):
        """Residuals ``measured - model`` of every residual.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs and measured outputs, columns as in ``fit``.
        groups : array-like of shape (n_samples,), default=None
            Experiment labels; models restart at every change.

        Returns
        -------
        residuals : ndarray of shape (n_samples, n_residuals)
            Columns ``residual_<name>`` (see ``get_feature_names_out``); a
            DataFrame with ``X``'s index after ``set_output(transform="pandas")``.
        """
        return self._residuals(X, groups)[0]

    def _feature_names_out(self, input_features):
        check_is_fitted(self)
        return self.generator_.get_feature_names_out(input_features)

    def evaluate(self, X, groups=None):
        """Filtered statistic of every residual: what the alarms compare.

        {parameters_X_groups}

        Returns
        -------
        statistics : ndarray of shape (n_samples, n_residuals)
            Residual ``j`` alarms where it exceeds
            ``statistic_thresholds_[j]``.
        """
        return self._statistics(X, groups)

    def score_samples(self, X, groups=None):
        """Normality score, higher = more normal.

        ``-max_j f_j / statistic_thresholds_[j]`` of the filtered statistics
        ``f_j`` (:meth:`evaluate`): below ``-1`` some residual alarms.

        {parameters_X_groups}

        Returns
        -------
        scores : ndarray of shape (n_samples,)
        """
        f = self._statistics(X, groups)
        if f.shape[0] == 0:
            return np.zeros(0)
        return -np.max(self._ratio(f, self.statistic_thresholds_), axis=1)

    def decision_function(self, X, groups=None):
        """``score_samples(X) - offset_``: negative = alarm.

        {parameters_X_groups}

        Returns
        -------
        decision : ndarray of shape (n_samples,)
        """
        return self.score_samples(X, groups) - self.offset_

    def predict(self, X, groups=None):
        """Alarms: -1 where a fault is detected, +1 where normal.

        {parameters_X_groups}

        Returns
        -------
        labels : ndarray of int of shape (n_samples,)
        """
        return np.where(self.decision_function(X, groups) < 0, -1, 1)

    def fit_predict(self, X, y=None, groups=None):
        """Fit on ``X`` (with fault labels ``y``), then ``predict(X)``.

        Parameters
        ----------
        {X_signals}
        y : array-like of shape (n_samples,), default=None
        {groups}

        Returns
        -------
        labels : ndarray of int of shape (n_samples,)
        """
        return self.fit(X, y, groups=groups).predict(X, groups=groups)

    def predict_residual_alarms(self, X, groups=None):
        """Which residual fired: per-residual alarms (DM_F / DM_X of [1]_).

        Residual ``j`` alarms where its filtered statistic exceeds
        ``statistic_thresholds_[j]``; ``predict`` alarms where any does.

        {parameters_X_groups}

        Returns
        -------
        alarms : ndarray of bool of shape (n_samples, n_residuals) or DataFrame
            A DataFrame with ``X``'s index and columns
            ``get_feature_names_out()`` when ``X`` is a DataFrame.
        """
        index = getattr(X, "index", None) if hasattr(X, "iloc") else None
        f = self._statistics(X, groups)
        alarms = self._ratio(f, self.statistic_thresholds_) > 1.0
        if index is None:
            return alarms
        import pandas as pd

        return pd.DataFrame(alarms, index=index, columns=self.get_feature_names_out())

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = False
        tags.input_tags.allow_nan = False
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags
