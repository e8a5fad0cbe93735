"""Residual evaluation as parts: statistics and band models.

A :class:`~gmdh_sklearn.FaultDetector` is built from these parts; an online
monitor uses the same objects sample by sample (every part has a batch form
over a whole record and an ``update`` that carries its state and gives the
same numbers).

Glossary
--------
Each word below has one meaning in the package.

residual
    ``r_j(k) = y_j(k) - model_j(k)``: a measured output minus its model's
    (simulated) output, in the output's unit. Its *scale* (``scales_``) is a
    robust spread of its fault-free, out-of-fold values; ``z_j = (r_j -
    centers_[j]) / scales_[j]`` is the normalised residual.
statistic
    What the alarm compares, per residual and sample, in units of the
    residual's scale: the evaluation of ``z_j`` (:class:`Instant` ``|z|``,
    :class:`EWMA`, :class:`CUSUM`, :class:`GLR`, any of them on the
    pre-whitened residual with :class:`Whitened`), divided by the band model's relative
    local scale and passed through the alarm filters (washout, persistence,
    hold). ``FaultDetector.monitor(X).statistics``.
threshold
    The level of the statistic above which a residual alarms, calibrated
    out of fold for the target false-alarm rate:
    ``FaultDetector.statistic_thresholds_`` (``calibrated_thresholds_``
    before ``threshold_scale``). A threshold is a number per residual, in
    the statistic's unit.
band
    The threshold expressed in the residual's own unit around its centre:
    ``threshold * scale * relative local scale``. Constant per residual with
    :class:`ConstantBand` (``FaultDetector.residual_bands_``); following the
    operating point with :class:`AdaptiveBand` (per sample:
    ``FaultDetector.monitor(X).bands``). A *band model* predicts the relative
    local scale. For the :class:`Instant` statistic, residual ``j`` alarms
    where ``|r_j - center_j|`` leaves its band.
alarm
    A sample where some residual's statistic exceeds its threshold
    (``predict == -1``); a residual that cannot be evaluated (not finite)
    always alarms.

Statistics
----------
:class:`Instant`, :class:`EWMA`, :class:`CUSUM`, :class:`GLR`; the
detector's string shorthands ``"instant"``, ``"ewma"``, ``"cusum"``,
``"glr"`` mean ``Instant()``, ``EWMA(window=window)``,
``CUSUM(allowance=drift)`` and ``GLR(window=window)``. :class:`Whitened`
wraps any of them: the statistic of the residual's innovations, after an AR
filter the detector fits on the fault-free out-of-fold residuals;
:class:`VarianceCUSUM` accumulates an increase of the residual's variance;
:class:`Maximum` alarms when any of several statistics exceeds its own
fault-free level (e.g. a slow CUSUM for small shifts, a GLR for fast
detection of large ones, a variance CUSUM for a widened residual).

Band models
-----------
:class:`ConstantBand`, :class:`AdaptiveBand`; shorthands ``"constant"`` and
``"adaptive"``. :class:`AdaptiveCenter` (``FaultDetector(center="adaptive")``)
is the same kind of model for the residual's local mean: the systematic
model error, subtracted before the band and the statistic.

A running record
----------------
:class:`AlarmFilter` (persistence and hold) and :class:`ResidualEvaluator`
(``FaultDetector.evaluator()``: all of the above with their state, equal to
``FaultDetector.monitor`` block by block). With the models' simulation state
too: :class:`~gmdh_sklearn.OnlineMonitor` (``FaultDetector.stream()``).
"""

from .bands import AdaptiveBand, AdaptiveCenter, ConstantBand
from .filters import AlarmFilter
from .online import ResidualEvaluator
from .statistics import CUSUM, EWMA, GLR, Instant, Maximum, VarianceCUSUM, Whitened

__all__ = [
    "CUSUM",
    "EWMA",
    "GLR",
    "AdaptiveBand",
    "AdaptiveCenter",
    "AlarmFilter",
    "ConstantBand",
    "Instant",
    "Maximum",
    "ResidualEvaluator",
    "VarianceCUSUM",
    "Whitened",
]
