"""Fault detection on the DAMADICS actuator with dynamic GMDH residuals.

The seed paper's scheme (Mrugalski, Arinton & Korbicz 2003, §4) in a few
lines: identify two dynamic GMDH models of the fault-free actuator,
``F = r_F(X, P1, P2, T1)`` (flow) and ``X = r_X(CV, P1, P2, T1)`` (rod
displacement), calibrate their residual thresholds by cross-validation on
fault-free records, then watch the residuals of a faulty run. Here the
fault is f17 (unexpected pressure drop across the valve, abrupt, big) — the
fault of the seed's Fig. 9 — starting at t = 900 s.

The figure shows both residuals with their thresholds (dashed), the fault
window (orange) and the alarms (red). It is written to ``$GMDH_EXAMPLES_OUT``
(or a temporary folder). ``GMDH_EXAMPLES_FAST=1`` uses less data.
"""

import os
import tempfile
from pathlib import Path

import matplotlib

if "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gmdh_sklearn import DynamicGMDHRegressor, FaultDetector
from gmdh_sklearn.damadics import Scenario, fault_free_record, run_scenario
from gmdh_sklearn.metrics import detection_indices
from gmdh_sklearn.plotting import ResidualDisplay

FAST = os.environ.get("GMDH_EXAMPLES_FAST") == "1"
OUT = Path(os.environ.get("GMDH_EXAMPLES_OUT") or tempfile.mkdtemp())
SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]

# %%
# Fault-free identification data: the Step-I DGen inputs, several noise
# seeds, one group per record (models restart at every record). The first
# minute is the actuator's start-up from rest and is dropped.
n_records, duration = (3, 1200) if FAST else (4, 2400)
records = [
    fault_free_record(duration + 60, random_state=seed).iloc[60:]
    for seed in range(10, 10 + n_records)
]
X_train = pd.concat(records, ignore_index=True)[SIGNALS]
groups = np.repeat(np.arange(n_records), duration)

# %%
# One detector, one dynamic GMDH network per output; thresholds from
# out-of-fold residuals (one fold per record). An alarm must persist 3 s
# and is held for one DGen set-point period (100 s).
detector = FaultDetector(
    DynamicGMDHRegressor(n_d=2, p=4, admix_inputs=True, random_state=0),
    outputs={"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]},
    cv=n_records,
    false_alarm_rate=0.02,
    calibration="block_max",
    block_length=300 if FAST else 600,
    min_alarm_duration=3,
    alarm_hold=100,
)
detector.fit(X_train, groups=groups)
print(
    "thresholds:",
    dict(zip(detector.get_feature_names_out(), detector.residual_bands_, strict=True)),
)

# %%
# A faulty run: f17 big from t = 900 s; residuals, alarms and the DAMADICS
# indices of the decision.
scenario = Scenario(17, "big")
df = run_scenario(scenario, random_state=123)
decision = detector.predict(df[SIGNALS]) == -1
ind = detection_indices(
    decision, df["fault_strength"], df.index, t_on=scenario.t_on, t_hor=scenario.t_hor
)
print(
    f"f17 big: detected={ind.detected}, t_dt={ind.t_dt:.0f} s, "
    f"r_fd={ind.r_fd:.3f}, r_td={ind.r_td:.3f}"
)
which = pd.DataFrame(
    detector.monitor(df[SIGNALS]).residual_alarms,
    index=df.index,
    columns=detector.get_feature_names_out(),
)
print(
    "share of the fault window alarmed per residual:",
    which.loc[scenario.t_from :].mean().round(3).to_dict(),
)

display = ResidualDisplay.from_detector(
    detector.set_output(transform="pandas"),
    df[SIGNALS],
    fault_window=(scenario.t_from, scenario.t_hor),
)
display.axes_[0].set_title("Residuals for fault f17 (cf. seed Fig. 9)")
display.figure_.tight_layout()
path = OUT / "fault_detection_f17.png"
display.figure_.savefig(path, dpi=100)
plt.close(display.figure_)
print(f"figure: {path}")
