"""Profiles of the static engine's internals (developer tool, not a benchmark).

The benchmarks (``benchmarks/``) measure what a user gets from the public
API; this script looks inside: ``--phases`` profiles the ``n_jobs=2`` fit of
``benchmarks/bench_static.py --n-jobs-only``'s 100k x 20 record by engine
phase (wall time, CPU time, busy cores), ``--parts`` times the pieces the
two-core design rests on. It patches private functions of
``gmdh_sklearn._synthesis`` and may change with them.

Usage: ``python tools/profile_static.py --phases|--parts [--repeats 3]``
"""

import argparse
import os
import platform
import time

import numpy as np
import sklearn
from sklearn.datasets import make_friedman1

from gmdh_sklearn import GMDHRegressor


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
    parser.add_argument("--repeats", type=int, default=3)
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--phases", action="store_true",
                      help="the n_jobs case by engine phase (--repeats pairs)")
    what.add_argument("--parts", action="store_true",
                      help="the times of the pieces the two-core design rests on")
    args = parser.parse_args()
    print(
        f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}"
        f"; Python {platform.python_version()}, numpy {np.__version__}, "
        f"scikit-learn {sklearn.__version__}\n"
    )
    X, y = make_friedman1(n_samples=100_000, n_features=20, noise=1.0, random_state=0)
    (phases if args.phases else parts)(X, y, args.repeats)


if __name__ == "__main__":
    main()
