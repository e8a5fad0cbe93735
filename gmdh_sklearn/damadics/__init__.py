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
benchmark_detector(config=None, **overrides)
    The unfitted FaultDetector of the ``gmdh-damadics`` benchmark.
identification_data(config=None)
    Its identification records ``(X, groups)``.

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
from ._benchmark import benchmark_detector, identification_data
from ._display import DetectionTableDisplay
from ._faults import FAULTS, MODES, FaultInfo, FaultSchedule, fault_info
from ._scenarios import (
    NOISE_STD,
    PLANT_NOISE,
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
from ._table1 import NARXMLP, LagFeatures

__doc__ = fill_text(__doc__)

__all__ = [
    "FAULTS",
    "MODES",
    "NARXMLP",
    "NOISE_STD",
    "PLANT_NOISE",
    "DetectionTableDisplay",
    "FaultInfo",
    "FaultSchedule",
    "LagFeatures",
    "Scenario",
    "benchmark_detector",
    "dgen_inputs",
    "fault_free_record",
    "fault_free_records",
    "fault_info",
    "identification_data",
    "run_scenario",
    "run_scenarios",
    "simulate",
    "simulate_tank_loop",
    "step1_scenarios",
]
