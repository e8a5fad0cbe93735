"""DAMADICS fault isolation: Table 3 of the default run, and how it was chosen.

Runs the default Step-I benchmark (``run_benchmark(BenchmarkConfig())``, as
plain ``gmdh-damadics`` does, isolation included), and prints:

1. the time of the isolation step and its share of the run's wall time
   (training-record simulation, isolator fit, Table 3 scoring);
2. Table 3 against the issue's bars, the isolability structure and the
   residual signatures;
3. with ``--select``: the out-of-fold isolation of the *training* records
   (:func:`gmdh_sklearn.damadics.out_of_fold_isolation`, records
   held out by whole record, never the Step-I scenarios) over the grid of
   declaration settings (``smoothing`` x ``merge_threshold``) that chose
   :data:`~gmdh_sklearn.damadics.ISOLATOR_SETTINGS`, and the
   same with ``HistGradientBoostingClassifier`` (the ``FaultIsolator``
   default) at its former settings with ``--hgb``, with wall times;
4. with ``--extra``: a third residual, F from CV instead of X
   (``FaultDetector(outputs={"F": ["CV", "P1", "P2", "T1"]})``, fitted on
   the benchmark's identification records), and what it buys.

``--quick`` uses a small detector (for trying the script, not for the
report).

Usage::

    nice -n 10 python benchmarks/bench_isolation.py [--quick] [--select [--hgb]]
        [--extra] [--report DIR]
"""

import argparse
import os
import time

import numpy as np
from threadpoolctl import threadpool_limits


def _build(quick):
    from gmdh_sklearn.damadics import BenchmarkConfig

    n_jobs = os.cpu_count() or 1
    if quick:
        return BenchmarkConfig(
            n_id_records=3,
            id_duration=1500,
            detector={"estimator__max_layers": 2},
            table1=False,
            n_ff_scenarios=2,
            n_jobs=n_jobs,
        )
    return BenchmarkConfig(n_jobs=n_jobs)


def _extra_generator(cfg):
    """F from CV (not X): a third residual, fitted on identification data."""
    from dataclasses import replace

    from gmdh_sklearn import FaultDetector
    from gmdh_sklearn.damadics import (
        benchmark_detector,
        identification_data,
        make_dynamic,
    )

    X, groups = identification_data(replace(cfg, excitation="dgen"))
    gen = FaultDetector(
        make_dynamic(cfg),
        outputs={"F": ["CV", "P1", "P2", "T1"]},
        cv=2,
        washout=benchmark_detector(cfg).washout,
        n_jobs=cfg.n_jobs,
    )
    return gen.fit(X, groups=groups)


def _oof_row(name, isolator, data):
    from gmdh_sklearn.damadics import out_of_fold_isolation

    t0 = time.perf_counter()
    rec = out_of_fold_isolation(isolator, *data)
    wall = time.perf_counter() - t0
    det = rec[rec["detected"]]
    score = (float(det["dacc"].mean()), int(det["isolated"].sum()))
    score += (float(det["r_mi"].mean()),)
    line = (
        f"| {name} | {len(rec)} | {len(det)} | {score[1]} | "
        f"{score[0]:.3f} | {score[2]:.3f} | {wall:.1f} |"
    )
    return line, score


def choose(scores, max_r_mi=0.1, tie=0.01):
    """The selection rule: the best mean dacc with mean r_mi <= ``max_r_mi``;
    among the settings within ``tie`` of it, the most isolated records, then
    the lowest r_mi. ``scores`` maps a setting to ``(dacc, isolated, r_mi)``."""
    ok = {k: v for k, v in scores.items() if v[2] <= max_r_mi}
    best = max(v[0] for v in ok.values())
    near = [k for k, v in ok.items() if v[0] >= best - tie]
    return max(near, key=lambda k: (ok[k][1], -ok[k][2]))


def _select(detector, data, n_jobs, random_state, hgb=False):
    from sklearn.ensemble import HistGradientBoostingClassifier

    from gmdh_sklearn.damadics import ISOLATOR_SETTINGS, make_isolator

    print("## How the declaration rule was chosen (out of fold, training records)\n")
    print(
        "3 folds of whole training records (stratified by fault); each fold's "
        "isolator is fitted on the other records and diagnoses the held-out "
        "ones; indices with t_on = 300 s, t_hor = the record's end; means over "
        "the detected faulty records. The Step-I scenarios play no part.\n"
    )
    print(
        "| classifier, smoothing, merge_threshold | faulty records | detected | "
        "isolated (<= 3) | mean dacc | mean r_mi | wall s |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    current = (ISOLATOR_SETTINGS["smoothing"], ISOLATOR_SETTINGS["merge_threshold"])
    scores = {}
    for smoothing in (1, 60, 300):
        for thr in (0.2, 0.25, 0.3):
            iso = make_isolator(
                detector,
                random_state=random_state,
                n_jobs=n_jobs,
                smoothing=smoothing,
                merge_threshold=thr,
            )
            mark = " (ISOLATOR_SETTINGS)" if (smoothing, thr) == current else ""
            line, scores[(smoothing, thr)] = _oof_row(
                f"ExtraTrees, {smoothing}, {thr}{mark}", iso, data
            )
            print(line, flush=True)
    if hgb:
        iso = make_isolator(
            detector,
            random_state=random_state,
            classifier=HistGradientBoostingClassifier(random_state=random_state),
            smoothing=60,
            merge_threshold=0.2,
        )
        print(_oof_row("HistGradientBoosting (default), 60, 0.2", iso, data)[0])
    pick = choose(scores)
    print(
        "\nRule (`choose`): the best mean dacc with mean r_mi <= 0.1; among the "
        "settings within 0.01 of it, the most isolated records, then the lowest "
        f"r_mi. Chosen: smoothing={pick[0]}, merge_threshold={pick[1]} "
        + (
            "= ISOLATOR_SETTINGS."
            if pick == current
            else f"(ISOLATOR_SETTINGS holds {current}: update it)."
        )
    )
    print()


def main(argv=None):
    from gmdh_sklearn.damadics import (
        isolation_markdown,
        make_isolator,
        plot_isolation_confusion,
        run_benchmark,
        scenario_table_markdown,
        table3,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--figure", default=None, help="confusion-matrix PNG path")
    ap.add_argument("--select", action="store_true", help="the out-of-fold grid")
    ap.add_argument("--extra", action="store_true", help="the 3rd residual")
    ap.add_argument(
        "--hgb",
        action="store_true",
        help="with --select: also HistGradientBoosting (slow: minutes)",
    )
    ap.add_argument(
        "--report", default=None, help="also write the run's report to this folder"
    )
    args = ap.parse_args(argv)

    cfg = _build(args.quick)
    t0 = time.perf_counter()
    run = run_benchmark(cfg)
    t_run = time.perf_counter() - t0
    run.timings["wall_s"] = t_run
    if args.report:
        from gmdh_sklearn.damadics import write_report

        write_report(
            run,
            args.report,
            command="run_benchmark(BenchmarkConfig()) in benchmarks/bench_isolation.py",
            figures=False,
        )
    res = run.isolation
    info, lt = res.info, res.info["timings"]
    iso = info["isolator"]
    plan = info["plan"]
    tcfg = info["training"]
    t_iso = run.timings["isolation_s"]

    flags = "".join(
        f" --{k}" for k in ("quick", "select", "hgb", "extra") if getattr(args, k)
    ) + (" --report DIR" if args.report else "")
    print("# DAMADICS fault isolation (Table 3)\n")
    print(
        f"Command: `nice -n 10 python benchmarks/bench_isolation.py{flags}`; "
        f"machine: {os.cpu_count()} cores.\n"
    )
    print(
        f"Training set: {len(plan)} records x {tcfg.duration} s "
        f"({int((plan['fault'] > 0).sum())} faulty: {tcfg.n_per_fault} per fault "
        f"f1-f19, alternately abrupt and ramped with t_fd in {tcfg.ramp} s, "
        f"strength uniform in {tcfg.strength}, t_from in {tcfg.t_from} s; "
        f"{tcfg.n_fault_free} fault-free; {int(plan['mixed'].sum())} on mixed "
        "excitation (DGen + random CV steps), the others on DGen at a random "
        "phase; seeds from SeedSequence(random_state, spawn_key="
        "(_isolation.ISOLATION_STREAM,))). "
        f"{info['simulated_s']:.0f} simulated s; classifier rows "
        f"{iso.n_train_rows_} (alarmed rows, every {iso.train_stride}th); "
        f"classifier {type(iso.classifier_).__name__}.\n"
    )
    print(
        f"Wall time: default run (isolation included) {t_run:.1f} s; isolation "
        f"{t_iso:.1f} s (training simulation {lt['simulate_s']:.1f}, isolator "
        f"fit {lt['fit_s']:.1f}, Table 3 scoring {lt['score_s']:.1f}) = "
        f"**{100 * t_iso / t_run:.0f} %** of the run "
        f"[bar <= 30 %: {'PASS' if t_iso <= 0.3 * t_run else 'FAIL'}]\n"
    )
    s = res.summary
    print("## Against the issue's bars\n")
    print(
        f"- isolated with a diagnosis of <= 3 faults: **{s['n_isolated']} / "
        f"{s['n_scenarios']}** [bar >= 30: "
        f"{'PASS' if s['n_isolated'] >= 30 else 'FAIL'}]; detected "
        f"{s['n_detected']}"
    )
    print(
        f"- mean dacc over detected: **{s['mean_dacc_detected']:.3f}** [bar >= 0.6: "
        f"{'PASS' if s['mean_dacc_detected'] >= 0.6 else 'FAIL'}]"
    )
    print(
        f"- mean r_mi over detected: **{s['mean_r_mi_detected']:.3f}** [bar <= 0.1: "
        f"{'PASS' if s['mean_r_mi_detected'] <= 0.1 else 'FAIL'}]\n"
    )
    print(isolation_markdown(res))
    print("### Signatures (mean scaled residuals while alarmed, Step I)\n")
    print(scenario_table_markdown(res.signatures))
    print()
    # HistGradientBoosting's OpenMP threads spin against the other jobs of a
    # shared 2-core machine (measured 100x slower on small fits).
    limits = threadpool_limits(1, user_api="openmp")
    data = info["data"]
    if args.select:
        _select(run.detector, data, cfg.n_jobs, cfg.random_state, hgb=args.hgb)
    if args.extra:
        from dataclasses import replace

        from sklearn.frozen import FrozenEstimator

        from gmdh_sklearn.damadics import step1_runs

        scen, frames = step1_runs(replace(cfg, scenarios=None))
        t0 = time.perf_counter()
        gen = _extra_generator(cfg)
        t_gen = time.perf_counter() - t0
        t0 = time.perf_counter()
        iso3 = make_isolator(
            run.detector,
            random_state=cfg.random_state,
            n_jobs=cfg.n_jobs,
            residual_generators=[FrozenEstimator(gen)],
        ).fit(*data[:2], groups=data[2])
        res3 = table3(run.detector, scen, frames, iso3)
        t3 = time.perf_counter() - t0
        s3 = res3.summary
        print("## A third residual: F from CV instead of X\n")
        print(
            "| residuals | isolated (<= 3 faults) | mean dacc | mean r_mi | "
            "diagnoses | extra wall s |"
        )
        print("| --- | --- | --- | --- | --- | --- |")
        for name, ss, tt in (
            ("r_F(X,P1,P2,T1), r_X(CV,P1,P2,T1)", s, 0.0),
            ("+ r_F(CV,P1,P2,T1)", s3, t_gen + t3),
        ):
            print(
                f"| {name} | {ss['n_isolated']} | {ss['mean_dacc_detected']:.3f} | "
                f"{ss['mean_r_mi_detected']:.3f} | {ss['n_diagnoses']} | {tt:.1f} |"
            )
        print()
        print(
            "Diagnoses with the third residual: "
            + ", ".join(f"`{d}`" for d in s3["diagnoses"])
        )
        print()
    limits.unregister()
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        ax = plot_isolation_confusion(res)
        ax.figure.savefig(args.figure, dpi=120, bbox_inches="tight")
    return res


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
