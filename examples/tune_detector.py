"""Supervised tuning of a fault detector with GridSearchCV.

When labelled fault scenarios exist, scikit-learn's own machinery tunes the
detector (DESIGN.md §7.6): ``GridSearchCV`` over the threshold multiplier
``threshold_scale``, the alarm persistence ``min_alarm_duration`` and the
filter order of the dynamic GMDH models ``estimator__n_d``, scored by an
event-level detection F1 with a delay tolerance
(:func:`gmdh_sklearn.metrics.make_detection_scorer`), with
``LeaveOneGroupOut`` over scenarios: every fold fits the detector on the
other scenarios — on their fault-free rows only, the fault labels ``y``
exclude the faulty ones — and scores it on the held-out scenario.

The data are DAMADICS Step-I scenarios (DGen inputs, fault from t = 900 s)
of faults that are hard for a loose threshold, plus one fault-free run.
``GMDH_EXAMPLES_FAST=1`` uses shorter runs and a smaller grid.
"""

import os
import time

import numpy as np
import pandas as pd
from sklearn.model_selection import GridSearchCV, LeaveOneGroupOut

from gmdh_sklearn import DynamicGMDHRegressor, FaultDetector
from gmdh_sklearn.damadics import Scenario, fault_free_record, run_scenarios
from gmdh_sklearn.metrics import make_detection_scorer

FAST = os.environ.get("GMDH_EXAMPLES_FAST") == "1"
SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]

# %%
# Labelled data: one experiment (group) per scenario. y = 1 where the fault
# is active, 0 elsewhere; the first minute (actuator start-up) is dropped.
faults = [(19, "small"), (10, "big")]
if not FAST:
    faults += [(16, "big"), (18, "small"), (13, "small"), (1, "medium")]
duration = 1100 if FAST else 1500
scenarios = [Scenario(f, m, duration=duration) for f, m in faults]
runs = run_scenarios(scenarios, random_state=0, independent_noise=True)
runs.append(fault_free_record(duration, random_state=99))
frames = [r.iloc[60:] for r in runs]
X = pd.concat([f[SIGNALS] for f in frames], ignore_index=True)
y = np.concatenate([(f["fault_strength"] != 0).to_numpy(int) for f in frames])
groups = np.concatenate([np.full(len(f), i) for i, f in enumerate(frames)])
print(f"{len(frames)} scenarios, {len(X)} samples, {y.mean():.0%} faulty")

# %%
# The detector and the grid. The inner cv (out-of-fold residuals for the
# thresholds) uses contiguous blocks of the fault-free training rows.
detector = FaultDetector(
    DynamicGMDHRegressor(
        n_d=2, p=4, admix_inputs=True, n_select=4, max_layers=3, random_state=0
    ),
    outputs={"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]},
    cv=3,
    false_alarm_rate=0.01,
    alarm_hold=100,
)
grid = {
    "threshold_scale": [0.8, 1.2] if FAST else [0.7, 1.0, 1.3],
    "min_alarm_duration": [1, 5] if FAST else [1, 3, 10],
    "estimator__n_d": [1, 2] if FAST else [1, 2, 3],
}
search = GridSearchCV(
    detector,
    grid,
    # zero_division=1: a fault-free held-out run without alarms scores 1.
    scoring=make_detection_scorer("f1", tolerance=60, zero_division=1.0),
    cv=LeaveOneGroupOut(),
    n_jobs=2,
    error_score="raise",
)
t0 = time.perf_counter()
search.fit(X, y, groups=groups)
print(
    f"grid search: {len(search.cv_results_['params'])} settings × "
    f"{search.n_splits_} folds in {time.perf_counter() - t0:.1f} s"
)

# %%
# Results: mean event-level F1 over the held-out scenarios per setting.
res = pd.DataFrame(search.cv_results_)
cols = [
    "param_threshold_scale",
    "param_min_alarm_duration",
    "param_estimator__n_d",
    "mean_test_score",
    "std_test_score",
    "rank_test_score",
]
print(res[cols].sort_values("rank_test_score").to_string(index=False))
print("best:", search.best_params_, f"F1 = {search.best_score_:.3f}")
