"""Report folder of a benchmark run: report.md, CSV tables, PNG figures."""

import os
import platform
from pathlib import Path

import numpy as np

from ._tables import MODE_CODES, n_detected, to_markdown

#: Why scenarios stay below the noise, from the fault effects measured with a
#: faithful DABLib simulation in the DGen setting (this simulator) and the
#: fault formulas of DABLib v1.22. Used to annotate undetected scenarios in the report.
EFFECT_NOTES = {
    "f14": "invisible by construction: only the extended output Ps' changes "
    "(DABLib v1.22)",
    "f8": "effect below the noise in DABLib v1.22 (ΔX', ΔF' ≈ 2e-4 for B)",
    "f12": "small: ΔX' ≈ −0.012, ΔF' ≈ +0.019 for B; S/M smaller still",
    "f11": "small: ΔX' ≈ +0.011, ΔF' ≈ −0.012 for B",
    "f1": "S only cuts the top of the CV cycle (ΔX' mean abs 0.007)",
    "f5": "F' drops by at most 5 % of the flow (Fv(1 − 0.05 fs)), hidden when F' is "
    "clipped at 1",
    "f9": "tiny air leak (0.1·fs·2e-6·√Ps kg/s) that the positioner compensates",
    "f16": "S/M: the remaining supply (450/300 kPa) still closes the valve",
    "f4": "friction dead band grows slowly; visible only as extra tracking lag",
    "f10": "S/M: leak and area loss that the positioner largely compensates",
    "f7": "T1' saturates at 1 (visible in the model inputs)",
}


def _fmt_s(v):
    return "–" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.1f}"


def summary_lines(result):
    """Plain-text summary of the results beside the published ones (also
    printed by the CLI)."""
    s = result.summary
    cfg = result.config
    lines = []
    fdr = s["false_detection_rate"]
    lines.append(
        f"False detection rate on {s['n_ff_scenarios']} fault-free validation "
        "scenarios "
        f"(DD incl. {result.detector.alarm_hold}-s hold, t_on…t_hor): "
        f"{100 * fdr:.2f} % "
        f"({s['n_false_detections']} false detections; pre-fault zones of the "
        f"scenarios: {100 * s.get('pre_fault_rate', np.nan):.2f} %)"
    )
    n, nd = s["n_scenarios"], s["n_detected"]
    paper_n = s["published_detected_same_scenarios"]
    lines.append(
        f"Detected scenarios: {nd} of {n} (Mrugalski et al. 2003: {paper_n} of the "
        f"same {n})"
    )
    lines.append(
        f"Mean t_dt over detected big abrupt faults: {_fmt_s(s['mean_t_dt_big'])} s "
        f"({s['n_big_detected']} of {s['n_big']} big detected)"
    )
    if "table1_best_valid" in s:
        best = ", ".join(f"{k}: {v}" for k, v in s["table1_best_valid"].items())
        lines.append(f"Table 1 lowest validation SSE — {best}")
    mlp = s.get("mlp_fit_s_F", np.nan)
    lines.append(
        f"Runtime: {s['runtime_s']:.1f} s (n_jobs={cfg.n_jobs})"
        + (
            f" = {s['runtime_s'] / mlp:.0f} × the MLP fit for F in Table 1 "
            f"({mlp:.2f} s)"
            if n == 44 and not cfg.full and np.isfinite(mlp)
            else ""
        )
    )
    if not cfg.full:
        lines.append(
            f"Note: the 1-day incipient ramps were time-compressed to "
            f"{cfg.compressed_ramp:.0f} s (run with --full for 86 400 s)."
        )
    return lines


def setting_name(cfg):
    """One-line name of the noise/identification setting of a run."""
    noise = "DABLib noise"
    if cfg.noise == "plant":
        noise = "plant-like noise (F 0.05, X 0.025)"
    return f"{noise}, {cfg.excitation} identification"


def settings_table(result):
    """One row per setting run: detected/44, r_fd, mean t_dt (big)."""
    s = result.summary
    plant = result.config.noise == "plant"
    cmd = "`gmdh-damadics" + (" --plant-noise`" if plant else "`")
    return [
        "| setting | command | detected | r_fd fault-free runs | r_fd pre-fault zones "
        "| mean t_dt (big) |",
        "| --- | --- | --- | --- | --- | --- |",
        f"| {setting_name(result.config)} | {cmd} "
        f"| {s['n_detected']}/{s['n_scenarios']} "
        f"| {100 * s['false_detection_rate']:.2f} % "
        f"| {100 * s.get('pre_fault_rate', np.nan):.2f} % "
        f"| {_fmt_s(s['mean_t_dt_big'])} s |",
    ]


def _given_fits_note(t1):
    """Says which dynamic GMDH rows are the detector's networks (or nothing)."""
    given = [] if t1 is None else t1.attrs.get("given_fits", [])
    if not given:
        return ""
    return (
        f" Dynamic GMDH ({', '.join(given)}): the detector's final-refit "
        "networks (the same estimator on the same identification records, "
        "fitted once); their fit_s is that fit's: after the cross-validation "
        "folds, one network at a time with the run's n_jobs as its own "
        "(FaultDetector's refit), as the MLP and the static GMDH are fitted "
        "alone."
    )


def table1_markdown(t1):
    """Table 1 as markdown (model × output, SSE_t / SSE_v)."""
    if t1 is None:
        return "(Table 1 not computed)"
    view = t1.set_index(["model", "output"])[["SSE_t", "SSE_v", "n_t", "n_v", "fit_s"]]
    view = view.reset_index()
    view.index = view.pop("model")
    return to_markdown(view, index_name="model")


def table2_markdown(result):
    """Our Table 2 beside the published one (columns ``paper S`` … ``paper I``)."""
    comp = result.comparison.copy()
    return to_markdown(comp, index_name="fault")


def undetected_markdown(result):
    """Undetected scenarios with the measured effect/threshold ratio and why."""
    df = result.scenarios
    nd = df[~df["detected"]]
    if nd.empty:
        return "All scenarios run were detected."
    lines = [
        "| scenario | r_F: fault (fault-free) | r_X: fault (fault-free) | verdict | "
        "why |",
        "| --- | --- | --- | --- | --- |",
    ]
    for _, r in nd.iterrows():
        lines.append(
            f"| {r['fault']} {r['mode']} | {r.get('effect_F', np.nan):.2f} "
            f"({r.get('noise_F', np.nan):.2f}) | {r.get('effect_X', np.nan):.2f} "
            f"({r.get('noise_X', np.nan):.2f}) | {_verdict(r)} | "
            f"{EFFECT_NOTES.get(r['fault'], '')} |"
        )
    return "\n".join(lines)


def _verdict(row):
    """Below the noise, or visible but inside the band the model error sets."""
    ratios = [
        (row.get(f"effect_{k}", np.nan), row.get(f"noise_{k}", np.nan)) for k in "FX"
    ]
    gain = max((e / n for e, n in ratios if n and n == n), default=np.nan)
    if gain != gain or gain < 1.15:
        return "no visible effect: residual as in the fault-free part"
    return (
        f"visible (×{gain:.1f} the fault-free level) but inside the threshold band, "
        "which the model error sets"
    )


def scenario_markdown(result):
    """Per-scenario results as markdown."""
    cols = [
        "fault",
        "mode",
        "strength",
        "t_hor",
        "label",
        "t_dt",
        "r_fd",
        "r_td",
        "fs_d",
        "effect_F",
        "effect_X",
    ]
    df = result.scenarios[[c for c in cols if c in result.scenarios.columns]].copy()
    df.index = [f"{i + 1}" for i in range(len(df))]
    return to_markdown(df, index_name="#")


def write_figures(result, out):
    """Write the PNG figures; returns the list of file names."""
    import matplotlib

    if "MPLBACKEND" not in os.environ:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting import ModelOutputDisplay, ResidualDisplay
    from ._display import DetectionTableDisplay

    names = []
    preds = result.plot_data.get("table1_predictions") or {}
    dyn = {o: v for (o, m), v in preds.items() if m == "dynamic GMDH"}
    if dyn:
        fig, axes = plt.subplots(
            len(dyn), 1, figsize=(8, 2.6 * len(dyn)), squeeze=False
        )
        for ax, (o, (y, yhat)) in zip(axes[:, 0], dyn.items(), strict=True):
            n = min(len(y), 600)
            ModelOutputDisplay(
                np.arange(n), y[:n], yhat[:n], name=f"{o} (scaled)"
            ).plot(
                ax=ax,
                title=f"{o}: system (—) and dynamic GMDH model (···), validation data",
            )
        fig.tight_layout()
        fig.savefig(out / "fig8_system_vs_model.png", dpi=110)
        plt.close(fig)
        names.append("fig8_system_vs_model.png")
    for (fault, mode), tr in result.plot_data.get("traces", {}).items():
        d = ResidualDisplay(
            tr["time"],
            tr["residuals"],
            thresholds=tr["thresholds"],
            alarms=tr["alarms"].to_numpy(),
            fault_window=tr["fault_window"],
        )
        d.plot(title=f"residuals, fault {fault} {mode} (shaded: fault window, alarms)")
        d.figure_.tight_layout()
        name = f"fig9_residuals_{fault}_{mode}.png"
        d.figure_.savefig(out / name, dpi=110)
        plt.close(d.figure_)
        names.append(name)
    if getattr(result, "isolation", None) is not None:
        from ._isolation import plot_isolation_confusion

        ax = plot_isolation_confusion(result.isolation)
        ax.figure.savefig(out / "table3_confusion.png", dpi=110, bbox_inches="tight")
        plt.close(ax.figure)
        names.append("table3_confusion.png")
    d = DetectionTableDisplay(
        result.table2, reference=result.published_table2, modes=MODE_CODES
    ).plot(
        titles=(
            f"gmdh-sklearn ({n_detected(result.table2)} detected)",
            f"Mrugalski et al. 2003 ({n_detected(result.published_table2)} detected)",
        )
    )
    d.figure_.tight_layout()
    d.figure_.savefig(out / "table2_heatmap.png", dpi=110)
    plt.close(d.figure_)
    names.append("table2_heatmap.png")
    return names


def write_report(result, out, *, command="gmdh-damadics", figures=True):
    """Write ``report.md``, CSVs and PNGs into ``out``; returns the report text."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result.scenarios.to_csv(out / "scenarios.csv", index=False)
    result.table2.to_csv(out / "table2.csv")
    result.published_table2.to_csv(out / "table2_published.csv")
    result.comparison.to_csv(out / "table2_comparison.csv")
    result.validation.to_csv(out / "validation_fault_free.csv", index=False)
    if result.table1 is not None:
        result.table1.to_csv(out / "table1.csv", index=False)
    if getattr(result, "isolation", None) is not None:
        result.isolation.table.to_csv(out / "table3.csv")
    fig_names = write_figures(result, out) if figures else []
    text = render_report(result, command=command, figures=fig_names)
    (out / "report.md").write_text(text, encoding="utf-8")
    return text


def render_report(result, *, command="gmdh-damadics", figures=()):
    """The markdown report of a run."""
    import sklearn

    from .. import __version__

    t = result.timings
    parts = [
        "# DAMADICS Step-I fault-detection benchmark (gmdh-sklearn)",
        "",
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"scikit-learn {sklearn.__version__}, gmdh-sklearn {__version__}  ",
        f"Runtime: {t.get('wall_s', t.get('total_s', float('nan'))):.1f} s wall clock "
        "(simulation of identification data "
        f"{t.get('simulate_identification_s', 0):.1f} s, "
        f"Table 1 {t.get('table1_s', 0):.1f} s, detector fit "
        f"{t.get('detector_fit_s', 0):.1f} s, "
        f"fault-free validation {t.get('validation_s', 0):.1f} s, scenario simulation "
        f"{t.get('simulate_scenarios_s', 0):.1f} s, scoring "
        f"{t.get('scoring_s', 0):.1f} s"
        + (f", isolation {t['isolation_s']:.1f} s" if "isolation_s" in t else "")
        + ")",
        "",
        "## Summary",
        "",
        *[f"- {line}" for line in summary_lines(result)],
        "",
        "## Settings",
        "",
        *settings_table(result),
        "",
        "## Diagnosis",
        "",
        *[f"- {line}" for line in diagnosis_lines(result)],
        "",
        "## Setup",
        "",
        *setup_lines(result),
        "",
        "## Table 1 — SSE on training (SSE_t) and validation (SSE_v) data",
        "",
        "Output scaled to [−0.8, 0.8] by the training range; free-run (parallel-model) "
        "outputs; first 20 s of each record dropped. Mrugalski et al. (2003): "
        "MLP 0.191 / 0.650, "
        "static "
        "GMDH 0.231 / 0.259, dynamic GMDH 0.163 / 0.166 (real data, other sample "
        "sizes)."
        + _given_fits_note(result.table1),
        "",
        table1_markdown(result.table1),
        "",
        "## Table 2 — fault detection (S, M, B, I: this package; paper S … paper I: "
        "Mrugalski, Arinton & Korbicz 2003)",
        "",
        f"Detected: this package {n_detected(result.table2)}, Mrugalski et al. "
        f"{result.summary['published_detected_same_scenarios']} "
        "(of the scenarios run). "
        "Blank = DGen defines no such scenario.",
        "",
        table2_markdown(result),
        "",
        "## Scenarios not detected, and why",
        "",
        "Numbers: 95th percentile of |residual| / threshold over the last 600 s "
        "before t_hor (fault at full strength); in brackets the same over the "
        "fault-free part [t_on, t_from) of the same run. A fault is detectable when "
        "its ratio exceeds 1 persistently; the fault-free ratio shows how far the "
        "threshold sits above the model error and noise.",
        "",
        undetected_markdown(result),
        "",
        "## Per-scenario results",
        "",
        "t_dt: time from t_from to the last rising edge of DD (s, −1 = not "
        "determinable); "
        "r_fd over [t_on, t_from), r_td over [t_from, t_hor); fs_d: fault strength at "
        "detection (PICalc conventions, `gmdh_sklearn.metrics.detection_indices`).",
        "",
        scenario_markdown(result),
        "",
        "## Fault-free validation scenarios",
        "",
        to_markdown(result.validation, index_name="#"),
        "",
    ]
    if getattr(result, "isolation", None) is not None:
        parts += isolation_lines(result)
    if figures:
        parts += ["## Figures", "", *[f"![{f}]({f})" for f in figures], ""]
    return "\n".join(parts)


def diagnosis_lines(result):
    """What limits detection, from this run's own numbers."""
    out = []
    from ._scenarios import NOISE_STD, PLANT_NOISE

    cfg = result.config
    thr = _thresholds(result)

    def sigma(k):
        return PLANT_NOISE.get(k, NOISE_STD) if cfg.noise == "plant" else NOISE_STD

    adaptive = getattr(cfg, "band", "constant") == "adaptive"
    out.append(
        ("Threshold bands at the residual's global scale: " if adaptive
         else "Threshold bands: ")
        + ", ".join(
            f"±{v:.3f} on {k} (= {v / sigma(k):.0f} σ of the sensor noise)"
            for k, v in thr.items()
        )
        + (
            "; the adaptive band scales them with the predicted local size of the "
            "model error (narrow where the model is accurate, wide in the phases of "
            "the DGen cycle where it is not)."
            if adaptive
            else ". The band is set by the largest persistent out-of-fold model "
            "error on fault-free data, which repeats with the DGen cycle "
            "(deterministic model error, not noise)."
        )
    )
    t1 = result.table1
    if t1 is not None and len(t1):
        parts = []
        for o, g in t1.groupby("output"):
            best = g.loc[g["SSE_v"].idxmin()]
            dyn = g[g["model"] == "dynamic GMDH"]
            if len(dyn):
                ratio = float(dyn["SSE_v"].iloc[0] / best["SSE_v"])
                parts.append(
                    f"{o}: dynamic GMDH SSE_v = {ratio:.1f} × the best "
                    f"({best['model']})"
                )
        out.append("Model accuracy (Table 1) — " + "; ".join(parts) + ".")
    nd = result.scenarios[~result.scenarios["detected"]]
    if len(nd):
        vis = [
            f"{r.fault} {r.mode}"
            for r in nd.itertuples()
            if not _verdict(r._asdict()).startswith("no visible")
        ]
        out.append(
            f"{len(nd)} scenarios not detected: {len(nd) - len(vis)} show no visible "
            f"effect in the residuals; {len(vis)} are visible but inside the band "
            f"({', '.join(vis) if vis else '–'}) — these need a more accurate model."
        )
    return out


def _models_sentence(det, est):
    """How the residual generator's models were chosen (one or selected)."""
    if not isinstance(det.estimator, list):
        return f"one clone each of `{est}`."
    cands = "; ".join(
        f"{i}: `{' '.join(repr(c).split())}`" for i, c in enumerate(det.estimator)
    )
    kept = ", ".join(
        f"{name}: candidate {c} (out-of-fold RMS "
        + " / ".join(f"{e:.4g}" for e in det.candidate_errors_[:, j])
        + ")"
        for j, (name, c) in enumerate(det.selected_.items())
    )
    return (
        "each the candidate with the lowest out-of-fold free-run RMS error on "
        "the detector's own folds (`FaultDetector` with a list of estimators; "
        f"`DYNAMIC_CANDIDATES`). Candidates: {cands}. Kept: {kept}."
    )


def setup_lines(result):
    """Markdown bullets describing exactly what the run did."""
    cfg = result.config
    det = result.detector
    thr = ", ".join(f"{k} = {v:.4g}" for k, v in _thresholds(result).items())
    est = " ".join(repr(det.estimator).split())
    comp = (
        "full length (86 400-s ramps, t_hor = 85 500 s)."
        if cfg.full
        else f"the 1-day ramps are **time-compressed** to {cfg.compressed_ramp:.0f} s "
        "(t_hor = t_from + ramp + 600 s); `--full` runs them at full length. The "
        "short (f13, 900 s) and medium (f4, f17, 3600 s) ramps are unchanged."
    )
    return [
        f"- Identification: {cfg.n_id_records} fault-free simulator records of "
        f"{cfg.id_duration:.0f} s, excitation `{cfg.excitation}`: the 44 Step-I "
        "scenarios run on the DGen sines, so the residual generators are identified "
        "in that operating regime; the records differ by their noise seeds (master "
        f"seed {cfg.random_state}). Each record keeps its start (actuator "
        "start-up from rest), as every scenario and validation run starts.",
        "- Models (as in Mrugalski et al. 2003, §4): F = r_F(X, P1, P2, T1) and "
        "X = r_X(CV, P1, P2, T1), " + _models_sentence(det, est),
        f"- Detector: `benchmark_detector()` = `FaultDetector(statistic="
        f"{det.statistic!r}, band={det.band!r}, "
        + ("" if getattr(det, "center", "constant") == "constant"
           else f"center={det.center!r}, ")
        + f"calibration={det.calibration!r}, "
        f"block_length={det.block_length}, false_alarm_rate={det.false_alarm_rate:g}, "
        f"min_alarm_duration={det.min_alarm_duration}, alarm_hold={det.alarm_hold}, "
        f"threshold_scale={det.threshold_scale:g})`"
        + (f", EWMA window {det.window} s" if det.statistic == "ewma" else "")
        + (f", CUSUM drift {det.drift:g} scales" if det.statistic == "cusum" else "")
        + ". One cross-validation pass "
        f"({det.calibration_.get('n_folds', '?')} folds of whole records, washout "
        f"{det.washout_} samples); per-residual thresholds calibrated jointly on "
        "the statistic that alarms (after persistence and hold) over "
        f"{det.calibration_.get('n_scores', '?')} out-of-fold windows "
        f"(rank {det.calibration_.get('rank', '?')}"
        + ("" if det.calibration_.get("exact", True) else ": too few, max used")
        + f"): at most a {det.false_alarm_rate:g} chance of a false alarm of the "
        f"whole detector per {det.block_length}-s window. "
        + f"Bands: {thr}.",
        f"- Alarms: exceedance for {det.min_alarm_duration} consecutive samples, held "
        f"for {det.alarm_hold} s (`alarm_hold`, one DGen set-point period). Decision "
        "DD = `detector.predict(X) == -1`.",
        "- Detected: DD has a rising edge in [t_from, t_hor) after which it stays high "
        "up to t_hor (PICalc's last rising edge starts a permanent detection). "
        "DM_F / DM_X: the residual(s) whose own held alarm "
        "(`monitor(X).residual_alarms`) covers at least half of [t_edge, t_hor).",
        f"- Fault-free validation: {cfg.n_ff_scenarios} DGen runs of 1500 s with seeds "
        "never used for identification or calibration; false detection rate = share "
        "of [t_on, t_hor) = [300, 1500) s with DD high (hold included). The Step-I "
        "scenarios have independent noise each.",
        f"- Incipient scenarios: {comp}",
    ]


def _thresholds(result):
    from ._benchmark import band_of

    return band_of(result.detector)


def isolation_lines(result):
    """The "Table 3 — fault isolation" section (runs with ``isolation=True``)."""
    from ._isolation import isolation_markdown, method_markdown

    iso = result.isolation
    info = iso.info
    t = result.timings
    wall = t.get("wall_s", t.get("total_s", np.nan))
    iso_s = t.get("isolation_s", np.nan)
    lines = []
    if info:
        cfg, plan = info["training"], info["plan"]
        n_faulty = int((plan["fault"] > 0).sum())
        lt = info["timings"]
        lines += [
            f"Training set (simulated, seeds disjoint from every Step-I and "
            f"validation run): {len(plan)} records x {cfg.duration} s, "
            f"{n_faulty} faulty ({cfg.n_per_fault} per fault, alternately abrupt "
            f"and ramped with t_fd in {cfg.ramp} s, strength uniform in "
            f"{cfg.strength}), {len(plan) - n_faulty} fault-free, "
            f"{int(plan['mixed'].sum())} on mixed excitation; "
            f"{info['n_train_rows']} classifier rows. Time: training simulation "
            f"{lt['simulate_s']:.1f} s, isolator fit {lt['fit_s']:.1f} s, "
            f"Table 3 scoring {lt['score_s']:.1f} s.",
            "",
            method_markdown(info["isolator"]),
            "",
        ]
    lines += [
        f"Isolation: {iso_s:.1f} s = **{100 * iso_s / wall:.0f} %** of this run's "
        f"{wall:.1f} s wall time (training included).",
        "",
        "Columns (`gmdh_sklearn.metrics.isolation_indices`, −1 = not "
        "determinable): isolated (the true fault in the declared diagnosis from "
        "its last rising edge to t_hor), the declared diagnosis at t_hor, t_it, "
        "r_fi, r_ti, r_mi, fs_i, dacc. Also in `table3.csv`. \"detected\" here is "
        "PICalc's gate of the isolation indices (a rising edge of DD in the "
        "fault zone); Table 2 also asks that DD stay high to t_hor, so it may "
        "count fewer.",
        "",
    ]
    body = isolation_markdown(iso, title="## Table 3 — fault isolation")
    head, _, rest = body.partition("\n\n")
    return [head, "", *lines, rest]
