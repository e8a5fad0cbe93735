"""FaultDetector: cross-validated, per-residual alarm thresholds on residuals.

The detector orchestrates parts: the out-of-fold residuals of candidate
residual generators and the choice among them (:mod:`._selection`), a band
model and a statistic (:mod:`gmdh_sklearn.evaluation`), the calibration and
the alarm filters (:mod:`._thresholds`).
"""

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
from sklearn.utils import Bunch
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.deprecation import deprecated
from sklearn.utils.parallel import Parallel, delayed
from sklearn.utils.validation import check_is_fitted, validate_data

from ._base import store_params
from ._docs import fill_doc
from ._residuals import (
    ResidualGenerator,
    _EstimatorParamsMixin,
    _ResidualColumnsMixin,
    side_by_side,
)
from ._segments import check_groups, position_in_segment, segment_ids
from ._selection import (
    HeldOut,
    fit_candidates,
    fit_fold,
    fold_splits,
    fold_washouts,
    frame,
    segment_function,
    select_candidates,
)
from ._thresholds import calibrate_joint, persistent_scores, robust_scale
from ._validation import check_fault_labels
from .evaluation.bands import BANDS, AdaptiveCenter, ConstantBand, compiled_evaluation
from .evaluation.online import ResidualEvaluator
from .evaluation.statistics import CUSUM, EWMA, GLR, STATISTICS, Instant

__all__ = ["FaultDetector"]

_DEFAULT_WINDOW, _DEFAULT_DRIFT = 30, 0.5


def _resolve_statistic(statistic, window, drift):
    """The statistic object of ``statistic`` (a shorthand or an object)."""
    if isinstance(statistic, str):
        if statistic == "ewma":
            return EWMA(window=window)
        if statistic == "cusum":
            return CUSUM(allowance=drift)
        if statistic == "glr":
            return GLR(window=window)
        return Instant()
    for name, value, default in (
        ("window", window, _DEFAULT_WINDOW), ("drift", drift, _DEFAULT_DRIFT),
    ):
        if value != default:
            raise ValueError(
                f"{name}={value!r} applies to the string forms of statistic "
                f"only; with statistic={statistic!r} set the parameter on the "
                "object (EWMA(window=...), GLR(window=...), CUSUM(allowance=...))."
            )
    return clone(statistic)


def _generators(estimator, outputs):
    """One unfitted ResidualGenerator per candidate structure."""
    if isinstance(estimator, ResidualGenerator):
        if outputs is not None:
            raise ValueError(
                "estimator is a ResidualGenerator, which holds its own "
                "outputs; pass outputs=None to FaultDetector."
            )
        return [estimator]
    if not isinstance(estimator, list):
        return [ResidualGenerator(estimator, outputs)]
    if not estimator:
        raise ValueError(
            "estimator is an empty list; list at least one candidate model "
            "(or pass a single regressor)."
        )
    for i, cand in enumerate(estimator):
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
    return [ResidualGenerator(c, outputs) for c in estimator]


def _check_finite(resid, labels, held, groups):
    """Out-of-fold residuals that are not finite: a model that diverged."""
    bad = ~np.isfinite(resid)
    if not bad.any():
        return
    j = int(np.flatnonzero(bad.any(axis=0))[0])
    rows = held.rows[bad[:, j]]
    fold = int(held.fold[bad[:, j]][0])
    where = f"cv fold {fold}, rows {int(rows.min())}..{int(rows.max())}"
    if groups is not None:
        where += f", experiment(s) {np.unique(groups[rows]).tolist()[:5]}"
    raise ValueError(
        f"The out-of-fold residual {labels[j]!r} is not finite (NaN or "
        f"infinity) on {int(bad[:, j].sum())} held-out samples ({where}): "
        "its model, fitted without that fold, simulates to NaN/inf there (it "
        "diverges). Use a model that stays stable on held-out records "
        "(fewer lags, another structure), or fault-free data that covers them."
    )


def _warn_failing_experiments(resid, used, rows, groups, names):
    """Warn when one experiment's out-of-fold residuals dwarf the others'.

    A model that fails on one held-out record (e.g. trapped in a saturated
    state) would otherwise silently widen that residual's band.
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


def _segment_lengths(segment):
    if segment.size == 0:
        return np.zeros(1, dtype=int)
    return np.bincount(np.unique(segment, return_inverse=True)[1])


def _check_lengths(det, statistic, segment):
    """Filter lengths against the held-out segments they must fit in."""
    lengths = _segment_lengths(segment)
    shortest, longest = int(lengths.min()), int(lengths.max())
    if det.min_alarm_duration > longest:
        raise ValueError(
            f"min_alarm_duration={det.min_alarm_duration} is longer than every "
            f"held-out segment after the washout (longest {longest} samples): "
            "no calibration sample could alarm and the thresholds would be 0. "
            "Pass a smaller min_alarm_duration, fewer folds (cv), or longer "
            "fault-free records."
        )
    for name, value in (
        ("min_alarm_duration", det.min_alarm_duration),
        ("alarm_hold", det.alarm_hold),
        ("window", getattr(statistic, "window", 0)),
    ):
        if value > shortest:
            warnings.warn(
                f"{name}={value} is longer than the shortest held-out segment "
                f"after the washout ({shortest} samples); there the filter "
                "never reaches its steady state and the calibration is biased. "
                f"Pass a smaller {name}, fewer folds (cv), or longer records.",
                UserWarning,
                stacklevel=4,
            )


def _warn_inexact(info, false_alarm_rate, calibration):
    """Never silently the largest value: say so, and how to fix it."""
    unit = "windows" if calibration == "block_max" else "samples"
    need = info["rank"]
    warnings.warn(
        f"Only {info['n_scores']} out-of-fold calibration {unit}: "
        f"false_alarm_rate={false_alarm_rate} needs at least {need} (rank "
        f"{need}); the thresholds are the largest out-of-fold values "
        f"(guaranteed rate only 1/{info['n_scores'] + 1}). Pass more or longer "
        "fault-free records, a larger false_alarm_rate"
        + (", or a smaller block_length" if unit == "windows" else "")
        + ".",
        UserWarning,
        stacklevel=5,
    )


def _fit_band(band, features, residual, segment, scale):
    return band.fit(features, residual, segment, scale)


def _cross_fit_bands(band, X, resid, held, used, columns, scales, center, n_jobs,
                     *, method="relative_scale", fill=1.0, offset=None):
    """Cross-fitted relative local scales and the final band of each residual.

    One band per residual and fold (fitted on the other folds, predicting
    the held-out one) and one per residual on all folds, all in one pool.
    ``method``/``fill``: what a fold model predicts (a local centre's
    ``local_center``, 0 elsewhere); ``offset``: a cross-fitted local centre
    (in scales) taken off the targets.
    """
    local = np.full_like(resid, fill)
    seg, folds = held.segment[used], held.fold[used]
    feats, targets, tasks = [], [], []
    for j, (o, ins) in enumerate(columns):
        feat = band.features(X[:, ins], X[:, o] - resid[:, j], held.segment)
        feats.append(feat[used])
        target = resid[used, j] - center[j]
        if offset is not None:
            target = target - scales[j] * offset[used, j]
        targets.append(target)
        tasks += [(j, f) for f in np.unique(folds) if not np.all(folds == f)]
        tasks.append((j, None))
    fitted = Parallel(n_jobs=n_jobs)(
        delayed(_fit_band)(
            clone(band), feats[j][rows], targets[j][rows], seg[rows], scales[j]
        )
        for j, f in tasks
        for rows in [slice(None) if f is None else folds != f]
    )
    final = [None] * len(feats)
    for (j, f), model in zip(tasks, fitted, strict=True):
        if f is None:
            final[j] = model
            continue
        test = np.flatnonzero(used)[folds == f]
        local[test, j] = getattr(model, method)(feats[j][folds == f])
    return local, final


def _alarm_statistic(det, z, segment, wash):
    """The filtered statistic of normalised residuals ``z``: what alarms.

    ``wash`` masks the samples of the washout (they enter the recursion as
    0 and never alarm); a residual that is not finite alarms.
    """
    evaluable = np.isfinite(z)
    z = np.where(wash[:, None], 0.0, z)
    g = det.statistic_.evaluate(z, segment)
    g[wash] = 0.0
    g = persistent_scores(
        g, segment, min_duration=det.min_alarm_duration, hold=det.alarm_hold
    )
    g[~evaluable] = np.inf
    return g


def _check_fold_count(cv, n):
    if isinstance(cv, Integral) and n < cv:
        raise ValueError(
            f"cv={cv} folds need at least {cv} samples; got n_samples={n}. "
            "Pass more data or a smaller cv."
        )


def _resolve_parts(det):
    """The statistic, band and centre objects of detector ``det``'s
    parameters (shorthands built, objects cloned)."""
    band = BANDS[det.band]() if isinstance(det.band, str) else clone(det.band)
    center = None if det.center == "constant" else (
        AdaptiveCenter() if det.center == "adaptive" else clone(det.center)
    )
    return _resolve_statistic(det.statistic, det.window, det.drift), band, center


def _calibration_rows(calibrate_on, n):
    """``calibrate_on`` checked: None, or a boolean mask of the ``n`` rows."""
    if calibrate_on is None:
        return None
    cal = np.asarray(calibrate_on)
    if cal.shape != (n,) or cal.dtype != bool:
        raise ValueError(
            "calibrate_on must be a boolean array with one entry per row "
            f"of X ({n}), got {cal.dtype} of shape {cal.shape}."
        )
    return cal


def _monitor(det, X, segment, resid):
    """:meth:`FaultDetector.monitor` of a simulated record."""
    resid = np.asarray(resid, dtype=float).reshape(X.shape[0], len(det.scales_))
    local = _local_scale(det, X, resid, segment)
    offset = _local_center(det, X, resid, segment)
    wash = position_in_segment(segment) < det.washout_
    stats = _statistic(det, resid, segment, wash, local, offset)
    residual_alarms = stats / np.maximum(
        det.statistic_thresholds_, np.finfo(float).tiny
    ) > 1.0
    bands = (
        np.broadcast_to(det.residual_bands_, resid.shape).copy()
        if local is None else local * det.residual_bands_
    )
    return Bunch(
        residuals=resid, statistics=stats, bands=bands,
        residual_alarms=residual_alarms, alarms=residual_alarms.any(axis=1),
    )


def _cross_validate(det, X, names, fault_free, groups):
    """Out-of-fold residuals of detector ``det``'s candidates on the
    fault-free rows, the candidate kept per residual and its refit."""
    generators = _generators(det.estimator, det.outputs)
    # a wrong mapping of outputs or models fails before any fit
    plans = [g.plan(det.n_features_in_ if names is None else names)
             for g in generators]
    kept = np.flatnonzero(fault_free)
    folds = fold_splits(det.cv, X, groups, kept)
    segment_of = segment_function(groups)
    fold_gens, fold_resid = fit_candidates(
        generators, X, names, segment_of, folds, det.n_jobs
    )
    held = HeldOut(folds, segment_of)
    labels = list(plans[0])
    errors, choice = select_candidates(
        fold_gens, fold_resid, labels, len(generators), held, det.washout
    )
    resid = np.column_stack([fold_resid[c][:, j] for j, c in enumerate(choice)])
    _check_finite(resid, labels, held, groups)
    used = held.used_after(fold_washouts(fold_gens, labels, choice, det.washout))
    if not used.any():
        raise ValueError(
            f"No calibration samples: every held-out segment (longest "
            f"{int(held.position.max()) + 1} samples) is shorter than the "
            "washout. Pass longer fault-free records, fewer folds (cv), or "
            "a smaller washout."
        )
    chosen = generators[choice[0]] if len(set(choice)) == 1 else (
        ResidualGenerator(
            {lab: plans[c][lab][2] for lab, c in zip(labels, choice, strict=True)},
            generators[0].outputs, n_jobs=generators[0].n_jobs,
        )
    )
    # The refit alone, after the folds, its models with the workers as
    # their own n_jobs (fit_times_ are then those of a user's own fit),
    # in a worker of the same pool (compiled kernels already loaded).
    final = Parallel(n_jobs=det.n_jobs)([delayed(fit_fold)(
        chosen.with_n_jobs(det.n_jobs), X, names, segment_of, kept, None,
    )])[0][0]
    return Bunch(
        generator=final, residuals=resid, held=held, used=used, errors=errors,
        selected=dict(zip(labels, choice, strict=True)),
        n_fault_free=int(kept.shape[0]),
    )


def _calibrate(self, X_held, resid, held, used, n, cal=None):
    """Scales, centres, bands and thresholds of detector ``self`` from its
    out-of-fold residuals (set as its fitted attributes); ``cal``: the held
    rows that calibrate (``None``: all ``used``), the bands learn on all."""
    cal = used if cal is None else used & cal
    if not cal.any():
        raise ValueError(
            "calibrate_on selects no out-of-fold sample after the washout; "
            "mark at least one fault-free record (or None for all)."
        )
    self.scales_ = robust_scale(resid[cal], self.scale)
    constant = isinstance(self.band_, ConstantBand)
    if isinstance(self.statistic_, Instant) and constant:
        self.centers_ = np.zeros(resid.shape[1])
    else:
        self.centers_ = np.median(resid[cal], axis=0)
    local, self.band_models_ = None, None
    offset, self.center_models_ = None, None
    columns = list(self.generator_.columns_.values())
    if self.center_ is not None:  # the local centre first: the band's target
        offset, self.center_models_ = _cross_fit_bands(
            self.center_, X_held, resid, held, used, columns, self.scales_,
            self.centers_, self.n_jobs, method="local_center", fill=0.0,
        )
    if not constant:
        local, self.band_models_ = _cross_fit_bands(
            self.band_, X_held, resid, held, used, columns, self.scales_,
            self.centers_, self.n_jobs, offset=offset,
        )
    _check_lengths(self, self.statistic_, held.segment[cal])
    if hasattr(self.statistic_, "fit"):  # e.g. Whitened: its AR filter
        z = (resid[cal] - self.centers_) / self.scales_
        if offset is not None:
            z = z - offset[cal]
        if local is not None:
            z = z / local[cal]
        self.statistic_.fit(z, held.segment[cal])
    stats = _statistic(self, resid, held.segment, ~used, local, offset)
    thresholds, info = calibrate_joint(
        stats[cal], held.segment[cal], false_alarm_rate=self.false_alarm_rate,
        method=self.calibration, block_length=self.block_length,
    )
    if info["n_scores"] == 0:
        raise ValueError(
            f"No complete window of block_length={self.block_length} samples "
            "in any held-out segment after the washout; pass a smaller "
            "block_length, fewer folds (cv), or longer records."
        )
    if not info["exact"]:
        _warn_inexact(info, self.false_alarm_rate, self.calibration)
    thresholds = np.where(np.isfinite(thresholds), thresholds, 0.0)
    self.calibrated_thresholds_ = thresholds
    self.statistic_thresholds_ = self.threshold_scale * thresholds
    self.residual_bands_ = self.statistic_thresholds_ * self.scales_
    self.offset_ = -1.0
    rows = held.rows
    self.oof_statistics_ = np.full((n, resid.shape[1]), np.nan)
    self.oof_statistics_[rows[used]] = stats[used]
    self.oof_scores_ = np.full(n, np.nan)
    self.oof_scores_[rows[used]] = np.max(stats[used] / np.maximum(
        thresholds, np.finfo(float).tiny), axis=1)
    info.update(
        statistic=self.statistic if isinstance(self.statistic, str) else repr(
            self.statistic_),
        n_samples=int(cal.sum()),
        per_residual={
            name: {"threshold": float(t),
                   "n_windows" if self.calibration == "block_max" else
                   "n_samples": info["n_scores"]}
            for name, t in zip(self.outputs_, thresholds, strict=True)
        },
    )
    if isinstance(self.statistic_, EWMA):
        info["window"] = int(self.statistic_.window)
    allowance = getattr(self.statistic_, "allowance", None)
    if isinstance(self.statistic_, CUSUM) and np.ndim(allowance) == 0:
        info["drift"] = float(allowance)
    self.calibration_ = info


def _statistic(self, resid, segment, wash, local=None, offset=None):
    """Filtered statistic of raw residuals of detector ``self`` (``wash``:
    washout mask; ``offset``: local centres in scales)."""
    z = (resid - self.centers_) / self.scales_
    if offset is not None:
        z = z - offset
    if local is not None:
        z = z / local
    return _alarm_statistic(self, z, segment, wash)


def _per_residual(det, models, X, resid, segment, predict, fill):
    """``predict(model_j, features_j)`` for every residual ``j`` of detector
    ``det`` (side by side where the models are compiled)."""
    out = np.full_like(resid, fill)
    columns = list(det.generator_.columns_.values())

    def one(j):
        o, ins = columns[j]
        feat = models[j].features(X[:, ins], X[:, o] - resid[:, j], segment)
        out[:, j] = predict(models[j], feat)

    side_by_side(one, len(columns), X.shape[0], compiled_evaluation(models))
    return out


def _local_center(self, X, resid, segment):
    """Local centre (in scales) of every residual of detector ``self``."""
    models = getattr(self, "center_models_", None)
    if models is None:
        return None
    return _per_residual(self, models, X, resid, segment,
                         lambda m, f: m.local_center(f), 0.0)


def _local_scale(self, X, resid, segment):
    """Relative local scale of every residual of detector ``self``."""
    if self.band_models_ is None:
        return None
    return _per_residual(self, self.band_models_, X, resid, segment,
                         lambda m, f: m.relative_scale(f), 1.0)


class _DeprecatedOutputs:
    """The detector's output methods and attributes renamed in this release:
    each warns with a ``FutureWarning`` and gives what it gave before."""

    @deprecated("evaluate() is deprecated: use monitor(X, groups).statistics.")
    def evaluate(self, X, groups=None):
        """Deprecated: ``monitor(X, groups).statistics``."""
        return self.monitor(X, groups).statistics

    @deprecated("bands() is deprecated: use monitor(X, groups).bands.")
    def bands(self, X, groups=None):
        """Deprecated: ``monitor(X, groups).bands``."""
        return self.monitor(X, groups).bands

    @deprecated(
        "predict_residual_alarms() is deprecated: use "
        "monitor(X, groups).residual_alarms."
    )
    def predict_residual_alarms(self, X, groups=None):
        """Deprecated: ``monitor(X, groups).residual_alarms`` (a DataFrame
        with ``X``'s index for a DataFrame ``X``)."""
        alarms = self.monitor(X, groups).residual_alarms
        if not hasattr(X, "iloc"):
            return alarms
        import pandas as pd

        return pd.DataFrame(
            alarms, index=X.index, columns=self.get_feature_names_out()
        )

    @property
    @deprecated("thresholds_ is deprecated: the band is residual_bands_.")
    def thresholds_(self):
        """Deprecated: ``residual_bands_``."""
        return self.residual_bands_

    @property
    @deprecated("scale_models_ is deprecated: use band_models_[j].estimator_.")
    def scale_models_(self):
        """Deprecated: the estimators of ``band_models_``."""
        if self.band_models_ is None:
            return None
        return [b.estimator_ for b in self.band_models_]


@fill_doc
class FaultDetector(
    _DeprecatedOutputs,
    _EstimatorParamsMixin,
    _ResidualColumnsMixin,
    OutlierMixin,
    TransformerMixin,
    BaseEstimator,
):
    """Residual-based fault detector with cross-validated per-residual thresholds.

    A :class:`ResidualGenerator` (one clone of ``estimator`` per residual)
    models each measured output from its input columns on fault-free data;
    the residual ``r_j = y_j - model_j(inputs)`` stays inside its band while
    the plant is healthy, a fault pushes it out. Words as in the glossary of
    :mod:`gmdh_sklearn.evaluation` (residual, statistic, threshold, band).

    One method per question: :meth:`predict` (is there a fault?),
    :meth:`score_samples` / :meth:`decision_function` (how abnormal?),
    :meth:`transform` (the residuals), :meth:`monitor` (all of it with the
    statistics, bands and which residual alarms), :meth:`evaluator` (the
    same for a running record, block by block).

    Fitting, one cross-validation pass and one refit:

    1. **Out-of-fold residuals** of every candidate model on every fold of
       ``cv`` (a model's own training residuals are too small).
    2. **Scale** ``scales_[j]`` of each residual after the washout; ``z_j =
       (r_j - centers_[j]) / scales_[j]`` / the band model's local scale.
    3. **Statistic** of ``z_j`` (``statistic``), then the **filters**: zero
       during ``washout`` samples after every start, persistence (minimum
       over ``min_alarm_duration`` samples), hold (maximum over
       ``alarm_hold`` samples).
    4. **Joint calibration** of that filtered statistic, out of fold: the
       split-conformal rank ``ceil((n + 1)(1 - false_alarm_rate))`` of the
       largest per-residual rank, each residual's threshold its own value at
       that common rank: the whole detector meets ``false_alarm_rate`` per
       sample (``"quantile"``) or per window of ``block_length`` samples
       (``"block_max"``), and no residual's tail sets another's threshold.
    5. **Refit** on all fault-free data.

    Parameters
    ----------
    estimator : regressor, dict, list or ResidualGenerator, default=None
        Model of one output from its inputs, cloned per residual and fold;
        ``None``: ``DynamicGMDHRegressor()``. A dict ``{residual name:
        regressor}`` gives each residual its own model. A **list of
        candidates** (regressors or such dicts): each residual keeps the
        candidate of lowest out-of-fold RMS residual (``candidate_errors_``,
        ties to the first); a candidate whose fit raises a ``ValueError`` on
        some fold is dropped with a warning. Or an unfitted
        :class:`ResidualGenerator` (``outputs=None`` then). A fitted
        ``washout_`` of the models gives the samples to ignore after a start.
    outputs : dict, list, str, int or None, default=None
        Measured outputs and the inputs of each model, as
        :class:`ResidualGenerator`'s ``outputs``.
    cv : int, cross-validation generator or iterable, default=5
        An int ``k``: ``k`` contiguous blocks of the fault-free rows (never
        shuffled), or ``GroupKFold(k)`` when ``groups`` holds at least ``k``
        experiments. A splitter or iterable of ``(train, test)`` positions is
        applied to all rows, the faulty rows then removed from each side.
    false_alarm_rate : float in (0, 0.5), default=0.01
        Target false-alarm probability of the whole detector, per sample or
        per window of ``block_length`` samples.
    calibration : {"quantile", "block_max"}, default="quantile"
        Per-sample, or per-window (valid with autocorrelated residuals).
    block_length : int, default=100
        Window of ``"block_max"`` (incomplete windows are not used).
    statistic : {"instant", "ewma", "cusum", "glr"} or object, default="instant"
        :class:`~gmdh_sklearn.evaluation.Instant` (the test of [1]_),
        :class:`~gmdh_sklearn.evaluation.EWMA`,
        :class:`~gmdh_sklearn.evaluation.CUSUM`,
        :class:`~gmdh_sklearn.evaluation.GLR`, or their shorthands
        (``"ewma"`` = ``EWMA(window=window)``, ``"cusum"`` =
        ``CUSUM(allowance=drift)``, ``"glr"`` = ``GLR(window=window)``). The
        accumulating statistics see a small persistent shift that no single
        sample shows. A statistic with a ``fit(z, segment)`` method
        (:class:`~gmdh_sklearn.evaluation.Whitened`) is fitted on the
        out-of-fold normalised residuals before the calibration.
    band : {"constant", "adaptive"} or band object, default="constant"
        :class:`~gmdh_sklearn.evaluation.ConstantBand` or
        :class:`~gmdh_sklearn.evaluation.AdaptiveBand` (a band that follows
        the operating point), or their shorthands.
    window, drift : int >= 1, float >= 0, default=30, 0.5
        Effective window of ``statistic="ewma"`` (longest shift of
        ``"glr"``); allowance of
        ``statistic="cusum"`` (in residual scales).
    threshold_scale : float > 0, default=1.0
        Multiplier of the calibrated thresholds (< 1: earlier detection,
        more false alarms).
    min_alarm_duration : int >= 1, default=1
        Consecutive exceedances needed before an alarm (on-delay).
    alarm_hold : int >= 1, default=1
        Samples an alarm is held after its last exceedance (off-delay).
    washout : "auto" or int >= 0, default="auto"
        Samples after each start excluded from calibration and never
        alarmed; ``"auto"``: the generator's ``washout_``.
    scale : {"mad", "std"} or None, default="mad"
        1.4826 * median absolute deviation, standard deviation, or none.
    n_jobs : int, default=None
        Folds fitted in parallel with joblib; the refit follows, each model
        with ``n_jobs`` as its own ``n_jobs`` when it takes one left ``None``.
    center : {"constant", "adaptive"} or centre object, default="constant"
        The residual's centre: the constant ``centers_``, or in addition a
        local one that follows the operating point,
        :class:`~gmdh_sklearn.evaluation.AdaptiveCenter` (``"adaptive"``), a
        model of the systematic model error from the residual model's
        inputs, cross-fitted out of fold and subtracted (in scales) before
        the band and the statistic.

    Attributes
    ----------
    generator_ : ResidualGenerator
        Refit on all fault-free data (with candidates, its ``estimator`` is
        the dict of those kept, or the one kept by every residual).
    candidate_errors_ : ndarray of shape (n_candidates, n_residuals)
        Out-of-fold RMS residual of every candidate.
    selected_ : dict
        Residual name -> position in ``estimator`` of the kept candidate.
    estimators_, outputs_ : dict
        Residual name -> fitted model / list of input names.
    statistic_, band_ : objects
        The statistic and band model used; ``band_models_``: the fitted band
        model of each residual (``None`` for a constant band);
        ``center_models_``: the fitted local centre of each residual
        (``None`` for ``center="constant"``).
    scales_, centers_ : ndarray of shape (n_residuals,)
        Residual scales and centres (centres zero for an instant statistic
        with a constant band).
    calibrated_thresholds_ : ndarray of shape (n_residuals,)
        Out-of-fold thresholds of the filtered statistics.
    statistic_thresholds_ : ndarray of shape (n_residuals,)
        ``threshold_scale * calibrated_thresholds_``: residual ``j`` alarms
        where its statistic exceeds it.
    residual_bands_ : ndarray of shape (n_residuals,)
        ``statistic_thresholds_ * scales_``: the band in the residual's unit
        (times the local scale with an adaptive band).
    offset_, washout_ : float, int
        ``-1.0`` (``decision_function = score_samples - offset_``); the
        washout used at prediction time.
    oof_residuals_, oof_statistics_, oof_scores_ : ndarray
        Out-of-fold residuals, filtered statistics and ``max_j statistic_j /
        calibrated_thresholds_[j]``, row for row with ``X`` (``nan`` unused).
    calibration_ : dict
        ``method``, ``statistic``, ``n_scores``, ``n_samples``, ``rank``,
        ``common_rank``, ``false_alarm_rate``, ``block_length``, ``exact``,
        ``n_folds``, ``n_fault_free``, ``per_residual``.
    n_features_in_, feature_names_in_ : int, ndarray of str

    See Also
    --------
    ResidualGenerator : the residuals alone.
    gmdh_sklearn.metrics.detection_indices : DAMADICS indices of a decision.

    Notes
    -----
    Rows are time steps; ``groups`` marks separate experiments (models,
    statistics and filters restart at every change); rows removed as faulty
    (``y != 0``) split the record too. A sample whose residual cannot be
    evaluated (the model's output is NaN or infinite) is an **alarm**: its
    statistic is ``+inf``, ``score_samples`` ``-inf``, ``predict`` -1; it is
    never reported normal. At fit, such out-of-fold residuals raise.

    {references_mrugalski2003}

    Examples
    --------
    >>> import numpy as np, pandas as pd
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
    """

    _parameter_constraints: ClassVar[dict] = {
        "estimator": [HasMethods(["fit", "predict"]), dict, list, None,
                      HasMethods(["fit", "transform", "get_feature_names_out"])],
        "outputs": [dict, list, tuple, str, Integral, None],
        "cv": ["cv_object"],
        "false_alarm_rate": [Interval(Real, 0, 0.5, closed="neither")],
        "calibration": [StrOptions({"quantile", "block_max"})],
        "block_length": [Interval(Integral, 1, None, closed="left")],
        "statistic": [StrOptions(set(STATISTICS)), HasMethods(["evaluate", "update"])],
        "band": [StrOptions(set(BANDS)),
                 HasMethods(["features", "fit", "relative_scale", "update"])],
        "center": [StrOptions({"constant", "adaptive"}),
                   HasMethods(["features", "fit", "local_center", "update"])],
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
        self, estimator=None, outputs=None, *, cv=5, false_alarm_rate=0.01,
        calibration="quantile", block_length=100, statistic="instant",
        band="constant", window=_DEFAULT_WINDOW, drift=_DEFAULT_DRIFT,
        threshold_scale=1.0, min_alarm_duration=1, alarm_hold=1, washout="auto",
        scale="mad", n_jobs=None, center="constant",
    ):
        store_params(self, locals())

    @_fit_context(prefer_skip_nested_validation=False)  # the models check theirs
    def fit(self, X, y=None, groups=None, calibrate_on=None):
        """Fit the residual generator and calibrate the alarm thresholds.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs and measured outputs, rows in time order, fault-free (or
            with the faulty rows labelled in ``y``).
        y : array-like of shape (n_samples,), default=None
            Fault labels or strengths: rows with ``y != 0`` are excluded from
            fitting and calibration (the record is split there).
        groups : array-like of shape (n_samples,), default=None
            Experiment labels (a restart at every change); with ``cv`` an int
            and at least ``cv`` experiments, folds are whole experiments.
        calibrate_on : array-like of bool of shape (n_samples,), default=None
            The fault-free rows whose out-of-fold residuals set the scales,
            centres and thresholds: the operation the detector will watch
            (e.g. normal operation, not identification experiments such as
            random set-point steps, which still train the models and the
            band models). ``None``: every fault-free row.

        Returns
        -------
        self : FaultDetector
        """
        X = validate_data(self, X, reset=True, dtype=np.float64, ensure_min_features=2)
        n = X.shape[0]
        _check_fold_count(self.cv, n)
        names = getattr(self, "feature_names_in_", None)
        names = None if names is None else [str(c) for c in names]
        self.statistic_, self.band_, self.center_ = _resolve_parts(self)
        groups = check_groups(groups, n)
        cv = _cross_validate(self, X, names, check_fault_labels(y, n), groups)
        final, resid, held, used = cv.generator, cv.residuals, cv.held, cv.used
        self.candidate_errors_, self.selected_ = cv.errors, cv.selected
        self.generator_ = final
        self.estimators_ = final.estimators_
        self.outputs_ = final.outputs_
        self.washout_ = final.washout_ if self.washout == "auto" else int(self.washout)
        _warn_failing_experiments(resid, used, held.rows, groups, list(final.outputs_))
        cal = _calibration_rows(calibrate_on, n)
        _calibrate(self, X[held.rows], resid, held, used, n,
                   None if cal is None else cal[held.rows])
        self.oof_residuals_ = np.full((n, resid.shape[1]), np.nan)
        self.oof_residuals_[held.rows] = resid
        self.calibration_.update(n_folds=len(held.sizes), n_fault_free=cv.n_fault_free)
        return self

    def monitor(self, X, groups=None):
        """Everything the detector says about a record, from one simulation.

        The answer to "watch this record" (``transform`` and ``predict``
        would each simulate the models again).

        {parameters_X_groups}

        Returns
        -------
        result : Bunch
            ``residuals`` (n_samples, n_residuals): as :meth:`transform`;
            ``statistics``: the filtered statistic of each residual (``+inf``
            where its residual is not finite); ``bands``: each residual's band
            in its own unit at each sample; ``residual_alarms`` (bool):
            residual ``j`` alarms where ``statistics[:, j] >
            statistic_thresholds_[j]`` (DM_F / DM_X of [1]_); ``alarms``
            (bool, n_samples): any residual alarms, ``predict(X) == -1``.

        """
        return _monitor(self, *self._simulate(X, groups))

    def evaluator(self):
        """What :meth:`monitor` does after the models' simulation, stateful:
        ``update(X_block, residual_block)`` over consecutive blocks gives the
        rows of ``monitor`` (:class:`~gmdh_sklearn.evaluation.ResidualEvaluator`)."""
        check_is_fitted(self)
        return ResidualEvaluator(self)

    def stream(self, isolator=None):
        """An online monitor (:class:`~gmdh_sklearn.OnlineMonitor`):
        ``update(X_new)`` over consecutive rows or blocks gives the rows of
        :meth:`monitor` on the whole record, the models' state carried
        between calls, ``reset()`` a new segment.

        Parameters
        ----------
        isolator : FaultIsolator, default=None
            A fitted isolator of this detector: each update adds its diagnosis.
        """
        from ._online import OnlineMonitor

        return OnlineMonitor(self, isolator)

    def transform(self, X, groups=None):
        """Residuals ``measured - model`` of every residual.

        {parameters_X_groups}

        Returns
        -------
        residuals : ndarray of shape (n_samples, n_residuals)
            Columns ``residual_<name>`` (``get_feature_names_out``); a
            DataFrame with ``X``'s index after ``set_output(transform="pandas")``.
        """
        return self._simulate(X, groups)[2]

    def _simulate(self, X, groups):
        """Validated ``X``, its segment ids and its residuals."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        segment = segment_ids(groups=check_groups(groups, X.shape[0]),
                              n_samples=X.shape[0])
        names = getattr(self, "feature_names_in_", None)
        return X, segment, self.generator_.transform(frame(X, names), groups=segment)

    def _feature_names_out(self, input_features):
        check_is_fitted(self)
        return self.generator_.get_feature_names_out(input_features)

    def score_samples(self, X, groups=None):
        """How normal each sample is: higher = more normal.

        ``-max_j statistics_j / statistic_thresholds_[j]`` (the statistics of
        :meth:`monitor`): below ``-1`` some residual alarms; ``-inf`` where a
        residual cannot be evaluated.

        {parameters_X_groups}

        Returns
        -------
        scores : ndarray of shape (n_samples,)
        """
        f = self.monitor(X, groups).statistics
        if f.shape[0] == 0:
            return np.zeros(0)
        return -np.max(f / np.maximum(
            self.statistic_thresholds_, np.finfo(float).tiny), axis=1)

    def decision_function(self, X, groups=None):
        """``score_samples(X) - offset_``: negative = alarm.

        {parameters_X_groups}

        Returns
        -------
        decision : ndarray of shape (n_samples,)
        """
        return self.score_samples(X, groups) - self.offset_

    def predict(self, X, groups=None):
        """Is there a fault: -1 where the detector alarms, +1 where normal.

        {parameters_X_groups}

        Returns
        -------
        labels : ndarray of int of shape (n_samples,)
            Never +1 where a residual cannot be evaluated (NaN model output).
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

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = False
        tags.input_tags.allow_nan = False
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags
