"""Known-answer and property tests of the increment-form NARX kinds."""

import numpy as np
import pytest

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._neurons import make_kind
from gmdh_sklearn._neurons.increment import (
    INCREMENT,
    LINEAR,
    TANH,
    IncrementNARXKind,
    _inc_forgets,
    _inc_loop,
)
from gmdh_sklearn.utils import aprbs

N = 3000
SEG = np.array([0, N])


def servo(u, gain=0.5, r_close=0.02, r_open=0.06):
    """A rate-limited first-order servo: ``y(k) = y(k-1) + clip(g (u(k) -
    y(k-1)), -r_close, r_open)``, at rest at ``u(0)``."""
    y = np.empty_like(u)
    y[0] = u[0]
    for k in range(1, u.size):
        y[k] = y[k - 1] + np.clip(gain * (u[k] - y[k - 1]), -r_close, r_open)
    return y


def steps(n, rng, hold=40):
    return np.repeat(rng.uniform(0.0, 1.0, n // hold + 1), hold)[:n]


def test_rate_limited_servo_is_recovered():
    """The increment form recovers the servo's gain and both rate limits,
    and simulates new set-point steps with free-run R^2 > 0.999, where the
    level-form NARX of the same degree does not."""
    rng = np.random.default_rng(0)
    u = steps(6000, rng)
    y = servo(u)
    fit, test = slice(0, 4000), slice(4000, None)
    kw = {"n_d": 1, "degree": 1, "p": 1, "max_layers": 1, "n_select": 1}
    m = DynamicGMDHRegressor(neuron="narx_increment", **kw)
    m.fit(u[fit, None], y[fit])
    pred = m.predict(u[:, None])
    r2 = 1 - np.sum((pred[test] - y[test]) ** 2) / np.sum(
        (y[test] - y[test].mean()) ** 2
    )
    assert r2 > 0.999
    params = m.networks_[0].layers[-1].params[0]
    P = m.kind_.n_params(1)
    assert params[P] == INCREMENT
    # limits back in the units of y
    scale = (y[fit].max() - y[fit].min()) / np.subtract(*m.output_range_[::-1])
    np.testing.assert_allclose(params[P + 1] * scale, -0.02, rtol=0.03)
    np.testing.assert_allclose(params[P + 2] * scale, 0.06, rtol=0.03)
    # the y(k-1) coefficient is -gain in any units: y and its lag share them
    terms = m.kind_.terms(1)
    y1 = np.flatnonzero(terms[:, 0] == 2)[0]
    np.testing.assert_allclose(params[y1], -0.5, atol=0.01)
    level = DynamicGMDHRegressor(neuron="narx_auto", **kw).fit(u[fit, None], y[fit])
    assert level.score(u[test, None], y[test]) < 0.99


def test_auto_forms_pick_increment_for_the_servo_and_level_for_a_static_map():
    rng = np.random.default_rng(1)
    u = steps(4000, rng)
    kw = {"n_d": 1, "degree": 2, "p": 1, "max_layers": 1, "n_select": 1}
    m = DynamicGMDHRegressor(neuron="narx_auto_increment", **kw)
    m.fit(u[:, None], servo(u))
    assert m.summary()["form"].iloc[-1] == "increment"
    v = np.column_stack([aprbs(4000, rng)])
    m.fit(v, np.tanh(1.5 * v[:, 0]))
    assert m.summary()["form"].iloc[-1] in ("linear", "tanh")


def test_fed_back_outputs_enter_linearly():
    """No monomial multiplies a fed-back output by anything: one equilibrium
    per input, so no attractor at a bound."""
    kind = IncrementNARXKind(n_d=2, degree=3)
    q = 2
    terms = kind.terms(q)
    n_in = q * (kind.n_d + 1)
    with_y = (terms >= n_in).any(axis=1)
    assert with_y.sum() == kind.n_d
    assert np.all(terms[with_y, 1:] < 0)
    # every input monomial up to degree 3 (C(6 + 3, 3) - 1 of them) is kept
    assert (~with_y).sum() == 83
    assert kind.n_params(q) == terms.shape[0] + 1


def test_loop_forms_and_limits_known_answer():
    """The compiled loop: level linear, tanh and clipped increment forms."""
    kind = IncrementNARXKind(n_d=1, degree=1, bounds=(-0.8, 0.8))
    n = 50
    seg = np.array([0, n], dtype=np.int64)
    # P = a y(k-1) + u(k): input part (n, runs, [y(k-1) coefficient, 1])
    u = np.where(np.arange(n) < 10, -0.5, 0.5)
    C = np.zeros((n, 1, 2))
    C[:, 0, 0] = -0.5
    C[:, 0, 1] = 0.5 * u
    terms = kind._split(1)[1]
    out = _inc_loop(
        C, np.zeros(3, np.int64), terms, seg, 1, np.array([LINEAR, TANH, INCREMENT]),
        -0.8, 0.8, np.full(3, -0.05), np.full(3, 0.1),
    )
    lin = np.empty(n)
    inc = np.empty(n)
    lin_prev = -0.5 / 3  # rest of y = -y/2 + u/2 at u = -0.5
    inc_prev = -0.5  # rest of dy = u/2 - y/2: y = u
    for k in range(n):
        lin_prev = -0.5 * lin_prev + 0.5 * u[k]
        inc_prev = inc_prev + np.clip(0.5 * u[k] - 0.5 * inc_prev, -0.05, 0.1)
        lin[k], inc[k] = lin_prev, inc_prev
    np.testing.assert_allclose(out[0], lin, atol=1e-12)
    np.testing.assert_allclose(out[2], inc, atol=1e-12)
    # the step up runs at the rate limit 0.1 per step until near the target
    assert np.allclose(np.diff(out[2][10:17]), 0.1)
    assert np.all(np.abs(out[1]) < 1.0)
    ok = _inc_forgets(
        C, np.zeros(3, np.int64), terms, seg, 1, np.array([LINEAR, TANH, INCREMENT]),
        -0.8, 0.8, np.full(3, -0.05), np.full(3, 0.1), out,
        np.arange(0, 20, 5, dtype=np.int64), 30, 0.01,
    )
    assert ok.tolist() == [True, True, True]


def test_poles_of_increment_and_level_rows():
    kind = IncrementNARXKind(n_d=1, degree=1)
    P = kind.n_params(1)
    terms = kind.terms(1)
    y1 = np.flatnonzero(terms[:, 0] == 2)[0]
    params = np.zeros((2, P + 3 + 2))
    params[:, y1] = -0.3
    params[:, P] = [INCREMENT, LINEAR]
    poles = kind.poles(params)
    np.testing.assert_allclose(poles[:, 0].real, [0.7, -0.3])


@pytest.mark.parametrize("name", ["narx_increment", "narx_auto_increment"])
def test_causal_prefix_segment_reset_and_summary(name):
    rng = np.random.default_rng(2)
    X = np.column_stack([steps(N, rng), aprbs(N, rng)])
    y = servo(0.7 * X[:, 0] + 0.1 * X[:, 1] ** 2)
    groups = np.repeat([0, 1], N // 2)
    m = DynamicGMDHRegressor(neuron=name, n_d=1, degree=2, n_select=2, max_layers=2)
    m.fit(X, y, groups=groups)
    assert m.score(X, y, groups=groups) > 0.99
    full = m.predict(X[:1000])
    np.testing.assert_allclose(m.predict(X[:700]), full[:700], atol=1e-12)
    both = m.predict(X, groups=groups)
    np.testing.assert_allclose(both[N // 2 :], m.predict(X[N // 2 :]), atol=1e-12)
    assert m.max_pole_modulus_ < 1.0
    assert set(m.summary()["form"]) <= {"linear", "tanh", "increment"}


def test_factory_and_arguments():
    kind = make_kind("narx_auto_increment", dynamic=True, n_d=1, degree=(2, 3))
    assert (kind.forms, kind.degree, kind.min_degree) == ("auto", 3, 2)
    assert make_kind("narx_increment", dynamic=True).forms == "increment"
    with pytest.raises(ValueError, match="n_d must be >= 1"):
        IncrementNARXKind(n_d=0)
    with pytest.raises(ValueError, match="forms"):
        IncrementNARXKind(forms="level")
    with pytest.raises(ValueError, match="does not apply"):
        make_kind("narx_increment", dynamic=True, refinement="iv")
    assert IncrementNARXKind(1, 2) != IncrementNARXKind(1, 2, forms="auto")


@pytest.mark.parametrize(
    ("mode", "b", "lims"),
    [(LINEAR, 0.6, (-0.1, 0.1)), (LINEAR, -0.9, (-0.1, 0.1)), (INCREMENT, -0.3,
     (-0.05, 0.1)), (INCREMENT, -1.7, (-0.5, 0.5)), (INCREMENT, -0.3, (0.01, 0.1)),
     (INCREMENT, 0.2, (-0.05, 0.1)), (TANH, 0.5, (-0.1, 0.1))],
)
def test_rest_state_closed_form_equals_iteration(mode, b, lims):
    """The closed-form rest of an affine held recursion is the iterated one
    (and the iteration is kept where it would not converge to it)."""
    from gmdh_sklearn._neurons.increment import (
    _inc_step,
    _rest,
)

    kind = IncrementNARXKind(n_d=1, degree=1, bounds=(-0.8, 0.8))
    terms = kind._split(1)[1]
    for p in (-0.3, 0.02, 0.4):
        C = np.array([[[b, p]]])
        hist = np.zeros(1)
        y0 = 0.0
        for _ in range(20000):
            hist[:] = y0
            y1 = _inc_step(C, 0, 0, terms, hist, mode, -0.8, 0.8, *lims)
            if abs(y1 - y0) < 1e-15:
                break
            y0 = y1
        rest = _rest(C, 0, 0, terms, np.zeros(1), mode, -0.8, 0.8, *lims)
        np.testing.assert_allclose(rest, y0, atol=1e-9)


def _two_lag_terms(C):
    """The same recursion through the generic step: ``y(k-1)`` twice, the
    second copy with coefficient 0 (``C`` -> its input part, terms)."""
    n, k, _ = C.shape
    C2 = np.zeros((n, k, 3))
    C2[:, :, 0], C2[:, :, 2] = C[:, :, 0], C[:, :, 1]
    return C2, np.array([[0, -1, -1], [0, -1, -1]], dtype=np.int64)


def test_scalar_loop_is_the_generic_step():
    """The free run of one fed-back lag (registers) is bit for bit the
    generic step's, every form, rest states at every segment start."""
    rng = np.random.default_rng(5)
    n = 900
    seg = np.array([0, 250, 250, 600, n], dtype=np.int64)
    C = np.empty((n, 3, 2))
    C[:, :, 0] = rng.uniform(-0.9, -0.1, 3)
    wave = 0.3 * np.sin(np.arange(n) / 40.0)[:, None]
    C[:, :, 1] = wave + rng.normal(0, 0.05, (n, 3))
    terms = IncrementNARXKind(n_d=1, degree=3)._split(1)[1]
    assert terms.tolist() == [[0, -1, -1]]
    col = np.array([0, 1, 2, 2, 1], np.int64)
    mode = np.array([LINEAR, TANH, INCREMENT, INCREMENT, INCREMENT], np.int64)
    dlo, dhi = np.array([-1, -1, -0.02, -0.05, 0.01]), np.array([1, 1, 0.03, 0.08, 0.1])
    fast = _inc_loop(C, col, terms, seg, 1, mode, -0.7, 0.7, dlo, dhi)
    C2, terms2 = _two_lag_terms(C)
    generic = _inc_loop(C2, col, terms2, seg, 1, mode, -0.7, 0.7, dlo, dhi)
    np.testing.assert_array_equal(fast, generic)
    # the trap probe too (restarts at both bounds), where it passes and not
    rows = np.arange(0, 800, 50, dtype=np.int64)
    for warm in (fast, fast + 0.05):
        np.testing.assert_array_equal(
            _inc_forgets(C, col, terms, seg, 1, mode, -0.7, 0.7, dlo, dhi, warm,
                         rows, 60, 0.01),
            _inc_forgets(C2, col, terms2, seg, 1, mode, -0.7, 0.7, dlo, dhi, warm,
                         rows, 60, 0.01),
        )
    assert _inc_forgets(C, col, terms, seg, 1, mode, -0.7, 0.7, dlo, dhi, fast,
                        rows, 60, 0.01).any()
    assert not _inc_forgets(C, col, terms, seg, 1, mode, -0.7, 0.7, dlo, dhi,
                            fast + 0.05, rows, 60, 0.01).any()
    # the limits bind somewhere and the level clip too: every branch is run
    assert np.any(np.isclose(np.abs(np.diff(fast[2, 250:600])), 0.03))
    assert np.any(np.abs(fast[0]) == 0.7) or np.any(np.abs(fast[2]) == 0.7)


def test_limit_search_equals_running_every_try():
    """The coordinate search that reuses the held try's run picks the
    limits (ties to the first quantile) and runs of running all of them."""
    from gmdh_sklearn._neurons.increment import _run_errors

    rng = np.random.default_rng(7)
    u = steps(2000, rng, hold=60)
    y = servo(u, gain=0.4, r_close=0.015, r_open=0.04)
    # rare jumps, faster than the rate limit: not the extreme quantiles
    y[[300, 900, 1500]] += 0.08
    y += rng.normal(0.0, 3e-4, y.size)  # distinct quantiles: no ties
    kind = IncrementNARXKind(n_d=1, degree=1, bounds=(0.0, 1.0))
    seg = np.array([0, 1000, 2000], dtype=np.int64)
    # two increment options: the true gain and a wrong one
    C = np.empty((2000, 2, 2))
    C[:, 0, 0], C[:, 0, 1] = -0.4, 0.4 * u
    C[:, 1, 0], C[:, 1, 1] = -0.25, 0.25 * u
    dy = np.diff(y, prepend=y[0])
    qs = np.array([0.0, 0.002, 0.005, 0.01, 0.02, 0.05])
    lows, highs = np.quantile(dy, qs), np.quantile(dy, 1 - qs)
    on = np.ones(2000, dtype=bool)
    on[[0, 1000]] = False
    w = rng.uniform(0.5, 1.5, on.sum())
    inc = np.array([0, 1])
    dlo, dhi = np.full(2, lows[0]), np.full(2, highs[0])
    run = kind._run_forms(C, 1, inc, [INCREMENT] * 2, dlo, dhi, seg)
    kind._choose_limits(C, 1, inc, dlo, dhi, lows, highs, seg, on, y[on], w, run)
    # every try run, side by side
    idx = np.flatnonzero(on)
    lo_ref, hi_ref = np.full(2, lows[0]), np.full(2, highs[0])
    for side in (0, 1):
        for i in inc:
            los = lows if side == 0 else np.full(6, lo_ref[i])
            his = highs if side else np.full(6, hi_ref[i])
            tries = kind._run_forms(C, 1, np.full(6, i), [INCREMENT] * 6, los, his, seg)
            best = np.argmin(_run_errors(tries, idx, y[on], w))
            lo_ref[i], hi_ref[i] = los[best], his[best]
            ref_run = tries[best]
            if side:
                np.testing.assert_array_equal(run[i], ref_run)
    np.testing.assert_array_equal(dlo, lo_ref)
    np.testing.assert_array_equal(dhi, hi_ref)
    # the true gain finds the servo's limits among the inner quantiles
    assert dlo[0] != lows[0] and dhi[0] != highs[0]
    assert dlo[0] == pytest.approx(-0.015, rel=0.05)
    assert dhi[0] == pytest.approx(0.04, rel=0.05)


def test_input_part_sets_the_output_coefficients():
    """The input part with the fed-back outputs' columns set equals the
    GEMM over every column: those columns exactly, the polynomial to
    rounding; a non-finite row is zeros as there."""
    from gmdh_sklearn._neurons.kernels import segment_starts
    from gmdh_sklearn._neurons.narx import NARXKind

    rng = np.random.default_rng(3)
    kind = IncrementNARXKind(n_d=2, degree=3)
    q, n = 2, 5000
    U = rng.uniform(-1, 1, (n, q))
    starts = segment_starts(n, np.array([0, 1800, n]))
    coef = rng.normal(size=(4, kind.n_params(q)))
    coef[2, 5] = np.nan
    mine = kind._input_part(U, starts, coef, q)
    ref = NARXKind._input_part(kind, U, starts, coef, q)
    n_y = kind._split(q)[1].shape[0]
    assert mine.shape == ref.shape == (n, 4, n_y + 1) and n_y == 2
    np.testing.assert_array_equal(mine[:, :, :n_y], ref[:, :, :n_y])
    np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12)
    assert np.all(mine[:, 2] == 0.0)
    Du = rng.normal(size=(n, kind._split(q)[0][0].size + 1))
    Du[:, -1] = 1.0  # the monomials' constant
    np.testing.assert_allclose(
        kind._input_part(U, starts, coef, q, Du=Du),
        NARXKind._input_part(kind, U, starts, coef, q, Du=Du), rtol=1e-12, atol=1e-12,
    )
