"""Table 1 of the DAMADICS benchmark alone: fit times and SSE of the models.

Run from the repository root::

    python benchmarks/bench_table1.py [--n-jobs N] [--excitation dgen]

(``--n-jobs`` defaults to all cores, as ``gmdh-damadics`` does.)

Builds the benchmark's identification and validation records exactly as
``gmdh-damadics`` does (``BenchmarkConfig()`` defaults, 10 x 3300 s
identification, 2 x 3300 s validation) and prints the Table-1 rows
(``gmdh_sklearn.damadics.table1``) as markdown: SSE on training and
validation data in the scaled output units, and the fit time of each model
(fit plus the free-run predictions on both sets, as Table 1 measures it).
"""

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gmdh_sklearn import GMDHRegressor
from gmdh_sklearn.damadics import (
    PAPER_OUTPUTS,
    BenchmarkConfig,
    identification_data,
    make_dynamic,
    table1,
    validation_data,
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--n-jobs", type=int, default=os.cpu_count(),
        help="workers of the dynamic GMDH fits (default: all cores, as gmdh-damadics)",
    )
    ap.add_argument("--excitation", default="dgen")
    ap.add_argument("--random-state", type=int, default=0)
    args = ap.parse_args(argv)
    config = BenchmarkConfig(
        excitation=args.excitation, random_state=args.random_state, n_jobs=args.n_jobs
    )
    t0 = time.perf_counter()
    identification = identification_data(config)
    validation = validation_data(config)
    t_sim = time.perf_counter() - t0
    dynamic = make_dynamic(config).set_params(n_jobs=config.n_jobs)
    t1, _ = table1(
        identification,
        validation,
        outputs=PAPER_OUTPUTS,
        dynamic=dynamic,
        static=GMDHRegressor(random_state=config.random_state),
        random_state=config.random_state,
    )
    print("# DAMADICS Table 1 (identification quality, free run)\n")
    print(
        f"Command: `python benchmarks/bench_table1.py"
        f" --n-jobs {args.n_jobs}"
        f"{'' if args.excitation == 'dgen' else f' --excitation {args.excitation}'}`"
    )
    print(
        f"\nmachine: {os.cpu_count()} cores; records simulated in {t_sim:.1f} s; "
        f"dynamic GMDH: `{dynamic!r}`\n"
    )
    print("| output | model | SSE_t | SSE_v | fit s |")
    print("| --- | --- | ---: | ---: | ---: |")
    for r in t1.itertuples():
        print(
            f"| {r.output} | {r.model} | {r.SSE_t:.3f} | {r.SSE_v:.3f} | "
            f"{r.fit_s:.2f} |"
        )


if __name__ == "__main__":
    main()
