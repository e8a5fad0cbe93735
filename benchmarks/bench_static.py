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
   ``--n-jobs-only``; ``--phases`` profiles it by engine phase instead,
   ``--parts`` times the pieces the two-core design rests on).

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


def phases(X, y, repeats):
    """Wall and CPU time of the engine's phases, n_jobs=1 against 2.

    A profile, not a benchmark number: it wraps three private functions of
    ``gmdh_sklearn._synthesis`` (the screening pass, the full fit of the
    shortlists, the layer outputs); "the rest" is the fit's other work
    (checks, split, scaling, bookkeeping), all of it serial. ``cores busy``
    is process CPU time over wall time (2.00: both cores all the time).
    """
    from gmdh_sklearn import _synthesis

    names = {"_screen": "screen", "_full_fit": "full fit of the shortlists",
             "_evaluate": "layer outputs"}
    spent = {}
    real = {name: getattr(_synthesis, name) for name in names}

    def timed(name):
        def wrapper(*args, **kwargs):
            t0, c0 = time.perf_counter(), time.process_time()
            out = real[name](*args, **kwargs)
            wall, cpu = spent.get(name, (0.0, 0.0))
            spent[name] = (wall + time.perf_counter() - t0,
                           cpu + time.process_time() - c0)
            return out
        return wrapper

    rows = {(k, n): [] for k in [*names, "rest"] for n in (1, 2)}
    try:
        for name in names:
            setattr(_synthesis, name, timed(name))
        for n_jobs in (1, 2):
            GMDHRegressor(n_select=20, n_jobs=n_jobs, random_state=0).fit(X, y)
        for _ in range(repeats):
            for n_jobs in (1, 2):
                spent.clear()
                t0, c0 = time.perf_counter(), time.process_time()
                GMDHRegressor(n_select=20, n_jobs=n_jobs, random_state=0).fit(X, y)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                for name in names:
                    rows[name, n_jobs].append(spent[name])
                    wall, cpu = wall - spent[name][0], cpu - spent[name][1]
                rows["rest", n_jobs].append((wall, cpu))
    finally:
        for name in names:
            setattr(_synthesis, name, real[name])
    print(f"## Phases of the 100k × 20 fit ({repeats} fits each, min-max)\n")
    print("| phase | n_jobs=1 wall (s) | n_jobs=2 wall (s) | n_jobs=2 cores busy "
          "| CPU n_jobs=2 / n_jobs=1 |")
    print("|---|---:|---:|---:|---:|")

    def span(values):
        return f"{min(values):.3f}-{max(values):.3f}"

    for key, label in [*names.items(), ("rest", "the rest")]:
        one, two = rows[key, 1], rows[key, 2]
        busy = [c / w for w, c in two]
        inflation = [b[1] / a[1] for a, b in zip(one, two, strict=True)]
        print(f"| {label} | {span([w for w, _ in one])} | {span([w for w, _ in two])} "
              f"| {span(busy)} | {span(inflation)} |")
    print()


def _best(func, repeats):
    func()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return min(times)


def _layer_screen(X, y):
    """The arguments of the engine's screen of layer 1 and layer 3 of the
    100k x 20 fit (captured by wrapping the private ``_screen``)."""
    from gmdh_sklearn import _synthesis

    seen, real = [], _synthesis._screen

    def capture(*args, **kwargs):
        seen.append(args)
        return real(*args, **kwargs)

    _synthesis._screen = capture
    try:
        GMDHRegressor(n_select=20, max_layers=3, random_state=0).fit(X, y)
    finally:
        _synthesis._screen = real
    return seen[0], seen[2]


def _screen_parts(label, args, repeats):
    """A screening pass three ways: its chunks here, in 2 worker processes,
    and as one chunk (when the kind takes the layer as one)."""
    from joblib import Parallel, delayed

    from gmdh_sklearn import _synthesis

    _, kind, Z, y, combos, weight, select, _, alpha, _, n_train, _ = args
    sub = slice(None, None, kind.screen_stride(n_train, combos.shape[1]))
    data = (Z[sub], y[sub], weight[sub], select[sub])
    seg = np.array([0, len(data[1])], np.intp)
    chunks = _synthesis._chunks(combos, kind, len(y))
    tasks = np.array_split(np.arange(len(chunks)), 4)

    def chunked(some):
        return _synthesis._score_chunks(
            kind, data[0], data[1], some, data[2], data[3], seg, alpha, 1
        )

    what = f"{label} screen ({len(combos)} candidates x {len(data[1])} rows)"
    out = [(f"{what}: {len(chunks)} chunks in this process",
            _best(lambda: chunked(chunks), repeats))]
    with Parallel(n_jobs=2, prefer="processes") as par:
        out.append(("... the same chunks in 2 worker processes (4 tasks)",
                    _best(lambda: par(delayed(chunked)([chunks[i] for i in t])
                                      for t in tasks), repeats)))
    if kind.fits_in_one_chunk(combos):
        out.append(("... one chunk, one thread (what `n_jobs=1` runs)",
                    _best(lambda: _synthesis._score_chunk(
                        kind, data[0], data[1], combos, data[2], data[3], seg,
                        alpha, "regularity"), repeats)))
    return out


def parts(X, y, repeats):
    """Times of the pieces the static fit's two-core design rests on.

    Each row is best of ``repeats``; the ``n_jobs`` ratio itself is the
    ``--n-jobs-only`` section. Private functions are called directly: this
    is a profile, not a benchmark of the public API.
    """
    from concurrent.futures import ThreadPoolExecutor

    from joblib import Parallel, delayed

    from gmdh_sklearn._neurons import thread_map
    from gmdh_sklearn._static import _row_units

    rows = []
    # the split's unit labels: first 8 bytes against whole rows
    R = np.ascontiguousarray(np.column_stack([X, y]))
    keys = R.view(np.dtype((np.void, R.strides[0]))).ravel()
    rows.append(("split labels of 100k rows x 21: whole rows as bytes (np.unique)",
                 _best(lambda: np.unique(keys, return_inverse=True), repeats)))
    rows.append(("... the first 8 bytes (`_row_units`, the same labels)",
                 _best(lambda: _row_units(R), repeats)))
    # gathering a chunk's columns, as the moment kernels do
    rng = np.random.default_rng(0)
    Zc = rng.normal(size=(len(X), 40))
    Zf = np.asfortranarray(Zc)
    cols = np.sort(rng.choice(40, 25, replace=False))
    for name, Z in (("C", Zc), ("F", Zf)):
        rows.append((f"25 of 40 columns of 100k rows, transposed, from a {name}-order "
                     "array", _best(lambda Z=Z: np.ascontiguousarray(Z[:, cols].T),
                                    repeats)))
    # joblib: opening a process pool per call against one open pool
    small = rng.normal(size=(2858, 40))

    def open_and_call():
        with Parallel(n_jobs=2, prefer="processes") as par:
            par(delayed(np.sum)(small) for _ in range(4))

    rows.append(("4 small tasks in 2 worker processes, opening the pool",
                 _best(open_and_call, repeats)))
    with Parallel(n_jobs=2, prefer="processes") as par:
        rows.append(("... in an open pool (`_Pools`)",
                     _best(lambda: par(delayed(np.sum)(small) for _ in range(4)),
                           repeats)))
    # threads: started per call against kept (thread_map)
    def fresh():
        with ThreadPoolExecutor(2) as pool:
            list(pool.map(abs, (1, 2)))

    rows.append(("2 trivial tasks on 2 threads started for the call", _best(fresh,
                                                                          repeats)))
    rows.append(("... on 2 kept threads (`thread_map`)",
                 _best(lambda: thread_map(abs, (1, 2), 2), repeats)))
    # a layer's screen: one term Gram against chunks of grouped products
    first, third = _layer_screen(X, y)
    rows += _screen_parts("layer 1", first, repeats)
    rows += _screen_parts("layer 3", third, repeats)
    print(f"## Parts of the static fit (best of {repeats})\n")
    print("| part | time (ms) |")
    print("|---|---:|")
    for text, t in rows:
        print(f"| {text} | {1e3 * t:.2f} |")
    print()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--n-jobs-only", action="store_true",
        help="only the n_jobs section (the 100k x 20 record), --repeats runs each",
    )
    parser.add_argument(
        "--phases", action="store_true",
        help="only a profile of the n_jobs case by engine phase (--repeats pairs)",
    )
    parser.add_argument(
        "--parts", action="store_true",
        help="only the times of the pieces the two-core design rests on",
    )
    args = parser.parse_args()
    print(
        f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}"
        f"; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scikit-learn {sklearn.__version__}; best of {args.repeats} fits\n"
    )
    if args.n_jobs_only or args.phases or args.parts:
        X, y = make_friedman1(
            n_samples=100_000, n_features=20, noise=1.0, random_state=0
        )
        section = phases if args.phases else parts if args.parts else n_jobs_ratio
        section(X, y, args.repeats)
        return
    known_answer()
    friedman(args.repeats)
    scaling(max(1, args.repeats // 2))


if __name__ == "__main__":
    main()
