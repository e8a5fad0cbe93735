"""Which residual evaluation should the DAMADICS benchmark detector use?

Run:  python benchmarks/bench_detector_evaluation.py [--plant-noise] [--n-jobs 2]

Fits ``benchmark_detector()`` once on the benchmark's identification records
(one cross-validation pass), then re-calibrates it for every evaluation
setting below from the same out-of-fold residuals (the residual generators
do not depend on the evaluation, so this equals fitting each setting anew,
without refitting the models twelve times), and scores each on the
benchmark's 40 fault-free validation runs and 44 Step-I scenarios exactly
as ``gmdh-damadics`` does. Prints one markdown row per setting.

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
false-alarm rate).
"""

import argparse
import copy
import time

import numpy as np

from gmdh_sklearn.damadics import _benchmark as B
from gmdh_sklearn.damadics import fault_free_records, run_scenarios
from gmdh_sklearn.damadics._scoring import score_residual_alarms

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
#: Margin of a setting: the same, thresholds raised by these factors
#: (``threshold_scale``): do its detections hold?
MARGIN = (1.15, 1.3, 1.5)


def _recalibrated(det, X, params, oof):
    """``det`` with the evaluation ``params``, calibrated on its own
    out-of-fold residuals (what ``fit`` would give with those params)."""
    resid, segment, used, fold = oof
    d = copy.deepcopy(det).set_params(**params)
    local = None
    d.scale_models_ = None
    if d.band == "adaptive":
        local, d.scale_models_ = d._fit_bands(
            X, resid, segment, used, fold, d.generator_
        )
    _, thr, _ = d._calibrate(resid, segment, used, local)
    d.calibrated_thresholds_ = thr
    d.statistic_thresholds_ = d.threshold_scale * thr
    d.thresholds_ = d.statistic_thresholds_ * d.scales_
    return d


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plant-noise", action="store_true")
    p.add_argument("--n-jobs", type=int, default=2)
    args = p.parse_args()
    cfg = B.BenchmarkConfig(n_jobs=args.n_jobs)
    if args.plant_noise:
        # the networks of `gmdh-damadics --plant-noise`
        cfg.noise, cfg.excitation = "plant", "mixed"
        cfg.detector["estimator__degree"] = 2
    noise = B._noise(cfg)
    t0 = time.perf_counter()
    X, groups = B.identification_data(cfg)
    det = B.benchmark_detector(cfg).fit(X, groups=groups)
    fit_s = time.perf_counter() - t0
    from sklearn.model_selection import GroupKFold

    from gmdh_sklearn._thresholds import position_in_segment

    seg = np.asarray(groups)
    used = position_in_segment(seg) >= int(det.washout)
    fold = np.empty(seg.shape[0], dtype=int)
    for i, (_, te) in enumerate(GroupKFold(det.calibration_["n_folds"]).split(
            X, groups=seg)):
        fold[te] = i
    oof = (det.oof_residuals_, seg, used, fold)
    Xa = X.to_numpy(float)

    _, _, ff_seeds, scen_seed = B._purpose_seeds(cfg)
    ff = fault_free_records(1500, [int(s) for s in ff_seeds], noise=noise,
                            n_jobs=cfg.n_jobs)
    scen = B._scenario_objects(B.parse_scenarios(None), cfg)
    frames = run_scenarios(scen, n_jobs=cfg.n_jobs, random_state=scen_seed,
                           independent_noise=True, noise=noise)
    name = "plant-like noise, mixed" if args.plant_noise else "DABLib noise, dgen"
    print(f"Setting: {name} identification; one CV pass + refit {fit_s:.0f} s\n")
    print("| statistic | band | min_alarm_duration | windows alarmed (target) "
          "| band F, X (gmean) | half-scale bias caught F, X | detected "
          "| r_fd fault-free | r_fd pre-fault | mean t_dt (big) | missed |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    # the evaluation gmdh-damadics uses in this setting: CUSUM on the
    # adaptive band, allowance 0.25 (plant-like) or 0.5
    chosen = GRID[-2] if args.plant_noise else GRID[-1]
    rows = GRID + [{**chosen, "threshold_scale": s} for s in MARGIN]
    for params in rows:
        d = _recalibrated(det, Xa, params, oof)
        r_fd, windows, bands = [], [], []
        for df in ff:
            mon = d.monitor(df[B.SIGNALS])
            dd = mon.alarms
            t = df.index.to_numpy(float)
            r_fd.append(dd[(t >= 300) & (t < 1500)].mean())
            windows += [dd[(t >= a) & (t < a + 600)].any() for a in (300, 900)]
            bands.append(mon.bands[t >= 300])
        gmean = np.exp(np.log(np.concatenate(bands)).mean(axis=0))
        caught = []
        for j, name in enumerate(d.outputs_):
            col = d.generator_.measured_[name]
            hits = []
            for df in ff:
                x = df[B.SIGNALS].copy()
                late = x.index >= 900
                x.loc[late, col] += 0.5 * d.scales_[j]
                hits.append(d.monitor(x).alarms[late].any())
            caught.append(100 * np.mean(hits))
        n_det, big, pre, missed = 0, [], [], []
        for s, df in zip(scen, frames, strict=True):
            sc = B._sc_dict(s)
            t = df.index.to_numpy(float)
            mon = d.monitor(df[B.SIGNALS])
            dd = mon.alarms
            row = score_residual_alarms(
                B._alarm_dict(d, mon), t, sc["t_on"], sc["t_from"], sc["t_hor"],
                indices=B._indices, fault_strength=df["fault_strength"].to_numpy(float),
                decision=dd, min_duration=d.alarm_hold,
            )
            n_det += row["detected"]
            pre.append(dd[(t >= sc["t_on"]) & (t < sc["t_from"])].mean())
            if row["detected"] and sc["mode"] == "B":
                big.append(row["t_dt"])
            if not row["detected"]:
                missed.append(f"{sc['fault']} {sc['mode']}")
        stat = params["statistic"] + (
            f" (window {params['window']})" if "window" in params
            else f" (drift {params['drift']})" if "drift" in params else "") + (
            f", thresholds x{params['threshold_scale']}"
            if "threshold_scale" in params else "")
        tdt = np.mean(big) if big else float("nan")
        print(
            f"| {stat} | {params['band']} | {params['min_alarm_duration']} "
            f"| {100 * np.mean(windows):.1f} % ({100 * d.false_alarm_rate:.0f} %) "
            f"| {gmean[0]:.4f}, {gmean[1]:.4f} "
            f"| {caught[0]:.0f} %, {caught[1]:.0f} % "
            f"| {n_det}/44 | {100 * np.mean(r_fd):.2f} % "
            f"| {100 * np.mean(pre):.2f} % | {tdt:.1f} s | {', '.join(missed)} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
