"""Choosing the filter order n_d by time-series cross-validation.

The seed paper tried IIR filter orders ``n_d = 1 .. 5`` and found ``n_d = 2``
best for the DAMADICS actuator. This example does the same selection the
scikit-learn way: ``GridSearchCV`` over ``n_d`` (and the selection size
``n_select``) of a ``DynamicGMDHRegressor`` inside a ``Pipeline``, with
``TimeSeriesSplit`` so that every validation fold lies *after* its training
data, and every fold is scored on the free-run simulation (R² after the
washout). The static network (``n_d = 0``) cannot follow the plant's
dynamics; the score jumps at ``n_d = 1`` and levels off around the plant's
own order, 2, where extra filter order only adds parameters.

Figures go to ``$GMDH_EXAMPLES_OUT`` if set, else a temporary directory.
"""

import os
import tempfile
from pathlib import Path

import numpy as np
from scipy.signal import lfilter
from sklearn.model_selection import GridSearchCV, TimeSeriesSplit
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn.utils import aprbs

FAST = os.environ.get("GMDH_EXAMPLES_FAST") == "1"
rng = np.random.default_rng(0)


# A Wiener plant of order 2 with measurement noise, driven by two of four
# measured inputs (the other two are distractors the selection must drop).
n = 3000 if FAST else 8000
U = np.column_stack([aprbs(n, rng) for _ in range(4)])
x = lfilter([0, 0.3, 0.15], [1, -1.2, 0.45], U[:, 0]) - lfilter(
    [0, 0.2, 0.1], [1, -1.2, 0.45], U[:, 1]
)
y = np.tanh(1.5 * x) + 0.02 * rng.standard_normal(n)

orders = [0, 1, 2, 3] if FAST else [0, 1, 2, 3, 4, 5]
sizes = [2, 6]
pipe = make_pipeline(StandardScaler(), DynamicGMDHRegressor(max_layers=3))
grid = GridSearchCV(
    pipe,
    {"dynamicgmdhregressor__n_d": orders, "dynamicgmdhregressor__n_select": sizes},
    cv=TimeSeriesSplit(n_splits=3),
).fit(U, y)

print("best parameters:", grid.best_params_)
print(f"best CV free-run R²: {grid.best_score_:.4f}")
model = grid.best_estimator_[-1]
rho = model.max_pole_modulus_
print(f"washout_: {model.washout_} samples, slowest |pole| {rho:.3f}")
print(model.summary()[["layer", "inputs", "a", "poles"]].to_string())

scores = grid.cv_results_["mean_test_score"].reshape(len(orders), len(sizes))
stds = grid.cv_results_["std_test_score"].reshape(len(orders), len(sizes))
for order, row in zip(orders, scores, strict=True):
    print(f"n_d={order}: " + ", ".join(f"{v:.4f}" for v in row))

import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(6, 4))
for j, size in enumerate(sizes):
    ax.errorbar(orders, scores[:, j], yerr=stds[:, j], marker="o", capsize=3,
                label=f"n_select={size}")
ax.set_xlabel("filter order n_d")
ax.set_ylabel("CV free-run R² (TimeSeriesSplit)")
ax.set_title("Choosing n_d by time-series cross-validation")
ax.set_ylim(max(0.0, np.nanmin(scores) - 0.05), 1.005)
ax.legend()
fig.tight_layout()

out_dir = Path(os.environ.get("GMDH_EXAMPLES_OUT") or tempfile.mkdtemp())
out_dir.mkdir(parents=True, exist_ok=True)
fig.savefig(out_dir / "grid_search_n_d.png", dpi=100)
print("figure written to", out_dir / "grid_search_n_d.png")
if not FAST and os.environ.get("MPLBACKEND", "").lower() != "agg":
    plt.show()
