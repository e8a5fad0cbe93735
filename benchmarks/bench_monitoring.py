"""Monitoring: batch throughput, per-call cost, compiled trees, plant defaults.

Prints markdown tables (``benchmarks/results/monitoring.md``):

1. (default) ``monitor`` / ``predict`` of ``benchmark_detector()`` fitted on
   ``identification_data()`` over a 36 000- and a 3 600-sample fault-free
   record (samples/s), the cost of one call on 1 / 100 / 1 000 rows, and
   ``HistGradientBoostingRegressor.predict`` against the compiled tree
   evaluator ``gmdh_sklearn.tree_eval.predict_trees`` on 1 / 100 / 36 000 rows
   of an adaptive band's features.
2. ``--profile``: a cProfile breakdown of ``monitor`` on 36 000 rows.
3. ``--defaults``: the settings of ``gmdh-monitor fit`` measured on the
   plant-like simulator data (sensor noise of the real actuator, mixed DGen
   and random-step excitation): false alarms on held-out fault-free records
   and detection of a sensor bias.

``--quick`` uses small data and a small network (for trying the script).

Usage::

    nice -n 10 python benchmarks/bench_monitoring.py [--quick] [--profile]
        [--defaults]
"""

import argparse
import os
import time

import numpy as np
import pandas as pd

SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]
OUTPUTS = {"F": ["X", "P1", "P2", "T1"], "X": ["CV", "P1", "P2", "T1"]}


def _load():
    return ", ".join(f"{v:.1f}" for v in os.getloadavg())


# ---------------------------------------------------------------- defaults
def _plant_records(n, duration, seed0):
    from gmdh_sklearn.damadics import PLANT_NOISE, fault_free_records

    kinds = ["dgen" if i % 2 == 0 else "random" for i in range(n)]
    frames = fault_free_records(
        duration, list(range(seed0, seed0 + n)), excitation=kinds,
        noise=dict(PLANT_NOISE),
    )
    return [f[SIGNALS].reset_index(drop=True) for f in frames]


DEFAULT_GRID = [
    ("instant, constant band", {"statistic": "instant"}),
    ("cusum 0.5, constant band", {"drift": 0.5}),
    ("cusum 0.25, constant band", {"band": "constant"}),
    ("cusum 0.25, adaptive band", {"band": "adaptive"}),
    ("cusum 0.25, constant band, block_max 600 at 0.02",
     {"band": "constant", "calibration": "block_max", "false_alarm_rate": 0.02}),
    ("cusum 0.25, adaptive band, block_max 600 at 0.02, hold 100 "
     "(gmdh-damadics --plant-noise)",
     {"band": "adaptive", "calibration": "block_max", "false_alarm_rate": 0.02,
      "alarm_hold": 100}),
]
#: Sensor biases tried, in units of the sensor noise sigma of PLANT_NOISE.
BIASES = (0.5, 1.0, 2.0)


def _defaults(quick):
    """Each setting: fit on identification records, watch held-out ones."""
    from gmdh_sklearn.damadics import PLANT_NOISE
    from gmdh_sklearn.monitor_cli import PLANT_DETECTOR, plant_detector

    n_id, n_test, dur, t_bias = (3, 3, 1500, 700) if quick else (6, 8, 2400, 900)
    train = _plant_records(n_id, dur, 100)
    test = _plant_records(n_test, dur, 500)
    X = pd.concat(train, ignore_index=True)
    groups = np.repeat(np.arange(n_id), dur)
    washout = PLANT_DETECTOR["washout"]
    net = {"max_layers": 2} if quick else {}
    print(
        f"### Plant-data defaults of `gmdh-monitor fit`\n\n"
        f"`plant_detector(outputs, **setting)` fitted on {n_id} fault-free "
        f"records of {dur} s (DGen and random-step excitation alternating, "
        f"`noise=PLANT_NOISE`), watching {n_test} other records. False alarms: "
        f"share of the held-out samples after the {washout}-s washout that "
        f"alarm, and share of 600-s windows with an alarm. Bias: b x the sensor "
        f"noise sigma (F {PLANT_NOISE['F']}, X {PLANT_NOISE['X']}) added to that "
        f"output from t = {t_bias} s; cell = runs in which that residual alarms "
        f"after the onset (median delay, s). Thresholds in residual scales. "
        f"Load at the start: {_load()}.\n"
    )
    head = [f"{o} +{b:g} sigma" for o in ("F", "X") for b in BIASES]
    print("| setting | fit [s] | threshold F, X | false-alarm samples | windows "
          "alarmed | " + " | ".join(head) + " |")
    print("|---|" + "---:|" * (4 + len(head)))
    for name, params in DEFAULT_GRID:
        det = plant_detector(OUTPUTS, network=net, **params)
        t0 = time.perf_counter()
        try:
            det.fit(X, groups=groups)
        except ValueError as exc:
            print(f"| {name} | fit failed: {str(exc)[:80]} |" + " |" * (3 + len(head)))
            continue
        fit_s = time.perf_counter() - t0
        fa, win = [], []
        for rec in test:
            alarm = det.predict(rec) == -1
            fa.append(alarm[washout:].mean())
            w = alarm[: len(alarm) // 600 * 600].reshape(-1, 600).any(axis=1)
            win.extend(w.tolist())
        cells = []
        names = list(det.outputs_)
        for out in ("F", "X"):
            j = names.index(out)
            for b in BIASES:
                delays = []
                for rec in test:
                    biased = rec.copy()
                    biased.loc[t_bias:, out] += b * PLANT_NOISE[out]
                    which = det.monitor(biased).residual_alarms[t_bias:, j]
                    if which.any():
                        delays.append(int(np.argmax(which)))
                med = f" ({np.median(delays):.0f})" if delays else ""
                cells.append(f"{len(delays)}/{len(test)}{med}")
        thr = ", ".join(f"{v:.3g}" for v in det.statistic_thresholds_)
        print(f"| {name} | {fit_s:.1f} | {thr} | {np.mean(fa):.4f} | "
              f"{np.mean(win):.3f} | " + " | ".join(cells) + " |", flush=True)
    print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--defaults", action="store_true")
    args = parser.parse_args(argv)
    if args.defaults:
        _defaults(args.quick)


if __name__ == "__main__":
    main()
