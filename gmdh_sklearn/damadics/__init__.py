"""A fast, faithful simulator of the DAMADICS valve-actuator FDI benchmark.

DAMADICS (EU RTN, Lublin sugar factory 2001-2003; benchmark study [2]_) is a
control valve with a
pneumatic servomotor and a smart positioner, with 19 faults, abrupt and
incipient. This module reimplements the original Simulink library DABLib
v1.22 [1]_ block by block: RK4 at 2.5 ms, the
library's Memory feedbacks, backlash blocks and 35-ms positioner hold, the
data generator DGen and fault generator FGen, and the transducers with their
noise (sigma 1.414e-3 on every measurement). The time loop is compiled with
numba and runs several actuators ("lanes") at once.

Units. All measurements are normalised like the library's transducers:
``CV`` 0..1 (positioner set point, 1 = valve closed), ``P1``/``P2`` =
pressure / 4 MPa, ``T1`` = temperature / 200 degC, ``X`` = rod displacement
(valve *closing*) / 38.1 mm, ``F`` = flow / 40 t/h. DataFrames have one row
per second, index ``time_s``.

Public API
----------
simulate(inputs, faults=None, *, noise=True, random_state=None,
         physical_units=False, interpolation="linear", extended=False,
         verbose=False)
    Actuator driven by any 1-s input signals ``CV, P1, P2, T1`` (DABLib
    Example II). ``faults`` maps fault ids to a :class:`FaultSchedule` or to
    per-sample signed fault values.
dgen_inputs(duration_s, *, physical_units=False)
    The DGen sine inputs at 1 s.
FAULTS, fault_info(fault), FaultInfo, MODES
    Metadata of f1..f19: group, name, range, DGen direction and modes.
FaultSchedule(strength, direction=1, t_from=900, t_fd=0, t_to=inf)
    FGen step (``t_fd=0``) or ramp of a fault.
Scenario(fault, mode, ...), step1_scenarios()
    A DGen scenario with its time zones (``t_on=300``, ``t_from=900``,
    ``t_fd``, ``t_hor``, ``duration``); the 44 Step-I scenarios in a fixed
    order. Time-compress a long incipient one with
    ``scenario.compressed(t_fd=3600)`` (sets ``t_hor = t_from + t_fd + 600``).
run_scenario(scenario, *, noise=True, random_state=None, verbose=False)
run_scenarios(scenarios, *, noise=True, n_jobs=None, random_state=None,
              independent_noise=False, verbose=False)
    DGen runs; many scenarios run as lanes of one compiled loop, the lanes
    split over joblib workers.
fault_free_record(duration_s, *, excitation="dgen", noise=True,
                  random_state=None, cv_range=(0.25, 0.9), hold_s=(10, 60),
                  verbose=False)
    Fault-free identification data: DGen sines or seeded random CV steps
    with slowly varying P1, P2, T1.
simulate_tank_loop(duration_s, faults=None, *, setpoint=0.5, h0=0.9,
                   t1=43.0, noise=True, random_state=None,
                   physical_units=False, extended=False, verbose=False)
    The actuator inside DABLib's closed-loop tank process (Example IV).
NOISE_STD
    Measurement-noise standard deviation (normalised units).
NARXMLP(n_lag=2, *, estimator=None, output_bound=None, random_state=None)
    The MLP-NARX baseline of Table 1 [3]_: a regressor on lagged inputs and
    outputs, simulated in free run (a scikit-learn estimator).
LagFeatures(n_lag=2)
    Transformer stacking the lags 0..n_lag of every column (a static
    regressor on lagged inputs).
DetectionTableDisplay(table, *, reference=None, modes=("S", "M", "B", "I"))
    Heat-map of a Table-2-style detection table (needs matplotlib).
PLANT_NOISE
    Sensor-noise sigmas measured on the real actuator (``noise=PLANT_NOISE``).

The benchmark (``gmdh-damadics`` is a thin map of flags onto these)
-------------------------------------------------------------------
BenchmarkConfig(...), BenchmarkConfig.plant_like(), .static_model(), .quick(),
BenchmarkConfig.from_options(plant_noise=False, model="dynamic", quick=False)
    Every setting the command runs, validated; ``PLANT_LIKE``, ``QUICK``,
    ``DETECTOR_DEFAULTS``, ``DYNAMIC_DEFAULTS``, ``DYNAMIC_CANDIDATES`` hold
    their values.
run_benchmark(config=None, progress=None) -> BenchmarkResult
    The whole run (Table 1, Table 2, fault-free validation, Table 3);
    ``write_report(result, out)`` writes its report folder.
benchmark_detector(config=None, **overrides)
    The unfitted FaultDetector of the benchmark.
identification_data(config=None), validation_data(config=None)
    Its identification and Table-1 validation records ``(X, groups)``.
benchmark_seeds(config), benchmark_scenarios(config), fault_free_runs(config),
step1_runs(config)
    The seeds, Step-I scenario objects and simulated runs of a run.
score_scenario(detector, scenario, frame), score_fault_free(detector, frame)
    One scored row, as the benchmark scores it.
parse_scenarios(spec), make_dynamic(config), make_candidates(config),
static_estimator(random_state), simulator_noise(config), PAPER_OUTPUTS, SIGNALS
    The pieces: scenario lists, the residual generators, the model structure
    of the paper, the measured signals.
table1(...), table2(cells), published_table2(), compare_table2(ours),
n_detected(table)
    Table 1 (SSE of the MLP, static and dynamic GMDH) and Table 2 (beside the
    published one).
IsolationTrainingConfig, isolation_training_config(config),
isolation_training_data, make_isolator, ISOLATOR_SETTINGS,
out_of_fold_isolation, run_isolation, table3,
IsolationResult, plot_isolation_confusion, isolation_markdown,
scenario_table_markdown, summary_markdown
    Fault isolation (Table 3).

Output columns: ``CV, P1, P2, T1, X, F`` (plus ``L`` for the tank loop,
``Pz, CVI, Ps`` when ``extended=True``), ``fault`` (active fault id, 0 if
none) and ``fault_strength`` (its signed value). The same ``random_state``
gives identical data, and the noise does not depend on the faults, so a
faulty and a fault-free run with the same seed differ only by the fault.

Parallel parts (the lanes of :func:`run_scenarios`, and everything
``gmdh-damadics`` runs) are ``joblib.Parallel`` loops: inside
``joblib.parallel_config(backend="dask")`` with a ``distributed.Client`` they
run on that dask cluster with identical results (``gmdh-damadics --dask
ADDRESS`` does this for the command line).

References
----------
.. [1] {ref_dablib}
.. [2] {ref_bartys2006}
.. [3] {ref_mrugalski2003}

Examples
--------
>>> from gmdh_sklearn.damadics import Scenario, run_scenario, fault_free_record
>>> ok = fault_free_record(1200, random_state=1)
>>> f1 = run_scenario(Scenario(1, "big", duration=1200), random_state=1)
>>> d = (f1 - ok).loc[950:1199]
>>> bool(d["X"].mean() < -0.2 and d["F"].mean() > 0.2)
True
"""

from .._docs import fill_text
from ._benchmark import (
    DETECTOR_DEFAULTS,
    DYNAMIC_CANDIDATES,
    DYNAMIC_DEFAULTS,
    PAPER_OUTPUTS,
    PLANT_LIKE,
    QUICK,
    BenchmarkConfig,
    BenchmarkResult,
    BenchmarkSeeds,
    benchmark_detector,
    benchmark_scenarios,
    benchmark_seeds,
    fault_free_runs,
    identification_data,
    isolation_training_config,
    make_candidates,
    make_dynamic,
    parse_scenarios,
    run_benchmark,
    score_fault_free,
    score_scenario,
    simulator_noise,
    static_estimator,
    step1_runs,
    validation_data,
)
from ._display import DetectionTableDisplay
from ._faults import FAULTS, MODES, FaultInfo, FaultSchedule, fault_info
from ._isolation import (
    ISOLATOR_SETTINGS,
    IsolationResult,
    IsolationTrainingConfig,
    isolation_markdown,
    isolation_training_data,
    make_isolator,
    out_of_fold_isolation,
    plot_isolation_confusion,
    run_isolation,
    scenario_table_markdown,
    summary_markdown,
    table3,
)
from ._report import write_report
from ._scenarios import (
    NOISE_STD,
    PLANT_NOISE,
    SIGNALS,
    Scenario,
    dgen_inputs,
    fault_free_record,
    fault_free_records,
    run_scenario,
    run_scenarios,
    simulate,
    simulate_tank_loop,
    step1_scenarios,
)
from ._table1 import NARXMLP, LagFeatures, table1
from ._tables import compare_table2, n_detected, published_table2, table2

__doc__ = fill_text(__doc__)

__all__ = [
    "DETECTOR_DEFAULTS",
    "DYNAMIC_CANDIDATES",
    "DYNAMIC_DEFAULTS",
    "FAULTS",
    "ISOLATOR_SETTINGS",
    "MODES",
    "NARXMLP",
    "NOISE_STD",
    "PAPER_OUTPUTS",
    "PLANT_LIKE",
    "PLANT_NOISE",
    "QUICK",
    "SIGNALS",
    "BenchmarkConfig",
    "BenchmarkResult",
    "BenchmarkSeeds",
    "DetectionTableDisplay",
    "FaultInfo",
    "FaultSchedule",
    "IsolationResult",
    "IsolationTrainingConfig",
    "LagFeatures",
    "Scenario",
    "benchmark_detector",
    "benchmark_scenarios",
    "benchmark_seeds",
    "compare_table2",
    "dgen_inputs",
    "fault_free_record",
    "fault_free_records",
    "fault_free_runs",
    "fault_info",
    "identification_data",
    "isolation_markdown",
    "isolation_training_config",
    "isolation_training_data",
    "make_candidates",
    "make_dynamic",
    "make_isolator",
    "n_detected",
    "out_of_fold_isolation",
    "parse_scenarios",
    "plot_isolation_confusion",
    "published_table2",
    "run_benchmark",
    "run_isolation",
    "run_scenario",
    "run_scenarios",
    "scenario_table_markdown",
    "score_fault_free",
    "score_scenario",
    "simulate",
    "simulate_tank_loop",
    "simulator_noise",
    "static_estimator",
    "step1_runs",
    "step1_scenarios",
    "summary_markdown",
    "table1",
    "table2",
    "table3",
    "validation_data",
    "write_report",
]
