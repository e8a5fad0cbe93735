"""``gmdh-monitor fit``: identify and calibrate a detector on fault-free data."""

import math
import threading
import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ._data import (
    InputError,
    cut_segments,
    numeric_signals,
    read_table,
    require_columns,
    time_seconds,
)
from ._defaults import PLANT_CANDIDATES, PLANT_DETECTOR, PLANT_NETWORK, plant_detector
from ._figures import plot_statistics
from ._report import fit_report
from ._spec import parse_residual, read_config

BUNDLE_FORMAT = "gmdh-monitor/1"


def _outputs(args, config):
    outputs = dict(config.get("residuals", {}))
    for spec in args.residual or ():
        name, inputs = parse_residual(spec)
        outputs[name] = inputs
    if not outputs:
        raise InputError(
            "no residual models: pass --residual OUTPUT=INPUT,... (e.g. "
            "--residual F=X,P1,P2,T1) or a --config file with [residuals]."
        )
    return outputs


def _settings(args, config):
    """Detector and network parameters: defaults < config file < options."""
    detector = {**PLANT_DETECTOR, **config.get("detector", {})}
    network = {**PLANT_NETWORK, **config.get("network", {})}
    for key in ("statistic", "drift", "band", "false_alarm_rate", "calibration",
                "block_length", "washout", "cv", "alarm_hold", "threshold_scale"):
        value = getattr(args, key)
        if value is not None:
            detector[key] = value
    for key in ("degree", "max_layers"):
        value = getattr(args, key)
        if value is not None:
            network[key] = value
    return detector, network


def _build(outputs, detector, network, args):
    """The unfitted detector, its parameters checked before any work."""
    try:
        det = plant_detector(
            outputs, random_state=args.seed, n_jobs=args.n_jobs, network=network,
            candidates=PLANT_CANDIDATES[:1] if args.one_network else PLANT_CANDIDATES,
            **detector,
        )
        # the parameter checks of fit, run now so that a wrong value is reported
        # before minutes of fitting
        det._validate_params()
        for model in det.estimator if isinstance(det.estimator, list) else [
                det.estimator]:
            model._validate_params()
    except (TypeError, ValueError) as exc:
        first = str(exc).splitlines()[0]
        raise InputError(f"bad detector or network setting: {first}") from None
    return det


def needed_units(false_alarm_rate):
    """Calibration samples (or windows) the conformal rank needs at a rate."""
    return math.ceil((1.0 - false_alarm_rate) / false_alarm_rate - 1e-9)


def calibration_units(lengths, detector):
    """Out-of-fold samples (or windows) after the washout, as the detector cuts.

    With at least ``cv`` segments each held-out fold is whole segments;
    otherwise the rows are cut into ``cv`` contiguous blocks and each block
    restarts (washes out) where it starts.
    """
    cv, washout = detector.cv, detector.washout
    washout = 0 if washout == "auto" else int(washout)
    if len(lengths) >= cv:
        pieces = np.asarray(lengths)
    else:
        bounds = np.r_[0, np.cumsum(lengths)]
        n = int(bounds[-1])
        block = np.r_[0, np.cumsum([n // cv + (i < n % cv) for i in range(cv)])]
        cuts = np.unique(np.r_[bounds, block])
        pieces = np.diff(cuts)
    used = np.maximum(pieces - washout, 0)
    if detector.calibration == "block_max":
        return int(np.sum(used // detector.block_length)), "windows"
    return int(used.sum()), "samples"


def check_enough(lengths, detector):
    have, unit = calibration_units(lengths, detector)
    need = needed_units(detector.false_alarm_rate)
    if have >= need:
        return
    washout = detector.washout
    per = (
        f" of {detector.block_length} samples" if unit == "windows" else ""
    )
    raise InputError(
        f"too little fault-free data for the calibration: {have} out-of-fold "
        f"{unit}{per} after the washout of {washout} samples at each segment "
        f"start ({sum(lengths)} rows in {len(lengths)} segments); "
        f"false_alarm_rate={detector.false_alarm_rate:g} with "
        f"calibration={detector.calibration} needs at least {need} {unit}. Pass "
        "more fault-free data, a larger --false-alarm-rate"
        + (", a smaller --block-length or --calibration quantile"
           if unit == "windows" else "")
        + "."
    )


class _Ticker:
    """A progress line every ``every`` seconds while a long step runs."""

    def __init__(self, say, what, every=30.0):
        self.say, self.what, self.every = say, what, every
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = time.perf_counter()

    def _run(self):
        while not self._stop.wait(self.every):
            self.say(f"  still {self.what} ({time.perf_counter() - self.t0:.0f} s)")

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.seconds = time.perf_counter() - self.t0


def prepare(args, say):
    """Everything ``fit`` checks before any work: data, specs, settings."""
    config = read_config(args.config) if args.config else {}
    time_col = args.time or config.get("time", "time")
    gap_factor = args.gap_factor or float(config.get("gap_factor", 3.0))
    outputs = _outputs(args, config)
    detector_params, network = _settings(args, config)
    det = _build(outputs, detector_params, network, args)
    columns_needed = list(dict.fromkeys(
        c for out, ins in outputs.items() for c in (*ins, out)
    ))
    table = read_table(args.data)
    require_columns(table, columns_needed, args.data)
    columns = [c for c in table.columns if c in set(columns_needed)]
    t = time_seconds(table, time_col)
    signals = numeric_signals(table, columns)
    washout = 0 if det.washout == "auto" else int(det.washout)
    segs = cut_segments(
        t, signals, table[time_col], gap_factor=gap_factor,
        min_length=max(2 * washout, 30),
    )
    say(f"read {len(table)} rows of {len(columns)} signals from {args.data}; "
        f"{segs.n_segments} segment(s), median step {segs.median_step:g} s")
    for note in segs.notes:
        say(f"  {note}")
    if segs.n_segments == 0:
        raise InputError(
            f"no usable segment in {args.data}: every stretch between gaps and "
            f"missing values is shorter than {max(2 * washout, 30)} rows."
        )
    check_enough(segs.lengths(), det)
    return SimpleNamespace(
        det=det, table=table, t=t, signals=signals, segs=segs, columns=columns,
        outputs=outputs, time_col=time_col, gap_factor=gap_factor,
    )


def run_fit(args, say):
    """The ``fit`` command; returns the exit status."""
    p = prepare(args, say)
    det, segs = p.det, p.segs
    used = segs.used
    X = p.signals.loc[used].reset_index(drop=True)
    groups = segs.ids[used]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    say(f"fitting {len(p.outputs)} residual model(s) on {used.sum()} rows: "
        f"{det.cv} cross-validation folds and a refit")
    with warnings.catch_warnings(record=True) as caught, \
            _Ticker(say, "fitting") as tick:
        warnings.simplefilter("always", UserWarning)
        det.fit(X, groups=groups)
    cautions = list(dict.fromkeys(
        str(w.message) for w in caught if issubclass(w.category, UserWarning)
    ))
    for text in cautions:
        say(f"warning: {text}")
    say(f"fitted in {tick.seconds:.1f} s")

    import joblib

    from .. import __version__

    bundle = {
        "format": BUNDLE_FORMAT,
        "version": __version__,
        "detector": det,
        "columns": p.columns,
        "time_column": p.time_col,
        "gap_factor": p.gap_factor,
        "median_step": segs.median_step,
        "outputs": p.outputs,
        "isolator": None,
    }
    path = out / "detector.joblib"
    joblib.dump(bundle, path)
    t_used = p.t[used]
    fig_note = plot_statistics(
        out / "fit.png", t_used, det.oof_statistics_, det.statistic_thresholds_,
        list(det.outputs_), title="out-of-fold statistics on the fault-free data",
    )
    report = fit_report(
        det, data=args.data, table=p.table, segs=segs,
        X=X, figure=None if fig_note else "fit.png", figure_note=fig_note,
        command=getattr(args, "command_line", ""), seconds=tick.seconds,
        cautions=cautions,
    )
    (out / "report.md").write_text(report, encoding="utf-8")
    say(f"wrote {path}, {out / 'report.md'}"
        + ("" if fig_note else f", {out / 'fit.png'}"))
    if fig_note:
        say(fig_note)
    return 0
