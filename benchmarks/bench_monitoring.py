"""Monitoring: batch throughput, per-call cost, compiled trees, plant defaults.

Prints markdown tables (``benchmarks/results/monitoring.md``):

1. (default) ``monitor`` / ``predict`` of ``benchmark_detector()`` fitted on
   ``identification_data()`` over a 36 000- and a 3 600-sample fault-free
   record (samples/s), the cost of one call on 1 / 100 / 1 000 rows, and
   ``HistGradientBoostingRegressor.predict`` of each adaptive band against
   the compiled trees (``gmdh_sklearn.utils.compile_trees``: the walk and the
   QuickScorer, one and two threads) on 1 / 100 / 36 000 rows of the band's
   features (``--trees`` alone; ``--cache FILE`` keeps the fitted detector).
2. ``--band``: a small detector (``FaultDetector(DynamicGMDHRegressor(n_d=2,
   max_layers=2), band="adaptive")`` fitted on one fault-free hour): the
   cost of one-row ``ResidualEvaluator.update`` and of ``monitor`` on 36 000
   rows, where the adaptive band's evaluation weighs most.
3. ``--profile``: a cProfile breakdown of ``monitor`` on 36 000 rows.
   ``--online``: the online monitor (``FaultDetector.stream()``) of the same
   detector: its equality with ``monitor`` for blocks of 1, 7, 100 rows and
   the whole record, the cost of a one-row ``update`` and the throughput of
   blocks (also part of the default run).
4. ``--defaults``: the settings of ``gmdh-monitor fit`` measured on the
   plant-like simulator data (sensor noise of the real actuator, mixed DGen
   and random-step excitation): false alarms on held-out fault-free records
   and detection of a sensor bias.

``--quick`` uses small data and a small network (for trying the script).

Usage::

    nice -n 10 python benchmarks/bench_monitoring.py [--quick] [--cache FILE]
        [--profile | --trees | --band | --online | --defaults [--only TEXT ...]
         | --small-data]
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


ONE = ({},)  # the first of PLANT_CANDIDATES alone
DEFAULT_GRID = [
    ("instant, one network",
     {"statistic": "instant", "band": "constant", "threshold_scale": 1.0}, ONE),
    ("one network, thresholds x1", {"band": "constant", "threshold_scale": 1.0},
     ONE),
    ("one network, thresholds x1.5", {"band": "constant"}, ONE),
    ("two candidates, thresholds x1.5", {"band": "constant"}, None),
    ("two candidates, adaptive band (chosen)", {}, None),
    ("two candidates, block_max 600 at 0.02",
     {"band": "constant", "calibration": "block_max", "false_alarm_rate": 0.02},
     None),
    ("two candidates, adaptive, block_max 600 at 0.02, hold 100, x1 "
     "(gmdh-damadics --plant-noise before the adaptive centre)",
     {"band": "adaptive", "calibration": "block_max", "false_alarm_rate": 0.02,
      "alarm_hold": 100, "threshold_scale": 1.0}, None),
    ("two candidates, adaptive band and centre, max(CUSUM 0.1, GLR 600, "
     "variance CUSUM 0.5), x1.5 (the evaluation of BenchmarkConfig.plant_like())",
     {"center": "adaptive", "statistic": "plant_like"}, None),
    ("the same, x1",
     {"center": "adaptive", "statistic": "plant_like", "threshold_scale": 1.0},
     None),
]


def _setting(params):
    """The grid's parameters with ``statistic="plant_like"`` made into the
    plant-like run's statistic (a fresh object per detector)."""
    from gmdh_sklearn import FaultDetector
    from gmdh_sklearn.evaluation import CUSUM, GLR, Maximum, VarianceCUSUM

    if params.get("statistic") != "plant_like":
        return params
    # PLANT_DETECTOR's drift is the string "cusum"'s: back to the default
    return {**params, "drift": FaultDetector().drift, "statistic": Maximum(
        [CUSUM(allowance=0.1), GLR(window=600), VarianceCUSUM(allowance=0.5)])}


#: Sensor biases tried, in units of the sensor noise sigma of PLANT_NOISE.
BIASES = (0.5, 1.0, 2.0)


def _defaults(quick, only=None):
    """Each setting (those whose name holds one of ``only``, default all):
    fit on identification records, watch held-out ones."""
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
        f"`plant_detector(outputs, **setting)` (`PLANT_DETECTOR`: cusum, drift "
        f"0.25, adaptive band, quantile calibration at 0.001 per sample, "
        f"thresholds x1.5, unless the setting says otherwise) fitted on "
        f"{n_id} fault-free records of {dur} s (DGen and random-step "
        f"excitation alternating, "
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
    for name, params, candidates in DEFAULT_GRID:
        if only and not any(o in name for o in only):
            continue
        det = plant_detector(OUTPUTS, network=net, **_setting(params),
                             **({} if candidates is None else
                                {"candidates": candidates}))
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


def _small_data(quick):
    """Little history (two DGen records of 20 min): thresholds x1 and x1.5."""
    from gmdh_sklearn.damadics import PLANT_NOISE, fault_free_records
    from gmdh_sklearn.monitor_cli import plant_detector

    n_id, n_test, dur, onset = 2, 6, 1200, 600
    recs = [
        r[SIGNALS].reset_index(drop=True)
        for r in fault_free_records(dur, list(range(11, 11 + n_id + n_test)),
                                    excitation="dgen", noise=dict(PLANT_NOISE))
    ]
    X = pd.concat(recs[:n_id], ignore_index=True)
    groups = np.repeat(np.arange(n_id), dur)
    print(f"### Little history: thresholds x1 or x1.5\n\n`plant_detector(outputs, "
          f"cv=3, threshold_scale=s)` fitted on {n_id} DGen records of {dur} s "
          f"(plant noise), watching {n_test} others; bias +1 sigma on F from "
          f"t = {onset} s. Load at the start: {_load()}.\n")
    print("| thresholds | false-alarm samples per record | records with a false "
          "alarm | F bias detected (median delay, s) |")
    print("|---|---|---:|---:|")
    for scale in (1.0, 1.5):
        det = plant_detector(OUTPUTS, cv=3, threshold_scale=scale)
        det.fit(X, groups=groups)
        fa = [float((det.predict(r) == -1).mean()) for r in recs[n_id:]]
        delays = []
        for r in recs[n_id:]:
            biased = r.copy()
            biased.loc[onset:, "F"] += PLANT_NOISE["F"]
            which = det.monitor(biased).residual_alarms[onset:, 0]
            if which.any():
                delays.append(int(np.argmax(which)))
        med = f" ({np.median(delays):.0f})" if delays else ""
        print(f"| x{scale:g} | {', '.join(f'{v:.4f}' for v in fa)} | "
              f"{sum(v > 0 for v in fa)}/{n_test} | "
              f"{len(delays)}/{n_test}{med} |", flush=True)
    print()


# -------------------------------------------------------------- throughput
def _fitted_benchmark_detector(cache):
    """``benchmark_detector()`` fitted on ``identification_data()`` (cached)."""
    import joblib

    from gmdh_sklearn.damadics import benchmark_detector, identification_data

    if cache and os.path.exists(cache):
        return joblib.load(cache), None
    X, groups = identification_data()
    det = benchmark_detector()
    t0 = time.perf_counter()
    det.fit(X, groups=groups)
    fit_s = time.perf_counter() - t0
    if cache:
        joblib.dump(det, cache)
    return det, fit_s


def _best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def _record(n, seed):
    from gmdh_sklearn.damadics import fault_free_record

    return fault_free_record(n, random_state=seed)[SIGNALS].reset_index(drop=True)


def _throughput(det, quick):
    lengths = (3600, 36_000)
    print("### Batch throughput of the benchmark's detector\n")
    print("| record [samples] | call | best [s] | median [s] | samples/s (best) |")
    print("|---:|---|---:|---:|---:|")
    for n in lengths:
        rec = _record(n, 7)
        det.monitor(rec.iloc[:100])  # kernels loaded
        for name, fn in (("monitor", det.monitor), ("predict", det.predict)):
            best, med = _best(lambda fn=fn, rec=rec: fn(rec), 2 if quick else 5)
            print(f"| {n} | {name} | {best:.3f} | {med:.3f} | {n / best:,.0f} |")
    print("\n### Cost of one `monitor` call\n")
    print("| rows | best [ms] | median [ms] | per row [us] |")
    print("|---:|---:|---:|---:|")
    rec = _record(1000, 8)
    for n in (1, 100, 1000):
        best, med = _best(lambda n=n: det.monitor(rec.iloc[:n]), 5 if quick else 30)
        print(f"| {n} | {1e3 * best:.2f} | {1e3 * med:.2f} | {1e6 * best / n:.1f} |")
    print()


def _online(det, quick):
    """``det.stream()``: equal to ``monitor``; cost per row and per block."""
    n = 1200 if quick else 3600
    rec = _record(n, 9)
    rec.loc[n // 2 :, "F"] += 0.05  # a sensor bias: alarms to compare too
    whole = det.monitor(rec)
    fields = ("residuals", "statistics", "bands", "residual_alarms", "alarms")
    print(f"### Online monitor (`FaultDetector.stream()`), {n}-sample record\n")
    print("| block [rows] | equal to `monitor` (np.array_equal, 5 fields) | "
          "time [s] | per row [us] | samples/s |")
    print("|---:|---|---:|---:|---:|")
    for block in (1, 7, 100, 1000, n):
        # the kernels of this block size loaded (compiled on a cold cache) first
        warm = det.stream()
        for a in range(0, min(n, 3 * block), block):
            warm.update(rec.iloc[a : a + block].to_numpy())
        online = det.stream()
        t0 = time.perf_counter()
        parts = [online.update(rec.iloc[a : a + block].to_numpy())
                 for a in range(0, n, block)]
        dt = time.perf_counter() - t0
        equal = all(np.array_equal(np.concatenate([p[f] for p in parts]), whole[f])
                    for f in fields)
        print(f"| {block} | {equal} | {dt:.3f} | {1e6 * dt / n:.0f} | "
              f"{n / dt:,.0f} |")
    online = det.stream()
    rows = rec.to_numpy()
    calls = []
    for k in range(min(n, 2000)):
        t0 = time.perf_counter()
        online.update(rows[k : k + 1])
        calls.append(time.perf_counter() - t0)
    calls = 1e6 * np.array(calls)
    print(f"\nOne-row `update` over {len(calls)} rows: median {np.median(calls):.0f} "
          f"us, 10th percentile {np.percentile(calls, 10):.0f} us, 90th "
          f"{np.percentile(calls, 90):.0f} us; load {_load()}.\n")


def _tree_row(name, model, compiled, Z):
    """One row of the trees' table: best times of ``Z`` through each path."""
    import dataclasses

    walk = dataclasses.replace(compiled, quick=())
    calls = (model.predict, walk.predict, compiled.predict,
             lambda Z: compiled.predict(Z, n_threads=2))
    ref = model.predict(Z)
    same = all(np.array_equal(f(Z), ref) for f in calls[1:])
    r = 7 if Z.shape[0] > 1000 else 200
    a, w, q, q2 = (_best(lambda f=f: f(Z), r)[0] for f in calls)
    print(f"| {name} | {Z.shape[0]} | {1e3 * a:.3f} | {1e3 * w:.3f} | "
          f"{1e3 * q:.3f} | {w / q:.1f} | {1e3 * q2:.3f} | {same} |")


def _trees(det, quick):
    """Every band's HGB: sklearn ``predict``, the compiled walk and the
    compiled QuickScorer (one and two threads), on the band's features."""
    from threadpoolctl import threadpool_limits

    from gmdh_sklearn.utils import compile_trees

    # each band on its own features over a fault-free record
    # (AdaptiveBand.features of the model's inputs and prediction)
    rec = _record(3600 if quick else 36_000, 9)
    resid = det.monitor(rec).residuals
    print("### The adaptive bands' trees (compiled: the walk of every tree, "
          "`CompiledTrees.quick=()`, against the QuickScorer; "
          f"load {_load()} at the start)\n")
    print("| band | rows | `HistGradientBoostingRegressor.predict` [ms] | "
          "walk [ms] | QuickScorer [ms] | walk / QuickScorer | QuickScorer, "
          "`n_threads=2` [ms] | same bits as `predict` |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for j, (name, inputs) in enumerate(det.outputs_.items()):
        band = det.band_models_[j]
        if not hasattr(band, "estimator_"):  # a constant band
            continue
        feats = band.features(rec[inputs].to_numpy(),
                              rec[name].to_numpy() - resid[:, j],
                              np.zeros(len(rec), dtype=np.intp))
        model = band.estimator_
        compiled = compile_trees(model)
        with threadpool_limits(limits=1, user_api="openmp"):
            for n in (1, 100, len(rec)):
                _tree_row(name, model, compiled, np.ascontiguousarray(feats[:n]))
    print(f"\nload {_load()} at the end.\n")


def _band_costs(quick):
    """One-row online update and batch monitor of a small adaptive-band detector."""
    from gmdh_sklearn import DynamicGMDHRegressor, FaultDetector

    det = FaultDetector(
        DynamicGMDHRegressor(n_d=2, max_layers=2, random_state=0),
        outputs=OUTPUTS, band="adaptive",
    ).fit(_record(600 if quick else 3600, 0))
    n = 3600 if quick else 36_000
    rec = _record(n, 7)
    det.monitor(rec.iloc[:100])  # kernels loaded
    best, med = _best(lambda: det.monitor(rec), 2 if quick else 5)
    whole = det.monitor(rec.iloc[:2000])
    X = rec.iloc[:2000].to_numpy()
    ev = det.evaluator()
    ev.update(X[:1], whole.residuals[:1])
    times, bands = [], [whole.bands[:1]]
    for i in range(1, 2000):
        t0 = time.perf_counter()
        out = ev.update(X[i:i + 1], whole.residuals[i:i + 1])
        times.append(time.perf_counter() - t0)
        bands.append(out.bands)
    same = np.array_equal(np.vstack(bands), whole.bands)
    print(f"### The adaptive band in a small detector ({len(OUTPUTS)} residuals)\n")
    print("| call | best | median | online bands equal to monitor's |")
    print("|---|---:|---:|---|")
    print(f"| `ResidualEvaluator.update`, 1 row [us] | {1e6 * min(times):.0f} | "
          f"{1e6 * float(np.median(times)):.0f} | {same} |")
    print(f"| `monitor`, {n} rows [s] | {best:.3f} | {med:.3f} | |")
    print()


def _profile(det):
    """Where ``monitor`` spends its time on 36 000 rows (cProfile)."""
    import cProfile
    import pstats

    rec = _record(36_000, 7)
    det.monitor(rec.iloc[:100])
    prof = cProfile.Profile()
    prof.enable()
    det.monitor(rec)
    prof.disable()
    stats = pstats.Stats(prof)
    total = sum(v[2] for v in stats.stats.values())  # tottime
    rows = sorted(stats.stats.items(), key=lambda kv: kv[1][3], reverse=True)
    print(f"### cProfile of `monitor` on 36 000 rows ({total:.3f} s of own time)\n")
    print("| function | calls | cumulative [s] | share | own [s] |")
    print("|---|---:|---:|---:|---:|")
    shown = 0
    for (file, line, func), (_, ncalls, tt, ct, _) in rows:
        if shown >= 18:
            break
        where = f"{os.path.basename(file)}:{line} {func}"
        if "cProfile" in file or func.startswith("<"):
            continue
        print(f"| `{where}` | {ncalls} | {ct:.3f} | {ct / total:.0%} | {tt:.3f} |")
        shown += 1
    print()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--defaults", action="store_true")
    parser.add_argument("--small-data", action="store_true",
                        help="only the little-history part of --defaults")
    parser.add_argument("--trees", action="store_true",
                        help="only the band's trees (predict against compiled)")
    parser.add_argument("--band", action="store_true",
                        help="only the band's cost in a small detector")
    parser.add_argument("--online", action="store_true",
                        help="only the online monitor of the benchmark's detector")
    parser.add_argument("--cache", help="joblib file of the fitted detector (reused)")
    parser.add_argument("--only", nargs="+", metavar="TEXT",
                        help="with --defaults: only the settings whose name "
                        "holds one of these texts")
    args = parser.parse_args(argv)
    print(f"command: `python benchmarks/bench_monitoring.py"
          f"{' ' + ' '.join(argv) if argv else ''}`; machine: {os.cpu_count()} "
          f"cores, load average {_load()} at the start\n")
    if args.defaults:
        _defaults(args.quick, args.only)
        if not args.only:
            _small_data(args.quick)
        return
    if args.small_data:
        _small_data(args.quick)
        return
    if args.band:
        _band_costs(args.quick)
        return
    det, fit_s = _fitted_benchmark_detector(args.cache)
    if fit_s is not None:
        print(f"`benchmark_detector().fit(*identification_data())`: {fit_s:.0f} s\n")
    if args.profile:
        _profile(det)
        return
    if args.online:
        _online(det, args.quick)
        return
    if not args.trees:
        _throughput(det, args.quick)
        _online(det, args.quick)
    _trees(det, args.quick)


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
