"""Admissibility on slow and integrating plants (issue 19).

The trap probe restarts a candidate's free run at an output bound and asks
it to rejoin the uninterrupted run; a fixed window of a hundred-odd steps
rejected every candidate of a plant slower than the window. These plants
are fitted by a linear ARX, so ``narx_linear`` must fit them too.
"""

import time

import numpy as np
import pytest
from scipy.signal import lfilter

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._neurons import make_kind
from gmdh_sklearn._neurons.kernels import _narx_forgets
from gmdh_sklearn._neurons.narx import (
    NARXKind,
    _narx_loop,
)
from gmdh_sklearn._structure import probe_window
from gmdh_sklearn._synthesis import _no_admissible_message
from gmdh_sklearn.utils import aprbs


def _slow_saturating_plant(n=12000, tau=600.0, seed=0):
    """First order, time constant ``tau`` samples, behind an input saturation."""
    rng = np.random.default_rng(seed)
    u = aprbs(n, rng, hold=(800, 3000))
    a = np.exp(-1.0 / tau)
    v = np.clip(1.5 * u, -1.0, 1.0)
    y = lfilter([1 - a], [1, -a], v, zi=[a * v[0]])[0]  # at rest
    return u[:, None], y + 0.002 * rng.standard_normal(n)


def _closed_loop_integrator(n=8000, seed=1):
    """A position servo: the position integrates the velocity, the velocity
    the force of a PD law on the set-point (input) error."""
    rng = np.random.default_rng(seed)
    r = aprbs(n, rng, hold=(200, 800))
    x, v = r[0], 0.0  # at rest
    y = np.empty(n)
    for k in range(n):
        force = 0.02 * (r[k] - x) - 0.2 * v
        v += force
        x += 0.1 * v
        y[k] = x
    return r[:, None], y + 0.001 * rng.standard_normal(n)


def _free_run_r2(model, X, y):
    yhat = model.predict(X)
    return 1 - np.sum((y - yhat) ** 2) / np.sum((y - y.mean()) ** 2)


@pytest.mark.parametrize("n_d", [1, 2, 4])
def test_narx_linear_fits_a_slow_saturating_plant(n_d):
    X, y = _slow_saturating_plant()
    model = DynamicGMDHRegressor(n_d=n_d, neuron="narx_linear", degree=1).fit(X, y)
    # a linear ARX, which cannot bend at the saturation either, reaches 0.985
    assert _free_run_r2(model, X, y) > 0.98


@pytest.mark.parametrize("n_d", [2, 3])
def test_narx_linear_fits_a_closed_loop_integrator(n_d):
    X, y = _closed_loop_integrator()
    model = DynamicGMDHRegressor(n_d=n_d, neuron="narx_linear", degree=1).fit(X, y)
    assert _free_run_r2(model, X, y) > 0.995


def test_trap_probe_window_scales_with_the_data():
    """A pole at 0.999 rejoins long after the fixed window of 120 steps; the
    window measured from the data (its ARX settling) waits for it, and a
    pole at 1.2 (a trap at the bound) still never rejoins."""
    n = 20000
    seg = np.array([0, n], dtype=np.int64)
    u = 0.1 * np.sin(np.arange(n) / 300.0)
    C = np.zeros((n, 2, 2))
    C[:, :, 0] = [0.999, 1.2]
    C[:, :, 1] = 0.001 * u[:, None]
    terms = NARXKind(n_d=1, degree=1)._split(1)[1]
    lin = np.array([True, True])
    warm = _narx_loop(C, terms, seg, 1, lin, -0.8, 0.8)
    # the data: the slow run itself, driven by u
    window = probe_window(u[:, None], warm[0], seg, np.ones(n))
    assert 4000 < window <= n // 2  # ln(0.01) / ln(0.999) = 4603
    rows = np.arange(0, n, n // 100, dtype=np.int64)
    ok = _narx_forgets(C, terms, seg, 1, lin, -0.8, 0.8, warm, rows, window, 0.03)
    assert ok.tolist() == [True, False]
    ok = _narx_forgets(C, terms, seg, 1, lin, -0.8, 0.8, warm, rows, 120, 0.03)
    assert ok.tolist() == [False, False]
    # a fast plant keeps the fixed window
    fast = lfilter([0.5], [1, -0.5], u)
    assert probe_window(u[:, None], fast, seg, np.ones(n)) == 120


def test_a_huge_narx_neuron_is_rejected_at_once():
    """Issue 23: the too-few-samples check counts the monomials, it does not
    list 18 million of them first."""
    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(300, 2)), rng.normal(size=300)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"too few samples.*18021006 parameters"):
        DynamicGMDHRegressor(n_d=2000, neuron="narx", n_select=2, max_layers=2).fit(
            X, y
        )
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize("name", ["narx", "narx_increment", "narx_rational"])
def test_monomials_are_counted_as_listed(name):
    kind = make_kind(name, dynamic=True, n_d=3, degree=3)
    for q in (1, 2, 3):
        assert kind.n_terms(q) == kind.terms(q).shape[0]


def test_no_admissible_error_counts_every_reason():
    kind = NARXKind(n_d=1, degree=1)
    params = np.zeros((3, kind.n_params(1) + 1))
    params[0, 0] = np.nan
    message = _no_admissible_message(kind, params, np.array([np.inf] * 3))
    assert "of 3 fitted candidates" in message
    assert "1 with non-finite parameters" in message
    assert "2 whose free run is trapped" in message
    assert "narx_linear" in message
