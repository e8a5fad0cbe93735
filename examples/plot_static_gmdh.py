"""A static GMDH network grows its own structure.

Friedman's benchmark function ``10 sin(pi x1 x2) + 20 (x3 - 1/2)^2 + 10 x4 +
5 x5`` hides five informative inputs among ten. A ``GMDHRegressor`` is given
all ten and nothing else: layer by layer it builds candidate neurons of two
(here three) inputs, keeps those that predict a held-out selection part
best, and stops when another layer no longer helps. ``summary()`` shows the
pruned network that remains: which inputs each neuron reads, and that the
five noise inputs were left out. The figure plots predicted against true
values on fresh test data and the best selection criterion per layer (the
growth stops where the curve flattens out, seed eqs. 5-6).

Figures go to ``$GMDH_EXAMPLES_OUT`` if set, else a temporary directory.
"""

import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from sklearn.datasets import make_friedman1

from gmdh_sklearn import GMDHRegressor

FAST = os.environ.get("GMDH_EXAMPLES_FAST") == "1"

X, y = make_friedman1(n_samples=2000, n_features=10, noise=1.0, random_state=0)
X = pd.DataFrame(X, columns=[f"x{i + 1}" for i in range(10)])
X_train, y_train, X_test, y_test = X[:1500], y[:1500], X[1500:], y[1500:]

# p=3 neurons re-reading the original inputs in every layer: the setting
# that reaches R^2 >= 0.90 here (benchmarks/results/static.md).
reg = GMDHRegressor(p=3, n_select=8, max_layers=6, alpha=1e-4, random_state=0)
t0 = time.perf_counter()
reg.fit(X_train, y_train)
fit_time = time.perf_counter() - t0
r2 = reg.score(X_test, y_test)
print(f"fit in {fit_time:.3f} s, {reg.n_layers_} layers, test R^2 = {r2:.3f}")

with pd.option_context("display.width", 120, "display.max_colwidth", 40):
    print(reg.summary()[["layer", "neuron", "inputs", "criterion", "n_params"]])

used = {
    name
    for inputs in reg.summary()["inputs"]
    for name in inputs.split(", ")
    if name.startswith("x")
}
print("inputs the network reads:", sorted(used, key=lambda s: int(s[1:])))

import matplotlib

if FAST:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
pred = reg.predict(X_test)
ax1.scatter(y_test, pred, s=6, alpha=0.6)
lims = [min(y_test.min(), pred.min()), max(y_test.max(), pred.max())]
ax1.plot(lims, lims, "k--", lw=1)
ax1.set(xlabel="true y", ylabel="predicted y", title=f"test data, R² = {r2:.3f}")
layers = np.arange(1, len(reg.layer_criteria_) + 1)
ax2.plot(layers, reg.layer_criteria_, "o-")
ax2.axvline(reg.n_layers_, color="grey", ls=":", label="output layer")
ax2.set(xlabel="layer", ylabel="best regularity criterion (SSE, scaled)",
        title="growth of the network", yscale="log")
ax2.legend()
fig.tight_layout()

out_dir = Path(os.environ.get("GMDH_EXAMPLES_OUT") or tempfile.mkdtemp())
out_dir.mkdir(parents=True, exist_ok=True)
fig.savefig(out_dir / "plot_static_gmdh.png", dpi=100)
print("figure written to", out_dir / "plot_static_gmdh.png")
if not FAST:
    plt.show()
