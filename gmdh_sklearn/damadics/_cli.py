"""Command line ``gmdh-damadics``: the DAMADICS Step-I benchmark, as in [1]_.

Runs the whole pipeline of :mod:`gmdh_sklearn.damadics._benchmark`, prints
Table 1, Table 2 (beside the published one), a summary and the headline of
Table 3 (fault isolation; ``--no-isolation`` skips it) on stdout, progress on
stderr, and writes a report folder (``report.md``, CSV tables, PNG figures).

Every argument is checked before any work (:func:`validate_args`): a bad
one ends the command with exit status 2 and one line on stderr. Should the
report still fail to be written at the end, it goes to a fallback folder
that the message names, so a long run is never lost. ``--dask ADDRESS`` runs
the parallel parts on a dask.distributed cluster.

References
----------
.. [1] M. Mrugalski, E. Arinton, J. Korbicz, IFAC SAFEPROCESS 2003, pp. 969–974.
"""

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

from .._dask import use_dask
from ._benchmark import (
    BenchmarkConfig,
    benchmark_detector,
    parse_scenarios,
    run_benchmark,
)

#: Seeds reach numpy's and scikit-learn's RandomState, which takes 32 bits.
_MAX_SEED = 2**32 - 1


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr, exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser():
    """The argument parser of ``gmdh-damadics``."""
    p = _Parser(
        prog="gmdh-damadics",
        description=(
            "Fault detection on the DAMADICS valve-actuator benchmark with dynamic "
            "GMDH "
            "models (Mrugalski, Arinton & Korbicz 2003): identify r_F and r_X on "
            "fault-free simulator data, calibrate thresholds by cross-validation, run "
            "the "
            "44 Step-I scenarios, isolate the faults, print Table 1, Table 2 and a "
            "summary, write a report (with Table 3)."
        ),
    )
    p.add_argument(
        "--out",
        default="damadics-report",
        help="report folder: created if missing, must be writable, must not be "
        "an existing file (default: %(default)s)",
    )
    p.add_argument(
        "--n-jobs",
        type=int,
        default=None,
        help="parallel workers for the scenario simulations, > 0 or joblib's -1 "
        "(all cores), -2 (all but one), … (default: all cores; with --dask all "
        "workers)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="master random seed, 0 … 2**32 - 1 (default: 0)",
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
    p.add_argument(
        "--plant-noise",
        action="store_true",
        help="plant-like setting: sensor noise measured on the real actuator "
        "(0.05 of the range on F, 0.025 on X, DABLib's on the inputs), "
        "identification on 20 mixed DGen/random-step records, the networks' "
        "systematic error taken off (adaptive centre), the largest of a CUSUM, "
        "a GLR and a variance CUSUM, an isolator trained on plant-noise records",
    )
    p.add_argument("--no-table1", action="store_true", help="skip Table 1 (faster)")
    p.add_argument(
        "--no-isolation",
        action="store_true",
        help="skip fault isolation (by default a FaultIsolator is trained on "
        "simulated records disjoint from the test and Table 3, the DAMADICS "
        "isolation indices, is reported)",
    )
    # Deprecated (isolation is on by default): warns, removed next release.
    p.add_argument("--isolation", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--no-figures", action="store_true", help="do not write PNG figures")
    # Hidden: a small configuration for tests and smoke runs.
    p.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)
    return p


def validate_args(parser, args):
    """Check every argument before any work; errors go through ``parser.error``.

    Checks the seed (0 … 2**32 - 1), ``--n-jobs`` (non-zero; a negative
    value, joblib's "all cores but ``|n| - 1``", at least ``-cpu_count``),
    the settings (:func:`config_from_args`: the scenario list, parsed once,
    and the detector of the setting, built, so that a combination it cannot
    take fails here) and the report folder: a non-empty path that is not an
    existing file, created if missing, and writable (a file is created in it
    and removed).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser of :func:`build_parser` (its ``error`` exits with 2).
    args : argparse.Namespace
        Parsed arguments; not modified.

    Returns
    -------
    config : BenchmarkConfig
        The run's settings.
    """
    if not 0 <= args.seed <= _MAX_SEED:
        parser.error(
            f"argument --seed: must be an integer in 0 … {_MAX_SEED}, got {args.seed}"
        )
    cores = os.cpu_count() or 1
    n_jobs = args.n_jobs
    if n_jobs is not None and not (n_jobs >= 1 or -cores <= n_jobs <= -1):
        parser.error(
            f"argument --n-jobs: must be a positive number of workers, or -1 … "
            f"-{cores} (all cores, all but one, …), got {args.n_jobs}"
        )
    if getattr(args, "isolation", False):
        print(
            f"{parser.prog}: warning: --isolation is deprecated and will be "
            "removed in the next release: fault isolation runs by default "
            "(--no-isolation skips it)",
            file=sys.stderr,
        )
    try:
        cells = parse_scenarios(args.scenarios)
    except ValueError as exc:
        parser.error(f"argument --scenarios: {exc}")
    try:
        cfg = config_from_args(args, cells=cells)
        benchmark_detector(cfg)
    except (ValueError, TypeError) as exc:
        one_line = " ".join(str(exc).split())  # whatever the message's layout
        parser.error(f"these settings cannot run together: {one_line}")
    _check_out(parser, args.out)
    return cfg


def _check_out(parser, out):
    """The report folder exists (created here if missing) and is writable."""
    if not str(out).strip():
        parser.error("argument --out: the report folder is an empty path; name one")
    path = Path(out)
    try:
        if path.exists() and not path.is_dir():
            parser.error(
                f"argument --out: {out} exists and is not a folder; name a new or "
                "an existing folder for the report"
            )
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        text = str(out)
        shown = text if len(text) <= 80 else f"{text[:60]}… ({len(text)} characters)"
        parser.error(
            f"argument --out: cannot write the report into {shown} "
            f"({exc.strerror or exc}); choose a writable folder"
        )


def parse_args(argv=None):
    """Parse ``argv`` (as :func:`main` takes it) and check it with
    :func:`validate_args`; returns the ``argparse.Namespace``, whose report
    folder then exists. Invalid arguments exit with status 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    validate_args(parser, args)
    return args


def _write_report_or_fallback(result, out, *, command, figures):
    """Write the report into ``out``; if that fails, into a fallback folder.

    Returns the folder written and the exit status (0, or 1 after a fallback).
    """
    from ._report import write_report

    try:
        write_report(result, out, command=command, figures=figures)
        return str(out), 0
    except Exception as exc:  # whatever failed, the computed results must survive
        fallback = tempfile.mkdtemp(prefix="gmdh-damadics-report-")
        print(
            f"gmdh-damadics: error: writing the report to {out} failed "
            f"({type(exc).__name__}: {exc}); the results are written to "
            f"{fallback} instead",
            file=sys.stderr,
        )
    try:
        write_report(result, fallback, command=command, figures=figures)
    except Exception:  # e.g. the figure backend: keep at least the tables
        write_report(result, fallback, command=command, figures=False)
    return fallback, 1


def config_from_args(args, *, cells=None):
    """Translate parsed arguments into a :class:`BenchmarkConfig`.

    The flags map onto :meth:`BenchmarkConfig.from_options`
    (``--plant-noise``, ``--model``, ``--quick``) and its fields; the one
    default set here is ``n_jobs``: all cores, or every dask worker with
    ``--dask`` (joblib's -1). ``cells``: the scenarios already parsed from
    ``args.scenarios`` (by :func:`validate_args`), else it is parsed here.

    Raises
    ------
    ValueError, TypeError
        For settings :class:`BenchmarkConfig` rejects.
    """
    n_jobs = args.n_jobs
    if n_jobs is None:
        n_jobs = -1 if getattr(args, "dask", None) else (os.cpu_count() or 1)
    return BenchmarkConfig.from_options(
        plant_noise=getattr(args, "plant_noise", False),
        model=args.model,
        quick=args.quick,
        random_state=args.seed,
        full=args.full,
        scenarios=None if args.scenarios is None else (
            args.scenarios if cells is None else cells
        ),
        n_jobs=n_jobs,
        table1=not args.no_table1,
        isolation=not args.no_isolation,
    )


def _use_dask(stack, address):
    """Route joblib to the dask scheduler at ``address`` for the ``stack``'s life."""
    try:
        return use_dask(stack, address)
    except ValueError as exc:
        raise SystemExit(f"gmdh-damadics: error: {exc}") from None


def main(argv=None):
    """Entry point of ``gmdh-damadics`` (and ``python -m gmdh_sklearn.damadics``).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    status : int
        0 on success; 1 when the report had to go to a fallback folder.
        Invalid arguments exit with status 2 before any work.

    Examples
    --------
    >>> from gmdh_sklearn.damadics._cli import main
    >>> main(["--scenarios", "f18B", "--quick", "--out", "/tmp/r"])  # doctest: +SKIP
    0
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    cfg = validate_args(parser, args)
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
            _use_dask(stack, args.dask)
            progress(f"parallel parts run on the dask cluster at {args.dask}")
        result = run_benchmark(cfg, progress=progress)
    # Wall clock of the whole command so far (numba compilation included).
    result.summary["runtime_s"] = result.timings["wall_s"] = time.perf_counter() - t0

    from ._report import summary_lines, table1_markdown, table2_markdown

    command = "gmdh-damadics " + " ".join(argv if argv is not None else sys.argv[1:])
    progress(f"writing report to {args.out}")
    report_dir, status = _write_report_or_fallback(
        result, args.out, command=command.strip(), figures=not args.no_figures
    )
    out = sys.stdout
    print(
        "## Table 1 — SSE on training / validation data (output scaled to [-0.8, "
        "0.8])\n",
        file=out,
    )
    print(table1_markdown(result.table1), file=out)
    print(
        "\n## Table 2 — fault detection (S, M, B, I: this package; paper S … paper I: "
        "Mrugalski, Arinton & Korbicz 2003)\n",
        file=out,
    )
    print(table2_markdown(result), file=out)
    print("\n## Summary\n", file=out)
    for line in summary_lines(result):
        print(f"- {line}", file=out)
    if result.isolation is not None:
        from ._isolation import summary_markdown

        print("\n## Table 3 — fault isolation (summary)\n", file=out)
        print(summary_markdown(result.isolation), file=out)
    print(f"\nReport: {os.path.join(report_dir, 'report.md')}", file=out)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
