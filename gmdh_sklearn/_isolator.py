"""FaultIsolator: which fault it is, from windows of residuals and inputs."""

import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context, clone
from sklearn.exceptions import NotFittedError
from sklearn.metrics import accuracy_score
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold
from sklearn.utils import Bunch
from sklearn.utils._param_validation import HasMethods, Interval
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from ._base import store_params
from ._docs import fill_doc
from ._segments import bounds_to_ids, check_groups, position_in_segment, segment_bounds
from ._thresholds import robust_scale
from ._validation import check_items

__all__ = ["FaultIsolator"]


# ---------------------------------------------------------------------------
# kernels: windows over segments (pure functions)
# ---------------------------------------------------------------------------
def _segment_starts(segment):
    """First row of each row's segment."""
    return np.arange(segment.shape[0]) - position_in_segment(segment)


def _window_starts(segment, w):
    """First row of the trailing window of ``w`` rows, cut at segment starts."""
    return np.maximum(np.arange(segment.shape[0]) - w + 1, _segment_starts(segment))


def _rolling_mean(A, lo):
    """Mean of ``A[lo[k] : k + 1]`` for every row ``k`` (``A`` 2-D)."""
    cs = np.vstack([np.zeros((1, A.shape[1])), np.cumsum(A, axis=0)])
    k = np.arange(A.shape[0])
    return (cs[k + 1] - cs[lo]) / (k + 1 - lo)[:, None]


def window_features(inputs, residuals, segment, windows):
    """Window features of residuals and inputs, one row per sample (causal).

    Every statistic at row ``k`` uses rows ``max(k - w + 1, s) ... k`` only,
    ``s`` the first row of ``k``'s segment, so a record shorter than a window
    gets the statistics of what it has (a window of 1 row at its start).

    Parameters
    ----------
    inputs : ndarray of shape (n, p)
        Measured signals (the operating point).
    residuals : ndarray of shape (n, q)
        Scaled residuals (``q`` may be 0).
    segment : ndarray of int of shape (n,)
        Run ids; windows never cross a change.
    windows : sequence of int
        Window lengths in samples.

    Returns
    -------
    features : ndarray of shape (n, n_features)
    names : list of str
    """
    p, q = inputs.shape[1], residuals.shape[1]
    r_names = [f"r{j}" for j in range(q)]
    x_names = [f"x{j}" for j in range(p)]
    cols, names = [residuals, inputs], [*r_names, *x_names]
    means = {}
    seg_start = _segment_starts(segment)
    for w in windows:
        lo = _window_starts(segment, w)
        both = np.hstack([residuals, inputs])
        m = _rolling_mean(both, lo)
        sq = _rolling_mean(both**2, lo)
        sd = np.sqrt(np.maximum(sq - m**2, 0.0))
        # rate of change: this window's mean minus the previous window's
        prev = np.maximum(np.arange(len(lo)) - w, seg_start)
        rate = m[:, :q] - m[prev, :q]
        cols += [m, sd, rate]
        names += [f"mean{w}_{c}" for c in r_names + x_names]
        names += [f"std{w}_{c}" for c in r_names + x_names]
        names += [f"rate{w}_{c}" for c in r_names]
        means[w] = (m, sd, lo)
    w = max(windows)
    m, sd, lo = means[w]
    if q:
        cols += _signature_columns(m[:, :q])
        names += [f"angle{w}_{r_names[i]}_{r_names[j]}"
                  for i in range(q) for j in range(i + 1, q)]
        names.append(f"norm{w}")
        prod = _rolling_mean(
            (residuals[:, :, None] * inputs[:, None, :]).reshape(len(lo), q * p), lo
        ).reshape(len(lo), q, p)
        cols.append(_correlation_columns(prod, m, sd, q))
        names += [f"corr{w}_{a}_{b}" for a in r_names for b in x_names]
    return np.hstack(cols), names


def _signature_columns(rm):
    """Direction (angles of every pair) and length of the mean residual
    vector ``rm``: the fault's signature."""
    q = rm.shape[1]
    cols = [np.arctan2(rm[:, i], rm[:, j])[:, None]
            for i in range(q) for j in range(i + 1, q)]
    return [*cols, np.sqrt(np.sum(rm**2, axis=1))[:, None]]


def _correlation_columns(prod, m, sd, q):
    """How each residual moves with each signal over the window (the
    operating-point relation), from the window means of their products."""
    cov = prod - m[:, :q, None] * m[:, None, q:]
    den = sd[:, :q, None] * sd[:, None, q:]
    corr = np.divide(cov, den, out=np.zeros_like(cov), where=den > 1e-12)
    return corr.reshape(len(prod), prod.shape[1] * prod.shape[2])


def merge_diagnoses(confusion, threshold, max_size=None):
    """Elementary diagnoses from a confusion matrix by agglomerative merging.

    Starting from one diagnosis per class, the two diagnoses ``A``, ``B``
    with the largest mutual confusion ``S(A, B) = (n(A -> B) + n(B -> A)) /
    (n(A) + n(B))`` are merged while ``S >= threshold``; ``n(A -> B)`` counts
    the samples of the classes in ``A`` predicted as a class in ``B``, and
    ``n(A)`` all samples of ``A``'s classes. A merge that would exceed
    ``max_size`` classes is not made.

    Parameters
    ----------
    confusion : ndarray of shape (n_classes, n_classes)
        Counts, rows = true class, columns = predicted class.
    threshold : float
        Smallest mutual confusion that merges.
    max_size : int or None, default=None
        Largest diagnosis (``None``: no limit).

    Returns
    -------
    diagnoses : list of list of int
        Class indices of each diagnosis, sorted by their smallest index.
    """
    groups = [[i] for i in range(confusion.shape[0])]
    while len(groups) > 1:
        best, pair = -1.0, None
        for a in range(len(groups)):
            for b in range(a + 1, len(groups)):
                A, B = groups[a], groups[b]
                n = confusion[A].sum() + confusion[B].sum()
                if n == 0 or (max_size is not None and len(A) + len(B) > max_size):
                    continue
                s = (confusion[np.ix_(A, B)].sum() + confusion[np.ix_(B, A)].sum()) / n
                if s > best:
                    best, pair = s, (a, b)
        if pair is None or best < threshold:
            break
        a, b = pair
        groups[a] = sorted(groups[a] + groups[b])
        del groups[b]
    return sorted(groups, key=min)


def _py(value):
    """A numpy scalar as the Python scalar (labels in ``diagnoses_``)."""
    return value.item() if isinstance(value, np.generic) else value


def _resolve_ok_label(ok_label, y):
    """The fault-free label, of the type of the labels ``y``.

    An ``ok_label`` of another type would turn every class into a string
    (numpy's common type of ints and a string), so it is rejected.
    """
    text = y.dtype.kind in "US" or (
        y.dtype.kind == "O" and y.shape[0] > 0 and isinstance(y[0], str)
    )
    if ok_label == "auto":
        return "OK" if text else 0
    if isinstance(ok_label, str) != text:
        kind = "a string" if isinstance(ok_label, str) else "a number"
        raise ValueError(
            f"ok_label={ok_label!r} is {kind}, but the labels y are "
            f"{'strings' if text else 'numbers'} (e.g. {_py(y[0])!r}); pass "
            "the fault-free label as it appears in y, or ok_label='auto' "
            + ("('OK')." if text else "(0).")
        )
    return ok_label


def _detector_outputs(self, X, groups, n):
    """Residuals (n, q) and alarms (n,) of isolator ``self``'s detector and
    further residual generators (no alarm gating without a detector)."""
    parts = [
        np.asarray(g.transform(X, groups=groups), dtype=float).reshape(n, -1)
        for g in self.residual_generators_
    ]
    if self.detector_ is None:
        alarm = np.ones(n, dtype=bool)
    else:
        if hasattr(self.detector_, "monitor"):
            # a FaultDetector: one simulation of its models gives both
            # (transform and predict would each simulate them)
            mon = self.detector_.monitor(X, groups=groups)
            resid, alarm = mon.residuals, np.asarray(mon.alarms, dtype=bool)
        else:
            resid = self.detector_.transform(X, groups=groups)
            alarm = np.asarray(self.detector_.predict(X, groups=groups)) == -1
        parts.insert(0, np.asarray(resid, dtype=float).reshape(n, -1))
    return (np.hstack(parts) if parts else np.zeros((n, 0))), alarm


def _out_of_fold(self, classifier, F, y, groups):
    """Out-of-fold probabilities of isolator ``self``'s classifier, aligned
    with its ``classes_`` (or ``None`` with fewer than 2 folds)."""
    _, counts = np.unique(y, return_counts=True)
    # A class seen in fewer records than folds is held out with its
    # records like any other: its rows are then predicted by a model
    # that never saw it, which is what its confusion should measure.
    if groups is not None:
        n_splits = min(self.cv, np.unique(groups).shape[0])
        splitter = StratifiedGroupKFold(n_splits) if n_splits >= 2 else None
    else:
        n_splits = min(self.cv, int(counts.max()))
        splitter = StratifiedKFold(n_splits) if n_splits >= 2 else None
    if splitter is None:
        return None
    proba = np.zeros((F.shape[0], self.classes_.shape[0]))
    with warnings.catch_warnings():
        # "The least populated class has only k members": see above
        warnings.simplefilter("ignore", UserWarning)
        splits = list(splitter.split(F, y, groups))
    for train, test in splits:
        model = clone(classifier).fit(F[train], y[train])
        cols = np.searchsorted(self.classes_, model.classes_)
        proba[np.ix_(test, cols)] = model.predict_proba(F[test])
    return proba


def _membership(self):
    """``(n_classes, n_diagnoses)`` 0/1 matrix of isolator ``self``: class in
    diagnosis."""
    member = np.zeros((self.classes_.shape[0], len(self.diagnoses_)))
    for d, diag in enumerate(self.diagnoses_):
        member[np.searchsorted(self.classes_, np.asarray(diag)), d] = 1.0
    return member


def _declare(self, X, groups):
    """Smoothed probabilities, declared diagnosis, residuals and alarms of
    isolator ``self`` on ``X``."""
    check_is_fitted(self)
    X_in = X
    Xv = validate_data(self, X, reset=False, dtype=np.float64)
    n = Xv.shape[0]
    k = self.classes_.shape[0]
    groups = check_groups(groups, n)
    segment = bounds_to_ids(segment_bounds(groups, n))
    if n == 0:
        q = self.residual_scale_.shape[0]
        return (
            np.zeros((0, k)),
            np.zeros(0, dtype=np.intp),
            np.zeros((0, q)),
            np.zeros(0, dtype=bool),
        )
    resid, alarm = _detector_outputs(self, X_in, groups, n)
    proba = np.zeros((n, k))
    ok_col = int(np.searchsorted(self.classes_, self.ok_label_))
    has_ok = ok_col < k and self.classes_[ok_col] == self.ok_label_
    if alarm.any():
        F = self._features(Xv, resid, segment)[0][alarm]
        cols = np.searchsorted(self.classes_, self.classifier_.classes_)
        raw = np.zeros((F.shape[0], k))
        raw[:, cols] = self.classifier_.predict_proba(F)
        # alarm episodes: runs of alarm inside a segment
        full = np.zeros((n, k))
        full[alarm] = raw
        episode = segment * 2 + alarm
        episode = np.cumsum(np.r_[True, episode[1:] != episode[:-1]])
        lo = _window_starts(episode, self.smoothing)
        proba[alarm] = _rolling_mean(full, lo)[alarm]
    if has_ok:
        proba[~alarm, ok_col] = 1.0
    member = _membership(self)
    declared = np.argmax(proba @ member, axis=1)
    if has_ok:
        ok_diag = int(np.argmax(member[ok_col]))
        declared[~alarm] = ok_diag
    return proba, declared, resid, alarm


@fill_doc
class FaultIsolator(ClassifierMixin, BaseEstimator):
    """Fault isolation: which fault, from windows of residuals and inputs.

    A classifier over window features of a fault detector's residuals and of
    the measured signals, gated by the detector's alarm: the declared
    diagnosis is "OK" while the detector does not alarm, and a group of
    faults (an *elementary diagnosis*) while it does.

    Features (per sample, causal, windows cut at every record start): the
    detector's residuals divided by their robust fault-free scale and the
    columns of ``X``, with their window statistics (:func:`window_features`:
    means, standard deviations, rates, the direction and length of the mean
    residual vector, each residual's correlation with each signal).

    Fitting:

    1. The detector: used as is if it is fitted (wrap it in
       ``sklearn.frozen.FrozenEstimator`` to keep it fitted under ``clone``,
       e.g. in ``GridSearchCV``), else a clone is fitted on ``X`` with the
       fault labels ``y != ok_label`` (it drops the faulty rows itself).
    2. The training rows: the rows where the detector alarms (the rows the
       classifier will see in operation), every ``train_stride``-th of them;
       all rows without a detector.
    3. Out-of-fold probabilities over ``cv`` folds (whole records, i.e.
       ``groups``, stratified by label when ``groups`` is given), their
       confusion matrix ``confusion_``, and the elementary diagnoses
       ``diagnoses_`` from it (:func:`merge_diagnoses` with
       ``merge_threshold``): faults the features cannot tell apart on
       held-out records share one diagnosis.
    4. The classifier refitted on all training rows.

    Declared diagnosis (``predict_diagnosis``). While the detector alarms,
    the class probabilities are averaged over the last ``smoothing`` samples
    of the alarm episode (its start resets the average), each diagnosis
    gets the sum of its classes' averaged probabilities, and the diagnosis
    with the largest sum is declared. Outside alarms the diagnosis that
    contains ``ok_label`` is declared (``ok_label`` alone if no diagnosis
    holds it). ``predict`` returns the most probable class *inside* the
    declared diagnosis, so the predicted label always belongs to it.
    :meth:`diagnose` returns all of it from one call of the detector. A
    fault never seen in ``fit`` gets the known diagnosis it resembles most.

    Parameters
    ----------
    detector : estimator or None, default=None
        A :class:`~gmdh_sklearn.FaultDetector` (or any estimator with
        ``transform(X, groups=None)`` giving residuals and ``predict(X,
        groups=None)`` giving -1 on alarm). ``None``: no residuals and no
        gating, the features come from ``X`` alone and every sample is
        classified.
    classifier : classifier or None, default=None
        Any classifier with ``predict_proba``; ``None`` means
        ``HistGradientBoostingClassifier(random_state=random_state)``.
    residual_generators : list of estimators, default=()
        Further residuals for the features only (not for the alarm): each
        has ``transform(X, groups=None)`` (e.g. a ``FaultDetector`` with
        other ``outputs``, such as ``F`` modelled from ``CV`` instead of
        ``X``). Fitted ones are used as is, others are fitted like the
        detector. Their columns follow the detector's residuals.
    windows : tuple of int, default=(30, 120)
        Feature window lengths (samples).
    smoothing : int >= 1, default=60
        Samples over which the probabilities are averaged inside an alarm
        episode (1 = none). Without a detector each record is one episode.
    merge_threshold : float in (0, 1], default=0.2
        Mutual out-of-fold confusion from which two diagnoses are merged
        (1 keeps every class apart unless perfectly confused).
    max_diagnosis_size : int >= 1 or None, default=3
        Largest elementary diagnosis the merging may form (``None``: no
        limit); 3 is the DAMADICS report's bar for an isolating diagnosis.
    cv : int >= 2, default=3
        Folds for the out-of-fold confusion (fewer if there are fewer
        records / samples; with fewer than 2, every class is its own
        diagnosis and ``confusion_`` is ``None``). A class seen in fewer
        records than folds is held out with its records like the others.
    train_stride : int >= 1, default=1
        Keep every ``train_stride``-th training row (neighbouring rows carry
        nearly the same window features; a stride makes training cheaper).
    ok_label : "auto", int or str, default="auto"
        Label of fault-free rows, of the type of ``y`` (classes keep their
        type; another type is rejected): ``"auto"`` is ``"OK"`` for string
        labels, 0 otherwise.
    random_state : int, RandomState or None, default=None
        Seed of the default classifier.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
        Labels seen in ``fit`` (and ``ok_label`` when a detector gates).
    detector_ : estimator or None
        The detector used (the given fitted one, or the fitted clone).
    residual_generators_ : list of estimators
        The further residual generators used.
    classifier_ : classifier
        Fitted on the training rows' features.
    ok_label_ : int or str
        The resolved ``ok_label``.
    residual_scale_ : ndarray of shape (n_residuals,)
        1.4826 * MAD of each residual on the fault-free, non-alarmed rows.
    feature_names_ : list of str
        Names of the window features (``r<j>`` = residual ``j``, ``x<j>`` =
        column ``j`` of ``X``).
    confusion_ : ndarray of shape (n_classes, n_classes) or None
        Out-of-fold confusion counts of the per-sample argmax (rows = true).
    diagnoses_ : list of tuple
        The elementary diagnoses: tuples of labels of ``classes_``.
    n_train_rows_ : int
        Rows the classifier was fitted on.
    n_features_in_ : int
    feature_names_in_ : ndarray of str
        When ``X`` is a DataFrame with string column names.

    See Also
    --------
    gmdh_sklearn.FaultDetector : the detector whose residuals and alarms
        the isolator uses.
    gmdh_sklearn.metrics.isolation_indices : DAMADICS isolation indices of
        the declared diagnoses.

    Notes
    -----
    Rows are time steps; ``groups`` (in ``fit`` and every prediction
    method, routed by metadata routing) marks separate records. Windows,
    alarm episodes and the detector's models restart at every change.

    Examples
    --------
    >>> import numpy as np
    >>> from gmdh_sklearn import FaultIsolator
    >>> rng = np.random.default_rng(0)
    >>> y = np.repeat([0, 1, 2], 200)
    >>> X = rng.normal(size=(600, 2)) + np.c_[y == 1, y == 2] * 3.0
    >>> iso = FaultIsolator(windows=(5,), smoothing=1, random_state=0)
    >>> iso.fit(X, y, groups=np.repeat(np.arange(6), 100)).diagnoses_
    [(0,), (1,), (2,)]
    >>> float(iso.score(X, y, groups=np.repeat(np.arange(6), 100))) > 0.95
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "detector": [HasMethods(["transform", "predict"]), None],
        "classifier": [HasMethods(["fit", "predict_proba"]), None],
        "residual_generators": [list, tuple],
        "windows": [tuple, list],
        "smoothing": [Interval(Integral, 1, None, closed="left")],
        "merge_threshold": [Interval(Real, 0, 1, closed="right")],
        "max_diagnosis_size": [Interval(Integral, 1, None, closed="left"), None],
        "cv": [Interval(Integral, 2, None, closed="left")],
        "train_stride": [Interval(Integral, 1, None, closed="left")],
        "ok_label": [Integral, str],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        detector=None,
        classifier=None,
        *,
        residual_generators=(),
        windows=(30, 120),
        smoothing=60,
        merge_threshold=0.2,
        max_diagnosis_size=3,
        cv=3,
        train_stride=1,
        ok_label="auto",
        random_state=None,
    ):
        store_params(self, locals())

    # ------------------------------------------------------------- helpers
    def _check_windows(self):
        w = list(self.windows)
        if not w or not all(isinstance(v, Integral) and v >= 1 for v in w):
            raise ValueError(
                f"windows must be a non-empty tuple of ints >= 1 (samples); got "
                f"{self.windows!r}."
            )
        return tuple(int(v) for v in w)

    def _features(self, Xv, resid, segment):
        """Window features of the scaled residuals and signals, and their names."""
        scaled = resid / self.residual_scale_
        return window_features(Xv, scaled, segment, self.windows_)

    # ----------------------------------------------------------------- fit
    @_fit_context(prefer_skip_nested_validation=False)
    def fit(self, X, y, groups=None):
        """Fit on labelled records (fault-free and faulty).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Measured signals, rows = time steps, columns as the detector
            expects.
        y : array-like of shape (n_samples,)
            Fault label per sample (``ok_label`` where fault-free).
        groups : array-like of shape (n_samples,), default=None
            Record labels (windows restart, folds are whole records).

        Returns
        -------
        self : FaultIsolator
        """
        self.windows_ = self._check_windows()
        X_in = X
        Xv, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        n = Xv.shape[0]
        groups = check_groups(groups, n)
        segment = bounds_to_ids(segment_bounds(groups, n))
        self.ok_label_ = _resolve_ok_label(self.ok_label, y)
        check_items(self.residual_generators, [HasMethods(["transform"])],
                    "residual_generators")
        labels = np.unique(y)
        if labels.shape[0] < 2:
            raise ValueError(
                f"FaultIsolator needs at least 2 classes in y; got 1 class "
                f"({labels.tolist()[0]!r}). Add fault-free records (label "
                f"{self.ok_label_!r}) and records of at least one fault."
            )
        ok = y == self.ok_label_
        self.detector_ = self._resolve(self.detector, X_in, ok, groups)
        self.residual_generators_ = [
            self._resolve(g, X_in, ok, groups) for g in self.residual_generators
        ]
        resid, alarm = _detector_outputs(self, X_in, groups, n)
        calm = ok & ~alarm if self.detector_ is not None else ok
        ref = resid[calm] if calm.any() else resid
        self.residual_scale_ = (
            robust_scale(ref, "mad") if ref.shape[0] else np.ones(resid.shape[1])
        )
        features, self.feature_names_ = self._features(Xv, resid, segment)

        rows = np.flatnonzero(alarm)[:: self.train_stride]
        y_train = y[rows]
        train_labels = np.unique(y_train)
        if train_labels.shape[0] < 2:
            raise ValueError(
                f"The detector alarms on rows of only {train_labels.shape[0]} "
                f"class(es) ({train_labels.tolist()}); the isolator learns "
                "from alarmed rows. Add faulty records with stronger faults, or "
                "records of more faults."
            )
        classes = labels
        if self.detector_ is not None and self.ok_label_ not in set(labels.tolist()):
            classes = np.unique(np.r_[labels, np.asarray([self.ok_label_])])
        self.classes_ = classes
        F = features[rows]
        g_train = None if groups is None else groups[rows]
        classifier = self._make_classifier()
        proba = _out_of_fold(self, classifier, F, y_train, g_train)
        if proba is None:
            self.confusion_ = None
            self.diagnoses_ = [(c,) for c in self.classes_.tolist()]
        else:
            idx = np.searchsorted(self.classes_, y_train)
            pred = np.argmax(proba, axis=1)
            k = self.classes_.shape[0]
            conf = np.zeros((k, k), dtype=np.int64)
            np.add.at(conf, (idx, pred), 1)
            self.confusion_ = conf
            groups_idx = merge_diagnoses(
                conf, self.merge_threshold, self.max_diagnosis_size
            )
            self.diagnoses_ = [
                tuple(_py(self.classes_[i]) for i in g) for g in groups_idx
            ]
        self.classifier_ = clone(classifier).fit(F, y_train)
        self.n_train_rows_ = int(rows.shape[0])
        return self

    def _make_classifier(self):
        if self.classifier is not None:
            return clone(self.classifier)
        from sklearn.ensemble import HistGradientBoostingClassifier

        return HistGradientBoostingClassifier(random_state=self.random_state)

    def _resolve(self, detector, X, ok, groups):
        """A fitted detector as is, else a clone fitted on the fault-free rows."""
        if detector is None:
            return None
        try:
            check_is_fitted(detector)
            return detector
        except NotFittedError:
            pass
        if not ok.any():
            raise ValueError(
                f"The detector is not fitted and y has no fault-free row (label "
                f"{self.ok_label_!r}) to fit it on; pass a fitted detector or "
                "add fault-free records."
            )
        return clone(detector).fit(X, (~ok).astype(int), groups=groups)

    # ---------------------------------------------------------- prediction
    def _diagnosis_names(self, declared):
        names = np.asarray(
            ["|".join(str(c) for c in diag) for diag in self.diagnoses_], dtype=object
        )
        return names[declared] if declared.size else np.zeros(0, dtype=object)

    def diagnose(self, X, groups=None):
        """Everything the isolator decides on ``X``, in one call.

        ``predict_diagnosis``, ``predict_proba`` and the detector's residuals
        and alarms would each run the residual models over ``X``; this
        returns them together (what a monitoring display or a benchmark that
        scores both detection and isolation needs).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Measured signals, rows = time steps, columns as in ``fit``.
        groups : array-like of shape (n_samples,), default=None
            Record labels: windows, alarm episodes and models restart at
            every change.

        Returns
        -------
        result : Bunch
            ``diagnosis`` (as :meth:`predict_diagnosis`), ``proba`` (as
            :meth:`predict_proba`), ``residuals`` (ndarray of shape
            (n_samples, n_residuals): the detector's residuals, then those of
            ``residual_generators_``, unscaled), ``alarm`` (bool ndarray: the
            detector's ``predict(X) == -1``; all True without a detector).
        """
        proba, declared, resid, alarm = _declare(self, X, groups)
        return Bunch(
            diagnosis=self._diagnosis_names(declared),
            proba=proba,
            residuals=resid,
            alarm=alarm,
        )

    def predict_proba(self, X, groups=None):
        """Class probabilities, smoothed inside alarm episodes.

        Outside alarms the probability of ``ok_label`` is 1.

        {parameters_X_groups}

        Returns
        -------
        proba : ndarray of shape (n_samples, n_classes)
            Columns in the order of ``classes_``; rows sum to 1.
        """
        return _declare(self, X, groups)[0]

    def predict(self, X, groups=None):
        """Most probable class inside the declared diagnosis, per sample.

        {parameters_X_groups}

        Returns
        -------
        labels : ndarray of shape (n_samples,)
            ``ok_label_`` while the detector does not alarm.
        """
        proba, declared = _declare(self, X, groups)[:2]
        inside = np.where(_membership(self).T[declared] > 0, proba, -1.0)
        return self.classes_[np.argmax(inside, axis=1)]

    def predict_diagnosis(self, X, groups=None):
        """Declared elementary diagnosis per sample, labels joined by ``|``.

        {parameters_X_groups}

        Returns
        -------
        diagnosis : ndarray of str objects of shape (n_samples,)
            E.g. ``"f1|f15"``; the diagnosis holding ``ok_label`` while the
            detector does not alarm.
        """
        return self._diagnosis_names(_declare(self, X, groups)[1])

    def score(self, X, y, groups=None, sample_weight=None):
        """Accuracy of ``predict(X, groups)`` against ``y``.

        Labels of ``y`` never seen in ``fit`` simply count as errors.

        Parameters
        ----------
        {X_signals}
        y : array-like of shape (n_samples,)
        {groups}
        sample_weight : array-like of shape (n_samples,), default=None

        Returns
        -------
        score : float
        """
        return accuracy_score(y, self.predict(X, groups), sample_weight=sample_weight)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        return tags
