"""DAMADICS fault isolation: Table 3 on today's default detector.

Runs the default Step-I benchmark (``run_benchmark(BenchmarkConfig())``, as
``gmdh-damadics`` does, which also gives the default run's wall time), then:

1. simulates the isolation training records
   (:func:`gmdh_sklearn.damadics._isolation.isolation_training_data`: seeds
   from a stream the benchmark never uses, strengths from a range, abrupt and
   ramped, DGen at a random phase and mixed excitation, fault-free records);
2. fits :func:`~gmdh_sklearn.damadics._isolation.make_isolator` around the
   fitted detector (the seed's two residuals);
3. re-simulates the 44 Step-I runs with the benchmark's own scenario seed
   (identical data; not counted as isolation time, the benchmark has them)
   and scores them with :func:`~gmdh_sklearn.damadics._isolation.table3`;
4. the same with a third residual, F from CV instead of X
   (``FaultDetector(outputs={"F": ["CV", "P1", "P2", "T1"]})``, fitted on the
   benchmark's identification records), to measure what it buys.

Prints markdown: Table 3, the summary against the issue's bars, and the
isolability structure. ``--quick`` uses a small detector (for trying the
script, not for the report).

Usage::

    nice -n 10 python benchmarks/bench_isolation.py [--quick] [--figure PATH]
"""

import argparse
import os
import pickle
import time

import numpy as np
from threadpoolctl import threadpool_limits


def _build(quick):
    from gmdh_sklearn.damadics._benchmark import BenchmarkConfig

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


def _step1_runs(cfg):
    from gmdh_sklearn.damadics import run_scenarios
    from gmdh_sklearn.damadics._benchmark import (
        _purpose_seeds,
        _scenario_objects,
        parse_scenarios,
    )

    scen = _scenario_objects(parse_scenarios(None), cfg)
    seed = _purpose_seeds(cfg)[3]
    frames = run_scenarios(
        scen, n_jobs=cfg.n_jobs, random_state=seed, independent_noise=True
    )
    return scen, frames


def _extra_generator(cfg, detector):
    """F from CV (not X): a third residual, fitted on identification data."""
    from gmdh_sklearn import FaultDetector
    from gmdh_sklearn.damadics._benchmark import (
        SIGNALS,
        _concat,
        _purpose_seeds,
        _records,
        make_dynamic,
    )

    id_seeds = _purpose_seeds(cfg)[0]
    frames, groups = _records(cfg.n_id_records, cfg.id_duration, id_seeds, "dgen")
    X = _concat(frames)[SIGNALS]
    gen = FaultDetector(
        make_dynamic(cfg),
        outputs={"F": ["CV", "P1", "P2", "T1"]},
        cv=2,
        washout=detector.washout,
        n_jobs=cfg.n_jobs,
    )
    return gen.fit(X, groups=groups)


def main(argv=None):
    from gmdh_sklearn.damadics._benchmark import run_benchmark
    from gmdh_sklearn.damadics._isolation import (
        IsolationTrainingConfig,
        isolation_markdown,
        make_isolator,
        plot_isolation_confusion,
        run_isolation,
        scenario_table_markdown,
        table3,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--figure", default=None, help="confusion-matrix PNG path")
    ap.add_argument("--no-extra", action="store_true", help="skip the 3rd residual")
    ap.add_argument(
        "--cache",
        default=None,
        help="pickle of (detector, default-run wall time): reused if present",
    )
    ap.add_argument(
        "--merge-threshold",
        type=float,
        default=None,
        help="FaultIsolator(merge_threshold=...) (default: make_isolator's)",
    )
    args = ap.parse_args(argv)
    iso_params = {}
    if args.merge_threshold is not None:
        iso_params["merge_threshold"] = args.merge_threshold

    cfg = _build(args.quick)
    if args.cache and os.path.exists(args.cache):
        with open(args.cache, "rb") as fh:
            detector, t_default = pickle.load(fh)
    else:
        t0 = time.perf_counter()
        detector = run_benchmark(cfg).detector
        t_default = time.perf_counter() - t0
        if args.cache:
            with open(args.cache, "wb") as fh:
                pickle.dump((detector, t_default), fh)
    # HistGradientBoosting's OpenMP threads spin against the other jobs of a
    # shared 2-core machine (measured 100x slower on small fits); the
    # isolation phase runs with one OpenMP thread.
    limits = threadpool_limits(1, user_api="openmp")
    scen, frames = _step1_runs(cfg)

    tcfg = IsolationTrainingConfig(random_state=cfg.random_state, n_jobs=cfg.n_jobs)
    res = run_isolation(detector, scen, frames, tcfg, random_state=cfg.random_state)
    info, lt = res.info, res.info["timings"]
    iso = info["isolator"]
    X, y, groups = info["data"]
    t_sim, t_fit, t_score, t_iso = (
        lt[k] for k in ("simulate_s", "fit_s", "score_s", "total_s")
    )

    plan = info["plan"]
    print("# DAMADICS fault isolation (Table 3)\n")
    print(
        f"Command: `nice -n 10 python benchmarks/bench_isolation.py"
        f"{' --quick' if args.quick else ''}"
        f"{' --no-extra' if args.no_extra else ''}"
        + (
            f" --merge-threshold {args.merge_threshold}"
            if args.merge_threshold is not None
            else ""
        )
        + (" --cache PATH" if args.cache else "")
        + f"`; machine: {os.cpu_count()} cores (both wall times below are "
        "from this run"
        + (
            ", the default run's from the run that wrote the cache"
            if args.cache
            else ""
        )
        + ").\n"
    )
    print(
        f"Training set: {len(plan)} records x {tcfg.duration} s "
        f"({int((plan['fault'] > 0).sum())} faulty: {tcfg.n_per_fault} per fault "
        f"f1-f19, alternately abrupt and ramped with t_fd in {tcfg.ramp} s, "
        f"strength uniform in {tcfg.strength}, t_from in {tcfg.t_from} s; "
        f"{tcfg.n_fault_free} fault-free; {int(plan['mixed'].sum())} on mixed "
        "excitation (DGen + random CV steps), the others on DGen at a random "
        f"phase; seeds from SeedSequence(random_state, spawn_key="
        f"({tcfg.__class__.__module__.split('.')[-1]}.ISOLATION_STREAM,))). "
        f"{info['simulated_s']:.0f} simulated s; classifier rows "
        f"{iso.n_train_rows_} (alarmed rows, every 5th).\n"
    )
    print(
        f"Wall time: default benchmark run {t_default:.1f} s; isolation "
        f"{t_iso:.1f} s (training simulation {t_sim:.1f}, isolator fit "
        f"{t_fit:.1f}, Table 3 scoring {t_score:.1f}) = "
        f"**{100 * t_iso / t_default:.0f} %** of the default run "
        f"[bar <= 30 %: {'PASS' if t_iso <= 0.3 * t_default else 'FAIL'}]\n"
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
    if not args.no_extra:
        t0 = time.perf_counter()
        gen = _extra_generator(cfg, detector)
        t_gen = time.perf_counter() - t0
        from sklearn.frozen import FrozenEstimator

        t0 = time.perf_counter()
        iso3 = make_isolator(
            detector,
            random_state=cfg.random_state,
            residual_generators=[FrozenEstimator(gen)],
            **iso_params,
        ).fit(X, y, groups=groups)
        res3 = table3(detector, scen, frames, iso3)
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
