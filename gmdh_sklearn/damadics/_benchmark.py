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
6. **Table 2** in the layout of [1]_, beside its published table; with
   ``isolation=True`` (the default) **Table 3**, fault isolation.

Each step is a public function of its own (:func:`identification_data`,
:func:`benchmark_detector`, :func:`fault_free_runs`, :func:`step1_runs`,
:func:`score_scenario`, :func:`score_fault_free`), so a script can run one
step as the benchmark does.

The 1-day incipient ramps are time-compressed by default (see
:data:`DEFAULT_COMPRESSED_RAMP`); ``full=True`` runs them at full length.

What the detector and its residual generator are is set in one place:
:data:`DETECTOR_DEFAULTS` and :data:`DYNAMIC_DEFAULTS`, overridden per run by
``BenchmarkConfig(detector=..., estimator=...)``. The other settings
``gmdh-damadics`` runs are named constructors of :class:`BenchmarkConfig`
(:data:`PLANT_LIKE`, :data:`STATIC_DETECTOR`, :data:`QUICK`); the command
only maps its flags onto :meth:`BenchmarkConfig.from_options`.

References
----------
.. [1] {ref_mrugalski2003}
.. [2] {ref_dablib}
"""

import time
import warnings
from dataclasses import dataclass, field, replace
from numbers import Integral, Real
from typing import NamedTuple

import numpy as np
import pandas as pd
from sklearn.utils._param_validation import (
    HasMethods,
    Interval,
    StrOptions,
    validate_parameter_constraints,
)

from .._docs import fill_text
from ..evaluation import CUSUM, GLR, Maximum, VarianceCUSUM
from ._isolation import IsolationTrainingConfig
from ._scenarios import SIGNALS
from ._scoring import score_residual_alarms
from ._table1 import table1 as _table1
from ._tables import (
    DGEN_MODES,
    MODE_CODE_OF,
    ROWS,
    cell_of,
    compare_table2,
    n_detected,
    published_table2,
    step1_cells,
    table2,
)

__doc__ = fill_text(__doc__)

#: The model structure of Mrugalski, Arinton & Korbicz (2003), §4: the
#: inputs of the residual generator of each measured output.
PAPER_OUTPUTS = {"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]}

#: Ramp duration (s) the long incipient ramps (1 day) are compressed to by
#: default: the fault reaches strength 1 after one hour instead of 24 h, i.e.
#: like the "medium" incipient class. ``full=True`` keeps 86 400 s.
DEFAULT_COMPRESSED_RAMP = 3600.0

#: Faults whose residual traces the report plots: f17 (Fig. 9 of Mrugalski et
#: al. 2003) and one fault per group.
PLOT_SCENARIOS = (("f17", "B"), ("f1", "B"), ("f10", "B"), ("f13", "S"), ("f18", "S"))

#: Parameters of the benchmark's :class:`~gmdh_sklearn.DynamicGMDHRegressor`
#: (every output, and Table 1's dynamic GMDH), ``random_state`` aside.
#: Chosen on fault-free records only, by the free-run validation error of
#: Table 1 (``benchmarks/results/table1.md``, ``dynamic.md``).
#: ``BenchmarkConfig(detector={"estimator__<name>": ...})`` overrides one.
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
#: set of parameters over :data:`DYNAMIC_DEFAULTS`: the detector keeps, per
#: output, the one with the lowest out-of-fold free-run error. Which one
#: simulates best depends on how the plant was excited during identification
#: (the increment form is rate-limited, so random CV steps cannot trap it in
#: a saturated state; ``benchmarks/results/dynamic.md``).
DYNAMIC_CANDIDATES = (
    {},
    {"neuron": "narx_auto_increment", "alpha": 1e-5},
)

#: :class:`~gmdh_sklearn.FaultDetector` parameters of
#: :func:`benchmark_detector`, chosen on fault-free data only
#: (``benchmarks/bench_detector_evaluation.py``, table in
#: ``benchmarks/results/damadics_benchmark.md``).
#: ``BenchmarkConfig(detector={...})`` overrides them for a run. ``washout``
#: covers the actuator's start-up from rest, which the identification records
#: contain but which is not normal operation.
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

#: The plant-like setting (``gmdh-damadics --plant-noise``,
#: :meth:`BenchmarkConfig.plant_like`): sensor noise measured on the real
#: actuator, mixed DGen / random-step identification records (20 of them:
#: the noise hides more of the plant in each), and the evaluation chosen for
#: them on fault-free data: after the adaptive centre (the networks'
#: systematic error taken off), the largest of a CUSUM of allowance 0.1 (small
#: shifts), a GLR over 600 s (fast on large ones) and a CUSUM of the variance
#: (allowance 0.5: a widened residual), each in units of its own out-of-fold
#: maximum. ``estimator__degree`` applies to
#: the dynamic GMDH only: degree-3 networks fail out of fold on the
#: random-step records. The isolator trains on plant-noise records, 8 per
#: fault (chosen out of fold on the training records);
#: ``benchmarks/results/damadics_benchmark.md`` has the tables.
PLANT_LIKE = {
    "noise": "plant",
    "excitation": "mixed",
    "n_id_records": 20,
    "detector": {
        "statistic": Maximum(
            [CUSUM(allowance=0.1), GLR(window=600), VarianceCUSUM(allowance=0.5)]
        ),
        "center": "adaptive",
        "estimator__degree": 2,
    },
    "isolation_training": {"n_per_fault": 8},
}

#: Detector parameters of the static comparison model (``--model static``):
#: the lag transient plus a margin (a static model has no ``washout_``).
STATIC_DETECTOR = {"washout": 10}

#: The small configuration of ``--quick`` (tests and smoke runs):
#: :meth:`BenchmarkConfig.quick`.
QUICK = {
    "n_id_records": 2,
    "id_duration": 1200.0,
    "n_valid_records": 1,
    "n_ff_scenarios": 2,
    "detector": {"block_length": 300},
    "dynamic": {"estimator__n_select": 4, "estimator__max_layers": 2},
    "isolation_training": {
        "n_per_fault": 1,
        "n_fault_free": 2,
        "duration": 700,
        "t_from": (200.0, 300.0),
    },
}

#: One identification record is at most this long (s): the simulator keeps
#: every record in memory at 1 s.
MAX_RECORD_S = 30 * 86400.0

_PREFIX = "estimator__"

_CONFIG_CONSTRAINTS = {
    "random_state": [Interval(Integral, 0, 2**32 - 1, closed="both")],
    "full": ["boolean"],
    "compressed_ramp": [Interval(Real, 0, 86400.0, closed="right")],
    "scenarios": [None, str, list, tuple],
    "n_jobs": [Integral, None],
    "n_id_records": [Interval(Integral, 2, None, closed="left")],
    "id_duration": [Interval(Real, 0, MAX_RECORD_S, closed="right")],
    "n_valid_records": [Interval(Integral, 1, None, closed="left")],
    "n_ff_scenarios": [Interval(Integral, 1, None, closed="left")],
    "excitation": [StrOptions({"dgen", "mixed"})],
    "estimator": [None, HasMethods(["fit", "predict"]), list],
    "detector": [dict],
    "noise": [StrOptions({"dablib", "plant"})],
    "table1": ["boolean"],
    "isolation": ["boolean"],
    "isolation_training": [None, IsolationTrainingConfig],
}


@dataclass
class BenchmarkConfig:
    """Settings of one benchmark run (all documented in the report).

    ``BenchmarkConfig()`` is the default ``gmdh-damadics`` run; every other
    setting the command runs has a named constructor:
    :meth:`plant_like` (``--plant-noise``), :meth:`static_model`
    (``--model static``) and :meth:`quick` (``--quick``), combined by
    :meth:`from_options`. The fields are checked when the configuration is
    made and again by every function that takes it (a field set later is
    checked too).

    Attributes
    ----------
    random_state : int
        Master random seed, 0 … 2**32 - 1; every record and scenario seed
        derives from it.
    full : bool
        Run the 1-day incipient scenarios at full length.
    compressed_ramp : float
        Ramp length (s) of the long incipient scenarios when not ``full``
        (0 < ramp ≤ 86 400).
    scenarios : list of (fault, mode), str or None
        Subset of the 44 (``None`` = all); a string is parsed by
        :func:`parse_scenarios` (e.g. ``"f18B,f19"``), a list must hold
        Step-I cells such as ``("f18", "B")``.
    n_jobs : int or None
        joblib workers for the scenario simulations (non-zero).
    n_id_records, id_duration : int, float
        Fault-free identification records (at least 2: the thresholds are
        cross-validated over whole records) and their length (s), longer
        than the detector's ``washout`` plus one ``block_length``.
    n_valid_records : int
        Fault-free records for Table-1 validation (at least 1).
    n_ff_scenarios : int
        Fault-free validation scenarios (measured false detection rate; at
        least 1).
    excitation : {"dgen", "mixed"}
        See the module docstring.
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
    noise : {"dablib", "plant"}
        The simulator's measurement noise: DABLib's, or
        :data:`~gmdh_sklearn.damadics.PLANT_NOISE` on F and X.
    table1 : bool
        Compute Table 1.
    isolation : bool
        Also compute Table 3 (fault isolation, on by default as in
        ``gmdh-damadics``): after the Step-I runs, :func:`run_isolation`
        trains a :class:`~gmdh_sklearn.FaultIsolator` around the fitted
        detector and scores the same runs (``BenchmarkResult.isolation``).
    isolation_training : IsolationTrainingConfig or None
        Its training records; ``None``: the default
        ``IsolationTrainingConfig(random_state=random_state, n_jobs=n_jobs)``
        with the run's own measurement noise (:func:`simulator_noise`).

    Examples
    --------
    >>> from gmdh_sklearn.damadics import BenchmarkConfig
    >>> cfg = BenchmarkConfig.plant_like()
    >>> cfg.noise, cfg.excitation, cfg.n_id_records, cfg.detector["center"]
    ('plant', 'mixed', 20, 'adaptive')
    >>> BenchmarkConfig(scenarios="f18B").scenarios
    [('f18', 'B')]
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

    def __post_init__(self):
        if isinstance(self.scenarios, str):
            self.scenarios = parse_scenarios(self.scenarios)
        self.detector = dict(self.detector) if isinstance(self.detector, dict) else (
            self.detector
        )
        self.validate()

    def validate(self):
        """Check every field (types, ranges, lengths against the records).

        Returns
        -------
        self : BenchmarkConfig

        Raises
        ------
        ValueError, TypeError
            Naming the field, what it got and what it takes.
        """
        validate_parameter_constraints(
            _CONFIG_CONSTRAINTS, dict(vars(self)), caller_name="BenchmarkConfig"
        )
        if self.n_jobs == 0:
            raise ValueError(
                "The 'n_jobs' field of BenchmarkConfig must be a non-zero integer "
                "(a number of workers, or -1 for all cores) or None, got 0."
            )
        if isinstance(self.scenarios, (list, tuple)):
            self.scenarios = _check_cells(self.scenarios)
        if isinstance(self.estimator, list) and not all(
            hasattr(m, "fit") and hasattr(m, "predict") for m in self.estimator
        ):
            raise TypeError(
                "The 'estimator' field of BenchmarkConfig must be a regressor or "
                "a list of regressors (objects with fit and predict), got "
                f"{self.estimator!r}."
            )
        bad = [k for k in self.detector if not isinstance(k, str)]
        if bad:
            raise TypeError(
                f"The keys of BenchmarkConfig.detector are parameter names "
                f"(str), got {bad!r}."
            )
        params = {**DETECTOR_DEFAULTS, **self.detector}
        washout, block = params.get("washout"), params.get("block_length")
        if isinstance(washout, Real) and isinstance(block, Real):
            need = float(washout) + (
                float(block) if params.get("calibration") == "block_max" else 1.0
            )
            if self.id_duration < need:
                raise ValueError(
                    f"id_duration={self.id_duration!r} s is shorter than the "
                    f"detector's washout ({washout}) plus one calibration window "
                    f"(block_length {block}): {need:g} s; use longer "
                    "identification records or a shorter washout / block_length."
                )
        return self

    @classmethod
    def from_options(cls, *, plant_noise=False, model="dynamic", quick=False,
                     **fields):
        """The configuration of a ``gmdh-damadics`` command line.

        Parameters
        ----------
        plant_noise : bool, default=False
            The plant-like setting (:data:`PLANT_LIKE`, ``--plant-noise``).
        model : {"dynamic", "static"}, default="dynamic"
            The residual generator: the benchmark's dynamic GMDH candidates,
            or :func:`static_estimator` (``--model static``).
        quick : bool, default=False
            The small configuration of :data:`QUICK` (``--quick``).
        **fields
            Other :class:`BenchmarkConfig` fields (``random_state``,
            ``scenarios``, ``n_jobs``, ...); a ``detector`` dict is merged
            over the setting's.

        Returns
        -------
        config : BenchmarkConfig

        Examples
        --------
        >>> from gmdh_sklearn.damadics import BenchmarkConfig
        >>> cfg = BenchmarkConfig.from_options(plant_noise=True, quick=True)
        >>> cfg == BenchmarkConfig.plant_like().quick()
        True
        """
        if model not in ("dynamic", "static"):
            raise ValueError(f"model must be 'dynamic' or 'static', got {model!r}.")
        extra = dict(fields.pop("detector", None) or {})
        detector = {}
        if plant_noise:
            fields = {k: PLANT_LIKE[k] for k in ("noise", "excitation", "n_id_records")
                      } | fields
            detector.update(PLANT_LIKE["detector"])
        if model == "static":
            fields.setdefault(
                "estimator", static_estimator(fields.get("random_state", 0))
            )
            # the setting's network degree belongs to the dynamic GMDH only
            detector = {k: v for k, v in detector.items() if not k.startswith(_PREFIX)}
            detector.update(STATIC_DETECTOR)
        cfg = cls(**fields, detector={**detector, **extra})
        return cfg.quick() if quick else cfg

    @classmethod
    def plant_like(cls, **fields):
        """The plant-like setting of ``gmdh-damadics --plant-noise``.

        :data:`PLANT_LIKE`: plant sensor noise, 20 mixed identification
        records, degree-2 networks, the adaptive centre, the largest of a
        CUSUM (allowance 0.1), a GLR (600 s) and a variance CUSUM (allowance
        0.5), an isolator trained on plant-noise records; ``fields`` as in
        :meth:`from_options`.

        Returns
        -------
        config : BenchmarkConfig
        """
        return cls.from_options(plant_noise=True, **fields)

    @classmethod
    def static_model(cls, **fields):
        """The static comparison model of ``gmdh-damadics --model static``.

        :func:`static_estimator` seeded by ``random_state`` and
        :data:`STATIC_DETECTOR`; ``fields`` as in :meth:`from_options`.

        Returns
        -------
        config : BenchmarkConfig
        """
        return cls.from_options(model="static", **fields)

    def quick(self):
        """A copy with the small sizes of :data:`QUICK` (``--quick``).

        Fewer and shorter records, shorter calibration windows, a smaller
        dynamic GMDH (when the configuration has no estimator of its own) and
        fewer isolation training records; the other settings are kept.

        Returns
        -------
        config : BenchmarkConfig
        """
        detector = {**QUICK["detector"], **self.detector}
        if self.estimator is None:
            detector = {**QUICK["dynamic"], **detector}
        training = replace(
            isolation_training_config(self), **QUICK["isolation_training"]
        )
        sizes = {k: QUICK[k] for k in (
            "n_id_records", "id_duration", "n_valid_records", "n_ff_scenarios")}
        return replace(self, **sizes, detector=detector,
                       isolation_training=training)


def _check_cells(cells):
    """``cells`` as a list of Step-I ``(fault, mode)`` pairs, or a ValueError."""
    known = set(step1_cells())
    out = []
    for c in cells:
        cell = tuple(c) if isinstance(c, (list, tuple)) else c
        if cell not in known:
            raise ValueError(
                f"BenchmarkConfig.scenarios holds {c!r}, which is not a Step-I "
                "scenario; use (fault, mode) pairs such as ('f18', 'B'), or a "
                "string such as 'f18B,f19' (see parse_scenarios)."
            )
        out.append(cell)
    if not out:
        raise ValueError(
            "BenchmarkConfig.scenarios is empty; name at least one scenario, "
            "or None for all 44."
        )
    return out


def check_config(config):
    """``config`` checked (``None``: the default run); raises for anything else.

    Parameters
    ----------
    config : BenchmarkConfig or None

    Returns
    -------
    config : BenchmarkConfig
    """
    if config is None:
        return BenchmarkConfig()
    if not isinstance(config, BenchmarkConfig):
        raise TypeError(
            "config must be a BenchmarkConfig (or None for the default run), got "
            f"{type(config).__name__}; build one with BenchmarkConfig(**fields)."
        )
    return config.validate()


@dataclass
class BenchmarkResult:
    """Everything a benchmark run produced (tables, settings, plot data).

    ``published_table2`` is Table 2 as Mrugalski et al. (2003) published it;
    ``isolation`` is the :class:`IsolationResult` (Table 3) of a run with
    ``BenchmarkConfig(isolation=True)`` (the default), else ``None``.
    """

    config: BenchmarkConfig
    scenarios: pd.DataFrame
    table1: pd.DataFrame | None
    table2: pd.DataFrame
    published_table2: pd.DataFrame
    comparison: pd.DataFrame
    validation: pd.DataFrame
    summary: dict
    timings: dict
    detector: object
    plot_data: dict
    calibration: dict = field(default_factory=dict)
    isolation: object = None

    @property
    def seed_table2(self):
        """Deprecated name of ``published_table2`` (removed in the next release)."""
        warnings.warn(
            "BenchmarkResult.seed_table2 is deprecated and will be removed in the "
            "next release; use published_table2.",
            FutureWarning,
            stacklevel=2,
        )
        return self.published_table2


def __getattr__(name):
    if name == "SEED_OUTPUTS":
        warnings.warn(
            "SEED_OUTPUTS is deprecated and will be removed in the next release; "
            "use PAPER_OUTPUTS (the paper's model structure).",
            FutureWarning,
            stacklevel=2,
        )
        return PAPER_OUTPUTS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
        mode = MODE_CODE_OF.get(rest.upper() if len(rest) == 1 else rest)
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


def _records(n, duration, seeds, excitation, noise=True, n_jobs=None):
    """Fault-free records (simulated together), one group label per record."""
    from ._scenarios import fault_free_records

    seeds = [int(s) for s in seeds[:n]]
    kinds = (
        ["dgen" if i % 2 == 0 else "random" for i in range(len(seeds))]
        if excitation == "mixed"
        else excitation
    )
    frames = fault_free_records(
        int(duration), seeds, excitation=kinds, noise=noise, n_jobs=n_jobs
    )
    groups = [np.full(len(df), i) for i, df in enumerate(frames)]
    return frames, np.concatenate(groups)


def simulator_noise(config):
    """The simulator's ``noise`` argument of a benchmark setting.

    ``True`` (DABLib's noise) for ``config.noise == "dablib"``, a copy of
    :data:`~gmdh_sklearn.damadics.PLANT_NOISE` for ``"plant"``.
    """
    from ._scenarios import PLANT_NOISE

    config = check_config(config)
    return True if config.noise == "dablib" else dict(PLANT_NOISE)



def isolation_training_config(config=None):
    """The isolation training records of a benchmark setting.

    ``config.isolation_training`` when set, else
    ``IsolationTrainingConfig(random_state=config.random_state,
    n_jobs=config.n_jobs, noise=simulator_noise(config))``: the isolator
    learns the residual signatures under the noise its test runs have
    (DABLib's by default, the plant's with :meth:`BenchmarkConfig.plant_like`,
    with the record counts of ``PLANT_LIKE["isolation_training"]``), on
    seeds of its own stream.

    Parameters
    ----------
    config : BenchmarkConfig, default=None

    Returns
    -------
    training : IsolationTrainingConfig
    """
    config = check_config(config)
    if config.isolation_training is not None:
        return config.isolation_training
    # the plant's noise hides more of each signature: more records per fault
    sizes = PLANT_LIKE["isolation_training"] if config.noise == "plant" else {}
    return IsolationTrainingConfig(
        random_state=config.random_state, n_jobs=config.n_jobs,
        noise=simulator_noise(config), **sizes,
    )


def _concat(frames):
    return pd.concat([f.reset_index(drop=True) for f in frames], ignore_index=True)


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

    Raises
    ------
    ValueError, TypeError
        For a configuration that is not a valid :class:`BenchmarkConfig`, or
        parameters the detector or its estimator do not have; before any
        data is simulated.

    Notes
    -----
    One cross-validation pass over whole records (5 folds); per-residual
    thresholds calibrated jointly on the statistic that alarms (after the
    persistence filter of ``min_alarm_duration`` samples and the
    ``alarm_hold``), at a ``false_alarm_rate`` per window of
    ``block_length`` samples. The defaults were chosen on fault-free data
    only, never on which scenarios a setting detects: the share of
    fault-free windows that alarm against the target rate, the width of the
    bands, and how often a half-scale sensor bias is caught
    (``benchmarks/bench_detector_evaluation.py``; its tables, for the
    default and the plant-like setting, are in
    ``benchmarks/results/damadics_benchmark.md``).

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

    config = check_config(config)
    if overrides:
        config = replace(config, detector={**config.detector, **overrides})
    params = {**DETECTOR_DEFAULTS, **config.detector}
    if config.estimator is None:
        # the candidates take their "estimator__<name>" entries in
        # make_dynamic; a single estimator takes them through the detector
        estimator = make_candidates(config)
        params = {k: v for k, v in params.items() if not k.startswith(_PREFIX)}
    else:
        estimator = clone(config.estimator)
    detector = FaultDetector(
        estimator,
        outputs={k: list(v) for k, v in PAPER_OUTPUTS.items()},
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
    frames, groups = _fault_free_frames(check_config(config), "identification")
    return _concat(frames)[SIGNALS], groups


def validation_data(config=None):
    """Table 1's fault-free validation records: ``(X, groups)``.

    As :func:`identification_data`, ``config.n_valid_records`` records of
    ``config.id_duration`` s with seeds of their own.

    Parameters
    ----------
    config : BenchmarkConfig, default=None

    Returns
    -------
    X : DataFrame
    groups : ndarray of int
    """
    frames, groups = _fault_free_frames(check_config(config), "validation")
    return _concat(frames)[SIGNALS], groups


def _fault_free_frames(config, purpose):
    """The identification or Table-1 validation records of a run, and groups."""
    n = config.n_id_records if purpose == "identification" else config.n_valid_records
    return _records(
        n, config.id_duration, getattr(benchmark_seeds(config), purpose),
        config.excitation, noise=simulator_noise(config), n_jobs=config.n_jobs,
    )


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


def score_scenario(detector, scenario, frame, *, keep=False):
    """Score one simulated Step-I run with a fitted detector, as the benchmark does.

    Parameters
    ----------
    detector : FaultDetector
        Fitted on the benchmark's signals (:func:`benchmark_detector`).
    scenario : Scenario
        The scenario that was run (its time zones).
    frame : DataFrame
        Its run (:func:`~gmdh_sklearn.damadics.run_scenario`), with the
        columns of :data:`SIGNALS` and ``fault_strength``.
    keep : bool, default=False
        Also return the time traces the report plots.

    Returns
    -------
    row : dict
        ``fault``, ``mode``, ``strength``, the time zones, ``detected``,
        ``label`` (the Table 2 cell), the DAMADICS indices ``t_dt``, ``r_fd``,
        ``r_td``, ``fs_d`` of the detector's decision (its persistence filter
        and alarm hold inside), ``pre_fault_alarm`` and, per residual, the
        95th percentile of |residual| / threshold near the horizon
        (``effect_<output>``) and before the fault (``noise_<output>``).
    traces : dict or None
        With ``keep``: time, residuals, decision, alarms, fault window, bands.
    """
    sc = _sc_dict(scenario)
    t = frame.index.to_numpy(dtype=float)
    # The detector's own decision (persistence filter and alarm hold inside),
    # its residuals and bands: one simulation of the models
    mon = detector.monitor(frame[SIGNALS])
    alarms = _alarm_dict(detector, mon)
    fs = frame["fault_strength"].to_numpy(dtype=float)
    row = score_residual_alarms(
        alarms,
        t,
        sc["t_on"],
        sc["t_from"],
        sc["t_hor"],
        indices=_indices,
        fault_strength=fs,
        decision=mon.alarms,
        min_duration=detector.alarm_hold,
    )
    dd = row.pop("dd")
    res = pd.DataFrame(
        mon.residuals, columns=detector.get_feature_names_out(), index=frame.index
    )
    thr = band_of(detector)
    pre = (t >= sc["t_on"]) & (t < sc["t_from"])
    row["pre_fault_alarm"] = float(dd[pre].mean()) if pre.any() else np.nan
    # The last 600 s before the horizon: the fault at (nearly) full strength,
    # past the onset transient.
    post = (t >= max(sc["t_from"], sc["t_hor"] - 600.0)) & (t < sc["t_hor"])
    for k in detector.outputs_:
        r = np.abs(res[f"residual_{k}"].to_numpy(dtype=float))
        # > 1 means the residual leaves its band for a good part of the time;
        # the fault-free value shows the margin above model error and noise.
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
    if not keep:
        return out, None
    traces = {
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
    return out, traces


#: The zone of a fault-free validation run that is scored (s): the Step-I
#: time zones from ``t_on`` to ``t_hor``.
FAULT_FREE_ZONE = (300.0, 1500.0)


def score_fault_free(detector, frame):
    """Score one fault-free validation run: the false detection rate and count.

    Parameters
    ----------
    detector : FaultDetector
        Fitted.
    frame : DataFrame
        A fault-free run of at least :data:`FAULT_FREE_ZONE`'s end.

    Returns
    -------
    row : dict
        ``r_fd`` (share of the zone alarmed), ``false_detections`` (alarm
        onsets in the zone) and ``alarm_rate_<output>`` per residual.
    """
    t = frame.index.to_numpy(dtype=float)
    mon = detector.monitor(frame[SIGNALS])
    alarms = _alarm_dict(detector, mon)
    dd = mon.alarms
    zone = (t >= FAULT_FREE_ZONE[0]) & (t < FAULT_FREE_ZONE[1])
    edges = np.flatnonzero(dd & ~np.concatenate([[False], dd[:-1]]) & zone)
    return {
        "r_fd": float(dd[zone].mean()),
        "false_detections": len(edges),
        **{f"alarm_rate_{k}": float(v[zone].mean()) for k, v in alarms.items()},
    }


def _final_networks(detector, candidates):
    """Table 1's dynamic GMDH networks, when the detector already fitted them.

    The detector's final refit fits one network per output of
    :data:`PAPER_OUTPUTS` on all the identification records, of the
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
        for o, ins in PAPER_OUTPUTS.items()
        for m in [gen.estimators_.get(o)]
    )
    if not same:
        return None
    return {o: (gen.estimators_[o], gen.fit_times_[o]) for o in PAPER_OUTPUTS}


def band_of(detector):
    """``{output: band}`` of a fitted detector (its ``residual_bands_``)."""
    return dict(
        zip(detector.outputs_, map(float, detector.residual_bands_), strict=True)
    )


def benchmark_scenarios(config=None):
    """The Step-I scenario objects of a configuration, in table order.

    ``config.scenarios`` (default all 44); unless ``config.full``, the long
    (1-day) incipient ramps are replaced by ``config.compressed_ramp``-second
    ramps (``t_hor = t_from + ramp + 600``).

    Parameters
    ----------
    config : BenchmarkConfig, default=None

    Returns
    -------
    scenarios : list of Scenario
    """
    from ._scenarios import step1_scenarios

    config = check_config(config)
    cells = parse_scenarios(None) if config.scenarios is None else config.scenarios
    by_cell = {}
    for s in step1_scenarios():
        if (
            not config.full
            and s.mode == "incipient"
            and s.t_fd > config.compressed_ramp
        ):
            s = s.compressed(t_fd=config.compressed_ramp)
        by_cell[cell_of(s)] = s
    return [by_cell[c] for c in cells]


def _sc_dict(s):
    fault, mode = cell_of(s)
    return {
        "fault": fault,
        "mode": mode,
        "strength": float(s.fs_max) * int(s.direction),
        "t_on": float(s.t_on),
        "t_from": float(s.t_from),
        "t_hor": float(s.t_hor),
        "t_fd": float(s.t_fd),
    }


class BenchmarkSeeds(NamedTuple):
    """The noise seeds of a benchmark run, one independent stream per purpose."""

    #: One seed per identification record.
    identification: list
    #: One seed per Table-1 validation record.
    validation: list
    #: One seed per fault-free validation run.
    fault_free: list
    #: The ``random_state`` of the Step-I scenario simulations.
    scenarios: int


def benchmark_seeds(config=None):
    """The noise seeds of a benchmark run (derived from ``config.random_state``).

    One child stream of ``SeedSequence(random_state)`` per purpose, so that
    changing how many records or validation runs there are never changes the
    others' seeds.

    Parameters
    ----------
    config : BenchmarkConfig, default=None

    Returns
    -------
    seeds : BenchmarkSeeds
    """
    config = check_config(config)
    root = np.random.SeedSequence(config.random_state)
    id_ss, val_ss, ff_ss, sc_ss = root.spawn(4)

    def ints(ss, n):
        return [int(c.generate_state(1)[0]) for c in ss.spawn(n)]

    return BenchmarkSeeds(
        ints(id_ss, config.n_id_records),
        ints(val_ss, config.n_valid_records),
        ints(ff_ss, config.n_ff_scenarios),
        ints(sc_ss, 1)[0],
    )



def fault_free_runs(config=None):
    """The benchmark's fault-free validation runs (DGen, 1500 s, own seeds).

    Parameters
    ----------
    config : BenchmarkConfig, default=None

    Returns
    -------
    frames : list of DataFrame
        ``config.n_ff_scenarios`` runs, seeds ``benchmark_seeds(config).fault_free``.
    """
    from ._scenarios import fault_free_records

    config = check_config(config)
    return fault_free_records(
        int(FAULT_FREE_ZONE[1]), benchmark_seeds(config).fault_free,
        excitation="dgen", noise=simulator_noise(config), n_jobs=config.n_jobs,
    )


def step1_runs(config=None, scenarios=None):
    """The benchmark's Step-I runs: independent noise per scenario.

    Parameters
    ----------
    config : BenchmarkConfig, default=None
    scenarios : list of Scenario, default=None
        Default: :func:`benchmark_scenarios` of ``config``.

    Returns
    -------
    scenarios : list of Scenario
    frames : list of DataFrame
        One run per scenario, in the same order.
    """
    from ._scenarios import run_scenarios

    config = check_config(config)
    scen = benchmark_scenarios(config) if scenarios is None else list(scenarios)
    # Independent noise per scenario: 44 realisations of the fault-free
    # stretch [t_on, t_from) instead of one shared by all (DABLib's fixed seeds).
    frames = run_scenarios(
        scen, n_jobs=config.n_jobs, random_state=benchmark_seeds(config).scenarios,
        independent_noise=True, noise=simulator_noise(config),
    )
    frames = list(frames.values()) if isinstance(frames, dict) else list(frames)
    return scen, frames


def run_benchmark(config=None, progress=None):
    """Run the whole DAMADICS Step-I benchmark.

    Parameters
    ----------
    config : BenchmarkConfig, optional
        Settings; defaults to the CLI's default run
        (``BenchmarkConfig.from_options(...)`` gives every other setting the
        CLI runs).
    progress : callable, optional
        ``progress(message)`` receives status lines (the CLI prints them on
        stderr).

    Returns
    -------
    BenchmarkResult

    Raises
    ------
    ValueError, TypeError
        For an invalid configuration, before any simulation.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import BenchmarkConfig, run_benchmark
    >>> cfg = BenchmarkConfig(scenarios="f18B", n_id_records=2, id_duration=900,
    ...                       n_ff_scenarios=1, table1=False)
    >>> res = run_benchmark(cfg)  # doctest: +SKIP
    >>> res.scenarios[["fault", "mode", "label"]]  # doctest: +SKIP
    """
    config = check_config(config)
    # built first: a parameter the detector or its estimator lacks fails
    # here, before any simulation
    detector = benchmark_detector(config)
    timings = {}
    t_start = time.perf_counter()
    seeds = benchmark_seeds(config)

    _log(
        progress,
        f"identification: {config.n_id_records} fault-free records × "
        f"{config.id_duration:.0f} s ({config.excitation} excitation)",
    )
    t0 = time.perf_counter()
    id_frames, id_groups = _fault_free_frames(config, "identification")
    X_id = _concat(id_frames)
    va_frames, va_groups = _fault_free_frames(config, "validation")
    X_va = _concat(va_frames)
    timings["simulate_identification_s"] = time.perf_counter() - t0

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
            outputs=PAPER_OUTPUTS,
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
    validation = pd.DataFrame(
        [
            {"seed": int(seed), **score_fault_free(detector, df)}
            for seed, df in zip(
                seeds.fault_free, fault_free_runs(config), strict=True
            )
        ]
    )
    timings["validation_s"] = time.perf_counter() - t0

    scen = benchmark_scenarios(config)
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
    scen, frames = step1_runs(config, scen)
    timings["simulate_scenarios_s"] = time.perf_counter() - t0

    _log(progress, "scoring scenarios")
    t0 = time.perf_counter()
    rows, plot_traces = [], {}
    for s, df in zip(scen, frames, strict=True):
        cell = cell_of(s)
        row, extra = score_scenario(detector, s, df, keep=cell in PLOT_SCENARIOS)
        rows.append(row)
        if extra is not None:
            plot_traces[cell] = extra
        _log(
            progress,
            f"  {row['fault']:>3} {row['mode']}: {row['label']}"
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
            isolation_training_config(config),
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

    ours = table2(scen_df)
    published = published_table2()
    comparison = compare_table2(ours, reference=published)
    timings["total_s"] = time.perf_counter() - t_start

    cells = [cell_of(s) for s in scen]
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
        published_table2=published,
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
    """Headline numbers of a run, beside the published ones.

    Returns
    -------
    summary : dict
        Counts (``n_detected`` and ``published_detected_same_scenarios``, the
        scenarios Mrugalski et al. 2003 detected among those run), rates,
        times and the best model of Table 1 per output.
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
        "published_detected_same_scenarios": n_detected_published(cells),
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


def n_detected_published(cells=None):
    """Scenarios Mrugalski et al. (2003) detected, among ``cells`` (default all 44)."""
    published = published_table2()
    if cells is None:
        return n_detected(published)
    return int(sum(published.loc[f, m] not in ("", "ND") for f, m in cells))


def n_detected_seed(cells=None):
    """Deprecated name of :func:`n_detected_published` (removed in the next release)."""
    warnings.warn(
        "n_detected_seed() is deprecated and will be removed in the next release; "
        "use n_detected_published().",
        FutureWarning,
        stacklevel=2,
    )
    return n_detected_published(cells)
