"""From a CSV of plant data to alarms, with ``gmdh-monitor`` and in Python.

A process engineer's situation: a CSV export of a plant's historian (a time
column, signals, a gap where the logger stopped, a few empty cells), an
hour or two of fault-free operation to learn from, and a new record to
screen. Here the "plant" is the package's DAMADICS valve actuator with the
sensor noise measured on the real one (``PLANT_NOISE``) and a mix of sine
and random set-point excitation; the new record has a sensor bias on the
flow ``F`` from t = 900 s.

1. ``gmdh-monitor fit`` identifies one dynamic GMDH model per residual
   (``F`` from ``X, P1, P2, T1`` and ``X`` from ``CV, P1, P2, T1``),
   calibrates the thresholds out of fold and writes the detector and a
   report; ``gmdh-monitor run`` screens the new record into ``alarms.csv``.
2. The same in Python: cut the record into segments, fit
   ``plant_detector``, ``monitor`` the new record; the alarms are the
   command's.
3. Online, as the plant runs: ``detector.stream()`` takes the new record
   one row at a time (and ``gmdh-monitor run --follow`` a growing CSV);
   its alarms are ``monitor``'s.

Files go to ``$GMDH_EXAMPLES_OUT`` (or a temporary folder);
``GMDH_EXAMPLES_FAST=1`` uses less data and smaller networks.
"""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from gmdh_sklearn.damadics import PLANT_NOISE, fault_free_records
from gmdh_sklearn.monitor_cli import plant_detector

FAST = os.environ.get("GMDH_EXAMPLES_FAST") == "1"
OUT = Path(os.environ.get("GMDH_EXAMPLES_OUT") or tempfile.mkdtemp())
SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]
n_records, duration = (3, 1200) if FAST else (6, 2400)

# %%
# The plant's CSV exports: fault-free records one after another with a
# 10-minute logger gap between them and a few empty flow cells; then a new
# record with the flow sensor reading 0.05 (one noise sigma) too high from
# t = 900 s.
records = fault_free_records(
    duration, list(range(40, 41 + n_records)),
    # history: sine and random set-point steps alternating; the new record
    # runs on the sines (random-step records are harder for the models: see
    # benchmarks/results/monitoring.md)
    excitation=["dgen" if i % 2 == 0 else "random" for i in range(n_records)]
    + ["dgen"],
    noise=dict(PLANT_NOISE),
)
parts, t0 = [], 0
for rec in records:
    part = rec[SIGNALS].reset_index(drop=True)
    part.insert(0, "time", t0 + np.arange(len(part), dtype=float))
    parts.append(part)
    t0 += len(part) + 600
history = pd.concat(parts[:-1], ignore_index=True)
history.loc[400:404, "F"] = np.nan
history.to_csv(OUT / "plant_history.csv", index=False)
new = parts[-1].copy()
onset = new["time"].iloc[0] + 900
new.loc[new["time"] >= onset, "F"] += PLANT_NOISE["F"]
new.to_csv(OUT / "plant_new.csv", index=False)

# %%
# 1. The command line (``gmdh-monitor`` once installed; here through
# ``python -m`` so that it runs this copy of the package).
command = [sys.executable, "-m", "gmdh_sklearn.monitor_cli"]
small = ["--max-layers", "2", "--one-network"] if FAST else []
specs = ["--residual", "F=X,P1,P2,T1", "--residual", "X=CV,P1,P2,T1"]
subprocess.run(
    [*command, "fit", str(OUT / "plant_history.csv"), *specs, *small,
     "--out", str(OUT / "monitor")],
    check=True,
)
print((OUT / "monitor" / "report.md").read_text()[:1500])
subprocess.run(
    [*command, "run", str(OUT / "monitor" / "detector.joblib"),
     str(OUT / "plant_new.csv"), "--out", str(OUT / "monitor")],
    check=True,
)
alarms = pd.read_csv(OUT / "monitor" / "alarms.csv")
before = alarms["time"] < onset
print(f"command: alarms on {alarms.loc[before, 'alarm'].mean():.1%} of the rows "
      f"before the bias, {alarms.loc[~before, 'alarm'].mean():.1%} after it")

# %%
# 2. The same in Python. The command cuts the record where the time step
# exceeds 3 x the median step and at rows with a missing value; each piece
# is one group (the models and statistics restart there).
data = pd.read_csv(OUT / "plant_history.csv")
complete = data[SIGNALS].notna().all(axis=1)
step = data["time"].diff()
cut = (step > 3 * step.median()) | ~complete.shift(fill_value=True)
groups = cut.cumsum()[complete].to_numpy()
outputs = {"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]}
fast = {"network": {"max_layers": 2}, "candidates": [{}]} if FAST else {}
detector = plant_detector(outputs, **fast)
detector.fit(data.loc[complete, SIGNALS].reset_index(drop=True), groups=groups)
result = detector.monitor(pd.read_csv(OUT / "plant_new.csv")[SIGNALS])
print("thresholds (residual scales):",
      dict(zip(detector.outputs_, detector.statistic_thresholds_.round(1),
               strict=True)))
print("Python API: alarms before / after the bias:",
      f"{result.alarms[before.to_numpy()].mean():.1%} /",
      f"{result.alarms[~before.to_numpy()].mean():.1%}")
assert np.array_equal(result.alarms, alarms["alarm"].to_numpy() == 1)
assert not result.alarms[before.to_numpy()].any()
assert result.alarms[~before.to_numpy()].any()

# %%
# 3. Online: one row at a time, as a plant's samples arrive; the monitor's
# state (networks, CUSUM sums, band features) is carried between rows.
online = detector.stream()
rows = pd.read_csv(OUT / "plant_new.csv")[SIGNALS]
first = next(k for k in range(len(rows))
             if online.update(rows.iloc[k]).alarms[0])
print(f"online: first alarm {rows.index[first] - int(before.sum())} s after the "
      "bias onset")
assert first == np.argmax(result.alarms)
print(f"figures: {OUT / 'monitor' / 'fit.png'}, {OUT / 'monitor' / 'run.png'}")
