"""Command line ``gmdh-damadics``: the DAMADICS Step-I benchmark, as in [1]_.

Runs the whole pipeline of :mod:`gmdh_sklearn.damadics._benchmark`, prints
Table 1, Table 2 (beside the published one) and a summary on stdout, progress on
stderr, and writes a report folder (``report.md``, CSV tables, PNG figures).
``--dask ADDRESS`` runs the parallel parts on a dask.distributed cluster.

References
----------
.. [1] M. Mrugalski, E. Arinton, J. Korbicz, IFAC SAFEPROCESS 2003, pp. 969–974.
"""

import argparse
import contextlib
import os
import sys
import time

from ._benchmark import BenchmarkConfig, parse_scenarios, run_benchmark


def build_parser():
    """The argument parser of ``gmdh-damadics``."""
    p = argparse.ArgumentParser(
        prog="gmdh-damadics",
        description=(
            "Fault detection on the DAMADICS valve-actuator benchmark with dynamic "
            "GMDH "
            "models (Mrugalski, Arinton & Korbicz 2003): identify r_F and r_X on "
            "fault-free simulator data, calibrate thresholds by cross-validation, run "
            "the "
            "44 Step-I scenarios, print Table 1, Table 2 and a summary, write a report."
        ),
    )
    p.add_argument(
        "--out",
        default="damadics-report",
        help="report folder (created; default: %(default)s)",
    )
    p.add_argument(
        "--n-jobs",
        type=int,
        default=None,
        help="parallel workers for the scenario simulations (default: all cores)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="master random seed (default: 0)"
    )
    p.add_argument(
        "--full",
        action="store_true",
        help="run the 1-day incipient scenarios at full length "
        "(default: ramps time-compressed to 3600 s)",
    )
    p.add_argument(
        "--scenarios",
        default=None,
        help="subset, e.g. 'f1,f18B,f17:incipient' or scenario numbers '1,29' "
        "(default: all 44)",
    )
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        default=None,
        help="run the parallel parts (scenario simulations, detector folds, "
        "candidate chunks) on the dask.distributed scheduler at ADDRESS, e.g. "
        "tcp://10.0.0.5:8786 (needs dask[distributed]; --n-jobs then defaults "
        "to all workers)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument(
        "--model",
        choices=("dynamic", "static"),
        default="dynamic",
        help="residual generator: dynamic GMDH (default, as the paper) or static GMDH "
        "on lagged inputs (for comparison)",
    )
    p.add_argument("--no-table1", action="store_true", help="skip Table 1 (faster)")
    p.add_argument("--no-figures", action="store_true", help="do not write PNG figures")
    # Hidden: a small configuration for tests and smoke runs.
    p.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)
    return p


def config_from_args(args):
    """Translate parsed arguments into a :class:`BenchmarkConfig`."""
    try:
        cells = parse_scenarios(args.scenarios)
    except ValueError as exc:
        raise SystemExit(f"gmdh-damadics: error: --scenarios: {exc}") from None
    if args.n_jobs is not None and args.n_jobs == 0:
        raise SystemExit("gmdh-damadics: error: --n-jobs must be a non-zero integer.")
    cfg = BenchmarkConfig(
        random_state=args.seed,
        full=args.full,
        scenarios=None if args.scenarios is None else cells,
        n_jobs=args.n_jobs if args.n_jobs is not None else (os.cpu_count() or 1),
        table1=not args.no_table1,
        model=args.model,
    )
    if args.model == "static":
        cfg.washout = 10  # lag transient plus margin; the pipeline has no washout_
    if args.quick:
        cfg.n_id_records, cfg.id_duration = 2, 1200.0
        cfg.n_valid_records, cfg.n_ff_scenarios = 1, 2
        cfg.n_select, cfg.max_layers = 4, 2
        cfg.block_length = 300
    return cfg


def _use_dask(stack, address, cfg, *, n_jobs_given):
    """Route joblib to the dask scheduler at ``address`` for the ``stack``'s life."""
    try:
        from distributed import Client
    except ImportError:
        raise SystemExit(
            "gmdh-damadics: error: --dask needs dask.distributed: "
            "pip install 'dask[distributed]'."
        ) from None
    from joblib import parallel_config

    try:
        client = stack.enter_context(Client(address, timeout="30s"))
    except (OSError, TimeoutError, ValueError) as exc:
        raise SystemExit(
            f"gmdh-damadics: error: --dask: cannot connect to {address!r} ({exc}); "
            "pass the address of a running dask scheduler."
        ) from None
    stack.enter_context(parallel_config(backend="dask"))
    if not n_jobs_given:
        cfg.n_jobs = -1  # every worker thread of the cluster
    return client


def main(argv=None):
    """Entry point of ``gmdh-damadics`` (and ``python -m gmdh_sklearn.damadics``).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    status : int
        0 on success.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._cli import main
    >>> main(["--scenarios", "f18B", "--quick", "--out", "/tmp/r"])  # doctest: +SKIP
    0
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    cfg = config_from_args(args)
    t0 = time.perf_counter()

    def progress(msg):
        if not args.quiet:
            print(
                f"[{time.perf_counter() - t0:6.1f} s] {msg}",
                file=sys.stderr,
                flush=True,
            )

    if not cfg.full:
        progress(
            f"long incipient scenarios time-compressed to {cfg.compressed_ramp:.0f} s "
            "ramps (use --full for 1-day ramps)"
        )
    with contextlib.ExitStack() as stack:
        if args.dask is not None:
            _use_dask(stack, args.dask, cfg, n_jobs_given=args.n_jobs is not None)
            progress(f"parallel parts run on the dask cluster at {args.dask}")
        result = run_benchmark(cfg, progress=progress)
    # Wall clock of the whole command so far (numba compilation included).
    result.summary["runtime_s"] = result.timings["wall_s"] = time.perf_counter() - t0

    from ._report import summary_lines, table1_markdown, table2_markdown, write_report

    command = "gmdh-damadics " + " ".join(argv if argv is not None else sys.argv[1:])
    progress(f"writing report to {args.out}")
    write_report(result, args.out, command=command.strip(), figures=not args.no_figures)
    out = sys.stdout
    print(
        "## Table 1 — SSE on training / validation data (output scaled to [-0.8, "
        "0.8])\n",
        file=out,
    )
    print(table1_markdown(result.table1), file=out)
    print(
        "\n## Table 2 — fault detection (S, M, B, I: this package; seed S … seed I: "
        "Mrugalski, Arinton & Korbicz 2003)\n",
        file=out,
    )
    print(table2_markdown(result), file=out)
    print("\n## Summary\n", file=out)
    for line in summary_lines(result):
        print(f"- {line}", file=out)
    print(f"\nReport: {os.path.join(args.out, 'report.md')}", file=out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
