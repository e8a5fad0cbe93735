"""Which residual evaluation should the DAMADICS benchmark detector use?

Run:  python benchmarks/bench_detector_evaluation.py [--plant-noise] [--n-jobs 2]

Fits ``benchmark_detector(config)`` on the benchmark's identification records
for every evaluation setting below (``config`` is ``BenchmarkConfig()`` or,
with ``--plant-noise``, ``BenchmarkConfig.plant_like()``: the settings of
``gmdh-damadics`` and ``gmdh-damadics --plant-noise``), and scores each on the
benchmark's 40 fault-free validation runs and 44 Step-I scenarios exactly as
``gmdh-damadics`` does. Public API only: one full fit per setting, so a run
takes a while (results and times: ``benchmarks/results/damadics_benchmark.md``).
Prints one markdown row per setting.

Fault-free columns first (what the default is chosen on): the share of the
80 fault-free 600-s windows (two per validation run, [300, 1500) s) with
any alarm, against the target ``false_alarm_rate`` per window; the
geometric mean of each residual's band over the fault-free runs (narrower
at the same achieved rate = a sharper detector). Then the scenario columns:
detected of 44, r_fd on the fault-free runs and on the scenarios' pre-fault
zones, mean t_dt over detected big faults, the missed scenarios.

A third fault-free column measures power without any DAMADICS fault: a
sensor bias of half the out-of-fold residual scale added to the measured
output of one residual from t = 900 s in each fault-free run (F, then X);
the share of the 40 runs alarmed by t = 1500 s (the textbook criterion of a
CUSUM's allowance: the delay to a shift of a given size at a given
false-alarm rate). With ``--plant-noise`` the same for a quarter of the
scale, and the mean delay (s) to a bias of two scales (the fault-free
analogue of t_dt of the big faults); the plant-like grid holds the
statistics of this revision (``"glr"``, :class:`Whitened`) with and without
the adaptive centre (``center="adaptive"``).
"""

import argparse
import time

import numpy as np

from gmdh_sklearn.damadics import (
    SIGNALS,
    BenchmarkConfig,
    benchmark_detector,
    fault_free_runs,
    identification_data,
    score_scenario,
    step1_runs,
)
from gmdh_sklearn.evaluation import CUSUM, GLR, Maximum, VarianceCUSUM, Whitened

GRID = [
    {"statistic": "instant", "band": "constant", "min_alarm_duration": 3},
    {"statistic": "instant", "band": "constant", "min_alarm_duration": 1},
    {"statistic": "ewma", "window": 40, "band": "constant", "min_alarm_duration": 1},
    {"statistic": "cusum", "drift": 0.5, "band": "constant", "min_alarm_duration": 1},
    {"statistic": "instant", "band": "adaptive", "min_alarm_duration": 3},
    {"statistic": "instant", "band": "adaptive", "min_alarm_duration": 1},
    {"statistic": "ewma", "window": 40, "band": "adaptive", "min_alarm_duration": 1},
    {"statistic": "ewma", "window": 240, "band": "adaptive", "min_alarm_duration": 1},
    {"statistic": "cusum", "drift": 0.25, "band": "adaptive", "min_alarm_duration": 1},
    {"statistic": "cusum", "drift": 0.5, "band": "adaptive", "min_alarm_duration": 1},
]
#: The plant-like grid (``--plant-noise``): the statistics over the
#: constant centre of the previous revision and the adaptive centre.
PLANT_GRID = [
    {"center": c, **stat}
    for c in ("constant", "adaptive")
    for stat in (
        {"statistic": "cusum", "drift": 0.25},
        {"statistic": "cusum", "drift": 0.15},
        {"statistic": "glr", "window": 600},
        {"statistic": Whitened(CUSUM(0.25), order=2), "drift": 0.5},
        {"statistic": Whitened(GLR(600), order=2), "drift": 0.5},
        {"statistic": Maximum([CUSUM(0.1), GLR(600)]), "drift": 0.5},
        {"statistic": Maximum([CUSUM(0.1), GLR(600), VarianceCUSUM(0.25)]),
         "drift": 0.5},
        {"statistic": Maximum([CUSUM(0.1), GLR(600), VarianceCUSUM(1.0)]),
         "drift": 0.5},
        {"statistic": Maximum([CUSUM(0.1), GLR(600), VarianceCUSUM(0.5)]),
         "drift": 0.5},
    )
]
#: Bias sizes (in residual scales) of the power columns; the last one is
#: the large bias whose mean detection delay is reported.
BIASES = {False: (0.5,), True: (0.25, 0.5, 2.0)}
#: Margin of a setting: the same, thresholds raised by these factors
#: (``threshold_scale``): do its detections hold?
MARGIN = (1.15, 1.3, 1.5)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plant-noise", action="store_true")
    p.add_argument("--n-jobs", type=int, default=2)
    p.add_argument("--quick", action="store_true",
                   help="smoke run: the --quick configuration, two settings")
    args = p.parse_args()
    cfg = BenchmarkConfig.from_options(
        plant_noise=args.plant_noise, quick=args.quick, n_jobs=args.n_jobs
    )
    X, groups = identification_data(cfg)
    ff = fault_free_runs(cfg)
    scen, frames = step1_runs(cfg)
    name = "plant-like noise, mixed" if args.plant_noise else "DABLib noise, dgen"
    print(f"Setting: {name} identification\n")
    bias_cols = ("| quarter-scale bias caught F, X | half-scale bias caught F, X "
                 "| 2-scale bias delay F, X " if args.plant_noise
                 else "| half-scale bias caught F, X ")
    print("| statistic | band | min_alarm_duration | windows alarmed (target) "
          "| band F, X (gmean) " + bias_cols + "| detected "
          "| r_fd fault-free | r_fd pre-fault | mean t_dt (big) | missed | fit |")
    print("|" + " --- |" * (14 if args.plant_noise else 12))
    # the evaluation gmdh-damadics uses in this setting: CUSUM on the
    # adaptive band, allowance 0.5; plant-like: the adaptive centre and the
    # largest of CUSUM (0.1), GLR (600 s) and the variance CUSUM (0.5)
    grid = PLANT_GRID if args.plant_noise else GRID
    chosen = grid[-1]
    rows = grid + [{**chosen, "threshold_scale": s} for s in MARGIN]
    if args.quick:
        rows = [grid[0], chosen]
    if args.plant_noise:
        print("(plant-like rows: band adaptive, min_alarm_duration 1; bias "
              "columns: quarter, half scale caught F, X; mean delay to a "
              "2-scale bias F, X)\n")
    for params in rows:
        t0 = time.perf_counter()
        d = benchmark_detector(cfg, **params).fit(X, groups=groups)
        fit_s = time.perf_counter() - t0
        r_fd, windows, bands = [], [], []
        for df in ff:
            mon = d.monitor(df[SIGNALS])
            dd = mon.alarms
            t = df.index.to_numpy(float)
            r_fd.append(dd[(t >= 300) & (t < 1500)].mean())
            windows += [dd[(t >= a) & (t < a + 600)].any() for a in (300, 900)]
            bands.append(mon.bands[t >= 300])
        gmean = np.exp(np.log(np.concatenate(bands)).mean(axis=0))
        caught, delay = {}, {}
        for size in BIASES[args.plant_noise]:
            for j, name in enumerate(d.outputs_):
                col = d.generator_.measured_[name]
                hits, late_s = [], []
                for df in ff:
                    x = df[SIGNALS].copy()
                    late = x.index >= 900
                    x.loc[late, col] += size * d.scales_[j]
                    a = d.monitor(x).alarms[late]
                    hits.append(a.any())
                    late_s.append(float(np.argmax(a)) if a.any() else 600.0)
                caught.setdefault(size, []).append(100 * np.mean(hits))
                delay.setdefault(size, []).append(np.mean(late_s))
        n_det, big, pre, missed = 0, [], [], []
        for s, df in zip(scen, frames, strict=True):
            row, _ = score_scenario(d, s, df)
            n_det += row["detected"]
            pre.append(row["pre_fault_alarm"])
            if row["detected"] and row["mode"] == "B":
                big.append(row["t_dt"])
            if not row["detected"]:
                missed.append(f"{row['fault']} {row['mode']}")
        stat = params["statistic"]
        if isinstance(stat, str):
            stat += (
                f" (window {params['window']})" if "window" in params
                else f" (drift {params['drift']})" if "drift" in params else "")
        else:
            stat = " ".join(repr(stat).split())  # one line in the table
        if "center" in params:
            stat += f", center {params['center']}"
        stat += (f", thresholds x{params['threshold_scale']}"
                 if "threshold_scale" in params else "")
        tdt = np.mean(big) if big else float("nan")
        power = " | ".join(
            f"{c[0]:.0f} %, {c[1]:.0f} %" for size, c in caught.items()
            if size <= 0.5)
        if args.plant_noise:
            big_delay = delay[BIASES[True][-1]]
            power += f" | {big_delay[0]:.1f} s, {big_delay[1]:.1f} s"
        print(
            f"| {stat} | {params.get('band', 'adaptive')} "
            f"| {params.get('min_alarm_duration', 1)} "
            f"| {100 * np.mean(windows):.1f} % ({100 * d.false_alarm_rate:.0f} %) "
            f"| {gmean[0]:.4f}, {gmean[1]:.4f} "
            f"| {power} "
            f"| {n_det}/{len(scen)} | {100 * np.mean(r_fd):.2f} % "
            f"| {100 * np.mean(pre):.2f} % | {tdt:.1f} s | {', '.join(missed)} "
            f"| {fit_s:.0f} s |",
            flush=True,
        )


if __name__ == "__main__":
    main()
