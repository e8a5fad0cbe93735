"""``gmdh-monitor``: fault detection on a user's own plant data.

``gmdh-monitor fit DATA --residual F=X,P1,P2,T1 ... --out DIR`` identifies one
dynamic GMDH model per residual on a CSV (or Parquet) record of fault-free
operation, calibrates the alarm thresholds out of fold and writes
``DIR/detector.joblib``, ``DIR/report.md`` and ``DIR/fit.png``.
``gmdh-monitor run DETECTOR DATA [DATA ...] --out DIR`` watches new data with
it, writes ``DIR/alarms.csv`` and ``DIR/run.png`` (``DIR/<file name>/`` for
several records, screened in parallel with ``--n-jobs``) and prints a summary.

The record is cut into segments (the detector's ``groups``: models,
statistics and filters restart in each) at time gaps (a step longer than
``--gap-factor`` times the median step) and at rows with a missing value;
every cut is listed. The defaults (:data:`PLANT_DETECTOR`,
:data:`PLANT_NETWORK`) are chosen for noisy, wandering plant measurements:
see :func:`plant_detector`. Bad input gets one line on stderr and exit
status 2 before any work. ``gmdh-monitor run DETECTOR DATA --follow`` watches
a growing CSV through the online monitor and prints alarms as they come.
"""

import argparse
import contextlib
import shlex
import sys

from .._dask import use_dask
from ._data import InputError
from ._defaults import PLANT_CANDIDATES, PLANT_DETECTOR, PLANT_NETWORK, plant_detector

__all__ = [
    "PLANT_CANDIDATES",
    "PLANT_DETECTOR",
    "PLANT_NETWORK",
    "main",
    "plant_detector",
]

PROG = "gmdh-monitor"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # one line and status 2, like the input checks
        self.exit(2, f"{self.prog}: error: {message}\n")


def _positive(kind):
    def check(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
        return value

    return check


def build_parser():
    parser = _Parser(
        prog=PROG, description=__doc__.split("\n\n")[1].replace("``", ""),
        epilog="Details: docs/monitor.md.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    fit = sub.add_parser("fit", help="fit a detector on fault-free data")
    fit.add_argument("data", help="CSV (or Parquet) of fault-free operation")
    fit.add_argument("--residual", action="append", metavar="OUT=IN,IN,...",
                     help="one residual model (repeatable), e.g. F=X,P1,P2,T1")
    fit.add_argument("--config", metavar="TOML",
                     help="settings file ([residuals], [detector], [network])")
    fit.add_argument("--out", required=True, help="output folder")
    g = fit.add_argument_group("detector (defaults: PLANT_DETECTOR)")
    g.add_argument("--statistic", choices=["instant", "ewma", "cusum"])
    g.add_argument("--drift", type=float, help="CUSUM allowance (scales)")
    g.add_argument("--band", choices=["constant", "adaptive"])
    g.add_argument("--false-alarm-rate", type=_positive(float))
    g.add_argument("--threshold-scale", type=_positive(float),
                   help="multiplier of the calibrated thresholds")
    g.add_argument("--calibration", choices=["quantile", "block_max"])
    g.add_argument("--block-length", type=_positive(int))
    g.add_argument("--washout", type=int, help="samples ignored after each start")
    g.add_argument("--alarm-hold", type=_positive(int))
    g.add_argument("--cv", type=_positive(int), help="cross-validation folds")
    g = fit.add_argument_group("residual models (defaults: PLANT_NETWORK)")
    g.add_argument("--degree", type=_positive(int))
    g.add_argument("--max-layers", type=_positive(int))
    g.add_argument("--one-network", action="store_true",
                   help="fit only the first of PLANT_CANDIDATES (half the time)")
    g.add_argument("--seed", type=int, default=0, help="random seed of the fit")
    for p in (fit,):
        p.add_argument("--gap-factor", type=_positive(float),
                       help="a step > this x the median step cuts (default 3)")
    run = sub.add_parser("run", help="watch new data with a saved detector")
    run.add_argument("detector", help="detector.joblib written by fit")
    run.add_argument("data", nargs="+",
                     help="CSV (or Parquet) records to watch (several: in parallel "
                     "with --n-jobs, outputs in --out/<file name>)")
    run.add_argument("--out", help="output folder (required without --follow)")
    run.add_argument("--isolator", metavar="JOBLIB",
                     help="a fitted FaultIsolator (joblib.dump) for the diagnosis")
    g = run.add_argument_group("watching a growing CSV")
    g.add_argument("--follow", action="store_true",
                   help="watch DATA grow and print alarms as they come (online)")
    g.add_argument("--poll", type=_positive(float), default=1.0,
                   help="seconds between reads of the file (default 1)")
    g.add_argument("--idle-timeout", type=_positive(float), metavar="S",
                   help="stop after S seconds without a new line (default: never)")
    g.add_argument("--max-rows", type=_positive(int),
                   help="stop after this many rows")
    for p in (fit, run):
        p.add_argument("--dask", metavar="ADDRESS",
                       help="run the parallel parts (folds, records) on the dask "
                       "scheduler at ADDRESS")
        p.add_argument("--time", help="time column (default: 'time' or the fit's)")
        p.add_argument("--n-jobs", type=int, default=None)
        p.add_argument("-q", "--quiet", action="store_true",
                       help="no progress lines on stderr")
    return parser


def _use_dask(stack, address):
    """joblib on the dask scheduler at ``address`` for the ``stack``'s life."""
    try:
        use_dask(stack, address)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def main(argv=None):
    """Run ``gmdh-monitor``; returns the exit status (2: bad input)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, one line)
        return exc.code
    args.command_line = shlex.join([PROG, *argv])

    def say(msg):
        if not args.quiet:
            print(f"{PROG}: {msg}", file=sys.stderr, flush=True)

    def echo(msg):
        print(msg, flush=True)

    try:
        with contextlib.ExitStack() as stack:
            if args.dask:
                _use_dask(stack, args.dask)
                say(f"parallel parts run on the dask cluster at {args.dask}")
            if args.command == "fit":
                from ._fit import run_fit

                return run_fit(args, say)
            if args.follow:
                from ._follow import run_follow

                return run_follow(args, say, echo)
            if args.out is None:
                raise InputError("run needs --out (the output folder), or --follow.")
            from ._run import run_run

            return run_run(args, say, echo)
    except InputError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
