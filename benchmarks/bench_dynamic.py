"""Benchmark of DynamicGMDHRegressor against NARX baselines, in free run.

Run from the repository root::

    python benchmarks/bench_dynamic.py > benchmarks/results/dynamic.md

Prints markdown: a known-answer recovery, three plants (multi-input Wiener,
Narendra-Parthasarathy nonlinear output feedback, output-error IIR+tanh),
each driven by APRBS inputs with measurement noise, a scaling run (with
``n_jobs=1`` against ``n_jobs=2`` on the same record), and the DAMADICS
residual generators in leave-one-record-out free run on the benchmark's
``excitation="mixed"`` identification records (the benchmark's detector,
which selects each output's structure among its candidates); a hard-plant
section (the
IIR + tanh plant at amplitude ±1, MLP-NARX beside it), also alone with
``python benchmarks/bench_dynamic.py --hard-plants``; the n_jobs comparison
alone with ``--n-jobs-only``, the output map's cost with ``--output-map``,
the leave-one-record-out
section (DABLib noise: the benchmark's detector, then its first candidate
network alone) with ``--mixed-only``.

Protocol for the plants: 6000 samples; the models are identified on the
first 4000 and every model is *simulated in free run* (parallel model: from
the inputs alone, its own past outputs fed back) over the whole record; the
metrics are on the held-out last 2000 samples against the noisy measurement.
``RRSE = sqrt(sum (y - yhat)^2 / sum (y - mean y)^2)``; the noise floor is
the RRSE of the true noise-free plant output against the measurement.

Baselines, fitted in the same run on the same data:
* MLP-NARX: ``NARXMLP`` (``gmdh_sklearn.damadics``) around
  ``MLPRegressor(hidden_layer_sizes=(32,), early_stopping=True)``
  on standardised ``[y(k-1), y(k-2), u(k), u(k-1), u(k-2)]`` (series-
  parallel training), simulated recursively;
* poly-NARX: degree-2 polynomial of the same regressors + ``RidgeCV``;
* static GMDH: ``GMDHRegressor`` on the lagged inputs ``u(k) .. u(k-5)``
  (no output feedback, so no free-run problem, but no memory beyond 5).
"""

import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import lfilter
from sklearn.base import clone
from sklearn.linear_model import RidgeCV
from sklearn.metrics import r2_score
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import PolynomialFeatures, StandardScaler

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._dynamic_neurons import IIRKind
from gmdh_sklearn.damadics import NARXMLP, LagFeatures
from gmdh_sklearn.utils import aprbs

try:
    from gmdh_sklearn import GMDHRegressor
except ImportError:  # the static estimator lives in another module
    GMDHRegressor = None

N, N_ID = 6000, 4000
NA = 2  # NARX lags of inputs and outputs
STATIC_LAGS = 5


# --------------------------------------------------------------------------
# plants: (inputs, noise-free output, measured output)


def wiener_plant(rng, noise=0.02):
    """Three inputs, different linear dynamics each, then a tanh saturation."""
    U = np.column_stack([aprbs(N, rng) for _ in range(3)])
    x = (
        lfilter([0, 0.3, 0.15], [1, -1.1, 0.35], U[:, 0])
        + lfilter([0, 0.2], [1, -0.8], U[:, 1])
        - lfilter([0, 0.1, 0.1], [1, -1.3, 0.5], U[:, 2])
    )
    y0 = np.tanh(1.5 * x)
    return U, y0, y0 + noise * rng.standard_normal(N)


def narendra_plant(rng, noise=0.02):
    """y(k+1) = y(k) y(k-1) (y(k) + 2.5) / (1 + y(k)^2 + y(k-1)^2) + u(k)."""
    u = aprbs(N, rng, -2.0, 2.0, hold=(2, 20))
    y = np.zeros(N)
    for k in range(1, N - 1):
        a, b = y[k], y[k - 1]
        y[k + 1] = a * b * (a + 2.5) / (1 + a * a + b * b) + u[k]
    return u[:, None], y, y + noise * np.std(y) * rng.standard_normal(N)


def oe_plant(rng, noise=0.05):
    """Output error: IIR filter of two inputs, tanh, white measurement noise."""
    U = np.column_stack([aprbs(N, rng) for _ in range(2)])
    s = lfilter([0.3, 0.2], [1, -1.2, 0.5], U[:, 0]) + lfilter(
        [0, -0.4], [1, -1.2, 0.5], U[:, 1]
    )
    y0 = np.tanh(s)
    return U, y0, y0 + noise * rng.standard_normal(N)


def tanh_iir_plant(rng, noise=0.02):
    """Output exactly tanh of one 2nd-order IIR filter of two inputs, ±1."""
    U = np.column_stack([aprbs(N, rng) for _ in range(2)])
    a = [1, -1.2, 0.45]  # poles 0.6 ± 0.3j
    s = lfilter([0, 0.25, 0.15], a, U[:, 0]) - lfilter([0, 0.2], a, U[:, 1])
    y0 = np.tanh(s)
    return U, y0, y0 + noise * rng.standard_normal(N)


# --------------------------------------------------------------------------
# baselines


def fit_timed(model, *args, **kwargs):
    t0 = time.perf_counter()
    model.fit(*args, **kwargs)
    return time.perf_counter() - t0


def run_baselines(U, y):
    """Yield (name, fit time, free-run prediction over the whole record)."""
    # NARXMLP: fitted series-parallel on the measured past, simulated in free
    # run from zero past outputs (NaN from the step a simulation overflows).
    mlp = NARXMLP(
        NA,
        estimator=make_pipeline(
            StandardScaler(),
            MLPRegressor(
                hidden_layer_sizes=(32,),
                early_stopping=True,
                max_iter=500,
                random_state=0,
            ),
        ),
    )
    t = fit_timed(mlp, U[:N_ID], y[:N_ID])
    yield "MLP-NARX (32)", t, mlp.predict(U)
    poly = NARXMLP(
        NA,
        estimator=make_pipeline(StandardScaler(), PolynomialFeatures(2), RidgeCV()),
    )
    t = fit_timed(poly, U[:N_ID], y[:N_ID])
    yield "poly-NARX deg 2 + RidgeCV", t, poly.predict(U)
    if GMDHRegressor is not None:
        static = make_pipeline(LagFeatures(STATIC_LAGS), GMDHRegressor())
        t = fit_timed(static, U[:N_ID], y[:N_ID])
        yield f"static GMDHRegressor, u lags 0..{STATIC_LAGS}", t, static.predict(U)


DEFAULT = "dyn. GMDH iir (default: refinement=iv)"
FEEDBACK = "dyn. GMDH output_feedback_poly"
GMDH_VARIANTS = [
    ("dyn. GMDH iir, refinement=none (plain LS, as the seed)", {"refinement": "none"}),
    (DEFAULT, {}),
    ("dyn. GMDH iir, refinement=oe", {"refinement": "oe"}),
    ("dyn. GMDH iir, refinement=iv+oe", {"refinement": "iv+oe"}),
    ("dyn. GMDH iir, admix_inputs", {"admix_inputs": True}),
    ("dyn. GMDH iir_poly", {"neuron": "iir_poly"}),
    (
        "dyn. GMDH output_feedback_poly, refinement=none",
        {"neuron": "output_feedback_poly", "refinement": "none"},
    ),
    (FEEDBACK, {"neuron": "output_feedback_poly"}),
    (
        "dyn. GMDH output_feedback_poly, refinement=iv+oe",
        {"neuron": "output_feedback_poly", "refinement": "iv+oe"},
    ),
]


def run_plant(title, plant, seed):
    rng = np.random.default_rng(seed)
    U, y0, y = plant(rng)
    te = slice(N_ID, N)
    denom = np.sum((y[te] - y[te].mean()) ** 2)
    floor = np.sqrt(np.sum((y[te] - y0[te]) ** 2) / denom)
    rows = []

    def add(name, t, pred, note=""):
        p = pred[te]
        if not np.all(np.isfinite(p)):
            rows.append((name, t, -np.inf, np.inf, np.inf, "diverged in free run"))
            return
        rrse = np.sqrt(np.sum((y[te] - p) ** 2) / denom)
        rows.append((name, t, r2_score(y[te], p), rrse, rrse / floor, note))

    for name, kw in GMDH_VARIANTS:
        model = DynamicGMDHRegressor(**kw)
        try:
            t = fit_timed(model, U[:N_ID], y[:N_ID])
        except ValueError as exc:
            msg = f"no model: {exc!s:.60}"
            rows.append((name, np.nan, np.nan, np.nan, np.nan, msg))
            continue
        rho = model.max_pole_modulus_
        note = f"{model.n_layers_} layers, max pole modulus {rho:.3f}"
        add(name, t, model.predict(U), note)
    for name, t, pred in run_baselines(U, y):
        add(name, t, pred)

    print(f"\n### {title}\n")
    print(f"noise floor RRSE (true plant vs measurement): {floor:.4f}\n")
    print("| model | fit [s] | free-run R² | RRSE | RRSE / floor | notes |")
    print("|---|---:|---:|---:|---:|---|")
    for name, t, r2, rrse, ratio, note in rows:
        print(f"| {name} | {t:.3f} | {r2:.4f} | {rrse:.4f} | {ratio:.3f} | {note} |")
    return {r[0]: r for r in rows}, floor


def known_answer():
    rng = np.random.default_rng(0)
    true = np.array([[-1.2, 0.5, 0.3, 0.1, -0.05, 0.2, -0.1, 0.05, 0.1]])
    kind = IIRKind(2)

    def gen(X):
        seg = np.array([0, len(X)])
        return kind.evaluate(X, np.array([[0, 1]]), true, seg)[:, 0]

    X = np.column_stack([aprbs(4000, rng) for _ in range(4)])
    X_new = np.column_stack([aprbs(4000, rng) for _ in range(4)])
    y = gen(X)
    want = np.sort_complex(np.roots([1.0, -1.2, 0.5]))
    print("### Known answer: one iir neuron (n_d=2, inputs x0, x1 of 4, noise-free)\n")
    print(
        "First row: `output_range` set to the generator's output range, so the "
        "estimator's affine output scaling is the identity and one neuron is an "
        "exact model. Second row, for reference: the default `output_range`; "
        "the scaling then bends the target inside `atanh` and the network "
        "approximates it (poles of the first layer-1 neuron).\n"
    )
    print(
        "| output_range | fit [s] | layers | layer-1 neuron inputs | R² fresh "
        "| max pole error |"
    )
    print("|---|---:|---:|---|---:|---:|")
    result = None
    for label, rng_out in (("generator's", (y.min(), y.max())), ("default", None)):
        kw = {} if rng_out is None else {"output_range": rng_out}
        model = DynamicGMDHRegressor(**kw)
        t = fit_timed(model, X, y)
        r2 = model.score(X_new, gen(X_new))
        got = np.sort_complex(model.poles_[0])
        err = float(np.abs(got - want).max())
        inputs = model.summary()["inputs"].iloc[0]
        print(
            f"| {label} | {t:.3f} | {model.n_layers_} | {inputs} | {r2:.6f} "
            f"| {err:.2e} |"
        )
        result = (r2, err) if result is None else result
    return result


def scaling_record(n, m, rng):
    """The Wiener-type record of the scaling section: ``m`` APRBS inputs."""
    X = np.column_stack([aprbs(n, rng) for _ in range(m)])
    y = np.tanh(
        lfilter([0, 0.3, 0.2], [1, -1.2, 0.5], X[:, 0])
        + lfilter([0, 0.3], [1, -0.8], X[:, m // 2])
    ) + 0.02 * rng.standard_normal(n)
    return X, y


def n_jobs_section(repeats=3):
    """n_jobs=1 against n_jobs=2 on the scaling section's 100k x 20 record.

    Alternating fits, best of ``repeats`` each, with the load average and
    ``bench_static``'s two-core control beside the ratio (only a control
    near 2 makes the ratio a measurement).
    """
    import os

    from bench_static import two_core_control

    rng = np.random.default_rng(3)
    scaling_record(20_000, 4, rng)  # the scaling section draws this one first
    X, y = scaling_record(100_000, 20, rng)
    load0 = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    times, preds = {1: [], 2: []}, {}
    for _ in range(repeats):
        for n_jobs in (1, 2):
            model = DynamicGMDHRegressor(n_jobs=n_jobs)
            times[n_jobs].append(fit_timed(model, X, y))
            preds[n_jobs] = model.predict(X)
    control = two_core_control()
    load1 = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    t1, t2 = min(times[1]), min(times[2])
    print("## n_jobs on the 100k × 20 record (default DynamicGMDHRegressor)\n")
    print(f"command: `python benchmarks/bench_dynamic.py --n-jobs-only`; best of "
          f"{repeats} alternating fits\n")
    print("| n_jobs | fit time (s) | same predictions as n_jobs=1 |")
    print("|---:|---:|---|")
    print(f"| 1 | {t1:.2f} | — |")
    print(f"| 2 | {t2:.2f} | {bool(np.array_equal(preds[1], preds[2]))} |")
    print(f"\nn_jobs=2 is {t1 / t2:.2f}x faster than n_jobs=1 (load average at the "
          f"start: {load0}, at the end: {load1}). Control: two threads of GIL-free "
          f"numpy work ran {control:.2f}x faster than one (2.00 with two free "
          "cores).")


def output_map_section(repeats=21):
    """Fit time of the default with and without its output map, on the
    Wiener-type and the hard plant: median of ``repeats`` alternating fits."""
    import os

    load0 = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print("## Cost of the output map (default DynamicGMDHRegressor)\n")
    print(f"command: `python benchmarks/bench_dynamic.py --output-map`; median of "
          f"{repeats} alternating fits on the first {N_ID} samples, free-run R² "
          f"on the last {N - N_ID} (load average at the start: {load0})\n")
    print("| plant | fit, output_map='none' [ms] | fit, default [ms] | ratio | "
          "R² none | R² default | gain kept |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    te = slice(N_ID, N)
    plants = (("Wiener-type (3 inputs)", wiener_plant, 1),
              ("hard plant (tanh of an IIR filter)", tanh_iir_plant, 4))
    for name, plant, seed in plants:
        U, _, y = plant(np.random.default_rng(seed))
        times, r2 = {"none": [], "auto": []}, {}
        for _ in range(repeats):
            for output_map in times:
                model = DynamicGMDHRegressor(output_map=output_map)
                times[output_map].append(fit_timed(model, U[:N_ID], y[:N_ID]))
                r2[output_map] = r2_score(y[te], model.predict(U)[te])
        t0, t1 = np.median(times["none"]), np.median(times["auto"])
        print(f"| {name} | {1e3 * t0:.1f} | {1e3 * t1:.1f} | {t1 / t0:.2f} | "
              f"{r2['none']:.4f} | {r2['auto']:.4f} | {model.output_map_[0][0]:.3f} |")


def scaling():
    print("\n### Scaling (default parameters, n_d=2, unless noted)\n")
    print("| samples | inputs | settings | fit [s] | layers | R² (train) |")
    print("|---:|---:|---|---:|---:|---:|")
    rng = np.random.default_rng(3)
    out = {}
    runs = [
        (20_000, 4, {}),
        (100_000, 20, {}),
        (100_000, 20, {"refinement": "none"}),
        (100_000, 20, {"n_jobs": 2}),
    ]
    data, first = {}, {}
    for n, m, kw in runs:
        if (n, m) not in data:  # the same record for every setting of a size
            data[(n, m)] = scaling_record(n, m, rng)
        X, y = data[(n, m)]
        model = DynamicGMDHRegressor(**kw)
        t = fit_timed(model, X, y)
        out[(n, m, tuple(kw.items()))] = t
        label = ", ".join(f"{k}={v}" for k, v in kw.items()) or "default"
        pred = model.predict(X)
        if set(kw) <= {"n_jobs"}:
            same = first.setdefault((n, m), pred)
            out[("same", n, m, tuple(kw.items()))] = bool(np.array_equal(same, pred))
        print(
            f"| {n} | {m} | {label} | {t:.2f} | {model.n_layers_} | "
            f"{model.score(X, y):.4f} |"
        )
    return out


#: Samples after a record start left out of the DAMADICS errors: the
#: actuator start-up, the fault detector's ``washout`` in the benchmark.
DAMADICS_WASHOUT = 60


def damadics_mixed(n_jobs=2, noises=("dablib", "plant"), *, network=None, **params):
    """Leave-one-record-out free run on the benchmark's mixed records.

    The ten ``excitation="mixed"`` identification records of the DAMADICS
    benchmark (``identification_data(BenchmarkConfig(excitation="mixed",
    noise=...))``: DGen records and random CV-step records alternating,
    3300 s each), with DABLib's sensor noise and with the plant-like noise.
    For each record, the benchmark's detector (``benchmark_detector(config)``,
    whose residual generator keeps per output the candidate network of
    ``DYNAMIC_CANDIDATES`` with the lowest out-of-fold error on its own
    folds) is fitted on the other nine, and its network of each output is
    simulated in free run on the held-out record. ``network``: a single
    unfitted regressor fitted directly instead (no selection), e.g. one
    candidate alone. Errors in units of the output's range, after the first
    ``DAMADICS_WASHOUT`` samples, against the *measured* output (so the
    plant-like rows include the sensor noise). ``params`` are set on every
    candidate network (e.g. ``degree=(2, 3)``).
    """
    from gmdh_sklearn.damadics import (
        DYNAMIC_CANDIDATES,
        PAPER_OUTPUTS,
        SIGNALS,
        BenchmarkConfig,
        benchmark_detector,
        identification_data,
    )

    result = {}
    for noise in noises:
        config = BenchmarkConfig(excitation="mixed", noise=noise, n_jobs=n_jobs)
        X, groups = identification_data(config)
        records = np.unique(groups)
        detector = benchmark_detector(
            config, **{f"estimator__{k}": v for k, v in params.items()}
        )
        if network is None:
            cands = "; ".join(
                f"{i}: " + (", ".join(f"{k}={v!r}" for k, v in c.items()) or "defaults")
                for i, c in enumerate(DYNAMIC_CANDIDATES)
            )
            which = (
                "the benchmark's detector: `benchmark_detector(config)` fitted on 9 "
                "of the 10 records, each output's network chosen by the detector "
                f"among the candidates of `DYNAMIC_CANDIDATES` ({cands}) on its own "
                "folds of those 9; `candidate` is the one it kept"
            )
            if params:
                which += ", with " + ", ".join(f"{k}={v!r}" for k, v in params.items())
            fitted = {}
            for r in records:
                train = groups != r
                det = clone(detector).fit(X[SIGNALS][train], groups=groups[train])
                fitted[r] = {
                    out: (det.generator_.estimators_[out],
                          det.generator_.fit_times_[out], det.selected_[out])
                    for out in PAPER_OUTPUTS
                }
        else:
            model = clone(network).set_params(n_jobs=n_jobs, **params)
            which = f"`{model!r}` fitted directly on 9 of the 10 records"
            fitted = {r: {} for r in records}
            for r in records:
                train = groups != r
                for out, ins in PAPER_OUTPUTS.items():
                    m = clone(model)
                    t = fit_timed(
                        m, X[ins].to_numpy(float)[train],
                        X[out].to_numpy(float)[train], groups=groups[train],
                    )
                    fitted[r][out] = (m, t, "")
        print(
            f"\n### DAMADICS, mixed excitation, {noise} noise: leave-one-record-out "
            f"free run\n\n{which}; simulated on the held-out record; errors in "
            "units of the output's range, after the first "
            f"{DAMADICS_WASHOUT} s of the record. `fit [s]`: the network's own fit "
            "(the detector's final refit).\n"
        )
        print(
            "| held out | excitation | output | candidate | rms error "
            "| max abs error | fit [s] |"
        )
        print("|---:|---|---|---:|---:|---:|---:|")
        for out, ins in PAPER_OUTPUTS.items():
            U, y = X[ins].to_numpy(float), X[out].to_numpy(float)
            span = y.max() - y.min()
            rms, worst = [], []
            for r in records:
                m, t, cand = fitted[r][out]
                test = groups == r
                err = (m.predict(U[test]) - y[test])[DAMADICS_WASHOUT:] / span
                rms.append(float(np.sqrt(np.mean(err**2))))
                worst.append(float(np.abs(err).max()))
                exc = "dgen" if r % 2 == 0 else "random"
                print(
                    f"| {r} | {exc} | {out} | {cand} | {rms[-1]:.4f} "
                    f"| {worst[-1]:.3f} | {t:.1f} |"
                )
            result[(noise, out)] = np.asarray(rms), np.asarray(worst)
    return result


# --------------------------------------------------------------------------
# Narendra-Parthasarathy (1990) family: one uniform random input, nonlinear
# output feedback, measurement noise sigma 0.05


def _np_simulate(step, u, n_past):
    y = np.zeros(len(u))
    for k in range(n_past, len(u) - 1):
        y[k + 1] = step(y, u, k)
    return y


NP_PLANTS = {
    "NP ex. 2: y y1 (y + 2.5) / (1 + y² + y1²) + u": (
        (-2.0, 2.0),
        lambda y, u, k: y[k] * y[k - 1] * (y[k] + 2.5)
        / (1 + y[k] ** 2 + y[k - 1] ** 2) + u[k],
    ),
    "NP ex. 3: y / (1 + y²) + u³": (
        (-1.0, 1.0), lambda y, u, k: y[k] / (1 + y[k] ** 2) + u[k] ** 3
    ),
    "NP ex. 1: 0.3 y + 0.6 y1 + u³ + 0.3 u² - 0.4 u": (
        (-1.0, 1.0),
        lambda y, u, k: 0.3 * y[k] + 0.6 * y[k - 1] + u[k] ** 3 + 0.3 * u[k] ** 2
        - 0.4 * u[k],
    ),
    "NP ex. 4: (y y1 y2 u1 (y2 - 1) + u) / (1 + y1² + y2²)": (
        (-1.0, 1.0),
        lambda y, u, k: (y[k] * y[k - 1] * y[k - 2] * u[k - 1] * (y[k - 2] - 1) + u[k])
        / (1 + y[k - 1] ** 2 + y[k - 2] ** 2),
    ),
}


def np_plant(name, rng, noise=0.05):
    (low, high), step = NP_PLANTS[name]
    u = rng.uniform(low, high, N)
    y0 = _np_simulate(step, u, 3)
    return u[:, None], y0, y0 + noise * rng.standard_normal(N)


def wiener_hammerstein_plant(rng, noise=0.05):
    """Linear filter, static nonlinearity, linear filter; one uniform input."""
    u = rng.uniform(-1, 1, N)
    v = lfilter([0, 0.4, 0.2], [1, -0.9, 0.3], u)
    w = np.tanh(1.5 * v) + 0.3 * v**2
    y0 = lfilter([0.3, 0.2], [1, -0.5], w)
    return u[:, None], y0, y0 + noise * rng.standard_normal(N)


NP_GMDH = [
    ("dyn. GMDH narx_auto, n_d=2, degree=(2, 3)", {"neuron": "narx_auto", "n_d": 2,
                                                   "degree": (2, 3)}),
    ("dyn. GMDH narx_auto, n_d=3, degree=(2, 3)", {"neuron": "narx_auto", "n_d": 3,
                                                   "degree": (2, 3)}),
    # rational feedback (NP ex. 2): a polynomial over 1 + sum c_j y(k-j)^2 + ..
    ("dyn. GMDH narx_rational, n_d=2, degree=(2, 3)", {"neuron": "narx_rational",
                                                       "n_d": 2, "degree": (2, 3)}),
    ("dyn. GMDH narx_rational, n_d=3, degree=(2, 3)", {"neuron": "narx_rational",
                                                       "n_d": 3, "degree": (2, 3)}),
    # output-error refinement of the kept rational neurons (the linearised
    # fit is biased under output noise)
    ("dyn. GMDH narx_rational, n_d=2, degree=(2, 3), refinement=oe",
     {"neuron": "narx_rational", "n_d": 2, "degree": (2, 3), "refinement": "oe"}),
    ("dyn. GMDH narx_rational, n_d=3, degree=(2, 3), refinement=oe",
     {"neuron": "narx_rational", "n_d": 3, "degree": (2, 3), "refinement": "oe"}),
    ("dyn. GMDH output_feedback_poly, n_d=2", {"neuron": "output_feedback_poly"}),
    ("dyn. GMDH iir (default)", {}),
]


def _frols(U, y):
    """SysIdentPy's FROLS polynomial NARX (optional peer), or None."""
    try:
        from sysidentpy.basis_function import Polynomial
        from sysidentpy.model_structure_selection import FROLS
    except ImportError:
        return None
    model = FROLS(
        order_selection=True, n_info_values=30, ylag=3, xlag=3,
        basis_function=Polynomial(degree=3),
    )
    t = fit_timed(model, X=U[:N_ID], y=y[:N_ID, None])
    with np.errstate(all="ignore"):
        pred = model.predict(X=U, y=y[: model.max_lag, None])[:, 0]
    return t, pred


def np_section():
    """Hard plants with nonlinear output feedback (one input) and a
    Wiener-Hammerstein plant: dynamic GMDH beside MLP-NARX and FROLS."""
    plants = [(name, lambda rng, n=name: np_plant(n, rng)) for name in NP_PLANTS]
    plants.append(("Wiener–Hammerstein (one input)", wiener_hammerstein_plant))
    results = {}
    for seed, (title, plant) in enumerate(plants, start=10):
        rng = np.random.default_rng(seed)
        U, y0, y = plant(rng)
        te = slice(N_ID, N)
        rows = []
        for name, kw in NP_GMDH:
            model = DynamicGMDHRegressor(**kw)
            try:
                t = fit_timed(model, U[:N_ID], y[:N_ID])
            except ValueError as exc:
                rows.append((name, np.nan, None, f"no model: {exc!s:.60}"))
                continue
            rows.append((name, t, model.predict(U), f"{model.n_layers_} layer(s)"))
        for name, t, pred in run_baselines(U, y):
            if name.startswith("MLP"):
                rows.append((name, t, pred, ""))
        frols = _frols(U, y)
        if frols is None:
            rows.append(("SysIdentPy FROLS (not installed)", np.nan, None, "skipped"))
        else:
            rows.append(("SysIdentPy FROLS, lags 3, degree 3", *frols, ""))
        print(f"\n### Hard plant: {title} (σ 0.05)\n")
        print(
            "free-run R² of the true noise-free output against the measurement "
            f"(the ceiling): {r2_score(y[te], y0[te]):.4f}\n"
        )
        print("| model | fit [s] | free-run R² | notes |")
        print("|---|---:|---:|---|")
        r2s = {}
        for name, t, pred, note in rows:
            r2 = np.nan
            if pred is not None and np.all(np.isfinite(pred[te])):
                r2 = r2_score(y[te], pred[te])
            elif pred is not None:
                note = (note + "; " if note else "") + "diverged in free run"
            r2s[name] = r2
            print(f"| {name} | {t:.3f} | {r2:.4f} | {note} |")
        results[title] = r2s
    return results


HARD_VARIANTS = [
    (DEFAULT + ", output_map=affine (default)", {}),
    ("dyn. GMDH iir, output_map=none (the seed's output)", {"output_map": "none"}),
    ("dyn. GMDH iir, refinement=oe", {"refinement": "oe"}),
]


def hard_plants():
    """Hard-plant section: the IIR + tanh plant at amplitude ±1."""
    title = "Hard plant: tanh of one 2nd-order IIR filter of two inputs (±1, σ 0.02)"
    rng = np.random.default_rng(4)
    U, y0, y = tanh_iir_plant(rng)
    te = slice(N_ID, N)
    denom = np.sum((y[te] - y[te].mean()) ** 2)
    floor = np.sqrt(np.sum((y[te] - y0[te]) ** 2) / denom)
    rows = []
    for name, kw in HARD_VARIANTS:
        model = DynamicGMDHRegressor(**kw)
        t = fit_timed(model, U[:N_ID], y[:N_ID])
        gain, offset = model.output_map_[0]
        note = f"{model.n_layers_} layer(s), gain {gain:.3f}, offset {offset:+.4f}"
        rows.append((name, t, model.predict(U), note))
    for name, t, pred in run_baselines(U, y):
        if name.startswith("MLP"):
            rows.append((name, t, pred, ""))
    print(f"\n### {title}\n")
    print(f"noise floor RRSE (true plant vs measurement): {floor:.4f}\n")
    print("| model | fit [s] | free-run R² | RRSE | RRSE / floor | notes |")
    print("|---|---:|---:|---:|---:|---|")
    ratios = {}
    for name, t, pred, note in rows:
        p = pred[te]
        if not np.all(np.isfinite(p)):
            print(f"| {name} | {t:.3f} | | | | diverged in free run |")
            continue
        rrse = np.sqrt(np.sum((y[te] - p) ** 2) / denom)
        ratios[name] = rrse / floor
        print(
            f"| {name} | {t:.3f} | {r2_score(y[te], p):.4f} | {rrse:.4f} "
            f"| {rrse / floor:.3f} | {note} |"
        )
    ratio = ratios[HARD_VARIANTS[0][0]]
    print(
        f"\n- [{'x' if ratio <= 1.15 else ' '}] IIR + tanh plant: default "
        f"RRSE / floor {ratio:.3f} <= 1.15"
    )
    return ratios


def main():
    import os

    if "--mixed-only" in sys.argv:
        # the benchmark's detector (structure selected per output on its
        # folds), then its first candidate alone, DABLib noise
        from gmdh_sklearn.damadics import BenchmarkConfig, make_dynamic

        mixed = damadics_mixed(noises=("dablib",))
        first = make_dynamic(BenchmarkConfig(excitation="mixed"))
        damadics_mixed(noises=("dablib",), network=first)
        print("\n### Target (the benchmark's detector)\n")
        _mixed_checks(mixed)
        return
    if "--n-jobs-only" in sys.argv:
        n_jobs_section()
        return
    if "--output-map" in sys.argv:
        output_map_section()
        return
    if "--hard-plants" in sys.argv:
        load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
        print(
            "## Dynamic GMDH benchmark: hard plants\n\ncommand: `python "
            "benchmarks/bench_dynamic.py --hard-plants`; machine: "
            f"{os.cpu_count()} cores (shared: load average {load} at the start)"
        )
        hard_plants()
        np_results = np_section()
        print("\n### Targets (hard plants)\n")
        for title, r2s in np_results.items():
            gmdh = {k: v for k, v in r2s.items() if k.startswith("dyn.")}
            best = max(gmdh, key=lambda k: -np.inf if np.isnan(gmdh[k]) else gmdh[k])
            ok = gmdh[best] >= 0.97
            print(
                f"- [{'x' if ok else ' '}] {title}: best dyn. GMDH ({best}) free-run "
                f"R² {gmdh[best]:.4f} >= 0.97 (MLP-NARX {r2s['MLP-NARX (32)']:.4f})"
            )
        return

    print("## Dynamic GMDH benchmark\n")
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(
        f"command: `python benchmarks/bench_dynamic.py > "
        f"benchmarks/results/dynamic.md`; machine: {os.cpu_count()} cores "
        f"(shared: load average {load} at the start); all models fitted in "
        "the same run, single-threaded BLAS inside the GMDH fits.\n"
    )
    r2_ka, pole_err = known_answer()
    wiener, _ = run_plant(
        "Wiener-type plant (3 inputs, tanh saturation)", wiener_plant, 1
    )
    narendra, _ = run_plant(
        "Narendra–Parthasarathy plant (nonlinear output feedback)", narendra_plant, 2
    )
    oe, _ = run_plant("Output-error plant (IIR + tanh + white noise)", oe_plant, 3)
    hard_plants()
    times = scaling()
    mixed = damadics_mixed()

    print("\n### What the refinements buy (iir neurons, against plain LS)\n")
    print("| plant | refinement | RRSE change | fit time ratio |")
    print("|---|---|---:|---:|")
    base = GMDH_VARIANTS[0][0]
    for plant_name, rows in (("Wiener", wiener), ("N–P", narendra), ("OE", oe)):
        for name, *_ in GMDH_VARIANTS[1:4]:
            change = rows[name][3] / rows[base][3] - 1
            ratio = rows[name][1] / rows[base][1]
            label = name.replace("dyn. GMDH iir", "").strip(" ,") or name
            print(f"| {plant_name} | {label} | {100 * change:+.1f} % | {ratio:.1f}x |")

    mlp_w = wiener["MLP-NARX (32)"]
    fb = narendra[FEEDBACK]
    print("\n### Targets\n")
    checks = [
        (
            f"known answer R² {r2_ka:.6f} > 0.999, pole error {pole_err:.1e} < 1e-3",
            r2_ka > 0.999 and pole_err < 1e-3,
        ),
    ]
    r = wiener[DEFAULT]
    checks.append(
        (
            f"Wiener: {DEFAULT} R² {r[2]:.4f} >= MLP-NARX {mlp_w[2]:.4f}, "
            f"fit {r[1]:.3f} s <= 0.3 x {mlp_w[1]:.3f} s",
            r[2] >= mlp_w[2] and r[1] <= 0.3 * mlp_w[1],
        )
    )
    checks.append(
        (
            f"Narendra–Parthasarathy: {FEEDBACK} R² {fb[2]:.4f} >= 0.95",
            fb[2] >= 0.95,
        )
    )
    for name, *_ in GMDH_VARIANTS[:4]:
        ratio = oe[name][4]
        checks.append(
            (f"output-error plant: {name} RRSE / floor {ratio:.3f} <= 1.25",
             ratio <= 1.25)
        )
    t100 = times[(100_000, 20, ())]
    checks.append((f"100k x 20, n_d=2, default: fit {t100:.2f} s <= 10 s", t100 <= 10))
    t2 = times[(100_000, 20, (("n_jobs", 2),))]
    same = times[("same", 100_000, 20, (("n_jobs", 2),))]
    checks.append(
        (
            f"100k x 20: n_jobs=2 {t2:.2f} s, {t100 / t2:.2f}x faster than n_jobs=1 "
            f"(>= 1.3x), identical predictions: {same}",
            t100 >= 1.3 * t2 and same,
        )
    )
    t20 = times[(20_000, 4, ())]
    checks.append((f"20k x 4, n_d=2, default: fit {t20:.2f} s < 2 s", t20 < 2))
    checks += _mixed_checks(mixed, show=False)
    for text, ok in checks:
        print(f"- [{'x' if ok else ' '}] {text}")


def _mixed_checks(mixed, show=True):
    """The leave-one-record-out bar per (noise, output): ``[(text, met)]``."""
    checks = []
    for (noise, out), (rms, worst) in mixed.items():
        ratio = rms.max() / np.median(rms)
        checks.append(
            (
                f"DAMADICS mixed, {noise} noise, {out}: worst held-out rms "
                f"{ratio:.2f}x the median "
                f"(<= 3x), max |error| {worst.max():.3f} of the range (<= 0.1)",
                ratio <= 3 and worst.max() <= 0.1,
            )
        )
    if show:
        for text, ok in checks:
            print(f"- [{'x' if ok else ' '}] {text}")
    return checks


if __name__ == "__main__":
    main()
