"""The DAMADICS Step-I fault-detection benchmark of Mrugalski et al. (2003).

Pipeline (:func:`run_benchmark`), everything seeded by ``random_state``:

1. **Identification data.** Fault-free records from the simulator with the
   DGen inputs of Step I (``excitation="dgen"``: the 44 scenarios all run on
   the DGen sines, so the residual generators must be accurate in exactly
   that operating regime; only the measurement noise differs between
   records). ``excitation="mixed"`` adds records with random CV steps and
   slow P1/P2/T1 variations for models that must also generalise.
2. **Table 1.** MLP (NARX, free run), static GMDH (lagged inputs) and
   dynamic GMDH, SSE on training and validation records (other seeds).
3. **Detector.** :class:`gmdh_sklearn.FaultDetector` with one
   :class:`gmdh_sklearn.DynamicGMDHRegressor` per output, the
   structure ``F = r_F(X, P1, P2, T1)`` and ``X = r_X(CV, P1, P2, T1)``,
   thresholds calibrated on out-of-fold residuals (folds of whole records) at
   the target false-alarm rate; nothing of the faulty scenarios is used.
4. **Fault-free validation.** Extra fault-free DGen scenarios with seeds
   never used for identification/calibration give the measured false
   detection rate.
5. **Step-I scenarios.** The 44 scenarios (joblib-parallel simulation), one
   row each: fault, mode, strength, detected, by which residual, and the
   DAMADICS indices ``t_dt``, ``r_fd``, ``r_td``, ``fs_d`` of the decision
   (see :mod:`._scoring` for the exact detection criterion).
6. **Table 2** in the layout of [1]_, beside its published table.

The 1-day incipient ramps are time-compressed by default (see
:data:`DEFAULT_COMPRESSED_RAMP`); ``full=True`` runs them at full length.

What the detector and its residual generator are is set in one place:
:data:`DETECTOR_DEFAULTS` and :data:`DYNAMIC_DEFAULTS`, overridden per run by
``BenchmarkConfig(detector=..., estimator=...)``.

References
----------
.. [1] {ref_mrugalski2003}
.. [2] {ref_dablib}
"""

import os
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .._docs import fill_text
from ._faults import MODES
from ._scoring import score_residual_alarms
from ._table1 import table1 as _table1
from ._tables import (
    DGEN_MODES,
    MODE_CODES,
    ROWS,
    compare_table2,
    n_detected,
    seed_table2,
    step1_cells,
    table2,
)

__doc__ = fill_text(__doc__)

#: The model structure of Mrugalski, Arinton & Korbicz (2003), §4.
SEED_OUTPUTS = {"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]}

#: Measured signals the detector sees (the basic DAMADICS set).
SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]

#: Ramp duration (s) the long incipient ramps (1 day) are compressed to by
#: default: the fault reaches strength 1 after one hour instead of 24 h, i.e.
#: like the "medium" incipient class. ``full=True`` keeps 86 400 s.
DEFAULT_COMPRESSED_RAMP = 3600.0

#: A mode as ``--scenarios`` may spell it (a mode name of :data:`MODES` or
#: its code) -> its code.
_MODE_CODE = {
    **dict(zip(MODES, MODE_CODES, strict=True)),
    **{c: c for c in MODE_CODES},
}

#: Faults whose residual traces the report plots: f17 (Fig. 9 of Mrugalski et
#: al. 2003) and one fault per group.
PLOT_SCENARIOS = (("f17", "B"), ("f1", "B"), ("f10", "B"), ("f13", "S"), ("f18", "S"))

#: The benchmark's first candidate network (see :data:`DYNAMIC_CANDIDATES`),
#: the one its detector keeps for both outputs on the DGen records: parameters
#: of the :class:`~gmdh_sklearn.DynamicGMDHRegressor` of every output (and of
#: Table 1's dynamic GMDH), ``random_state`` aside. Chosen on fault-free records
#: only (identification records for fitting, other fault-free records for
#: validation): polynomial NARX neurons of degree 3 with one fed-back output
#: (``"narx_auto"``) and 3 inputs per neuron cut the free-run validation SSE
#: of both models below the MLP's, where the IIR neurons of Mrugalski,
#: Arinton & Korbicz (2003) stay 10-20x above it (``benchmarks/results/
#: table1.md``). A fixed degree, not the per-candidate choice
#: ``degree=(2, 3)``: on the same fault-free validation records the choice
#: gave no lower error (Table 1 SSE_v 0.2847 / 0.2729 against 0.2848 /
#: 0.2721 for F / X) at a longer fit (about 8 % more CPU). Not the
#: increment-form neurons (``neuron="narx_auto_increment", alpha=1e-5``,
#: the second candidate): they follow the random CV steps of the mixed
#: records within 0.1 of the range (leave-one-record-out, ``bench_dynamic.py
#: --mixed-only``) but on these DGen records raise Table 1 SSE_v to 0.3248 /
#: 0.4851.
#: ``BenchmarkConfig(detector={"estimator__<name>": ...})`` overrides one for
#: a run.
DYNAMIC_DEFAULTS = {
    "neuron": "narx_auto",
    "degree": 3,
    "n_d": 1,
    "n_select": 4,
    "max_layers": 6,
    "p": 3,
    "admix_inputs": True,
}

#: The candidate structures of the benchmark's residual generator, each a
#: set of parameters over :data:`DYNAMIC_DEFAULTS`: the detector fits every
#: candidate on its cross-validation folds and keeps, per output, the one
#: with the lowest out-of-fold free-run error (``FaultDetector`` with a list
#: of estimators). Which structure simulates best depends on how the plant
#: was excited during identification: on the DGen records the polynomial
#: in the fed-back output tracks X's stick-slip (Table 1); on records with
#: random CV steps the same structure can be trapped in a saturated state
#: out of fold (0.97 of the range on X, leave-one-record-out), where the
#: increment-form neurons (rate-limited, the fed-back output entering
#: linearly, ridge 1e-5) stay within 0.1 (``bench_dynamic.py
#: --mixed-only``).
DYNAMIC_CANDIDATES = (
    {},
    {"neuron": "narx_auto_increment", "alpha": 1e-5},
)

#: :class:`~gmdh_sklearn.FaultDetector` parameters of
#: :func:`benchmark_detector` (why these: its Notes).
#: ``BenchmarkConfig(detector={...})`` overrides them for a run. ``washout``:
#: samples after every record start that the thresholds ignore and that
#: never alarm; 60 s covers the actuator's start-up from rest, which the
#: identification records contain but which is not normal operation (the
#: residual generator's own ``washout_`` is shorter).
DETECTOR_DEFAULTS = {
    "false_alarm_rate": 0.02,
    "calibration": "block_max",
    "block_length": 600,
    "statistic": "cusum",
    "band": "adaptive",
    "window": 30,
    "drift": 0.5,
    "threshold_scale": 1.0,
    "min_alarm_duration": 1,
    "alarm_hold": 100,
    "washout": 60,
}


@dataclass
class BenchmarkConfig:
    """Settings of one benchmark run (all documented in the report).

    Attributes
    ----------
    random_state : int
        Master seed; every record and scenario seed derives from it.
    full : bool
        Run the 1-day incipient scenarios at full length.
    compressed_ramp : float
        Ramp length (s) of the long incipient scenarios when not ``full``.
    scenarios : list of (fault, mode) or None
        Subset of the 44 (``None`` = all).
    n_jobs : int or None
        joblib workers for the scenario simulations.
    n_id_records, id_duration : int, float
        Fault-free identification records and their length (s).
    n_valid_records : int
        Fault-free records for Table-1 validation.
    n_ff_scenarios : int
        Fault-free validation scenarios (measured false detection rate).
    excitation : str
        ``"dgen"`` or ``"mixed"`` (see module docstring).
    estimator : regressor, list or None
        The residual generator of the detector (any unfitted scikit-learn
        regressor, one clone per output, or a list of candidates, see
        :class:`~gmdh_sklearn.FaultDetector`). ``None``: the benchmark's
        candidate :class:`~gmdh_sklearn.DynamicGMDHRegressor` networks
        (:data:`DYNAMIC_CANDIDATES` over :data:`DYNAMIC_DEFAULTS`,
        :func:`make_candidates`), of which the detector keeps one per output;
        the kept networks are also the dynamic GMDH of Table 1.
    detector : dict
        Parameters of :func:`benchmark_detector` over
        :data:`DETECTOR_DEFAULTS`: :class:`~gmdh_sklearn.FaultDetector`
        parameters (``"statistic"``, ``"washout"``, ``"block_length"``, …)
        and, as ``"estimator__<name>"``, parameters of the residual
        generator (e.g. ``{"estimator__n_select": 2}``).
    table1 : bool
        Compute Table 1.
    isolation : bool
        Also compute Table 3 (fault isolation, on by default as in
        ``gmdh-damadics``; ``--no-isolation`` / ``False`` skips it): after
        the Step-I runs, :func:`~gmdh_sklearn.damadics._isolation.run_isolation`
        trains a :class:`~gmdh_sklearn.FaultIsolator` around the fitted
        detector and scores the same runs (``BenchmarkResult.isolation``,
        timed as ``timings["isolation_s"]``).
    isolation_training : IsolationTrainingConfig or None
        Its training records; ``None``: the default
        ``IsolationTrainingConfig(random_state=random_state, n_jobs=n_jobs)``.
    """

    random_state: int = 0
    full: bool = False
    compressed_ramp: float = DEFAULT_COMPRESSED_RAMP
    scenarios: list | None = None
    n_jobs: int | None = None
    n_id_records: int = 10
    id_duration: float = 3300.0
    n_valid_records: int = 2
    n_ff_scenarios: int = 40
    excitation: str = "dgen"
    estimator: object = None
    detector: dict = field(default_factory=dict)
    noise: str = "dablib"
    table1: bool = True
    isolation: bool = True
    isolation_training: object = None


@dataclass
class BenchmarkResult:
    """Everything a benchmark run produced (tables, settings, plot data).

    ``isolation`` is the :class:`~gmdh_sklearn.damadics._isolation.IsolationResult`
    (Table 3) of a run with ``BenchmarkConfig(isolation=True)`` (the default),
    else ``None``.
    """

    config: BenchmarkConfig
    scenarios: pd.DataFrame
    table1: pd.DataFrame | None
    table2: pd.DataFrame
    seed_table2: pd.DataFrame
    comparison: pd.DataFrame
    validation: pd.DataFrame
    summary: dict
    timings: dict
    detector: object
    plot_data: dict
    calibration: dict = field(default_factory=dict)
    isolation: object = None


def parse_scenarios(spec):
    """Parse a ``--scenarios`` specification into ``(fault, mode)`` cells.

    Parameters
    ----------
    spec : str or None
        Comma-separated items; each is a fault (``"f18"`` = all its modes),
        a fault with a mode (``"f18B"``, ``"f18:big"``, ``"f18-I"``) or a
        scenario number 1…44 in table order (f1 S, f1 M, f1 B, f2 B, f2 I, …).
        ``None`` or ``"all"`` selects all 44; an empty list (``""``,
        ``","``) is an error.

    Returns
    -------
    cells : list of tuple of str
        Unique ``(fault, mode)`` pairs in table order.

    Raises
    ------
    ValueError
        For an empty list, an unknown fault, mode or number, or a mode DGen
        does not define for the fault.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._benchmark import parse_scenarios
    >>> parse_scenarios("f18B,f19")
    [('f18', 'B'), ('f19', 'S'), ('f19', 'M'), ('f19', 'B')]
    >>> parse_scenarios("1,44")
    [('f1', 'S'), ('f19', 'B')]
    """
    cells = step1_cells()
    if spec is None or str(spec).strip().lower() == "all":
        return cells
    if not str(spec).replace(",", "").strip():
        raise ValueError(
            f"The scenario list {spec!r} names no scenario; name at least one "
            "(e.g. 'f18B' or '1,29'), or 'all' (the default) for all 44."
        )
    chosen = set()
    for raw in str(spec).split(","):
        item = raw.strip()
        if not item:
            continue
        if item.isdigit():
            k = int(item)
            if not 1 <= k <= len(cells):
                raise ValueError(
                    f"Scenario number {k} is out of range; use 1 … {len(cells)}."
                )
            chosen.add(cells[k - 1])
            continue
        low = item.lower()
        if not low.startswith("f"):
            raise ValueError(
                f"Cannot parse scenario {item!r}; use e.g. 'f18', 'f18B', 'f18:big' "
                "or a "
                "number 1 … 44."
            )
        digits = ""
        rest = low[1:]
        while rest and rest[0].isdigit():
            digits, rest = digits + rest[0], rest[1:]
        fault = f"f{int(digits)}" if digits else item
        if fault not in ROWS:
            raise ValueError(f"Unknown fault {item!r}; use f1 … f19.")
        rest = rest.lstrip(":-_ ")
        if not rest:
            chosen.update((fault, m) for m in DGEN_MODES[fault])
            continue
        mode = _MODE_CODE.get(rest.upper() if len(rest) == 1 else rest)
        if mode is None:
            raise ValueError(f"Unknown mode {rest!r} in {item!r}; use S, M, B or I.")
        if mode not in DGEN_MODES[fault]:
            raise ValueError(
                f"DGen defines no mode {mode} for {fault}; its modes are "
                f"{list(DGEN_MODES[fault])}."
            )
        chosen.add((fault, mode))
    return [c for c in cells if c in chosen]


def _log(progress, msg):
    if progress is not None:
        progress(msg)


#: Seconds dropped at the start of every identification record. The actuator
#: starts at rest (X = 0) and needs a few seconds to reach the set point
#: (DABLib v1.22); every scenario and fault-free validation run starts that
#: way, so the residual generators are identified on it too: a polynomial NARX
#: network identified without it met start-up inputs far outside its training
#: range and could be trapped in a saturated state for hundreds of seconds
#: (measured on fault-free validation runs).
STARTUP_S = 0


def _records(n, duration, seeds, excitation, noise=True, n_jobs=None):
    """Fault-free records (simulated together), one group label per record."""
    from . import fault_free_records

    seeds = [int(s) for s in seeds[:n]]
    kinds = (
        ["dgen" if i % 2 == 0 else "random" for i in range(len(seeds))]
        if excitation == "mixed"
        else excitation
    )
    frames = [
        df.iloc[STARTUP_S:]
        for df in fault_free_records(
            int(duration) + STARTUP_S, seeds, excitation=kinds, noise=noise,
            n_jobs=n_jobs,
        )
    ]
    groups = [np.full(len(df), i) for i, df in enumerate(frames)]
    return frames, np.concatenate(groups)


def _noise(config):
    """The simulator's ``noise`` argument of a benchmark setting."""
    from ._scenarios import PLANT_NOISE

    if config.noise == "dablib":
        return True
    if config.noise == "plant":
        return dict(PLANT_NOISE)
    raise ValueError(f"noise must be 'dablib' or 'plant', got {config.noise!r}.")


def _concat(frames):
    return pd.concat([f.reset_index(drop=True) for f in frames], ignore_index=True)


_PREFIX = "estimator__"


def _estimator_params(params):
    """The ``"estimator__<name>"`` entries of ``params``, prefix removed."""
    return {
        k.removeprefix(_PREFIX): v for k, v in params.items() if k.startswith(_PREFIX)
    }


def make_dynamic(config, candidate=None):
    """The benchmark's DynamicGMDHRegressor (unfitted) for a configuration.

    :data:`DYNAMIC_DEFAULTS` with ``random_state=config.random_state``, then
    ``candidate`` (parameters, e.g. one of :data:`DYNAMIC_CANDIDATES`), then
    the ``"estimator__<name>"`` entries of ``config.detector`` when the
    configuration has no estimator of its own.
    """
    from .. import DynamicGMDHRegressor

    model = DynamicGMDHRegressor(**DYNAMIC_DEFAULTS, random_state=config.random_state)
    model.set_params(**(candidate or {}))
    if config.estimator is None:
        model.set_params(**_estimator_params(config.detector))
    return model


def make_candidates(config):
    """The benchmark's candidate networks (unfitted), one per entry of
    :data:`DYNAMIC_CANDIDATES`, each built by :func:`make_dynamic`."""
    return [make_dynamic(config, c) for c in DYNAMIC_CANDIDATES]


def static_estimator(random_state=0, *, lags=2):
    """The static comparison model: GMDH on the inputs lagged 0…``lags``.

    ``gmdh-damadics --model static`` runs the benchmark with it
    (``BenchmarkConfig(estimator=static_estimator(seed))``).

    Parameters
    ----------
    random_state : int, default=0
        Seeds the GMDH split.
    lags : int, default=2
        Highest input lag.

    Returns
    -------
    estimator : Pipeline
        ``make_pipeline(LagFeatures(lags), GMDHRegressor(random_state=...))``,
        unfitted.
    """
    from sklearn.pipeline import make_pipeline

    from .. import GMDHRegressor
    from ._table1 import LagFeatures

    return make_pipeline(LagFeatures(lags), GMDHRegressor(random_state=random_state))


def benchmark_detector(config=None, **overrides):
    """The unfitted :class:`~gmdh_sklearn.FaultDetector` of the benchmark.

    The detector the default ``gmdh-damadics`` run fits, with its estimator
    (one :class:`~gmdh_sklearn.DynamicGMDHRegressor` per output in the
    structure of Mrugalski et al. (2003), ``F = r_F(X, P1, P2, T1)``,
    ``X = r_X(CV, P1, P2, T1)``). Fitted on the benchmark's identification
    records with their record labels as ``groups``
    (``detector.fit(X[SIGNALS], groups=...)``) it gives exactly the
    benchmark's thresholds: the benchmark builds its
    detector with this function and calibrates nothing outside it.

    Parameters
    ----------
    config : BenchmarkConfig, default=None
        Settings (``None``: the default run): ``config.estimator`` (or the
        candidates of :func:`make_candidates`), and ``config.detector`` over
        :data:`DETECTOR_DEFAULTS`.
    **overrides
        :class:`~gmdh_sklearn.FaultDetector` parameters set on the result
        (``set_params``) after those, e.g. ``statistic="instant"``, and
        ``"estimator__<name>"`` parameters set on every candidate network,
        e.g. ``estimator__n_d=2``.

    Returns
    -------
    detector : FaultDetector
        Unfitted.

    Notes
    -----
    Evaluation and calibration: one cross-validation pass over whole
    records (5 folds); per-residual thresholds calibrated jointly on the
    statistic that alarms (after the persistence filter of
    ``min_alarm_duration`` samples and the ``alarm_hold``), at a
    ``false_alarm_rate`` per window of ``block_length`` samples.

    Why these defaults. Chosen on fault-free data only, never on which
    scenarios a setting detects: one cross-validation pass of the default
    identification records, every setting re-calibrated from the same
    out-of-fold residuals and run on the 40 fault-free validation runs
    (``benchmarks/bench_detector_evaluation.py``, seed 0, table in
    ``benchmarks/results/damadics_benchmark.md``). The criteria: the share
    of fault-free 600-s windows that alarm against the target
    ``false_alarm_rate`` (0.02), the width of the bands at that rate
    (geometric mean over the fault-free runs: narrower = sharper), and the
    share of the fault-free runs in which a sensor bias of half a residual
    scale, added from t = 900 s, raises an alarm.

    * DGen identification (the default run): the two-sided CUSUM
      (allowance ``drift=0.5`` scales) on the adaptive band
      (``band="adaptive"``), no persistence filter. It was one of the two
      settings with no fault-free window alarmed (target 2 %) that caught
      the half-scale bias in every run (the EWMA of 40 s was the other;
      the CUSUM keeps the plant-like setting's evaluation). The instant
      test, the seed's, alarmed in 3.8 % of the fault-free windows with the
      adaptive band (11 % with a constant one) and caught the bias in 2-5
      % of the runs. The adaptive band's local-scale model sees the recent
      history of the inputs and of the prediction: 24 % narrower bands on
      X at the same window rate than one that sees the present sample
      only. Measured in the full run: see the report (37 of 44, r_fd 0.00
      % on the fault-free runs and the pre-fault zones in the evaluation
      script; every detection there holds with the thresholds raised by
      50 %).
    * Plant-like noise, mixed identification (``gmdh-damadics
      --plant-noise``): degree-3 networks fail out of fold on the
      random-step records (X: rms 0.06-0.12 there against 0.026 on the
      DGen records, peaks up to 0.9), which sets the X band at ~1600
      scales for the CUSUM; degree-2 networks do not (rms 0.027-0.043).
      The CUSUM of allowance 0.25 scales caught the half-scale bias in 95 %
      (F) and 100 % (X) of the fault-free runs, allowance 0.5 in 18 % / 62
      %, the EWMA of 240 s in 18 % / 100 %, the instant test in none; no
      fault-free window alarmed with any of them: the option uses degree 2
      and ``drift=0.25``. With the two candidate structures the detector
      keeps the (degree-2) increment network for F and X there: 30 of 44
      detected at r_fd 0.00 % (31 with ``narx_auto`` alone).

    Examples
    --------
    >>> from gmdh_sklearn.damadics import benchmark_detector
    >>> det = benchmark_detector()
    >>> det.outputs["F"], det.calibration
    (['X', 'P1', 'P2', 'T1'], 'block_max')
    >>> benchmark_detector(statistic="instant").statistic
    'instant'
    """
    from sklearn.base import clone

    from .. import FaultDetector

    config = BenchmarkConfig() if config is None else config
    params = {**DETECTOR_DEFAULTS, **config.detector, **overrides}
    if config.estimator is None:
        estimator = make_candidates(config)
        for model in estimator:
            model.set_params(**_estimator_params(overrides))
        params = {k: v for k, v in params.items() if not k.startswith(_PREFIX)}
    else:
        estimator = clone(config.estimator)
    detector = FaultDetector(
        estimator,
        outputs={k: list(v) for k, v in SEED_OUTPUTS.items()},
        cv=min(5, max(2, config.n_id_records)),
        # folds in parallel (their estimators serial), then the final refit
        # with n_jobs as its estimators' own (FaultDetector's n_jobs)
        n_jobs=config.n_jobs,
    )
    return detector.set_params(**params)


def identification_data(config=None):
    """The benchmark's identification records: ``(X, groups)``.

    ``X`` holds the columns of :data:`SIGNALS` of ``config.n_id_records``
    fault-free records one after another, ``groups`` the record of every row.
    ``benchmark_detector(config).fit(X, groups=groups)`` is the benchmark's
    detector.

    Parameters
    ----------
    config : BenchmarkConfig, default=None

    Returns
    -------
    X : DataFrame
    groups : ndarray of int
    """
    config = BenchmarkConfig() if config is None else config
    id_seeds = _purpose_seeds(config)[0]
    frames, groups = _records(
        config.n_id_records, config.id_duration, id_seeds, config.excitation,
        noise=_noise(config), n_jobs=config.n_jobs,
    )
    return _concat(frames)[SIGNALS], groups


def residual_alarms(detector, df):
    """Per-output alarm arrays ``{"F": ..., "X": ...}`` of a fitted detector."""
    return _alarm_dict(detector, detector.monitor(df[SIGNALS]))


def _alarm_dict(detector, monitored):
    """``{residual name: alarm array}`` of a :meth:`FaultDetector.monitor` result."""
    arr = monitored.residual_alarms
    return {k: arr[:, j] for j, k in enumerate(detector.outputs_)}


def _indices(dd, t, fs, t_on, t_from, t_hor):
    """DAMADICS indices of a decision through :mod:`gmdh_sklearn.metrics`."""
    from .. import metrics

    # t_from is measured from the fault-strength signal (PICalc convention).
    res = metrics.detection_indices(dd, fs, t, t_on=t_on, t_hor=t_hor)
    return {k: float(getattr(res, k)) for k in ("t_dt", "r_fd", "r_td", "fs_d")}


def _scenario_row(detector, sc, df, keep, min_duration=0.0):
    t = df.index.to_numpy(dtype=float)
    # The detector's own decision (persistence filter and alarm hold inside),
    # its residuals and bands: one simulation of the models
    mon = detector.monitor(df[SIGNALS])
    alarms = _alarm_dict(detector, mon)
    decision = mon.alarms
    fs = df["fault_strength"].to_numpy(dtype=float)
    row = score_residual_alarms(
        alarms,
        t,
        sc["t_on"],
        sc["t_from"],
        sc["t_hor"],
        indices=_indices,
        fault_strength=fs,
        decision=decision,
        min_duration=min_duration,
    )
    dd = row.pop("dd")
    res = pd.DataFrame(
        mon.residuals, columns=detector.get_feature_names_out(), index=df.index
    )
    thr = band_of(detector)
    pre = (t >= sc["t_on"]) & (t < sc["t_from"])
    row["pre_fault_alarm"] = float(dd[pre].mean()) if pre.any() else np.nan
    # The last 600 s before the horizon: the fault at (nearly) full strength,
    # past the onset transient.
    post = (t >= max(sc["t_from"], sc["t_hor"] - 600.0)) & (t < sc["t_hor"])
    for k in detector.outputs_:
        r = np.abs(res[f"residual_{k}"].to_numpy(dtype=float))
        # 95th percentile of |r| / threshold: > 1 means the residual leaves
        # its band for a good part of the time; the fault-free value shows
        # the margin the threshold keeps above the model error and noise.
        row[f"effect_{k}"] = (
            float(np.quantile(r[post], 0.95) / thr[k]) if post.any() else np.nan
        )
        row[f"noise_{k}"] = (
            float(np.quantile(r[pre], 0.95) / thr[k]) if pre.any() else np.nan
        )
    out = {
        **{k: sc[k] for k in ("fault", "mode", "strength", "t_on", "t_from", "t_hor")},
        **row,
    }
    extra = None
    if keep:
        extra = {
            "time": t,
            "residuals": res.reset_index(drop=True),
            "dd": dd,
            "alarms": pd.DataFrame(alarms),
            "fault_window": (sc["t_from"], sc["t_hor"]),
            # the band at every sample (it follows the operating point with
            # band="adaptive"), around the residual's centre
            "thresholds": {
                f"residual_{k}": np.column_stack(
                    [c - mon.bands[:, j], c + mon.bands[:, j]]
                )
                for j, (k, c) in enumerate(
                    zip(detector.outputs_, detector.centers_, strict=True)
                )
            },
        }
    return out, extra


def _final_networks(detector, candidates):
    """Table 1's dynamic GMDH networks, when the detector already fitted them.

    The detector's final refit fits one network per output of
    :data:`SEED_OUTPUTS` on all the identification records, of the
    candidate structure it kept for that output; when that network is one
    of ``candidates`` (the same parameters, ``n_jobs`` aside, which never
    changes a fitted model), it is the dynamic GMDH of Table 1, so it is
    not fitted twice. Returns ``{output: (network, fit_s)}``, ``fit_s``
    being that refit's own fit time (``detector.generator_.fit_times_``),
    or ``None``.
    """
    def params(model):
        return {k: v for k, v in model.get_params().items() if k != "n_jobs"}

    gen = detector.generator_
    same = all(
        any(type(m) is type(c) and params(m) == params(c) for c in candidates)
        and gen.outputs_.get(o) == list(ins)
        for o, ins in SEED_OUTPUTS.items()
        for m in [gen.estimators_.get(o)]
    )
    if not same:
        return None
    return {o: (gen.estimators_[o], gen.fit_times_[o]) for o in SEED_OUTPUTS}


def band_of(detector):
    """``{output: band}`` of a fitted detector (its ``residual_bands_``)."""
    return dict(
        zip(detector.outputs_, map(float, detector.residual_bands_), strict=True)
    )


def _scenario_objects(cells, config):
    """Step-I scenario objects of the simulator for the chosen cells.

    Unless ``config.full``, the long (1-day) incipient ramps are replaced by
    ``config.compressed_ramp``-second ramps (``t_hor = t_from + ramp + 600``).
    """
    from . import step1_scenarios

    by_cell = {}
    for s in step1_scenarios():
        if (
            not config.full
            and s.mode == "incipient"
            and s.t_fd > config.compressed_ramp
        ):
            s = s.compressed(t_fd=config.compressed_ramp)
        by_cell[(f"f{int(s.fault)}", _MODE_CODE[s.mode])] = s
    return [by_cell[c] for c in cells]


def _sc_dict(s):
    return {
        "fault": f"f{int(s.fault)}",
        "mode": _MODE_CODE[s.mode],
        "strength": float(s.fs_max) * int(s.direction),
        "t_on": float(s.t_on),
        "t_from": float(s.t_from),
        "t_hor": float(s.t_hor),
        "t_fd": float(s.t_fd),
    }


def _purpose_seeds(config):
    """Noise seeds: identification, Table-1 validation, fault-free runs, scenarios."""
    root = np.random.SeedSequence(config.random_state)
    id_ss, val_ss, ff_ss, sc_ss = root.spawn(4)

    def ints(ss, n):
        return [int(c.generate_state(1)[0]) for c in ss.spawn(n)]

    return (
        ints(id_ss, config.n_id_records),
        ints(val_ss, config.n_valid_records),
        ints(ff_ss, config.n_ff_scenarios),
        ints(sc_ss, 1)[0],
    )


def run_benchmark(config=None, progress=None):
    """Run the whole DAMADICS Step-I benchmark.

    Parameters
    ----------
    config : BenchmarkConfig, optional
        Settings; defaults to the CLI's default run.
    progress : callable, optional
        ``progress(message)`` receives status lines (the CLI prints them on
        stderr).

    Returns
    -------
    BenchmarkResult

    Examples
    --------
    >>> from gmdh_sklearn.damadics._benchmark import BenchmarkConfig, run_benchmark
    >>> cfg = BenchmarkConfig(scenarios=[("f18", "B")], n_id_records=2, id_duration=900,
    ...                       n_ff_scenarios=1, table1=False)
    >>> res = run_benchmark(cfg)  # doctest: +SKIP
    >>> res.scenarios[["fault", "mode", "label"]]  # doctest: +SKIP
    """
    from . import run_scenarios

    config = BenchmarkConfig() if config is None else config
    timings = {}
    t_start = time.perf_counter()
    # One independent stream per purpose, so that changing how many records
    # or validation runs there are never changes the others' seeds.
    id_seeds, val_seeds, ff_seeds, scen_seed = _purpose_seeds(config)

    _log(
        progress,
        f"identification: {config.n_id_records} fault-free records × "
        f"{config.id_duration:.0f} s ({config.excitation} excitation)",
    )
    t0 = time.perf_counter()
    noise = _noise(config)
    id_frames, id_groups = _records(
        config.n_id_records, config.id_duration, id_seeds, config.excitation,
        noise=noise, n_jobs=config.n_jobs,
    )
    X_id = _concat(id_frames)
    va_frames, va_groups = _records(
        config.n_valid_records, config.id_duration, val_seeds, config.excitation,
        noise=noise, n_jobs=config.n_jobs,
    )
    X_va = _concat(va_frames)
    timings["simulate_identification_s"] = time.perf_counter() - t0

    detector = benchmark_detector(config)
    _log(
        progress,
        "fitting the fault detector (out-of-fold thresholds, folds of whole records)",
    )
    t0 = time.perf_counter()
    detector.fit(X_id[SIGNALS], groups=id_groups)
    timings["detector_fit_s"] = time.perf_counter() - t0

    t1 = None
    preds = {}
    if config.table1:
        from .. import GMDHRegressor

        dynamic = make_dynamic(config).set_params(n_jobs=config.n_jobs)
        candidates = make_candidates(config) if config.estimator is None else [dynamic]
        t0 = time.perf_counter()
        # after the detector: its final refit already fitted Table 1's
        # dynamic GMDH networks (same estimator, same records)
        t1, preds = _table1(
            (X_id, id_groups),
            (X_va, va_groups),
            outputs=SEED_OUTPUTS,
            dynamic=dynamic,
            static=GMDHRegressor(random_state=config.random_state),
            random_state=config.random_state,
            progress=progress,
            fitted=_final_networks(detector, candidates),
        )
        timings["table1_s"] = time.perf_counter() - t0
    thr = band_of(detector)
    calib = dict(detector.calibration_)
    _log(
        progress,
        "thresholds: "
        + ", ".join(f"{k} {v:.4g}" for k, v in thr.items())
        + f" ({calib['n_scores']} out-of-fold windows of {detector.block_length} s)",
    )

    # Fault-free validation scenarios: DGen inputs, the Step-I time zones,
    # no fault, seeds never used above.
    _log(progress, f"fault-free validation: {config.n_ff_scenarios} scenarios × 1500 s")
    t0 = time.perf_counter()
    val_rows = []
    from . import fault_free_records

    ff_frames = fault_free_records(
        1500, [int(s) for s in ff_seeds], excitation="dgen", noise=noise,
        n_jobs=config.n_jobs,
    )
    for seed, df in zip(ff_seeds, ff_frames, strict=True):
        t = df.index.to_numpy(dtype=float)
        mon = detector.monitor(df[SIGNALS])
        alarms = _alarm_dict(detector, mon)
        dd = mon.alarms
        zone = (t >= 300.0) & (t < 1500.0)
        edges = np.flatnonzero(dd & ~np.concatenate([[False], dd[:-1]]) & zone)
        val_rows.append(
            {
                "seed": int(seed),
                "r_fd": float(dd[zone].mean()),
                "false_detections": len(edges),
                **{f"alarm_rate_{k}": float(v[zone].mean()) for k, v in alarms.items()},
            }
        )
    validation = pd.DataFrame(val_rows)
    timings["validation_s"] = time.perf_counter() - t0

    cells = (
        parse_scenarios(None) if config.scenarios is None else list(config.scenarios)
    )
    scen = _scenario_objects(cells, config)
    _log(
        progress,
        f"simulating {len(scen)} Step-I scenarios (n_jobs={config.n_jobs})"
        + (
            ""
            if config.full
            else f"; long incipient ramps compressed to {config.compressed_ramp:.0f} s"
        ),
    )
    t0 = time.perf_counter()
    # Independent noise per scenario: 44 realisations of the fault-free
    # stretch [t_on, t_from) instead of one shared by all (DABLib's fixed seeds).
    frames = run_scenarios(
        scen, n_jobs=config.n_jobs, random_state=scen_seed, independent_noise=True,
        noise=noise,
    )
    timings["simulate_scenarios_s"] = time.perf_counter() - t0
    frames = list(frames.values()) if isinstance(frames, dict) else list(frames)

    _log(progress, "scoring scenarios")
    t0 = time.perf_counter()
    rows, plot_traces = [], {}
    for s, df in zip(scen, frames, strict=True):
        sc = _sc_dict(s)
        keep = (sc["fault"], sc["mode"]) in PLOT_SCENARIOS
        row, extra = _scenario_row(detector, sc, df, keep, detector.alarm_hold)
        rows.append(row)
        if extra is not None:
            plot_traces[(sc["fault"], sc["mode"])] = extra
        _log(
            progress,
            f"  {sc['fault']:>3} {sc['mode']}: {row['label']}"
            + (f"  t_dt={row['t_dt']:.0f} s" if row["detected"] else ""),
        )
    scen_df = pd.DataFrame(rows)
    timings["scoring_s"] = time.perf_counter() - t0

    isolation = None
    if config.isolation:
        from ._isolation import run_isolation

        _log(progress, "fault isolation: training records, isolator, Table 3")
        t0 = time.perf_counter()
        isolation = run_isolation(
            detector,
            scen,
            frames,
            config.isolation_training,
            random_state=config.random_state,
            n_jobs=config.n_jobs,
        )
        timings["isolation_s"] = time.perf_counter() - t0
        iso_sum = isolation.summary
        _log(
            progress,
            f"isolated {iso_sum['n_isolated']} / {iso_sum['n_scenarios']} "
            f"(detected {iso_sum['n_detected']})",
        )

    ours = table2(scen_df.assign(label=scen_df["label"]))
    seed = seed_table2()
    comparison = compare_table2(ours, seed=seed)
    timings["total_s"] = time.perf_counter() - t_start

    summary = summarize(scen_df, validation, t1, timings, cells)
    plot_data = {
        "traces": plot_traces,
        "table1_predictions": preds,
        "validation_record": X_va.iloc[: len(va_frames[0])] if va_frames else None,
    }
    return BenchmarkResult(
        config=config,
        scenarios=scen_df,
        table1=t1,
        table2=ours,
        seed_table2=seed,
        comparison=comparison,
        validation=validation,
        summary=summary,
        timings=timings,
        detector=detector,
        plot_data=plot_data,
        calibration=calib,
        isolation=isolation,
    )


def summarize(scen_df, validation, t1, timings, cells=None):
    """Headline numbers and pass/fail of the issue's bars.

    Returns
    -------
    summary : dict
    """
    n = len(scen_df)
    n_det = int(scen_df["detected"].sum()) if n else 0
    big = scen_df[(scen_df["mode"] == "B") & scen_df["detected"]] if n else scen_df
    mean_tdt_big = float(big["t_dt"].mean()) if len(big) else np.nan
    n_big = int((scen_df["mode"] == "B").sum()) if n else 0
    fdr = float(validation["r_fd"].mean()) if len(validation) else np.nan
    pre = (
        float(scen_df["pre_fault_alarm"].mean())
        if n and "pre_fault_alarm" in scen_df
        else np.nan
    )
    out = {
        "n_scenarios": n,
        "n_detected": n_det,
        "seed_detected_same_scenarios": n_detected_seed(cells),
        "false_detection_rate": fdr,
        "pre_fault_rate": pre,
        "n_false_detections": int(validation["false_detections"].sum())
        if len(validation)
        else 0,
        "n_ff_scenarios": len(validation),
        "mean_t_dt_big": mean_tdt_big,
        "n_big_detected": len(big),
        "n_big": n_big,
        "runtime_s": timings.get("total_s", np.nan),
    }
    if t1 is not None:
        best = {}
        for o, g in t1.groupby("output"):
            best[o] = g.loc[g["SSE_v"].idxmin(), "model"]
        out["table1_best_valid"] = best
        mlp = t1[(t1["output"] == "F") & t1["model"].str.startswith("MLP")]
        if len(mlp) and "fit_s" in mlp:
            out["mlp_fit_s_F"] = float(mlp["fit_s"].iloc[0])
        out["table1_dynamic_best"] = all(v == "dynamic GMDH" for v in best.values())
    return out


def n_detected_seed(cells=None):
    """Scenarios Mrugalski et al. (2003) detected, among ``cells`` (default all 44)."""
    seed = seed_table2()
    if cells is None:
        return n_detected(seed)
    return int(sum(seed.loc[f, m] not in ("", "ND") for f, m in cells))


def default_n_jobs():
    """Workers for the default run: all cores (2 on the reference machine)."""
    return os.cpu_count() or 1
