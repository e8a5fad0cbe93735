"""One record through a saved detector: alarms.csv, run.png, the summary."""

from pathlib import Path

import numpy as np
import pandas as pd

from ._data import numeric_signals
from ._figures import plot_statistics

#: Rows monitored per call on long records (a progress line after each).
CHUNK_ROWS = 200_000


def _monitor(det, X, ids, say):
    """``det.monitor`` over the used rows, whole segments per call."""
    n = X.shape[0]
    bounds = np.r_[0, np.flatnonzero(np.diff(ids)) + 1, n]
    chunks, a = [], 0
    for b in bounds[1:]:
        if b - a >= CHUNK_ROWS or b == n:
            chunks.append((a, int(b)))
            a = int(b)
    parts = []
    for a, b in chunks:
        parts.append(det.monitor(X.iloc[a:b], groups=ids[a:b]))
        if len(chunks) > 1:
            say(f"  monitored {b} of {n} rows")
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def episodes(alarm, residual_alarms, ids, t_raw, names, ratio):
    """Alarm episodes: start, end, duration (rows), residuals, peak ratio."""
    edges = np.diff(np.r_[0, alarm.astype(np.int8), 0])
    out = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1),
                    strict=True):
        which = [names[j] for j in np.flatnonzero(residual_alarms[a:b].any(axis=0))]
        out.append({
            "start": t_raw[a], "end": t_raw[b - 1], "rows": int(b - a),
            "residuals": "|".join(which), "peak": float(np.nanmax(ratio[a:b])),
            "last": int(b - 1),
        })
    return out


def screen(det, isolator, rec, out, say):
    """Monitor one prepared record, write its files, return its summary lines.

    ``rec``: the checked record (:func:`~._run.prepare_record`); ``out``: its
    output folder.
    """
    table, segs, time_col = rec.table, rec.segs, rec.time_col
    used = segs.used
    ids = segs.ids[used]
    res = _monitor(det, rec.signals.loc[used].reset_index(drop=True), ids, say)
    names = list(det.outputs_)
    n, m = len(table), len(names)
    thr = det.statistic_thresholds_

    def full(values):
        out = np.full((n, m), np.nan)
        out[used] = values
        return out

    ratio = np.full(n, np.nan)
    ratio[used] = np.max(res["statistics"] / np.maximum(thr, np.finfo(float).tiny),
                         axis=1)
    alarm = np.zeros(n, dtype=bool)
    alarm[used] = res["alarms"]
    ralarm = np.zeros((n, m), dtype=bool)
    ralarm[used] = res["residual_alarms"]
    frame = {
        time_col: table[time_col].to_numpy(),
        "segment": segs.ids,
        "alarm": pd.array(np.where(used, alarm.astype(int), -1), dtype="Int64"),
        "residuals": ["|".join(names[j] for j in np.flatnonzero(r)) for r in ralarm],
    }
    frame["alarm"][~used] = pd.NA
    stats, bands, resid = (full(res[k]) for k in ("statistics", "bands", "residuals"))
    for j, name in enumerate(names):
        frame[f"statistic_{name}"] = stats[:, j]
        frame[f"threshold_{name}"] = np.where(used, thr[j], np.nan)
        frame[f"residual_{name}"] = resid[:, j]
        frame[f"band_{name}"] = bands[:, j]
    if isolator is not None:
        diag = isolator.diagnose(
            numeric_signals(table, rec.iso_cols).loc[used].reset_index(drop=True),
            groups=ids,
        ).diagnosis
        frame["diagnosis"] = np.full(n, "", dtype=object)
        frame["diagnosis"][used] = diag
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    alarms_path = out / "alarms.csv"
    pd.DataFrame(frame).to_csv(alarms_path, index=False)

    fig_note = plot_statistics(
        out / "run.png", rec.t_plot, stats, thr, names, alarms=ralarm,
        title=f"{rec.path}: statistics, thresholds (dashed), alarms (red)",
    )
    eps = episodes(alarm, ralarm, segs.ids, table[time_col].to_numpy(), names, ratio)
    say(f"wrote {alarms_path}" + ("" if fig_note else f", {out / 'run.png'}"))
    if fig_note:
        say(fig_note)
    return _summary(rec.path, n, used, alarm, segs, eps, ralarm, names,
                    frame.get("diagnosis"))


def _summary(data, n, used, alarm, segs, eps, ralarm, names, diagnosis,
             max_lines=10):
    """One screen: rows, alarmed share per residual, the alarm episodes."""
    lines = []
    echo = lines.append
    echo(f"{data}: {n} rows, {int(used.sum())} monitored in {segs.n_segments} "
         f"segment(s), {int((~used).sum())} without data")
    share = ", ".join(
        f"{name} {ralarm[used, j].mean():.2%}" for j, name in enumerate(names)
    )
    echo(f"alarmed: {alarm[used].mean():.2%} of the monitored rows ({share}); "
         f"{len(eps)} alarm episode(s)")
    for e in eps[:max_lines]:
        line = (f"  {e['start']} .. {e['end']}  {e['rows']} rows  "
                f"{e['residuals']}  peak {e['peak']:.3g} x threshold")
        if diagnosis is not None:
            line += f"  diagnosis {diagnosis[e['last']]}"
        echo(line)
    if len(eps) > max_lines:
        echo(f"  ... and {len(eps) - max_lines} more (see alarms.csv)")
    return lines
