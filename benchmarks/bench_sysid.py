"""DynamicGMDHRegressor on the field's measured benchmarks: Silverbox and WH.

Run from the repository root::

    python benchmarks/bench_sysid.py > benchmarks/results/sysid.md

Reads ``silverbox_SNLS80mV.csv.gz`` and ``wiener_hammerstein_2009.csv.gz``
from ``../shared/sysid/`` (or the directory in ``$GMDH_SYSID_DATA``) and
prints a markdown table; a record whose file is absent is skipped.

Protocol (the benchmarks' rules, see the data's README): fit on the official
estimation rows only (the estimator's own ``validation_fraction`` takes the
selection part out of them), simulate the test rows in free run from their
inputs alone, and report the RMS error of ``y[50:]`` in mV (the first 50
test samples are washout). Every model is fitted in the same run:

* ``DynamicGMDHRegressor()`` with its defaults, and with ``input_lags=6``
  (delayed copies of the one input as layer-1 candidates, so the network
  has pairs to combine);
* ``DynamicGMDHRegressor(**SETTING)``, the one documented setting for both
  records (``SETTING`` below, printed with the table);
* a peer: scikit-learn's ``MLPRegressor`` as a NARX (series-parallel
  training on ``[y(k-1..k-NA), u(k..k-NA)]``, standardised, then simulated
  recursively). (SysIdentPy is not a dependency and is not run.)

The published numbers (Champneys et al. 2024, arXiv:2405.10779) are beside.
``--quick`` fits on the first 20 000 estimation rows only (a smoke run).
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from sklearn.neural_network import MLPRegressor

from gmdh_sklearn import DynamicGMDHRegressor

DATA = Path(
    os.environ.get(
        "GMDH_SYSID_DATA", Path(__file__).resolve().parents[2] / "shared" / "sysid"
    )
)
WASHOUT = 50
#: the one documented setting for both records (see the estimator's docstring)
SETTING = {
    "neuron": "narx_linear", "n_d": "auto", "degree": 3, "headroom": 0.25,
    "max_layers": 1, "alpha": 1e-6,
}
NA = 4  # MLP NARX lags

PUBLISHED = {  # method: (multisine, arrow, arrow no extrapolation, WH), mV
    "LTI ARX": (6.95, 14.2, 6.59, 43.4),
    "MLP NARX": (2.80, 5.18, 2.40, 310),
    "polynomial NARX": (0.640, 2.25, 0.571, 27.3),
    "LSTM": (1.50, 2.68, 0.960, 4.45),
    "SUBNET": (0.36, 1.4, 0.32, 0.241),
}
COLUMNS = ("Silverbox multisine", "arrow", "arrow, no extrapolation", "WH")


def records():
    """``(name, u_est, y_est, {test: (u, y)})`` of each record present."""
    sb = DATA / "silverbox_SNLS80mV.csv.gz"
    if sb.exists():
        d = pd.read_csv(sb)
        u, y = d["u_V"].to_numpy(), d["y_V"].to_numpy()
        yield "Silverbox", u[40650:105712], y[40650:105712], {
            "Silverbox multisine": (u[105712:127400], y[105712:127400]),
            "arrow": (u[100:40575], y[100:40575]),
            "arrow, no extrapolation": (u[100:32100], y[100:32100]),
        }
    wh = DATA / "wiener_hammerstein_2009.csv.gz"
    if wh.exists():
        d = pd.read_csv(wh)
        u, y = d["u_V"].to_numpy(), d["y_V"].to_numpy()
        yield "WH", u[5200:105200], y[5200:105200], {
            "WH": (u[105200:184000], y[105200:184000])
        }


def rms_mv(y, yhat):
    e = np.asarray(y)[WASHOUT:] - np.asarray(yhat)[WASHOUT:]
    return float(np.sqrt(np.mean(e**2)) * 1e3) if np.all(np.isfinite(e)) else np.inf


class MLPNARX:
    """MLP fed with lagged outputs and inputs, simulated recursively."""

    def __init__(self, na=NA, seed=0):
        self.na = na
        self.mlp = MLPRegressor(
            hidden_layer_sizes=(32,), early_stopping=True, max_iter=200,
            random_state=seed,
        )

    def _lags(self, u, y):
        na = self.na
        rows = np.arange(na, len(u))
        cols = [y[rows - j] for j in range(1, na + 1)]
        cols += [u[rows - j] for j in range(na + 1)]
        return np.column_stack(cols), y[rows]

    def fit(self, u, y):
        self.su = (u.mean(), u.std())
        self.sy = (y.mean(), y.std())
        R, t = self._lags((u - self.su[0]) / self.su[1], (y - self.sy[0]) / self.sy[1])
        self.mlp.fit(R, t)
        return self

    def predict(self, u):
        us = (u - self.su[0]) / self.su[1]
        W, b = self.mlp.coefs_, self.mlp.intercepts_
        na, n = self.na, len(u)
        ys = np.zeros(n + na)
        up = np.concatenate([np.full(na, us[0]), us])
        for k in range(n):
            x = np.concatenate([ys[k : k + na][::-1], up[k : k + na + 1][::-1]])
            h = np.maximum(x @ W[0] + b[0], 0.0)
            ys[k + na] = np.clip((h @ W[1] + b[1])[0], -10, 10)
        return ys[na:] * self.sy[1] + self.sy[0]


def run(quick=False):
    rows = {}  # model -> {column: rms}, fit seconds per record
    times, notes = {}, {}
    for name, u, y, tests in records():
        if quick:
            u, y = u[:20000], y[:20000]
        models = {
            "`DynamicGMDHRegressor()` (defaults)": DynamicGMDHRegressor(),
            # the defaults with delayed inputs to choose among in layer 1
            "`DynamicGMDHRegressor(input_lags=6)`": DynamicGMDHRegressor(input_lags=6),
            "`DynamicGMDHRegressor(" + ", ".join(
                f"{k}={v!r}" for k, v in SETTING.items()
            ) + ")`": DynamicGMDHRegressor(**SETTING),
            "MLP NARX (sklearn, 32 ReLU, lags 4)": MLPNARX(),
        }
        for label, model in models.items():
            t0 = time.perf_counter()
            if isinstance(model, MLPNARX):
                model.fit(u, y)
            else:
                model.fit(u[:, None], y)
            times.setdefault(label, {})[name] = time.perf_counter() - t0
            if not isinstance(model, MLPNARX):
                notes.setdefault(label, []).append(
                    f"{name}: n_d={model.n_d_}, {model.n_layers_} layer(s)"
                )
            for col, (ut, yt) in tests.items():
                yhat = model.predict(ut) if isinstance(model, MLPNARX) else \
                    model.predict(ut[:, None])
                rows.setdefault(label, {})[col] = rms_mv(yt, yhat)
            print(f"{name} {label}: {rows[label]} {times[label]}", file=sys.stderr)
    return rows, times, notes


def table(rows, times, notes):
    out = [
        "| model | " + " | ".join(COLUMNS)
        + " | fit Silverbox [s] | fit WH [s] | structure |",
        "| --- |" + " ---: |" * (len(COLUMNS) + 2) + " --- |",
    ]
    for label, r in rows.items():
        cells = [f"{r[c]:.2f}" if c in r else "—" for c in COLUMNS]
        t = times[label]
        cells += [f"{t[k]:.1f}" if k in t else "—" for k in ("Silverbox", "WH")]
        cells.append("; ".join(notes.get(label, [])))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    for label, vals in PUBLISHED.items():
        cells = [f"{v:g}" for v in vals]
        out.append(f"| published: {label} | " + " | ".join(cells) + " | | | |")
    return "\n".join(out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    load = os.getloadavg()
    rows, times, notes = run(args.quick)
    if not rows:
        print(f"no benchmark data under {DATA}: skipped")
        return
    print("## System-identification benchmarks (free-run test RMS, mV)\n")
    print(
        "command: `python benchmarks/bench_sysid.py > benchmarks/results/sysid.md`; "
        f"machine: 2 cores (shared: load average {load[0]:.1f}, {load[1]:.1f}, "
        f"{load[2]:.1f} at the start); RMS of the free-run simulation error on "
        f"the official test rows, y[{WASHOUT}:], mV; fit on the official "
        "estimation rows.\n"
    )
    print(table(rows, times, notes))


if __name__ == "__main__":
    main()
