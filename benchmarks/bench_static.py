"""Static GMDH: accuracy and speed against scikit-learn peers.

Prints markdown tables (commit them as ``benchmarks/results/static.md``):

1. Known answer: an exact Ivakhnenko polynomial of two of ten inputs.
2. ``make_friedman1(n_samples=2000, n_features=10, noise=1.0,
   random_state=0)``, first 1500 rows fit, last 500 test: test R² and fit
   time of GMDHRegressor settings beside LinearRegression, degree-2
   polynomial + RidgeCV, MLPRegressor(64, 64) and
   HistGradientBoostingRegressor, all in the same run.
3. Scaling: ``make_friedman1(n, n_features=20)`` at 10k, 30k, 100k samples
   with ``n_select=20`` (otherwise defaults: p="auto" takes 3-input neurons,
   whose layers of C(40, 3) candidates are screened on a row subsample).
4. ``n_jobs=1`` against ``n_jobs=2`` on the 100k case (alone with
   ``--n-jobs-only``; ``tools/profile_static.py`` profiles that case by
   engine phase and times the engine's pieces).

Fit times are the best of ``--repeats`` runs (the machine is shared, the
minimum is the least noisy estimate), after one warm-up fit per model.

Usage: ``python benchmarks/bench_static.py [--repeats 5]``
"""

import argparse
import os
import platform
import time

import numpy as np
import sklearn
from sklearn.datasets import make_friedman1
from sklearn.ensemble import HistGradientBoostingRegressor
from sklearn.linear_model import LinearRegression, RidgeCV
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import PolynomialFeatures, StandardScaler

from gmdh_sklearn import GMDHRegressor

#: The defaults before ``p="auto"`` (Ivakhnenko's two-input neurons).
P2 = {"p": 2, "n_select": 10, "max_layers": 10, "alpha": 1e-6}


def best_fit_time(make, X, y, repeats):
    make().fit(X, y)  # warm-up: imports, caches, worker pools
    times, model = [], None
    for _ in range(repeats):
        model = make()
        t0 = time.perf_counter()
        model.fit(X, y)
        times.append(time.perf_counter() - t0)
    return min(times), model


def known_answer():
    rng = np.random.RandomState(0)
    X = rng.uniform(-1, 1, size=(800, 10))
    u, v = X[:, 3], X[:, 7]
    y = 1 + 2 * u - v + 0.5 * u**2 - 1.5 * v**2 + 3 * u * v
    reg = GMDHRegressor(p=2, random_state=0).fit(X[:600], y[:600])
    inputs = reg.summary().iloc[-1]["inputs"]
    print(
        "## Known answer: y = 1 + 2 x3 - x7 + 0.5 x3² - 1.5 x7² + 3 x3 x7, "
        "GMDHRegressor(p=2)\n"
    )
    print("| test R² | layers | output neuron inputs |")
    print("|---:|---:|---|")
    print(f"| {reg.score(X[600:], y[600:]):.6f} | {reg.n_layers_} | {inputs} |\n")


def friedman(repeats):
    X, y = make_friedman1(n_samples=2000, n_features=10, noise=1.0, random_state=0)
    Xtr, ytr, Xte, yte = X[:1500], y[:1500], X[1500:], y[1500:]
    models = {
        "GMDHRegressor() (defaults: p='auto' -> 3, n_select=8, max_layers=6, "
        "alpha=1e-4, admix on)": lambda: GMDHRegressor(random_state=0),
        "GMDHRegressor(admix_inputs=False)": lambda: GMDHRegressor(
            admix_inputs=False, random_state=0
        ),
        "GMDHRegressor(criterion='press')": lambda: GMDHRegressor(
            criterion="press", random_state=0
        ),
        "GMDHRegressor(p=2, n_select=10, max_layers=10, alpha=1e-6) "
        "(the former defaults)": lambda: GMDHRegressor(**P2, random_state=0),
        "same, admix_inputs=False (classical MIA)": lambda: GMDHRegressor(
            **P2, admix_inputs=False, random_state=0
        ),
        "LinearRegression": LinearRegression,
        "PolynomialFeatures(2) + RidgeCV": lambda: make_pipeline(
            PolynomialFeatures(2), StandardScaler(), RidgeCV(np.logspace(-4, 3, 15))
        ),
        "MLPRegressor(64, 64)": lambda: make_pipeline(
            StandardScaler(),
            MLPRegressor(hidden_layer_sizes=(64, 64), max_iter=1000, random_state=0),
        ),
        "HistGradientBoostingRegressor": lambda: HistGradientBoostingRegressor(
            random_state=0
        ),
    }
    print("## make_friedman1(2000, 10, noise=1): fit on 1500, test on 500\n")
    print("| model | test R² | fit time (s) | layers | p |")
    print("|---|---:|---:|---:|---:|")
    for name, make in models.items():
        t, model = best_fit_time(make, Xtr, ytr, repeats)
        layers = getattr(model, "n_layers_", "")
        p = getattr(model, "p_", "")
        print(f"| {name} | {model.score(Xte, yte):.4f} | {t:.3f} | {layers} | {p} |")
    print()


def scaling(repeats):
    print("## Scaling: make_friedman1(n, 20 features), GMDHRegressor(n_select=20)\n")
    print("(defaults otherwise: p='auto' -> 3)\n")
    print("| samples | fit time (s) | µs per sample | layers | train R² |")
    print("|---:|---:|---:|---:|---:|")
    data = {}
    for n in (10_000, 30_000, 100_000):
        X, y = make_friedman1(n_samples=n, n_features=20, noise=1.0, random_state=0)
        data[n] = X, y
        t, model = best_fit_time(
            lambda: GMDHRegressor(n_select=20, random_state=0), X, y, repeats
        )
        print(
            f"| {n} | {t:.3f} | {1e6 * t / n:.1f} | {model.n_layers_} "
            f"| {model.score(X, y):.4f} |"
        )
    print()
    n_jobs_ratio(*data[100_000], repeats)


def two_core_control():
    """Speed-up of two threads over one on GIL-free numpy work (ideal 2).

    Printed beside the n_jobs ratio: below ~1.8 the machine did not give
    this process two cores, and no n_jobs setting can be faster.
    """
    from concurrent.futures import ThreadPoolExecutor

    A = np.random.default_rng(0).random((4096, 400))

    def work(_):
        out = np.empty_like(A)
        for _ in range(100):
            np.multiply(A, 1.0001, out=out)

    t0 = time.perf_counter()
    work(0), work(0)
    serial = time.perf_counter() - t0
    with ThreadPoolExecutor(2) as pool:
        t0 = time.perf_counter()
        list(pool.map(work, range(2)))
        threaded = time.perf_counter() - t0
    return serial / threaded


def n_jobs_ratio(X, y, repeats):
    print("## n_jobs on the 100k × 20 case (n_select=20)\n")
    print("| n_jobs | fit time (s) | same model as n_jobs=1 |")
    print("|---:|---:|---|")
    # Interleaved runs, so that a change of the machine's load hits both.
    times, preds = {1: [], 2: []}, {}
    start = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    for n_jobs in (1, 2):
        GMDHRegressor(n_select=20, n_jobs=n_jobs, random_state=0).fit(X, y)
    for _ in range(repeats):
        for n_jobs in (1, 2):
            model = GMDHRegressor(n_select=20, n_jobs=n_jobs, random_state=0)
            t0 = time.perf_counter()
            model.fit(X, y)
            times[n_jobs].append(time.perf_counter() - t0)
            preds[n_jobs] = model.predict(X[:1000])
    same = bool(np.array_equal(preds[1], preds[2]))
    control = two_core_control()
    print(f"| 1 | {min(times[1]):.3f} | — |")
    print(f"| 2 | {min(times[2]):.3f} | {same} |")
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(
        f"\nn_jobs=2 is {min(times[1]) / min(times[2]):.2f}x faster than n_jobs=1 "
        f"(load average at the start: {start}, at the end: {load}; on a "
        "loaded machine a second "
        "worker finds no free core). Control: two threads of GIL-free numpy "
        f"work ran {control:.2f}x faster than one (2.00 with two free cores)."
    )
    print()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--n-jobs-only", action="store_true",
        help="only the n_jobs section (the 100k x 20 record), --repeats runs each",
    )
    args = parser.parse_args()
    print(
        f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}"
        f"; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scikit-learn {sklearn.__version__}; best of {args.repeats} fits\n"
    )
    if args.n_jobs_only:
        X, y = make_friedman1(
            n_samples=100_000, n_features=20, noise=1.0, random_state=0
        )
        n_jobs_ratio(X, y, args.repeats)
        return
    known_answer()
    friedman(args.repeats)
    scaling(max(1, args.repeats // 2))


if __name__ == "__main__":
    main()
