"""DAMADICS fault isolation: training records disjoint from the test, Table 3.

* :func:`isolation_training_data` simulates labelled training records:
  every fault of the library at strengths drawn from a range (not the test's
  0.25 / 0.5 / 0.75), abrupt and ramped, on DGen inputs started at a random
  phase and on mixed inputs (DGen plus random set-point steps), and
  fault-free records; all noise seeds come from a stream of the master seed
  that the Step-I benchmark never draws from (:data:`ISOLATION_STREAM`).
* :func:`make_isolator` is the benchmark's :class:`~gmdh_sklearn.FaultIsolator`.
* :func:`run_isolation` does the whole isolation step of a benchmark run:
  training records, isolator fit and Table 3 on given Step-I runs, timed.
* :func:`table3` scores a trained isolator on the Step-I runs: one row per
  scenario with the DAMADICS isolation indices, the scenario-level
  confusion, and the isolability structure measured from the residual
  signatures. :func:`plot_isolation_confusion` draws the confusion matrix.
"""

import math
import time
from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np
import pandas as pd
from sklearn.utils._param_validation import (
    HasMethods,
    Interval,
    validate_parameter_constraints,
    validate_params,
)

from ._scenarios import SIGNALS, _check_noise

#: Child ``spawn_key`` of ``SeedSequence(random_state)`` that seeds the
#: isolation training records. The benchmark's own streams are children
#: 0-3 of the same root (identification, Table-1 validation, fault-free
#: validation, scenarios), so these seeds never coincide with theirs.
ISOLATION_STREAM = 1010

_TRAINING_CONSTRAINTS = {
    "random_state": [Interval(Integral, 0, 2**32 - 1, closed="both")],
    "faults": [tuple, list],
    "n_per_fault": [Interval(Integral, 1, None, closed="left")],
    "n_fault_free": [Interval(Integral, 1, None, closed="left")],
    "duration": [Interval(Integral, 2, 30 * 86400, closed="both")],
    "t_from": [tuple, list],
    "strength": [tuple, list],
    "ramp": [tuple, list],
    "mixed_share": [Interval(Real, 0, 1, closed="both")],
    "mixed_cv": [Interval(Real, 0, 1, closed="both")],
    "max_phase": [Interval(Integral, 0, 30 * 86400, closed="both")],
    "noise": ["boolean", dict],
    "n_jobs": [Integral, None],
}

#: Column names of Table 3, in order.
TABLE3_COLUMNS = [
    "isolated",
    "diagnosis",
    "t_it",
    "r_fi",
    "r_ti",
    "r_mi",
    "fs_i",
    "dacc",
]


@dataclass
class IsolationTrainingConfig:
    """How the isolation training records are built (all seeded).

    Attributes
    ----------
    random_state : int
        Master seed (the benchmark's); the records use the child stream
        :data:`ISOLATION_STREAM`.
    faults : tuple of int
        Faults simulated (default all 19).
    n_per_fault : int
        Faulty records per fault: alternately abrupt and ramped.
    n_fault_free : int
        Fault-free records.
    duration : int
        Record length (s).
    t_from : tuple of float
        Range of the fault start (s).
    strength : tuple of float
        Range of the fault strength (uniform; DGen's direction).
    ramp : tuple of float
        Range of the ramp time ``t_fd`` (s to strength 1) of ramped faults.
    mixed_share : float
        Share of records on mixed inputs (DGen plus random CV steps of
        +/- ``mixed_cv``); the others run on DGen started at a random phase
        (offset up to ``max_phase`` s).
    mixed_cv : float
        Amplitude of the random set-point steps added to DGen's CV.
    max_phase : int
        Largest DGen time offset (s).
    noise : bool or dict
        The simulator's measurement noise (``simulate(noise=...)``): ``True``
        DABLib's, or ``{measurement: sigma}`` such as
        :data:`~gmdh_sklearn.damadics.PLANT_NOISE`; the benchmark trains its
        isolator on the noise of its own setting.
    n_jobs : int or None
        joblib workers for the simulations.
    """

    random_state: int = 0
    faults: tuple = tuple(range(1, 20))
    n_per_fault: int = 4
    n_fault_free: int = 6
    duration: int = 1500
    t_from: tuple = (400.0, 800.0)
    strength: tuple = (0.15, 1.0)
    ramp: tuple = (300.0, 1800.0)
    mixed_share: float = 1 / 3
    mixed_cv: float = 0.05
    max_phase: int = 3000
    noise: object = True
    n_jobs: int | None = None

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Check every field (types, ranges, ranges against ``duration``).

        Returns
        -------
        self : IsolationTrainingConfig

        Raises
        ------
        ValueError, TypeError
            Naming the field, what it got and what it takes.
        """
        validate_parameter_constraints(
            _TRAINING_CONSTRAINTS, dict(vars(self)),
            caller_name="IsolationTrainingConfig",
        )
        if self.n_jobs == 0:
            raise ValueError(
                "The 'n_jobs' field of IsolationTrainingConfig must be a non-zero "
                "integer or None, got 0."
            )
        self.noise = _check_noise(self.noise)
        faults = tuple(self.faults)
        if not faults or not all(
            isinstance(f, Integral) and not isinstance(f, bool) and 1 <= f <= 19
            for f in faults
        ):
            raise ValueError(
                "The 'faults' field of IsolationTrainingConfig must name at least "
                f"one fault id 1 … 19, got {self.faults!r}."
            )
        self.faults = faults
        # (low, high, whether high itself is allowed): a fault must start
        # inside its record
        limits = {"t_from": (0.0, self.duration, False), "strength": (0.0, 1.0, True),
                  "ramp": (0.0, math.inf, True)}
        for name, (low, high, closed) in limits.items():
            value = getattr(self, name)
            ok = len(value) == 2 and all(
                isinstance(v, Real) and math.isfinite(v) for v in value
            )
            ok = ok and low < value[0] <= value[1]
            ok = ok and (value[1] <= high if closed else value[1] < high)
            if not ok:
                top = "" if high == math.inf else f" {'<=' if closed else '<'} {high:g}"
                raise ValueError(
                    f"The '{name}' field of IsolationTrainingConfig must be a "
                    f"range (low, high) of finite numbers with {low:g} < low <= "
                    f"high{top}, got {value!r}."
                )
        return self


def isolation_seed_sequence(random_state):
    """The stream of seeds of the isolation training data for a master seed."""
    return np.random.SeedSequence(int(random_state), spawn_key=(ISOLATION_STREAM,))


def _record_plan(config):
    """One dict per record: fault, schedule, excitation, phase, noise seed."""
    ss = isolation_seed_sequence(config.random_state)
    draw_ss, noise_ss = ss.spawn(2)
    rng = np.random.default_rng(draw_ss)
    faults = [f for f in config.faults for _ in range(config.n_per_fault)]
    faults += [0] * config.n_fault_free
    seeds = [int(c.generate_state(1)[0]) for c in noise_ss.spawn(len(faults))]
    plan = []
    for i, (fault, seed) in enumerate(zip(faults, seeds, strict=True)):
        plan.append(
            {
                "record": i,
                "fault": int(fault),
                "ramped": bool(i % 2),
                "strength": float(rng.uniform(*config.strength)),
                "t_from": float(np.round(rng.uniform(*config.t_from))),
                "t_fd": float(np.round(rng.uniform(*config.ramp))),
                "mixed": bool(rng.random() < config.mixed_share),
                "phase": int(rng.integers(0, config.max_phase + 1)),
                "cv_seed": int(rng.integers(2**31)),
                "seed": seed,
            }
        )
    return plan


def _simulate_record(item, config):
    from ..utils import aprbs
    from ._faults import FaultSchedule, fault_info
    from ._scenarios import dgen_inputs, simulate

    n = int(config.duration)
    inputs = dgen_inputs(n + item["phase"]).iloc[item["phase"] :].reset_index(drop=True)
    if item["mixed"]:
        step = aprbs(
            n,
            random_state=item["cv_seed"],
            low=-config.mixed_cv,
            high=config.mixed_cv,
            hold=(20, 120),
        )
        inputs["CV"] = np.clip(inputs["CV"].to_numpy() + step, 0.0, 1.0)
    faults = None
    if item["fault"]:
        info = fault_info(item["fault"])
        faults = {
            item["fault"]: FaultSchedule(
                item["strength"],
                direction=info.direction,
                t_from=item["t_from"],
                t_fd=item["t_fd"] if item["ramped"] else 0.0,
            )
        }
    return simulate(inputs, faults, noise=config.noise, random_state=item["seed"])


def isolation_training_data(config=None):
    """Labelled training records for the isolator, disjoint from the test.

    Parameters
    ----------
    config : IsolationTrainingConfig, optional

    Returns
    -------
    X : DataFrame
        Columns :data:`SIGNALS`, the records one after another.
    y : ndarray of str objects
        ``"f<k>"`` where fault ``k`` is active (nonzero strength), ``"OK"``
        elsewhere (also before the fault starts).
    groups : ndarray of int
        Record number per row.
    info : dict
        ``plan`` (a DataFrame, one row per record: fault, ramped, strength,
        t_from, t_fd, mixed, phase, seed), ``simulated_s`` and ``wall_s``.
    """
    from joblib import Parallel, delayed

    if config is None:
        config = IsolationTrainingConfig()
    elif not isinstance(config, IsolationTrainingConfig):
        raise TypeError(
            "config must be an IsolationTrainingConfig (or None for the default), "
            f"got {type(config).__name__}."
        )
    config.validate()
    t0 = time.perf_counter()
    plan = _record_plan(config)
    frames = Parallel(n_jobs=config.n_jobs)(
        delayed(_simulate_record)(item, config) for item in plan
    )
    X = pd.concat([f[SIGNALS] for f in frames], ignore_index=True)
    fault = np.concatenate([f["fault"].to_numpy() for f in frames])
    strength = np.concatenate([f["fault_strength"].to_numpy() for f in frames])
    y = np.where(strength != 0, np.char.add("f", fault.astype(str)), "OK").astype(
        object
    )
    groups = np.repeat(np.arange(len(frames)), [len(f) for f in frames])
    info = {
        "plan": pd.DataFrame(plan),
        "simulated_s": float(len(X)),
        "wall_s": time.perf_counter() - t0,
    }
    return X, y, groups, info


#: The benchmark isolator's settings, chosen by out-of-fold isolation of the
#: training records (:func:`out_of_fold_isolation`, never on the Step-I
#: scenarios; ``benchmarks/bench_isolation.py --select`` prints the grid).
#: Extremely randomised trees: one multi-class tree per member instead of
#: gradient boosting's one tree per class and iteration (20 classes), as
#: accurate out of fold and cheaper (``benchmarks/results/isolation.md``).
ISOLATOR_SETTINGS = {
    "train_stride": 5,
    "smoothing": 1,
    "merge_threshold": 0.2,
    "max_diagnosis_size": 3,
}

#: ``ExtraTreesClassifier`` parameters of the benchmark isolator.
CLASSIFIER_SETTINGS = {"n_estimators": 100, "min_samples_leaf": 2}


def make_isolator(detector, random_state=0, n_jobs=None, **params):
    """The benchmark's FaultIsolator around a fitted detector.

    The detector is wrapped in ``FrozenEstimator`` (kept fitted, never
    refitted). The classifier is ``ExtraTreesClassifier(n_estimators=100,
    min_samples_leaf=2)``; training rows are taken every 5 s
    (``train_stride=5``), the diagnosis is declared from each second's
    probabilities (``smoothing=1``: the features are window statistics
    already), diagnoses merged from a mutual out-of-fold confusion of 0.2
    (:data:`ISOLATOR_SETTINGS`, chosen by :func:`out_of_fold_isolation` on
    the training records). Other keyword arguments go to
    :class:`~gmdh_sklearn.FaultIsolator`.

    Parameters
    ----------
    detector : FaultDetector
        Fitted.
    random_state : int, default=0
        Seed of the classifier.
    n_jobs : int or None, default=None
        Threads of the classifier's fit and predictions.
    **params
        ``FaultIsolator`` parameters overriding the settings above.

    Returns
    -------
    isolator : FaultIsolator
        Not fitted.
    """
    from sklearn.ensemble import ExtraTreesClassifier
    from sklearn.frozen import FrozenEstimator

    from .. import FaultIsolator

    classifier = ExtraTreesClassifier(
        **CLASSIFIER_SETTINGS, n_jobs=n_jobs, random_state=random_state
    )
    params = {"classifier": classifier, **ISOLATOR_SETTINGS, **params}
    return FaultIsolator(FrozenEstimator(detector), random_state=random_state, **params)


@validate_params(
    {
        "isolator": [HasMethods(["fit", "diagnose"])],
        "X": ["array-like"],
        "y": ["array-like"],
        "groups": ["array-like"],
        "cv": [Interval(Integral, 2, None, closed="left")],
        "t_on": [Interval(Real, None, None, closed="neither")],
        "max_faults": [Interval(Integral, 1, None, closed="left")],
    },
    prefer_skip_nested_validation=False,
)
def out_of_fold_isolation(isolator, X, y, groups, *, cv=3, t_on=300.0, max_faults=3):
    """Isolation indices of every training record, out of fold.

    The records (``groups``) are split into ``cv`` folds stratified by their
    fault; for each fold a clone of ``isolator`` is fitted on the other
    records and :meth:`~gmdh_sklearn.FaultIsolator.diagnose` runs on the
    held-out ones, whose declared diagnoses are scored with
    :func:`~gmdh_sklearn.metrics.isolation_indices` (``t_on`` as given,
    ``t_hor`` = the record's end, fault strength = 1 where ``y`` is not the
    fault-free label). This measures the declaration rule (``smoothing``,
    ``merge_threshold``, ``max_diagnosis_size``) and the classifier on
    records the isolator never saw, without touching the test scenarios.

    Parameters
    ----------
    isolator : FaultIsolator
        Not fitted (cloned per fold).
    X, y, groups :
        As :func:`isolation_training_data` returns them.
    cv : int, default=3
        Folds of records.
    t_on : float, default=300.0
        Start of the scored zone (s from each record's start).
    max_faults : int, default=3
        A record counts as isolated when its final diagnosis holds the fault
        and at most this many faults.

    Returns
    -------
    records : DataFrame
        One row per faulty record: ``fault``, ``detected``, ``isolated``
        (at most ``max_faults``), ``diagnosis`` (at the end), ``dacc``,
        ``r_mi``, ``fold``.
    """
    from sklearn.base import clone
    from sklearn.model_selection import StratifiedGroupKFold

    from ..metrics import isolation_indices

    y = np.asarray(y, dtype=object)
    groups = np.asarray(groups)
    recs = pd.unique(groups)
    label = np.asarray([str(y[np.flatnonzero(groups == r)[-1]]) for r in recs])
    rows = []
    splitter = StratifiedGroupKFold(cv)
    for k, (tr, te) in enumerate(splitter.split(recs, label, recs)):
        train = np.isin(groups, recs[tr])
        model = clone(isolator).fit(X[train], y[train], groups=groups[train])
        ok = str(model.ok_label_)
        test = np.isin(groups, recs[te])
        out = model.diagnose(X[test], groups=groups[test])
        g_test, y_test = groups[test], y[test].astype(str)
        for r in recs[te]:
            m = g_test == r
            lab = y_test[m]
            if lab[-1] == ok:
                continue
            diagnosis = out.diagnosis[m]
            pid, cid, n_ind = _isolation_signals(diagnosis, lab[-1], ok)
            t = np.arange(m.sum(), dtype=float)
            ind = isolation_indices(
                out.alarm[m],
                pid,
                (lab != ok).astype(float),
                t,
                complementary=cid,
                n_indicated=n_ind,
                t_on=t_on,
                t_hor=float(len(t)),
            )
            rows.append(
                {
                    "fault": lab[-1],
                    "detected": bool(ind.detected),
                    "isolated": bool(ind.isolated and n_ind[-1] <= max_faults),
                    "diagnosis": str(diagnosis[-1]),
                    "dacc": float(ind.dacc),
                    "r_mi": float(ind.r_mi),
                    "fold": k,
                }
            )
    return pd.DataFrame(rows)


def run_isolation(
    detector,
    scenarios,
    frames,
    training=None,
    *,
    random_state=0,
    n_jobs=None,
    keep=(),
    **params,
):
    """The isolation step of a benchmark run: train, fit, score, timed.

    Simulates the training records (:func:`isolation_training_data`), fits
    :func:`make_isolator` around the fitted ``detector`` and scores the given
    Step-I runs with :func:`table3`. The given runs are not re-simulated.

    Parameters
    ----------
    detector : FaultDetector
        Fitted.
    scenarios, frames : sequences
        The Step-I scenarios and their simulated runs (as for :func:`table3`).
    training : IsolationTrainingConfig, optional
        Default: ``IsolationTrainingConfig(random_state=random_state,
        n_jobs=n_jobs)``.
    random_state : int, default=0
        Seed of the isolator (and of the default training configuration).
    n_jobs : int or None
        joblib workers of the default training configuration, and threads
        of the classifier.
    keep : collection of (fault, mode), default=()
        Passed to :func:`table3`.
    **params
        Passed to :func:`make_isolator` (``FaultIsolator`` parameters).

    Returns
    -------
    result : IsolationResult
        With ``info`` filled (training set and timings).
    """
    from threadpoolctl import threadpool_limits

    if training is None:
        training = IsolationTrainingConfig(random_state=random_state, n_jobs=n_jobs)
    if len(scenarios) != len(frames):
        raise ValueError(
            f"run_isolation needs one run per scenario, got {len(scenarios)} "
            f"scenarios and {len(frames)} runs."
        )
    timings = {}
    t_start = time.perf_counter()
    # OpenMP threads of the classifiers spin against the other processes of
    # a loaded machine, slowing small fits many times: one thread.
    with threadpool_limits(1, user_api="openmp"):
        t0 = time.perf_counter()
        X, y, groups, info = isolation_training_data(training)
        timings["simulate_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        iso = make_isolator(
            detector, random_state=random_state, n_jobs=n_jobs, **params
        ).fit(X, y, groups=groups)
        timings["fit_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = table3(detector, scenarios, frames, iso, keep=keep)
        timings["score_s"] = time.perf_counter() - t0
    timings["total_s"] = time.perf_counter() - t_start
    result.info = {
        "training": training,
        "plan": info["plan"],
        "simulated_s": info["simulated_s"],
        "n_train_rows": int(iso.n_train_rows_),
        "timings": timings,
        "isolator": iso,
        "data": (X, y, groups),
    }
    return result


# ---------------------------------------------------------------------------
# Table 3
# ---------------------------------------------------------------------------
@dataclass
class IsolationResult:
    """Table 3 and what goes with it (see :func:`table3`).

    Attributes
    ----------
    table : DataFrame
        Index ``(fault, mode)``, columns exactly :data:`TABLE3_COLUMNS`.
    detected : Series of bool
        Whether the detection decision latched an edge (same index).
    confusion : DataFrame
        Scenarios per true fault (rows) and declared diagnosis at ``t_hor``
        (columns).
    signatures : DataFrame
        Per scenario, the mean scaled residuals while the detector alarms in
        the fault zone (``sig_<residual>``) and the isolator's diagnosis of
        the true fault.
    structure : list of str
        One sentence per elementary diagnosis with several faults: which
        faults, and why, from the measured signatures and out-of-fold
        confusion.
    summary : dict
        ``n_scenarios``, ``n_detected``, ``n_isolated`` (diagnosis of at most
        ``max_faults`` faults), ``mean_dacc_detected``, ``mean_r_mi_detected``,
        ``n_diagnoses``, ``diagnoses``.
    traces : dict
        Time traces of the scenarios asked for in ``keep``.
    info : dict
        Set by :func:`run_isolation`: ``training`` (the
        :class:`IsolationTrainingConfig`), ``plan``, ``simulated_s``,
        ``n_train_rows``, ``timings`` (``simulate_s``, ``fit_s``,
        ``score_s``, ``total_s``), the fitted ``isolator`` and the training
        ``data`` ``(X, y, groups)``.
    """

    table: pd.DataFrame
    detected: pd.Series
    confusion: pd.DataFrame
    signatures: pd.DataFrame
    structure: list
    summary: dict
    traces: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


def _members(diagnosis):
    return str(diagnosis).split("|")


def _isolation_signals(diagnosis, fault, ok_label):
    """PID, CID and L per sample from declared diagnoses and the true fault."""
    # a handful of distinct diagnoses: decide per diagnosis, index per sample
    names, inverse = np.unique(np.asarray(diagnosis, dtype=str), return_inverse=True)
    parts = [_members(d) for d in names]
    pid = np.array([fault in p for p in parts], dtype=bool)[inverse]
    is_ok = np.array([ok_label in p and fault not in p for p in parts], dtype=bool)
    cid = (~pid & ~is_ok[inverse]).astype(float)
    n_ind = np.array([len(p) for p in parts], dtype=float)[inverse]
    return pid, cid, n_ind


@validate_params(
    {
        "detector": [HasMethods(["monitor"])],
        "scenarios": [list, tuple],
        "frames": [list, tuple],
        "isolator": [HasMethods(["diagnose"])],
        "max_faults": [Interval(Integral, 1, None, closed="left")],
        "keep": [list, tuple, set, frozenset],
    },
    prefer_skip_nested_validation=True,
)
def table3(detector, scenarios, frames, isolator, *, max_faults=3, keep=()):
    """Table 3: DAMADICS isolation indices of every Step-I scenario.

    Parameters
    ----------
    detector : FaultDetector
        The fitted detector the isolator wraps: its decision
        ``predict(X) == -1`` is ``DD`` (taken from
        :meth:`~gmdh_sklearn.FaultIsolator.diagnose`, which runs the residual
        models once for both), its residual names label the signatures.
    scenarios : sequence of Scenario
        The Step-I scenarios (their ``t_on``, ``t_hor``).
    frames : sequence of DataFrame
        Their simulated runs (as :func:`~gmdh_sklearn.damadics.run_scenarios`
        returns), in the same order.
    isolator : FaultIsolator
        Fitted; its declared diagnosis gives ``PID`` (the diagnosis holds the
        simulated fault), ``CID`` (1 while a fault diagnosis without it is
        declared, 0 otherwise: one diagnosis is declared at a time) and ``L``
        (faults in the declared diagnosis).
    max_faults : int, default=3
        A scenario counts in ``summary["n_isolated"]`` when ``isolated`` and
        its final diagnosis holds at most this many faults.
    keep : collection of (fault, mode), default=()
        Scenarios whose time traces are kept in ``traces``.

    Returns
    -------
    result : IsolationResult
    """
    from ..metrics import isolation_indices
    from ._tables import cell_of

    if len(scenarios) != len(frames):
        raise ValueError(
            f"table3 needs one run per scenario, got {len(scenarios)} scenarios "
            f"and {len(frames)} runs."
        )
    ok = str(isolator.ok_label_)
    rows, det, sig_rows, traces = [], [], [], {}
    keys = []
    for sc, df in zip(scenarios, frames, strict=True):
        fault, mode = cell_of(sc)
        X = df[SIGNALS]
        t = df.index.to_numpy(dtype=float)
        fs = df["fault_strength"].to_numpy(dtype=float)
        # one call for detection and isolation: the isolator's alarm is the
        # detector's decision DD (the isolator wraps the same fitted detector)
        out = isolator.diagnose(X)
        dd, diagnosis = out.alarm, out.diagnosis
        pid, cid, n_ind = _isolation_signals(diagnosis, fault, ok)
        ind = isolation_indices(
            dd,
            pid,
            fs,
            t,
            complementary=cid,
            n_indicated=n_ind,
            t_on=sc.t_on,
            t_hor=sc.t_hor,
        )
        last = np.flatnonzero(t < sc.t_hor)[-1]
        row = ind.to_dict()
        row["diagnosis"] = str(diagnosis[last])
        rows.append({c: row[c] for c in TABLE3_COLUMNS})
        det.append(ind.detected)
        keys.append((fault, mode))
        names = [
            str(n).removeprefix("residual_") for n in detector.get_feature_names_out()
        ]
        resid = out.residuals[:, : len(names)]
        zone = dd & (fs != 0) & (t < sc.t_hor)
        scale = isolator.residual_scale_[: resid.shape[1]]
        sig = (
            resid[zone].mean(axis=0) / scale
            if zone.any()
            else np.full(len(names), np.nan)
        )
        sig_rows.append({f"sig_{n}": float(v) for n, v in zip(names, sig, strict=True)})
        if (fault, mode) in keep:
            traces[(fault, mode)] = {
                "time": t,
                "residuals": pd.DataFrame(resid, columns=names, index=df.index),
                "dd": dd,
                "diagnosis": diagnosis,
                "pid": pid,
            }
    index = pd.MultiIndex.from_tuples(keys, names=["fault", "mode"])
    table = pd.DataFrame(rows, index=index, columns=TABLE3_COLUMNS)
    detected = pd.Series(det, index=index, name="detected")
    truth = table.index.get_level_values("fault")
    confusion = pd.crosstab(
        pd.Series(truth, name="fault"),
        pd.Series(table["diagnosis"].to_numpy(), name="diagnosis"),
    )
    diag_of = {c: "|".join(str(x) for x in d) for d in isolator.diagnoses_ for c in d}
    signatures = pd.DataFrame(sig_rows, index=index)
    signatures["diagnosis_of_fault"] = [diag_of.get(f, "(unseen)") for f in truth]
    structure = isolability_structure(isolator, signatures, table, detected)
    summary = _summary(table, detected, isolator, max_faults)
    return IsolationResult(
        table, detected, confusion, signatures, structure, summary, traces
    )


def _summary(table, detected, isolator, max_faults):
    det = table[detected.to_numpy()]
    small = det["diagnosis"].map(lambda d: len(_members(d)) <= max_faults)
    return {
        "n_scenarios": len(table),
        "n_detected": int(detected.sum()),
        "n_isolated": int((det["isolated"] & small).sum()),
        "n_isolated_any_size": int(det["isolated"].sum()),
        "mean_dacc_detected": float(det["dacc"].mean()) if len(det) else np.nan,
        "mean_r_mi_detected": float(det["r_mi"].mean()) if len(det) else np.nan,
        "n_diagnoses": len(isolator.diagnoses_),
        "diagnoses": ["|".join(str(c) for c in d) for d in isolator.diagnoses_],
    }


def isolability_structure(isolator, signatures, table=None, detected=None):
    """Which faults share an elementary diagnosis, and why (measured).

    For every diagnosis with several labels: the out-of-fold share of each
    member's training rows declared as another member (``confusion_``), and
    the members' mean scaled residual signatures on the Step-I runs. With
    ``table`` and ``detected``: one line per detected scenario whose final
    diagnosis misses its fault (its signature beside the mean signature of
    the diagnosis it got), and one for the faults the detector never saw.

    Parameters
    ----------
    isolator : FaultIsolator
        Fitted.
    signatures : DataFrame
        As in :class:`IsolationResult` (columns ``sig_<residual>``).
    table : DataFrame, optional
        Table 3 (:attr:`IsolationResult.table`).
    detected : Series of bool, optional
        :attr:`IsolationResult.detected`.

    Returns
    -------
    lines : list of str
    """
    classes = [str(c) for c in isolator.classes_]
    conf = isolator.confusion_
    sig_cols = [c for c in signatures.columns if c.startswith("sig_")]
    faults = signatures.index.get_level_values("fault")
    lines = []
    for diag in isolator.diagnoses_:
        if len(diag) < 2:
            continue
        members = [str(c) for c in diag]
        parts = []
        if conf is not None:
            idx = [classes.index(m) for m in members]
            for i, m in zip(idx, members, strict=True):
                n = conf[i].sum()
                other = conf[i, idx].sum() - conf[i, i]
                if n:
                    parts.append(f"{m}: {100 * other / n:.0f} % of its rows")
        sigs, patterns = [], {}
        for m in members:
            s = signatures[faults == m][sig_cols].mean()
            if s.notna().any():
                vals = ", ".join(
                    f"{c.removeprefix('sig_')} {v:+.1f}" for c, v in s.items()
                )
                sigs.append(f"{m} ({vals})")
                patterns[m] = _sign_pattern(s.to_numpy(dtype=float), sig_cols)
            else:
                sigs.append(f"{m} (never alarmed on Step I)")
        if len(patterns) < 2:
            why = ""
        elif len(set(patterns.values())) == 1:
            why = (
                f" The same direction for all ({next(iter(patterns.values()))}): "
                "the faults move the residuals alike."
            )
        else:
            why = (
                " Different directions on average ("
                + "; ".join(f"{m}: {p}" for m, p in patterns.items())
                + "), but their training records overlap out of fold."
            )
        lines.append(
            f"{{{', '.join(members)}}}: out of fold declared as another member -- "
            + ("; ".join(parts) if parts else "n/a")
            + ". Mean scaled residuals while alarmed on Step I: "
            + "; ".join(sigs)
            + "."
            + why
        )
    if table is not None and detected is not None:
        lines += _misdiagnosed_lines(signatures, sig_cols, table, detected)
    return lines


def _sign_pattern(values, sig_cols, tol=1.0):
    """Signs of a mean scaled signature: ``+`` / ``-`` beyond ``tol`` (one
    fault-free robust scale), ``0`` inside it."""
    return ", ".join(
        f"{c.removeprefix('sig_')} " + ("+" if v > tol else "-" if v < -tol else "0")
        for c, v in zip(sig_cols, values, strict=True)
    )


def _signature_text(values, sig_cols):
    return ", ".join(
        f"{c.removeprefix('sig_')} {v:+.1f}"
        for c, v in zip(sig_cols, values, strict=True)
    )


def _misdiagnosed_lines(signatures, sig_cols, table, detected):
    """Detected scenarios whose final diagnosis misses the fault; never seen."""
    faults = signatures.index.get_level_values("fault")
    lines = []
    for key, row in table.iterrows():
        fault = key[0]
        if not detected.loc[key] or fault in _members(row["diagnosis"]):
            continue
        own = signatures.loc[key, sig_cols].to_numpy(dtype=float)
        got = _members(row["diagnosis"])
        ref = signatures[np.isin(faults, got)][sig_cols].mean()
        like = (
            f"; the mean signature of {row['diagnosis']} on Step I is "
            f"({_signature_text(ref.to_numpy(), sig_cols)})"
            if ref.notna().all()
            else ""
        )
        why = " (the detector no longer alarms)" if "OK" in got else ""
        lines.append(
            f"{fault} {key[1]}: declared {row['diagnosis']} at t_hor{why}; its "
            f"signature while alarmed ({_signature_text(own, sig_cols)}){like}."
        )
    never = [f for f in pd.unique(faults) if not detected[faults == f].any()]
    if never:
        lines.append(
            f"{', '.join(never)}: never detected on Step I (no alarm, so no "
            "signature and nothing to isolate)."
        )
    return lines


def plot_isolation_confusion(result, ax=None):
    """Confusion-matrix figure: true fault against declared diagnosis.

    Parameters
    ----------
    result : IsolationResult
    ax : matplotlib Axes, optional

    Returns
    -------
    ax : matplotlib Axes
    """
    import matplotlib.pyplot as plt

    conf = result.confusion
    order = sorted(conf.index, key=lambda f: int(str(f)[1:]))
    conf = conf.reindex(order)
    if ax is None:
        _, ax = plt.subplots(
            figsize=(1.0 + 0.45 * conf.shape[1], 1.0 + 0.35 * conf.shape[0])
        )
    ax.imshow(conf.to_numpy(), cmap="Blues", aspect="auto")
    ax.set_xticks(range(conf.shape[1]), conf.columns, rotation=90)
    ax.set_yticks(range(conf.shape[0]), conf.index)
    for (i, j), v in np.ndenumerate(conf.to_numpy()):
        if v:
            ax.text(j, i, str(v), ha="center", va="center", fontsize=7)
    ax.set_xlabel("declared diagnosis at t_hor")
    ax.set_ylabel("true fault")
    ax.set_title("Step I: true fault vs declared diagnosis (scenarios)")
    return ax


def scenario_table_markdown(table):
    """A per-scenario table (index ``(fault, mode)``) as markdown."""
    from ._tables import to_markdown

    view = table.copy()
    view.index = [f"{f} {m}" for f, m in table.index]
    return to_markdown(view, index_name="scenario")


def summary_markdown(result):
    """The headline of Table 3 as markdown bullets (no trailing newline)."""
    s = result.summary
    return "\n".join(
        [
            f"- isolated (true fault in a diagnosis of <= 3 faults, permanently to "
            f"t_hor): **{s['n_isolated']} / {s['n_scenarios']}** "
            f"(detected: {s['n_detected']})",
            f"- mean dacc over detected: **{s['mean_dacc_detected']:.3f}**",
            f"- mean r_mi over detected: **{s['mean_r_mi_detected']:.3f}**",
            f"- elementary diagnoses ({s['n_diagnoses']}): "
            + ", ".join(f"`{d}`" for d in s["diagnoses"]),
        ]
    )


def method_markdown(isolator):
    """How the isolator of a run works and how it was chosen (one paragraph)."""
    clf = isolator.classifier_
    kw = ", ".join(
        f"{k}={v!r}" for k, v in clf.get_params().items() if k in CLASSIFIER_SETTINGS
    )
    smoothed = (
        "each second's class probabilities (no averaging: the features are "
        "window statistics already)"
        if isolator.smoothing == 1
        else f"the class probabilities averaged over the last {isolator.smoothing}"
        " s of the alarm episode"
    )
    return (
        f"Isolator (`make_isolator`): `FaultIsolator` around the frozen detector, "
        f"classifier `{type(clf).__name__}({kw})`, {len(isolator.feature_names_)} "
        f"causal window features (residuals scaled by their fault-free MAD and "
        f"the six signals: values; means, standard deviations and residual rates "
        f"over {' and '.join(f'{w} s' for w in isolator.windows_)}; direction and "
        f"length of the mean residual vector and residual-signal correlations "
        f"over {max(isolator.windows_)} s), trained on every "
        f"{isolator.train_stride}th alarmed row. Declaration rule: while the "
        f"detector alarms, {smoothed}, each elementary diagnosis "
        f"scores the sum of its faults' probabilities and the best is declared; "
        f"\"OK\" while no alarm. Elementary diagnoses: faults merged while their "
        f"mutual out-of-fold confusion ({isolator.cv} folds of whole training "
        f"records) is >= {isolator.merge_threshold}, at most "
        f"{isolator.max_diagnosis_size} faults. smoothing and merge_threshold were "
        f"chosen by out-of-fold isolation of the training records "
        f"(`benchmarks/bench_isolation.py --select`), never on the Step-I "
        f"scenarios."
    )


def isolation_markdown(
    result,
    training_info=None,
    timings=None,
    title="## Table 3: fault isolation (DAMADICS isolation indices)",
):
    """Markdown of Table 3, the summary and the isolability structure.

    ``title`` is the section heading (the report's differs from the bench's).
    """
    lines = [title, "", summary_markdown(result)]
    if timings:
        lines += [
            "- timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in timings.items())
        ]
    lines += ["", scenario_table_markdown(result.table), ""]
    lines += ["### Isolability structure (measured)", ""]
    lines += [f"- {line}" for line in result.structure] or ["- every fault isolable"]
    return "\n".join(lines) + "\n"
