"""The markdown report of ``gmdh-monitor fit``."""

import numpy as np


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header)))
             + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def accuracy_rows(det, X):
    """Per residual: out-of-fold free-run RMS error against the output's spread.

    The out-of-fold residuals are the models simulated in free run on
    segments they were not fitted on (after the washout).
    """
    rows = []
    for j, (name, inputs) in enumerate(det.outputs_.items()):
        used = np.isfinite(det.oof_statistics_[:, j])
        r = det.oof_residuals_[used, j]
        rms = float(np.sqrt(np.mean(r**2))) if r.size else float("nan")
        # gmdh-monitor names each residual after its output column
        spread = float(np.std(X[name].to_numpy()[used]))
        rows.append([
            name, ", ".join(inputs), f"{rms:.4g}", f"{spread:.4g}",
            f"{rms / spread:.3f}" if spread > 0 else "-",
            f"{float(np.max(np.abs(r))) if r.size else float('nan'):.4g}",
        ])
    return rows


def fit_report(det, *, data, table, segs, X, figure, figure_note, command,
               seconds, cautions=()):
    """The report's text: data, cuts, model accuracy, thresholds, calibration."""
    cal = det.calibration_
    lengths = segs.lengths()
    lines = [
        "# gmdh-monitor fit",
        "",
        f"command: `{command}`" if command else "",
        "",
        "## Data",
        "",
        f"- file: `{data}`, {len(table)} rows; used: {int(segs.used.sum())} rows in "
        f"{segs.n_segments} segment(s) (lengths {lengths.min()}..{lengths.max()} "
        f"rows), median step {segs.median_step:g} s",
    ]
    lines += [f"- {note}" for note in segs.notes] or ["- no cuts"]
    lines += [
        "",
        "## Residual models: free-run error on held-out segments",
        "",
        f"Out of fold ({cal['n_folds']} folds): each model simulated without "
        f"its measured output on segments it was not fitted on, after the "
        f"washout of {det.washout_} samples. Fit time {seconds:.1f} s.",
        "",
    ]
    lines += _table(
        ["residual", "inputs", "RMS error", "output std", "RMS / std", "max |error|"],
        accuracy_rows(det, X),
    )
    if cautions:
        lines += ["", "Warnings of the fit:", ""] + [f"- {c}" for c in cautions]
    lines += ["", "## Thresholds", ""]
    statistic = det.statistic + (
        f" (drift {det.drift:g})" if det.statistic == "cusum" else
        f" (window {det.window})" if det.statistic == "ewma" else ""
    )
    lines += [
        f"Statistic {statistic}, band {det.band}, in units of each residual's "
        f"robust scale; the band is the threshold in the output's unit"
        + (" (at the global scale; the adaptive band follows the operating point)"
           if det.band == "adaptive" else "")
        + ".",
        "",
    ]
    lines += _table(
        ["residual", "scale", "centre", "threshold [scales]", "band [output unit]"],
        [[name, f"{det.scales_[j]:.4g}", f"{det.centers_[j]:.4g}",
          f"{det.statistic_thresholds_[j]:.4g}", f"{det.residual_bands_[j]:.4g}"]
         for j, name in enumerate(det.outputs_)],
    )
    unit = "windows" if cal["method"] == "block_max" else "samples"
    lines += [
        "",
        "## Calibration",
        "",
        f"- method {cal['method']}"
        + (f", windows of {cal['block_length']} samples"
           if cal["method"] == "block_max" else "")
        + f", false-alarm rate {cal['false_alarm_rate']:g} per "
        + ("window" if unit == "windows" else "sample"),
        f"- {cal['n_samples']} out-of-fold samples after the washout, "
        f"{cal['n_scores']} calibration {unit}; conformal rank {cal['rank']}"
        + ("" if cal["exact"] else " (too few: the thresholds are the largest "
           "out-of-fold values)"),
        f"- {cal['n_fault_free']} fault-free rows, {cal['n_folds']} folds",
        "",
        "## Figure",
        "",
        f"![out-of-fold statistics]({figure})" if figure else f"{figure_note}.",
        "",
    ]
    return "\n".join(line for line in lines if line is not None)
