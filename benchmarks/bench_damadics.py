"""Speed of the DAMADICS simulator, and the fault effects of the Step-I scenarios.

Run:  python benchmarks/bench_damadics.py [--n-jobs 2] [--no-effects]

Prints two markdown tables: (1) wall-clock time per run after numba
compilation (simulated seconds, wall seconds, simulated seconds per wall
second); (2) the effect of each Step-I scenario on the measurements, as the
mean difference to a fault-free DGen run with the same noise seed
(abrupt: t = 950..1199 s; incipient: the last 250 s before t_hor).
"""

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

from gmdh_sklearn.damadics import (
    Scenario,
    fault_free_record,
    run_scenario,
    run_scenarios,
    simulate_tank_loop,
    step1_scenarios,
)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


_COLD = (
    "import time; t = time.perf_counter();"
    "from gmdh_sklearn.damadics import Scenario, run_scenario;"
    "run_scenario(Scenario(1, 'big', t_on=0, t_from=10, duration=20), random_state=0);"
    "print(time.perf_counter() - t)"
)


def cold_start_seconds():
    """Import + numba compilation + a 20-s run, in a fresh process and cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", _COLD], env=env, check=True,
                             capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def speed_table(n_jobs):
    rows = [("import + numba compilation (cold cache), 20-s run", 20,
             cold_start_seconds())]
    short = Scenario(1, "big", t_on=0, t_from=10, duration=20)
    _, t_first = _timed(lambda: run_scenario(short, random_state=0))
    rows.append(("first call in this process (cached kernel), 20-s run", 20,
                 t_first))
    for sc in (Scenario(1, "big"), Scenario(13, "incipient"),
               Scenario(17, "incipient"), Scenario(2, "incipient")):
        _, t = _timed(lambda sc=sc: run_scenario(sc, random_state=0))
        rows.append((f"{sc.name} ({sc.mode}), 1 run", sc.duration, t))
    _, t = _timed(lambda: fault_free_record(3600, excitation="random",
                                            random_state=0))
    rows.append(("fault-free record, random excitation", 3600, t))
    _, t = _timed(lambda: simulate_tank_loop(3600, random_state=0))
    rows.append(("closed-loop tank process (Example IV)", 3600, t))
    scs = step1_scenarios()
    total = sum(s.duration for s in scs)
    results, t = _timed(lambda: run_scenarios(scs, n_jobs=n_jobs, random_state=0))
    rows.append((f"all 44 Step-I scenarios, n_jobs={n_jobs}", total, t))
    comp = [s.compressed(t_fd=3600) if s.duration > 6000 else s for s in scs]
    total_c = sum(s.duration for s in comp)
    _, t = _timed(lambda: run_scenarios(comp, n_jobs=n_jobs, random_state=0))
    rows.append((f"44 Step-I, long ramps compressed to 3600 s, n_jobs={n_jobs}",
                 total_c, t))
    lines = ["| run | simulated s | wall s | sim-s per wall-s |",
             "| --- | ---: | ---: | ---: |"]
    for name, sim, wall in rows:
        lines.append(f"| {name} | {sim} | {wall:.2f} | {sim / wall:,.0f} |")
    return "\n".join(lines), scs, results


def effects_table(scs, results):
    n_max = max(s.duration for s in scs)
    ok = fault_free_record(n_max, random_state=0)
    lines = ["| # | scenario | window s | ΔX' mean | ΔX' mean abs | ΔF' mean | "
             "ΔF' mean abs | other (mean) |",
             "| ---: | --- | --- | ---: | ---: | ---: | ---: | --- |"]
    for i, (sc, df) in enumerate(zip(scs, results, strict=True), 1):
        if sc.mode == "incipient":
            a, b = int(sc.t_hor) - 250, int(sc.t_hor) - 1
        else:
            a, b = 950, 1199
        d = (df - ok.iloc[: len(df)]).loc[a:b]
        other = [f"{c}' {d[c].mean():+.3f}" for c in ("P1", "P2", "T1")
                 if abs(d[c].mean()) > 0.005]
        lines.append(
            f"| {i} | {sc.name} | {a}-{b} | {d['X'].mean():+.4f} | "
            f"{d['X'].abs().mean():.4f} | {d['F'].mean():+.4f} | "
            f"{d['F'].abs().mean():.4f} | {', '.join(other)} |"
        )
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-jobs", type=int, default=2)
    ap.add_argument("--no-effects", action="store_true")
    args = ap.parse_args()
    print(f"machine: {args.n_jobs} cores used, {platform.processor() or 'cpu'}, "
          f"numpy {np.__version__}\n")
    table, scs, results = speed_table(args.n_jobs)
    print(table)
    if not args.no_effects:
        print()
        print(effects_table(scs, results))


if __name__ == "__main__":
    main()
