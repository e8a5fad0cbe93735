"""gmdh-sklearn: static and dynamic GMDH neural networks for scikit-learn.

:class:`GMDHRegressor` (static GMDH) and :class:`DynamicGMDHRegressor` (the
dynamic GMDH network of Mrugalski, Arinton & Korbicz [1]_), model-based
fault detection with their residuals (:class:`ResidualGenerator`,
:class:`FaultDetector`) and isolation (:class:`FaultIsolator`), the
benchmark's indices (:mod:`gmdh_sklearn.metrics`), and a simulator of the
DAMADICS valve-actuator benchmark [2]_, [3]_ (:mod:`gmdh_sklearn.damadics`).

References
----------
.. [1] M. Mrugalski, E. Arinton, J. Korbicz, "Fault detection with dynamic
   GMDH neural networks: application to the DAMADICS benchmark problem",
   Proc. 5th IFAC Symposium SAFEPROCESS 2003, Washington D.C., pp. 969-974.
.. [2] M. Bartyś, M. Syfert, "Using DAMADICS Actuator Benchmark Library
   (DABLib)", help file v1.22, Warsaw University of Technology, 2002.
.. [3] M. Bartyś, R. Patton, M. Syfert, S. de las Heras, J. Quevedo,
   "Introduction to the DAMADICS actuator FDI benchmark study", Control
   Engineering Practice 14(6), 2006, pp. 577-596.
"""

# First, before any kernel compiles: numba caches them outside the install tree.
from . import _numba_cache  # noqa: F401
from ._detector import FaultDetector
from ._dynamic import DynamicGMDHRegressor
from ._isolator import FaultIsolator
from ._residuals import ResidualGenerator
from ._static import GMDHRegressor

__version__ = "0.1.0"

__all__ = [
    "DynamicGMDHRegressor",
    "FaultDetector",
    "FaultIsolator",
    "GMDHRegressor",
    "ResidualGenerator",
    "__version__",
]
