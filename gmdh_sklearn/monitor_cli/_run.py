"""``gmdh-monitor run``: a saved detector on new records -> alarms, figures, summary.

Every record is read and checked first (exit 2 before any monitoring); the
records are then screened in parallel (``--n-jobs``, joblib).
"""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

from ._data import (
    InputError,
    cut_segments,
    numeric_signals,
    read_table,
    require_columns,
    time_seconds,
)
from ._screen import screen


def load_bundle(path):
    """The dict ``gmdh-monitor fit`` saved, checked."""
    import joblib

    from ._fit import BUNDLE_FORMAT

    path = Path(path)
    if not path.is_file():
        raise InputError(f"cannot read {path}: no such file.")
    try:
        bundle = joblib.load(path)
    except Exception as exc:  # unpickling raises many types
        raise InputError(f"cannot read {path} as a saved detector: {exc}") from None
    if not (isinstance(bundle, dict) and bundle.get("format") == BUNDLE_FORMAT):
        raise InputError(
            f"{path} is not a detector saved by gmdh-monitor fit (format "
            f"{BUNDLE_FORMAT})."
        )
    return bundle


def load_isolator(path):
    import joblib

    try:
        isolator = joblib.load(path)
    except Exception as exc:
        raise InputError(f"cannot read {path} as a saved isolator: {exc}") from None
    if not hasattr(isolator, "diagnose"):
        raise InputError(
            f"{path} holds a {type(isolator).__name__}, not a fitted FaultIsolator."
        )
    return isolator


def prepare_record(path, bundle, time_col, isolator, say):
    """Read and check one record; everything :func:`screen` needs."""
    columns = bundle["columns"]
    table = read_table(path)
    require_columns(table, columns, path)
    iso_cols = None
    if isolator is not None:
        iso_cols = [str(c) for c in getattr(isolator, "feature_names_in_", columns)]
        require_columns(table, iso_cols, path)
        numeric_signals(table, iso_cols)
    t = time_seconds(table, time_col)
    signals = numeric_signals(table, columns)
    segs = cut_segments(
        t, signals, table[time_col], gap_factor=bundle["gap_factor"],
        median_step=bundle["median_step"],
    )
    say(f"read {len(table)} rows from {path}; {segs.n_segments} segment(s)")
    for note in segs.notes:
        say(f"  {note}")
    if segs.n_segments == 0:
        raise InputError(f"no usable rows in {path}: every row misses a value.")
    step = float(np.median(np.diff(t))) if len(t) > 1 else bundle["median_step"]
    if abs(step - bundle["median_step"]) > 0.1 * bundle["median_step"]:
        say(f"warning: {path}: median step {step:g} s, the detector was fitted "
            f"at {bundle['median_step']:g} s; the models assume the fitted step")
    raw = table[time_col]
    numeric = raw.dtype.kind in "biuf" or pd.to_numeric(
        raw, errors="coerce").notna().all()
    t_plot = t if numeric else pd.to_datetime(raw, format="mixed").to_numpy()
    return SimpleNamespace(path=str(path), table=table, t_plot=t_plot,
                           signals=signals, segs=segs, time_col=time_col,
                           iso_cols=iso_cols)


def _out_folders(paths, out):
    """``out`` for one record; ``out/<file stem>`` for several."""
    if len(paths) == 1:
        return [Path(out)]
    stems = [Path(p).stem for p in paths]
    repeated = sorted({s for s in stems if stems.count(s) > 1})
    if repeated:
        raise InputError(
            f"several records share the file name {repeated[0]!r}; their outputs "
            "would overwrite each other in --out: rename them."
        )
    return [Path(out) / s for s in stems]


def run_run(args, say, echo):
    """The ``run`` command; returns the exit status."""
    from joblib import Parallel, delayed

    bundle = load_bundle(args.detector)
    isolator = load_isolator(args.isolator) if args.isolator else bundle["isolator"]
    time_col = args.time or bundle["time_column"]
    folders = _out_folders(args.data, args.out)
    records = [prepare_record(p, bundle, time_col, isolator, say) for p in args.data]
    det = bundle["detector"]
    # on a dask cluster (--dask) every record is one task
    n_jobs = 1 if len(records) == 1 else (-1 if args.dask else args.n_jobs)
    summaries = Parallel(n_jobs=n_jobs)(
        delayed(screen)(det, isolator, rec, out, say)
        for rec, out in zip(records, folders, strict=True)
    )
    for lines in summaries:
        for line in lines:
            echo(line)
    return 0
