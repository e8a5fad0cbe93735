"""gmdh-sklearn: static and dynamic GMDH neural networks for scikit-learn.

:class:`GMDHRegressor` (static GMDH) and :class:`DynamicGMDHRegressor` (the
dynamic GMDH network of Mrugalski, Arinton & Korbicz [1]_), model-based
fault detection with their residuals (:class:`ResidualGenerator`,
:class:`FaultDetector`, built of the parts in
:mod:`gmdh_sklearn.evaluation`: statistics, band models, alarm filters) and
isolation (:class:`FaultIsolator`), online monitoring of a running record
(:class:`OnlineMonitor`, from ``FaultDetector.stream()``), the
benchmark's indices (:mod:`gmdh_sklearn.metrics`), and a simulator of the
DAMADICS valve-actuator benchmark [2]_, [3]_ (:mod:`gmdh_sklearn.damadics`).

References
----------
.. [1] {ref_mrugalski2003}
.. [2] {ref_dablib}
.. [3] {ref_bartys2006}
"""

# First, before any kernel compiles: numba caches them outside the install tree.
from . import _numba_cache  # noqa: F401
from ._detector import FaultDetector
from ._docs import fill_text
from ._dynamic import DynamicGMDHRegressor
from ._isolator import FaultIsolator
from ._online import OnlineMonitor
from ._residuals import ResidualGenerator
from ._static import GMDHRegressor

__doc__ = fill_text(__doc__)

__version__ = "0.1.0"

__all__ = [
    "DynamicGMDHRegressor",
    "FaultDetector",
    "FaultIsolator",
    "GMDHRegressor",
    "OnlineMonitor",
    "ResidualGenerator",
    "__version__",
]
