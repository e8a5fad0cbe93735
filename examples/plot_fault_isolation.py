"""Fault isolation on the DAMADICS actuator: which fault it is.

A :class:`~gmdh_sklearn.FaultDetector` says *that* the actuator is faulty;
a :class:`~gmdh_sklearn.FaultIsolator` says *which* fault. It classifies
window features of the detector's residuals and of the measured signals
while the detector alarms, and declares an *elementary diagnosis*: a group
of faults its features cannot tell apart on held-out training records.

Steps: identify the detector on fault-free records; simulate labelled
training records (strengths drawn from a range, abrupt and ramped faults,
seeds disjoint from the test run); fit the isolator; diagnose one Step-I
scenario and score it with the DAMADICS isolation indices. The figure
shows the residuals, the alarm and the declared diagnosis over time. It is
written to ``$GMDH_EXAMPLES_OUT`` (or a temporary folder);
``GMDH_EXAMPLES_FAST=1`` uses fewer faults and less data.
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
from sklearn.ensemble import ExtraTreesClassifier
from sklearn.frozen import FrozenEstimator
from threadpoolctl import threadpool_limits

from gmdh_sklearn import DynamicGMDHRegressor, FaultDetector, FaultIsolator
from gmdh_sklearn.damadics import (
    IsolationTrainingConfig,
    Scenario,
    fault_free_record,
    isolation_training_data,
    run_scenario,
)
from gmdh_sklearn.metrics import isolation_indices

FAST = os.environ.get("GMDH_EXAMPLES_FAST") == "1"
OUT = Path(os.environ.get("GMDH_EXAMPLES_OUT") or tempfile.mkdtemp())
SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]

# %%
# The detector: the seed's two residuals, thresholds from out-of-fold
# residuals of fault-free DGen records.
n_records, duration = (3, 1200) if FAST else (4, 2400)
records = [
    fault_free_record(duration, random_state=seed) for seed in range(10, 10 + n_records)
]
X_id = pd.concat(records, ignore_index=True)[SIGNALS]
detector = FaultDetector(
    DynamicGMDHRegressor(
        neuron="narx_auto", degree=3, n_d=1, max_layers=2 if FAST else 4, random_state=0
    ),
    outputs={"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]},
    cv=n_records,
    false_alarm_rate=0.02,
    calibration="block_max",
    block_length=300,
    min_alarm_duration=3,
    alarm_hold=100,
    washout=60,
).fit(X_id, groups=np.repeat(np.arange(n_records), duration))

# %%
# Labelled training records, seeded from their own stream: every fault at a
# random strength, alternately abrupt and ramped, on DGen inputs at a random
# phase or on mixed inputs, plus fault-free records.
faults = (1, 7, 13, 17, 18, 19) if FAST else tuple(range(1, 20))
config = IsolationTrainingConfig(
    random_state=0, faults=faults, n_per_fault=2 if FAST else 4, n_fault_free=2
)
X, y, groups, info = isolation_training_data(config)
print(f"training: {len(info['plan'])} records, {info['wall_s']:.1f} s to simulate")

# %%
# The isolator around the fitted (frozen) detector, with the classifier and
# declaration settings of the benchmark: extremely randomised trees (one
# multi-class tree per member, far cheaper than gradient boosting's tree
# per class and iteration), each second's diagnosis from that second's
# probabilities (the features are window statistics already).
# One OpenMP thread keeps the default gradient boosting fast on a shared
# machine, should you swap it back in.
isolator = FaultIsolator(
    FrozenEstimator(detector),
    ExtraTreesClassifier(n_estimators=100, min_samples_leaf=2, random_state=0),
    train_stride=5,
    smoothing=1,
    merge_threshold=0.2,
    random_state=0,
)
with threadpool_limits(1, user_api="openmp"):
    isolator.fit(X, y, groups=groups)
    print("elementary diagnoses:", ["|".join(d) for d in isolator.diagnoses_])

    # %%
    # Diagnose one Step-I scenario: f18 big (partly opened bypass valve).
    scenario = Scenario(18, "big")
    df = run_scenario(scenario, random_state=123)
    # diagnoses, the detector's residuals and its alarm, in one call
    out = isolator.diagnose(df[SIGNALS])
diagnosis, resid, alarm = out.diagnosis, out.residuals, out.alarm
pid = np.array(["f18" in d.split("|") for d in diagnosis])
L = np.array([len(d.split("|")) for d in diagnosis])
ind = isolation_indices(
    alarm,
    pid,
    df["fault_strength"],
    df.index,
    n_indicated=L,
    t_on=scenario.t_on,
    t_hor=scenario.t_hor,
)
print(
    f"f18 big: declared at t_hor {diagnosis[-1]!r}, isolated={ind.isolated}, "
    f"t_it={ind.t_it:.0f} s, r_ti={ind.r_ti:.3f}, dacc={ind.dacc:.2f}"
)

# %%
# Residuals, alarm and declared diagnosis over time.
t = df.index.to_numpy()
fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
for j, name in enumerate(detector.get_feature_names_out()):
    axes[0].plot(t, resid[:, j], lw=0.8, label=name)
axes[0].axvspan(scenario.t_from, scenario.t_hor, color="orange", alpha=0.15)
axes[0].legend(loc="upper left")
axes[0].set_ylabel("residual")
axes[1].fill_between(t, alarm, step="post", color="red", alpha=0.6)
axes[1].set_ylabel("alarm")
names = sorted(set(diagnosis), key=lambda d: (d != "OK", d))
axes[2].step(t, [names.index(d) for d in diagnosis], where="post")
axes[2].set_yticks(range(len(names)), names)
axes[2].set_ylabel("diagnosis")
axes[2].set_xlabel("time (s)")
axes[0].set_title("Fault f18 (big) from t = 900 s: detection and isolation")
fig.tight_layout()
path = OUT / "fault_isolation_f18.png"
fig.savefig(path, dpi=100)
plt.close(fig)
print(f"figure: {path}")
