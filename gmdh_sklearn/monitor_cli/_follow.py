"""``gmdh-monitor run --follow``: watch a growing CSV, print alarms as they come.

New complete lines of the file are read every ``--poll`` seconds and fed to
the detector's online monitor (:meth:`gmdh_sklearn.FaultDetector.stream`);
the record is cut (``reset()``) where ``run`` cuts it: at a time gap longer
than the fit's ``gap_factor`` times its sampling step and at a row with a
missing value (not used). One line per alarmed row (time, ``ALARM``, which
residuals, the peak statistic over its threshold, the diagnosis with an
isolator), one when an alarm clears. Stops on Ctrl-C, after
``--idle-timeout`` seconds without a new line, or after ``--max-rows`` rows.
"""

import io
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ._data import InputError, numeric_signals, require_columns


class _Lines:
    """The complete lines appended to a file since the last read."""

    def __init__(self, path):
        self.path, self.offset, self.partial = Path(path), 0, b""

    def read(self):
        if not self.path.is_file():
            return []
        size = self.path.stat().st_size
        if size < self.offset:
            raise InputError(
                f"{self.path} shrank while followed (was {self.offset} bytes, now "
                f"{size}); --follow watches a file that only grows."
            )
        with open(self.path, "rb") as fh:
            fh.seek(self.offset)
            data = fh.read()
        self.offset += len(data)
        data = self.partial + data
        cut = data.rfind(b"\n") + 1
        self.partial = data[cut:]
        return [line + "\n" for line in data[:cut].decode().splitlines() if line]


def _seconds(raw, column):
    """Absolute seconds of a chunk of the time column (numbers or dates)."""
    numbers = pd.to_numeric(raw, errors="coerce")
    if numbers.notna().all():
        return numbers.to_numpy(dtype=float)
    stamps = pd.to_datetime(raw, errors="coerce", format="mixed")
    if stamps.isna().any():
        value = raw[stamps.isna()].iloc[0]
        raise InputError(
            f"time column {column!r} holds a value that is neither a number nor "
            f"a date: {value!r}."
        )
    return (stamps - pd.Timestamp(0)).dt.total_seconds().to_numpy()


class _Follower:
    """The online monitor of one followed record and what it printed."""

    def __init__(self, bundle, isolator, time_col, echo):
        det = bundle["detector"]
        self.columns = list(bundle["columns"])
        self.time_col = time_col
        # the diagnosis needs the isolator of this very detector (its residuals)
        same = isolator is not None and isolator.detector_ is det
        self.online = det.stream(isolator if same else None)
        self.diagnose = same
        self.names = list(det.outputs_)
        self.thr = np.maximum(det.statistic_thresholds_, np.finfo(float).tiny)
        self.gap = bundle["gap_factor"] * bundle["median_step"]
        self.echo = echo
        self.last_t, self.cut, self.started = None, False, False
        self.in_alarm, self.n_rows, self.n_alarms = False, 0, 0

    def feed(self, table):
        """Monitor the rows of ``table`` (a chunk of the file)."""
        require_columns(table, [self.time_col, *self.columns], "the followed file")
        raw = table[self.time_col]
        t = _seconds(raw, self.time_col)
        signals = numeric_signals(table, self.columns).to_numpy()
        prev = np.r_[np.nan if self.last_t is None else self.last_t, t[:-1]]
        back = np.flatnonzero(t - prev <= 0)
        if back.size:
            i = int(back[0])
            raise InputError(
                f"time column {self.time_col!r} does not increase at {raw.iloc[i]!r}; "
                "--follow takes rows in time order."
            )
        self.last_t = float(t[-1])
        gap = t - prev > self.gap
        missing = np.isnan(signals).any(axis=1)
        # runs of usable rows between cuts (a gap before a row, a missing row)
        start = None
        for k in range(len(t)):
            if missing[k] or gap[k]:
                if start is not None:
                    self._block(signals[start:k], raw.iloc[start:k])
                start, self.cut = None, True
            if start is None and not missing[k]:
                start = k
        if start is not None:
            self._block(signals[start:], raw.iloc[start:])

    def _block(self, X, times):
        if self.cut and self.started:
            self.online.reset()
        self.cut, self.started = False, True
        res = self.online.update(X)
        ratio = np.max(res.statistics / self.thr, axis=1)
        for i, alarm in enumerate(res.alarms):
            if alarm:
                which = "|".join(
                    n for n, a in zip(self.names, res.residual_alarms[i], strict=True)
                    if a
                )
                line = f"{times.iloc[i]}  ALARM  {which}  {ratio[i]:.3g} x threshold"
                if self.diagnose:
                    line += f"  diagnosis {res.diagnosis[i]}"
                self.echo(line)
                self.n_alarms += 1
            elif self.in_alarm:
                self.echo(f"{times.iloc[i]}  clear")
            self.in_alarm = bool(alarm)
        self.n_rows += X.shape[0]


def run_follow(args, say, echo):
    """``run --follow``; returns the exit status."""
    from ._run import load_bundle, load_isolator

    if len(args.data) != 1:
        raise InputError("--follow watches one file; pass one DATA.")
    bundle = load_bundle(args.detector)
    isolator = load_isolator(args.isolator) if args.isolator else bundle["isolator"]
    follower = _Follower(bundle, isolator, args.time or bundle["time_column"], echo)
    lines, header = _Lines(args.data[0]), None
    idle_since = time.monotonic()
    say(f"following {args.data[0]} (poll {args.poll:g} s); Ctrl-C stops")
    try:
        while args.max_rows is None or follower.n_rows < args.max_rows:
            new = lines.read()
            if header is None and new:
                header = new.pop(0)
            if not new:
                if (args.idle_timeout is not None
                        and time.monotonic() - idle_since >= args.idle_timeout):
                    break
                time.sleep(args.poll)
                continue
            idle_since = time.monotonic()
            if args.max_rows is not None:
                new = new[: args.max_rows - follower.n_rows]
            try:
                table = pd.read_csv(io.StringIO(header + "".join(new)))
            except pd.errors.ParserError as exc:
                raise InputError(f"cannot parse new lines of {args.data[0]}: "
                                 f"{str(exc).splitlines()[0]}") from None
            follower.feed(table)
    except KeyboardInterrupt:
        pass
    echo(f"{args.data[0]}: followed {follower.n_rows} rows, "
         f"{follower.n_alarms} alarmed")
    return 0
