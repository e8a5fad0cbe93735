"""gmdh-sklearn: static and dynamic GMDH neural networks for scikit-learn.

Model-based fault detection with residuals of dynamic GMDH models, and a
simulator of the DAMADICS valve-actuator benchmark (:mod:`gmdh_sklearn.damadics`).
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
