"""FaultDetector: model-based residuals, cross-validated thresholds, alarms."""

import inspect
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
    _check_feature_names_in,
    check_is_fitted,
    column_or_1d,
    validate_data,
)

from ._thresholds import (
    calibrate_threshold,
    persistent_scores,
    position_in_segment,
    robust_scale,
    segment_ids,
)

__all__ = ["FaultDetector"]


# ---------------------------------------------------------------------------
# helpers on the wrapped regressor (they work for any sklearn regressor)
# ---------------------------------------------------------------------------
def _default_estimator():
    from ._dynamic import DynamicGMDHRegressor

    return DynamicGMDHRegressor()


def _takes_groups(method):
    try:
        return "groups" in inspect.signature(method).parameters
    except (TypeError, ValueError):  # builtins without a signature
        return False


def _fit_model(model, X, y, segment):
    """Fit ``model``; with several segments pass them as ``groups`` if it can
    take them (a dynamic model then resets its state at every restart)."""
    if _takes_groups(model.fit) and segment[-1] != segment[0]:
        model.fit(X, y, groups=segment)
    else:
        model.fit(X, y)
    return model


def _predict_model(model, X, segment):
    """Free-run prediction restarted at every segment.

    Models without a ``groups`` argument are called once per segment, which
    resets any internal state the same way.
    """
    if segment[-1] == segment[0]:
        pred = model.predict(X)
    elif _takes_groups(model.predict):
        pred = model.predict(X, groups=segment)
    else:
        cuts = np.flatnonzero(np.diff(segment)) + 1
        pred = np.concatenate(
            [np.ravel(model.predict(part)) for part in np.split(X, cuts)]
        )
    pred = np.asarray(pred, dtype=float)
    if pred.ndim == 2 and pred.shape[1] == 1:
        pred = pred[:, 0]
    if pred.shape != (X.shape[0],):
        raise ValueError(
            f"The estimator's predict returned shape {pred.shape} for "
            f"{X.shape[0]} rows; FaultDetector needs one prediction per row "
            "(a single-output regressor)."
        )
    return pred


def _model_washout(model):
    washout = getattr(model, "washout_", 0)
    return int(washout) if washout is not None else 0


def _fit_fold(estimator, X, groups, outputs, train, test):
    """Fit one clone per output on ``train`` rows; residuals on ``test`` rows.

    ``train`` / ``test`` are sorted row positions of ``X``; ``test=None``
    means the final refit (no residuals).
    """
    seg_train = segment_ids(train, None if groups is None else groups[train])
    models = []
    for out_idx, in_idx in outputs:
        model = clone(estimator)
        _fit_model(model, X[np.ix_(train, in_idx)], X[train, out_idx], seg_train)
        models.append(model)
    if test is None:
        return models, None, None
    seg_test = segment_ids(test, None if groups is None else groups[test])
    resid = np.empty((test.shape[0], len(outputs)))
    for j, (out_idx, in_idx) in enumerate(outputs):
        pred = _predict_model(models[j], X[np.ix_(test, in_idx)], seg_test)
        resid[:, j] = X[test, out_idx] - pred
    washout = max(_model_washout(m) for m in models)
    return models, resid, washout


class FaultDetector(OutlierMixin, TransformerMixin, BaseEstimator):
    """Residual-based fault detector with cross-validated alarm thresholds.

    One clone of ``estimator`` per measured output models that output from
    its input columns on fault-free data. The residual ``r_j = y_j -
    model_j(inputs)`` (a free-run simulation for a dynamic model) stays
    inside a band while the plant is healthy; a fault pushes it out.

    Fitting (fault-free data, optionally with labelled faulty rows removed):

    1. **Out-of-fold residuals.** For every fold of ``cv``, each model is
       fitted on the other folds and simulated on the held-out fold; the first
       ``washout`` samples after every restart of the held-out data are
       dropped (cold-start transient). A model's residuals on its own
       training data are too small, a threshold taken from them raises false
       alarms in operation; the out-of-fold ones are honest.
    2. **Scale.** ``scales_[j]`` is a robust scale of the out-of-fold
       residuals of output ``j`` (``scale="mad"``: 1.4826 * MAD), and the
       detection score is ``s = max_j |r_j| / scales_[j]``.
    3. **Threshold.** ``calibration="quantile"``: the split-conformal,
       finite-sample-corrected quantile, the ``ceil((n + 1)(1 -
       false_alarm_rate))``-th smallest of the ``n`` out-of-fold scores, so a
       fresh fault-free sample exceeds it with probability at most
       ``false_alarm_rate`` (per-sample false-alarm rate).
       ``calibration="block_max"``: the same rank among the maxima of
       windows of ``block_length`` samples, so the probability of *any*
       false alarm in a window of ``block_length`` samples is at most
       ``false_alarm_rate`` (e.g. false alarms per shift; valid with
       autocorrelated residuals). Multiplied by ``threshold_scale``.
    4. **Refit** every model on all fault-free data; the out-of-fold
       threshold is kept.

    Detection: ``s`` above the threshold during ``min_alarm_duration``
    consecutive samples (the persistence filter) raises an alarm, held for
    ``alarm_hold`` samples, never within the first ``washout_`` samples
    after a start. The persistence filter can only lower the false-alarm
    rate below the calibrated one.

    Parameters
    ----------
    estimator : regressor, default=None
        Model of one output from its inputs; cloned once per output (and per
        fold). ``None`` means ``DynamicGMDHRegressor()``. Any sklearn
        regressor works: if its ``fit`` / ``predict`` accept ``groups`` they
        receive the segment ids of the data (a new id at every restart);
        otherwise ``predict`` is called once per segment. A fitted attribute
        ``washout_`` gives the samples to ignore after each start.
    outputs : dict, list, str, int or None, default=None
        Which columns of ``X`` are measured outputs, and the inputs of each
        output's model:

        - ``dict`` ``{output: [input, ...]}``, e.g. the seed's
          ``{"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]}``
          (an output may be another output's input, never its own);
        - list of outputs (or one output): each is modelled from all the
          columns that are not outputs;
        - ``None``: the last column is the output, all others its inputs.

        Columns are names for a DataFrame ``X`` with string column names, and
        integer positions otherwise (arrays). Residual columns are named
        ``residual_<output>`` (``residual_x3`` for column 3 of an array).
    cv : int, cross-validation generator or iterable, default=5
        Folds for the out-of-fold residuals. An int ``k`` makes ``k``
        contiguous blocks of the fault-free rows (never shuffled: rows are
        time), or, when ``groups`` holds at least ``k`` experiments,
        ``GroupKFold(k)`` over the experiments. A splitter or an iterable of
        ``(train, test)`` row positions is applied to all rows of ``X`` and
        the faulty rows are then removed from each side.
    false_alarm_rate : float in (0, 0.5), default=0.01
        Target false-alarm probability: per sample (``"quantile"``) or per
        window of ``block_length`` samples (``"block_max"``).
    calibration : {"quantile", "block_max"}, default="quantile"
        Threshold estimator, see above.
    block_length : int, default=100
        Window length (samples) of the block-maximum calibration; incomplete
        windows at the end of a held-out segment are not used.
    threshold_scale : float > 0, default=1.0
        Multiplier of the calibrated threshold (a grid-searchable
        sensitivity knob: < 1 detects earlier and raises more false alarms).
    min_alarm_duration : int >= 1, default=1
        Consecutive exceedances needed before an alarm (on-delay); an alarm
        is then reported from the ``min_alarm_duration``-th exceeding sample
        on.
    alarm_hold : int >= 1, default=1
        Samples an alarm is held after its last (persistent) exceedance
        (off-delay); 1 = no hold. A fault whose effect comes and goes with
        the operating point (e.g. with a periodic set point) then gives one
        sustained alarm instead of a train of alarms -- which matters for the
        DAMADICS detection time, measured to the *last* rising edge. Each
        false alarm lasts up to ``alarm_hold - 1`` samples longer: the
        per-sample false-alarm rate can grow up to ``alarm_hold`` times,
        the number of false-alarm episodes does not.
    washout : "auto" or int >= 0, default="auto"
        Samples after each start (of ``X``, of each group) excluded from
        calibration and never alarmed. ``"auto"``: the largest ``washout_``
        of the fitted models (0 if they have none).
    scale : {"mad", "std"} or None, default="mad"
        Scale of each residual: 1.4826 * median absolute deviation, standard
        deviation, or none (raw residuals, one common threshold).
    n_jobs : int, default=None
        Folds (and the final refit) fitted in parallel with joblib; ``None``
        means 1 unless in a ``joblib.parallel_config`` context.

    Attributes
    ----------
    estimators_ : dict
        Output name -> fitted model (refit on all fault-free data).
    outputs_ : dict
        Output name -> list of input names (the resolved ``outputs``).
    scales_ : ndarray of shape (n_outputs,)
        Residual scales, in the order of ``outputs_``.
    calibrated_threshold_ : float
        Out-of-fold threshold on the score ``s`` before ``threshold_scale``.
    threshold_ : float
        ``threshold_scale * calibrated_threshold_``: alarm when ``s >
        threshold_`` (persistently).
    thresholds_ : ndarray of shape (n_outputs,)
        ``threshold_ * scales_``: the band of each residual in its own unit
        (residual ``j`` fires when ``|r_j| > thresholds_[j]``).
    offset_ : float
        ``-threshold_``; ``decision_function = score_samples - offset_``.
    washout_ : int
        Washout used at prediction time.
    oof_residuals_ : ndarray of shape (n_samples, n_outputs)
        Out-of-fold residuals aligned with the rows of the training ``X``;
        ``nan`` where a row was not used for calibration (faulty, washout,
        or in no test fold).
    oof_scores_ : ndarray of shape (n_samples,)
        Out-of-fold scores ``s`` (``nan`` likewise).
    calibration_ : dict
        ``method``, ``n_scores`` (samples or blocks), ``rank``,
        ``false_alarm_rate``, ``block_length``, ``exact`` (``False`` when too
        few scores to guarantee the rate), ``n_folds``, ``n_fault_free``.
    n_features_in_ : int
        Number of columns of ``X`` (inputs and outputs).
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Column names of ``X`` if it was a DataFrame with string names.

    See Also
    --------
    gmdh_sklearn.metrics.detection_indices : DAMADICS indices of a decision.
    gmdh_sklearn.metrics.make_detection_scorer : scorer for ``GridSearchCV``.

    Notes
    -----
    Rows are time steps. ``groups`` (in ``fit`` and every prediction method)
    marks separate experiments: models restart and the washout and the
    persistence filter reset at every change of group. Rows removed as
    faulty (``y != 0``) split the record too, so no model is simulated
    across a gap.

    ``X`` with NaN or infinity raises a ``ValueError`` in every method
    (impute or drop such rows first, and mark the restart with ``groups``).

    ``score_samples`` already includes the washout, the persistence filter
    and the hold (it is ``-`` the maximum over the last ``alarm_hold``
    samples of the minimum of ``s`` over the last ``min_alarm_duration``
    samples, with ``s = 0`` during the washout), so
    ``predict == where(decision_function < 0, -1, 1)`` exactly. The raw
    per-sample residuals are ``transform(X)``.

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
        "estimator": [HasMethods(["fit", "predict"]), None],
        "outputs": [dict, list, tuple, str, Integral, None],
        "cv": ["cv_object"],
        "false_alarm_rate": [Interval(Real, 0, 0.5, closed="neither")],
        "calibration": [StrOptions({"quantile", "block_max"})],
        "block_length": [Interval(Integral, 1, None, closed="left")],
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
        threshold_scale=1.0,
        min_alarm_duration=1,
        alarm_hold=1,
        washout="auto",
        scale="mad",
        n_jobs=None,
    ):
        self.estimator = estimator
        self.outputs = outputs
        self.cv = cv
        self.false_alarm_rate = false_alarm_rate
        self.calibration = calibration
        self.block_length = block_length
        self.threshold_scale = threshold_scale
        self.min_alarm_duration = min_alarm_duration
        self.alarm_hold = alarm_hold
        self.washout = washout
        self.scale = scale
        self.n_jobs = n_jobs

    # ------------------------------------------------------------------ fit
    def _column_names(self):
        if hasattr(self, "feature_names_in_"):
            return [str(c) for c in self.feature_names_in_]
        return [f"x{i}" for i in range(self.n_features_in_)]

    def _column_index(self, key, names):
        """Position of column ``key`` (a name for DataFrames, an int otherwise)."""
        if hasattr(self, "feature_names_in_"):
            if isinstance(key, str) and key in names:
                return names.index(key)
            raise ValueError(
                f"outputs refers to column {key!r}, which is not a column of X "
                f"(columns: {names}). Fix `outputs` or pass an X that has it."
            )
        if isinstance(key, Integral) and not isinstance(key, bool):
            p = self.n_features_in_
            if -p <= key < p:
                return int(key) % p
            raise ValueError(
                f"outputs refers to column {key}, but X has {p} columns "
                f"(positions 0..{p - 1}). Fix `outputs` or pass an X that has it."
            )
        raise ValueError(
            f"outputs refers to column {key!r}, but X has no column names (it "
            "is not a DataFrame with string column names): use integer column "
            "positions, or pass X as a DataFrame."
        )

    def _resolve_outputs(self):
        names = self._column_names()
        p = self.n_features_in_
        spec = self.outputs
        if spec is None:
            spec = [p - 1]
        elif isinstance(spec, (str, Integral)):
            spec = [spec]
        if isinstance(spec, dict):
            if not spec:
                raise ValueError("outputs is an empty dict; name at least one output.")
            pairs = []
            for out, ins in spec.items():
                o = self._column_index(out, names)
                if isinstance(ins, (str, Integral)):
                    ins = [ins]
                i = [self._column_index(c, names) for c in ins]
                if not i:
                    raise ValueError(
                        f"output {names[o]!r} has no input columns; list at least "
                        f"one input in outputs[{out!r}]."
                    )
                if o in i:
                    raise ValueError(
                        f"output {names[o]!r} is listed among its own inputs; "
                        f"remove it from outputs[{out!r}]."
                    )
                if len(set(i)) != len(i):
                    raise ValueError(
                        f"outputs[{out!r}] lists an input twice; list each once."
                    )
                pairs.append((o, i))
        else:
            outs = [self._column_index(c, names) for c in spec]
            if not outs:
                raise ValueError("outputs is empty; name at least one output.")
            ins = [c for c in range(p) if c not in outs]
            if not ins:
                raise ValueError(
                    f"outputs lists every column of X ({p} column(s)); leave at "
                    "least one input column, or map outputs to inputs with a dict."
                )
            pairs = [(o, ins) for o in outs]
        out_cols = [o for o, _ in pairs]
        if len(set(out_cols)) != len(out_cols):
            raise ValueError("outputs lists an output twice; list each once.")
        return pairs

    def _validate_y_groups(self, y, groups, n):
        fault_free = np.ones(n, dtype=bool)
        if y is not None:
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
        if groups is not None:
            groups = column_or_1d(np.asarray(groups), warn=False)
            if groups.shape[0] != n:
                raise ValueError(
                    f"groups has {groups.shape[0]} entries but X has {n} rows; "
                    "pass one group label per row of X."
                )
        return fault_free, groups

    def _splits(self, X, groups, kept):
        """Train/test row positions of the fault-free rows, per fold."""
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
            is_kept = np.zeros(X.shape[0], dtype=bool)
            is_kept[kept] = True
            cv = check_cv(self.cv)
            folds = []
            for tr, te in cv.split(X, None, groups):
                tr = np.sort(np.asarray(tr))
                te = np.sort(np.asarray(te))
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
        """Fit one model per output and calibrate the alarm threshold.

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
        pairs = self._resolve_outputs()
        fault_free, groups = self._validate_y_groups(y, groups, n)
        kept = np.flatnonzero(fault_free)
        folds = self._splits(X, groups, kept)

        estimator = _default_estimator() if self.estimator is None else self.estimator
        tasks = [(tr, te) for tr, te in folds] + [(kept, None)]
        results = Parallel(n_jobs=self.n_jobs)(
            delayed(_fit_fold)(estimator, X, groups, pairs, tr, te) for tr, te in tasks
        )
        final_models = results[-1][0]

        # calibration samples: held-out rows after the washout of each restart
        parts, segs, rows = [], [], []
        seg_offset = 0
        longest = 0
        fold_results = zip(folds, results[:-1], strict=True)
        for (_, test), (_, resid, fold_washout) in fold_results:
            seg = segment_ids(test, None if groups is None else groups[test])
            pos = position_in_segment(seg)
            longest = max(longest, int(pos.max()) + 1)
            washout = fold_washout if self.washout == "auto" else int(self.washout)
            keep = pos >= washout
            parts.append(resid[keep])
            segs.append(seg[keep] + seg_offset)
            rows.append(test[keep])
            seg_offset += int(seg[-1]) + 1
        resid = np.concatenate(parts)
        if resid.shape[0] == 0:
            raise ValueError(
                f"No calibration samples: every held-out segment (longest "
                f"{longest} samples) is shorter than the washout "
                f"({washout} samples). Pass longer fault-free records, fewer "
                "folds (cv), or a smaller washout."
            )
        segment = np.concatenate(segs)
        rows = np.concatenate(rows)

        self.scales_ = robust_scale(resid, self.scale)
        scores = np.max(np.abs(resid) / self.scales_, axis=1)
        threshold, info = calibrate_threshold(
            scores,
            segment,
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
            unit = "windows" if self.calibration == "block_max" else "samples"
            warnings.warn(
                f"Only {info['n_scores']} calibration {unit}: the threshold for "
                f"false_alarm_rate={self.false_alarm_rate} needs rank "
                f"{info['rank']}; using the largest out-of-fold score (guaranteed "
                f"rate 1/{info['n_scores'] + 1}). Pass more fault-free data or a "
                "larger false_alarm_rate.",
                UserWarning,
                stacklevel=3,  # past the _fit_context wrapper, to the caller
            )
        info.update(n_folds=len(folds), n_fault_free=int(kept.shape[0]))

        names = self._column_names()
        self.outputs_ = {names[o]: [names[i] for i in ins] for o, ins in pairs}
        self._pairs = pairs
        self.estimators_ = dict(zip(self.outputs_, final_models, strict=True))
        if self.washout == "auto":
            self.washout_ = max(_model_washout(m) for m in final_models)
        else:
            self.washout_ = int(self.washout)
        self.calibrated_threshold_ = threshold
        self.threshold_ = float(self.threshold_scale * threshold)
        self.thresholds_ = self.threshold_ * self.scales_
        self.offset_ = -self.threshold_
        self.oof_residuals_ = np.full((n, len(pairs)), np.nan)
        self.oof_residuals_[rows] = resid
        self.oof_scores_ = np.full(n, np.nan)
        self.oof_scores_[rows] = scores
        self.calibration_ = info
        return self

    # ---------------------------------------------------------- prediction
    def _segments(self, groups, n):
        if groups is None:
            return np.zeros(n, dtype=np.intp)
        groups = column_or_1d(np.asarray(groups), warn=False)
        if groups.shape[0] != n:
            raise ValueError(
                f"groups has {groups.shape[0]} entries but X has {n} rows; pass "
                "one group label per row of X."
            )
        return segment_ids(groups=groups)

    def _residuals(self, X, groups):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        segment = self._segments(groups, X.shape[0])
        resid = np.empty((X.shape[0], len(self._pairs)))
        if X.shape[0] == 0:
            return resid, segment
        for j, (model, (o, ins)) in enumerate(
            zip(self.estimators_.values(), self._pairs, strict=True)
        ):
            resid[:, j] = X[:, o] - _predict_model(model, X[:, ins], segment)
        return resid, segment

    def transform(self, X, groups=None):
        """Residuals ``measured - model`` of every output.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs and measured outputs, columns as in ``fit``.
        groups : array-like of shape (n_samples,), default=None
            Experiment labels; models restart at every change.

        Returns
        -------
        residuals : ndarray of shape (n_samples, n_outputs)
            Columns ``residual_<output>`` (see ``get_feature_names_out``); a
            DataFrame with ``X``'s index after ``set_output(transform="pandas")``.
        """
        return self._residuals(X, groups)[0]

    def fit_transform(self, X, y=None, groups=None):
        """Fit, then return the residuals of ``X`` (``groups`` used in both).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,), default=None
            Fault labels (see ``fit``).
        groups : array-like of shape (n_samples,), default=None

        Returns
        -------
        residuals : ndarray of shape (n_samples, n_outputs)
        """
        return self.fit(X, y, groups=groups).transform(X, groups=groups)

    def get_feature_names_out(self, input_features=None):
        """Names of the residual columns, ``residual_<output>``.

        Parameters
        ----------
        input_features : array-like of str, default=None
            Only validated against the fitted column names.

        Returns
        -------
        feature_names_out : ndarray of str objects
        """
        check_is_fitted(self)
        _check_feature_names_in(self, input_features)
        return np.asarray([f"residual_{name}" for name in self.outputs_], dtype=object)

    def score_samples(self, X, groups=None):
        """Normality score, higher = more normal (``-s`` after the filters).

        ``s = max_j |r_j| / scales_[j]``, set to 0 during the washout after
        each start, then the persistence filter (minimum over the last
        ``min_alarm_duration`` samples) and the hold (maximum over the last
        ``alarm_hold`` samples).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        groups : array-like of shape (n_samples,), default=None

        Returns
        -------
        scores : ndarray of shape (n_samples,)
        """
        resid, segment = self._residuals(X, groups)
        s = np.max(np.abs(resid) / self.scales_, axis=1)
        return -persistent_scores(
            s,
            segment,
            washout=self.washout_,
            min_duration=self.min_alarm_duration,
            hold=self.alarm_hold,
        )

    def decision_function(self, X, groups=None):
        """``score_samples(X) - offset_``: negative = alarm.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        groups : array-like of shape (n_samples,), default=None

        Returns
        -------
        decision : ndarray of shape (n_samples,)
        """
        return self.score_samples(X, groups) - self.offset_

    def predict(self, X, groups=None):
        """Alarms: -1 where a fault is detected, +1 where normal.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        groups : array-like of shape (n_samples,), default=None

        Returns
        -------
        labels : ndarray of int of shape (n_samples,)
        """
        return np.where(self.decision_function(X, groups) < 0, -1, 1)

    def fit_predict(self, X, y=None, groups=None):
        """Fit on ``X`` (with fault labels ``y``), then ``predict(X)``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,), default=None
        groups : array-like of shape (n_samples,), default=None

        Returns
        -------
        labels : ndarray of int of shape (n_samples,)
        """
        return self.fit(X, y, groups=groups).predict(X, groups=groups)

    def predict_residual_alarms(self, X, groups=None):
        """Which residual fired: per-output alarms (the seed's DM_F / DM_X).

        Residual ``j`` alarms where ``|r_j| > thresholds_[j]`` during
        ``min_alarm_duration`` consecutive samples, outside the washout (held
        for ``alarm_hold`` samples).
        ``predict`` alarms on the combined score, so a sample may be alarmed
        by ``predict`` while no single residual persists (the exceedances
        alternate between residuals).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        groups : array-like of shape (n_samples,), default=None

        Returns
        -------
        alarms : ndarray of bool of shape (n_samples, n_outputs) or DataFrame
            A DataFrame with ``X``'s index and columns
            ``get_feature_names_out()`` when ``X`` is a DataFrame.
        """
        index = getattr(X, "index", None) if hasattr(X, "iloc") else None
        resid, segment = self._residuals(X, groups)
        filtered = persistent_scores(
            np.abs(resid) / self.scales_,
            segment,
            washout=self.washout_,
            min_duration=self.min_alarm_duration,
            hold=self.alarm_hold,
        )
        alarms = filtered > self.threshold_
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
