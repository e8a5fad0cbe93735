"""Known-answer and property tests of the dynamic neuron kinds."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gmdh_sklearn._neurons.filters import (
    ActivationFeedbackKind,
    IIRKind,
    OutputFeedbackKind,
    _feedback_loop,
    refine_output_error,
)
from gmdh_sklearn._neurons.kernels import (
    _narx_forgets,
    lag_index,
    segment_starts,
    valid_rows,
)
from gmdh_sklearn._neurons.narx import (
    NARXKind,
    _input_monomials,
    _narx_loop,
    _product_design,
    _warmup_windows,
    _workspace,
)
from gmdh_sklearn.utils import aprbs

N = 3000
SEG = np.array([0, N])
COMBOS = np.array([[0, 1], [0, 2], [1, 2]])


@pytest.fixture(scope="module")
def Z():
    rng = np.random.default_rng(0)
    return np.column_stack([aprbs(N, rng) for _ in range(3)])


IIR_TRUE = np.array([-1.2, 0.5, 0.3, 0.1, -0.05, 0.2, -0.1, 0.05, 0.1])


def r2(a, b):
    return 1 - np.sum((a - b) ** 2) / np.sum((b - b.mean()) ** 2)


def assert_causal_and_reset(Z, kind, params, full):
    """A prefix simulates as the whole does; a segment boundary restarts."""
    part = kind.evaluate(Z[:700], COMBOS, params, np.array([0, 700]))
    np.testing.assert_allclose(part, full[:700], rtol=0, atol=1e-13)
    seg = np.array([0, 1200, N])
    both = kind.evaluate(Z, COMBOS, params, seg)
    b = kind.evaluate(Z[1200:], COMBOS, params, np.array([0, N - 1200]))
    np.testing.assert_allclose(both[1200:], b, atol=1e-13)
    np.testing.assert_allclose(both[:1200], full[:1200], atol=1e-13)


def test_segment_helpers():
    seg = np.array([0, 3, 7])
    np.testing.assert_array_equal(segment_starts(7, seg), [0, 0, 0, 3, 3, 3, 3])
    np.testing.assert_array_equal(lag_index(7, seg, 2), [0, 0, 0, 3, 3, 3, 4])
    np.testing.assert_array_equal(
        valid_rows(7, seg, 1), [False, True, True, False, True, True, True]
    )


def test_iir_known_answer(Z):
    kind = IIRKind(n_d=2)
    y = kind.evaluate(Z, COMBOS[:1], IIR_TRUE[None], SEG)[:, 0]
    params = kind.fit(Z, y, COMBOS, np.ones(N), SEG, 1e-12)
    np.testing.assert_allclose(params[0], IIR_TRUE, atol=1e-7)
    poles = np.sort_complex(kind.poles(params[:1])[0])
    true_poles = np.sort_complex(np.roots([1.0, -1.2, 0.5]))
    np.testing.assert_allclose(poles, true_poles, atol=1e-6)
    out = kind.evaluate(Z, COMBOS, params, SEG)
    assert r2(out[:, 0], y) > 0.999999
    # the wrong input pairs cannot reproduce it
    assert r2(out[:, 2], y) < 0.5
    info = kind.describe(params[0], 2)
    assert info["max_pole_modulus"] == pytest.approx(np.sqrt(0.5), abs=1e-6)
    assert info["n_params"] == 9


def test_fit_equals_weighted_lstsq(Z):
    """The sliced shared Gram gives each candidate's own weighted LS solution."""
    rng = np.random.default_rng(1)
    kind = IIRKind(n_d=2)
    y = np.tanh(0.5 * Z[:, 0] - 0.3 * Z[:, 2] + 0.1 * rng.standard_normal(N))
    y = 0.8 * y / np.abs(y).max()
    w = rng.uniform(0, 2, N)
    w[rng.random(N) < 0.2] = 0.0
    seg = np.array([0, 1000, N])
    params = kind.fit(Z, y, COMBOS, w, seg, 0.0)
    t = np.arctanh(y)
    starts = segment_starts(N, seg)
    wv = w * valid_rows(N, seg, 2)
    # equations that read a zero-weight sample's output are dropped too
    for lag in (1, 2):
        wv = wv * (w[lag_index(N, seg, lag, starts)] > 0)
    for c, (i, j) in enumerate(COMBOS):
        cols = [-t[lag_index(N, seg, 1, starts)], -t[lag_index(N, seg, 2, starts)]]
        for col in (i, j):
            cols += [Z[lag_index(N, seg, lag, starts), col] for lag in range(3)]
        A = np.column_stack([*cols, np.ones(N)])
        sw = np.sqrt(wv)
        ref = np.linalg.lstsq(A * sw[:, None], t * sw, rcond=None)[0]
        np.testing.assert_allclose(params[c], ref, rtol=1e-7, atol=1e-9)


def test_activation_feedback_known_answer(Z):
    kind = ActivationFeedbackKind(n_d=2)
    true = np.array([[0.6, -0.2, 0.5, -0.3, 0.1]])
    y = kind.evaluate(Z, COMBOS[:1], true, SEG)[:, 0]
    params = kind.fit(Z, y, COMBOS, np.ones(N), SEG, 1e-12)
    np.testing.assert_allclose(params[0], true[0], atol=1e-7)
    np.testing.assert_allclose(
        np.sort_complex(kind.poles(true)[0]), np.sort_complex(np.roots([1, -0.6, 0.2]))
    )


def test_output_feedback_polynomial_known_answer(Z):
    kind = OutputFeedbackKind(n_d=2, degree=2)
    assert kind.n_feedback == 5  # y1, y2, y1^2, y1 y2, y2^2
    true = np.zeros((1, kind.n_params(2)))
    true[0, :5] = [0.5, -0.2, 0.3, 0.1, -0.2]
    true[0, 5:11] = [0.8, 0.3, 0.0, 0.5, 0.2, 0.0]
    true[0, -1] = 0.1
    y = kind.evaluate(Z, COMBOS[:1], true, SEG)[:, 0]
    params = kind.fit(Z, y, COMBOS, np.ones(N), SEG, 1e-12)
    np.testing.assert_allclose(params[0], true[0], atol=1e-7)
    assert r2(kind.evaluate(Z, COMBOS[:1], params[:1], SEG)[:, 0], y) > 0.999999


def test_iir_with_input_products_known_answer(Z):
    kind = IIRKind(n_d=2, input_products=True)
    assert kind.n_params(2) == 12
    true = np.zeros((1, 12))
    true[0, :8] = IIR_TRUE[:8]
    true[0, 8:11] = [0.2, -0.3, 0.1]  # u0^2, u0 u1, u1^2
    true[0, -1] = 0.1
    y = kind.evaluate(Z, COMBOS[:1], true, SEG)[:, 0]
    params = kind.fit(Z, y, COMBOS, np.ones(N), SEG, 1e-12)
    np.testing.assert_allclose(params[0], true[0], atol=1e-7)
    # the same neuron reading the columns in another order is the same model
    Zr = Z[:, ::-1].copy()
    p2 = kind.fit(Zr, y, np.array([[1, 2]]), np.ones(N), SEG, 1e-12)
    out = kind.evaluate(Zr, np.array([[1, 2]]), p2, SEG)[:, 0]
    np.testing.assert_allclose(out, y, atol=1e-8)
    assert kind.describe(params[0], 2)["product_weights"] == "[0.2, -0.3, 0.1]"


def test_output_feedback_linearised_poles():
    kind = OutputFeedbackKind(n_d=2, degree=1)
    params = np.zeros((1, kind.n_params(1)))
    params[0, :2] = [0.5, 0.3]
    # the tanh slope is largest at y* = 0, where the Jacobian is d itself
    expected = np.sort_complex(np.roots([1, -0.5, -0.3]))
    np.testing.assert_allclose(np.sort_complex(kind.poles(params)[0]), expected)
    assert kind.admissible(params)[0]
    params[0, :2] = [0.9, 0.3]  # a root at 1.13: no certificate
    assert kind.max_pole_modulus(params)[0] > 1.0
    # (finite coefficients stay admissible: fit_score probes the free run)
    assert kind.admissible(params)[0]
    assert kind.settling_steps(params, 0.01) is None
    # a quadratic feedback that is harmless at y=0 but unstable near y=0.9
    kind2 = OutputFeedbackKind(n_d=1, degree=2)
    p2 = np.array([[0.0, 4.0, 0.0, 0.0]])
    assert np.abs(kind2.poles(p2)[0]).max() > 1.0


def test_output_feedback_probe_rejects_a_bistable_feedback():
    """y(k) = tanh(g y(k-1) + u(k)): g = 0.5 forgets its start, g = 3 keeps
    whichever sign it started with (two attractors): trapped."""
    kind = OutputFeedbackKind(n_d=1, degree=1)
    n = 600
    seg = np.array([0, n], dtype=np.int64)
    x = np.tile(0.2 * np.sin(np.arange(n) / 9.0), (2, 1))
    coef = np.array([[0.5], [3.0]])
    warm = _feedback_loop(x, coef, kind._term_lags(), seg, 1)
    ok = kind._forgets(x.T, coef, warm.T, seg)
    assert ok.tolist() == [True, False]


def test_output_feedback_single_input_has_admissible_neurons():
    """A Narendra-Parthasarathy plant with one input: the grid certificate
    rejects every candidate at n_d=2, the probe admits those whose free run
    forgets its start, and the fit beats the linear feedback."""
    from sklearn.metrics import r2_score

    from gmdh_sklearn import DynamicGMDHRegressor

    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, 3000)
    y = np.zeros(3000)
    for k in range(2, 2999):
        y[k + 1] = y[k] / (1 + y[k] ** 2) + u[k] ** 3
    y += 0.05 * rng.standard_normal(3000)
    m = DynamicGMDHRegressor(neuron="output_feedback_poly", n_d=2)
    m.fit(u[:2000, None], y[:2000])
    assert r2_score(y[2000:], m.predict(u[:, None])[2000:]) > 0.75
    assert m.washout_ > 0


@pytest.mark.parametrize(
    "kind",
    [
        IIRKind(2),
        IIRKind(2, input_products=True),
        ActivationFeedbackKind(2),
        OutputFeedbackKind(2, degree=2),
    ],
)
def test_causal_prefix_and_segment_reset(Z, kind):
    rng = np.random.default_rng(2)
    params = 0.3 * rng.standard_normal((3, kind.n_params(2)))
    params[:, : kind.n_feedback] = 0.1 * rng.standard_normal((3, kind.n_feedback))
    assert kind.admissible(params).all()
    full = kind.evaluate(Z, COMBOS, params, SEG)
    assert_causal_and_reset(Z, kind, params, full)


@pytest.mark.parametrize(
    "kind", [IIRKind(2), ActivationFeedbackKind(2), OutputFeedbackKind(2, degree=2)]
)
def test_rest_state_for_constant_input(kind):
    """A segment starting with a held input starts at its steady state."""
    Zc = np.full((50, 2), 0.4)
    params = np.zeros((1, kind.n_params(2)))
    params[0, : kind.n_d] = [0.3, -0.2][: kind.n_d]
    params[0, kind.n_feedback :] = 0.25
    out = kind.evaluate(Zc, np.array([[0, 1]]), params, np.array([0, 50]))[:, 0]
    np.testing.assert_allclose(out, out[0], atol=1e-12)


def test_nd0_is_static_tanh(Z):
    kind = IIRKind(n_d=0)
    assert kind.n_params(2) == 3
    params = np.array([[0.4, -0.7, 0.2]])
    out = kind.evaluate(Z, np.array([[0, 2]]), params, SEG)[:, 0]
    np.testing.assert_allclose(out, np.tanh(0.4 * Z[:, 0] - 0.7 * Z[:, 2] + 0.2))


def test_unstable_filters_are_not_admissible():
    kind = IIRKind(2)
    params = np.zeros((3, kind.n_params(1)))
    params[0, :2] = [-1.5, 0.56]  # poles 0.7, 0.8
    params[1, :2] = [-2.0, 1.0]  # double pole at 1: marginal
    params[2, :2] = [-1.0, 1.2]  # complex pair with |p| > 1
    np.testing.assert_array_equal(kind.admissible(params), [True, False, False])
    params[0, 3] = np.nan
    assert not kind.admissible(params)[0]


def test_huge_inputs_stay_finite(Z):
    kind = IIRKind(2)
    out = kind.evaluate(Z * 1e12, COMBOS[:1], IIR_TRUE[None], SEG)
    assert np.isfinite(out).all()
    assert np.abs(out).max() <= 1.0


def test_iv_and_oe_reduce_noise_bias(Z):
    """Equation-error LS is biased under output noise; IV and OE remove it."""
    rng = np.random.default_rng(3)
    kind = IIRKind(2)
    y0 = kind.evaluate(Z, COMBOS[:1], IIR_TRUE[None], SEG)[:, 0]
    y = np.clip(y0 + 0.05 * rng.standard_normal(N), -0.99, 0.99)
    ls = kind.fit(Z, y, COMBOS[:1], np.ones(N), SEG, 1e-10)[0]
    iv = IIRKind(2, refinement="iv").fit(Z, y, COMBOS[:1], np.ones(N), SEG, 1e-10)[0]
    oe, improved = refine_output_error(kind, Z, y, COMBOS[0], ls, np.ones(N), SEG)
    assert improved

    def err(p):
        return np.mean((kind.evaluate(Z, COMBOS[:1], p[None], SEG)[:, 0] - y0) ** 2)

    assert err(iv) < 0.3 * err(ls)
    assert err(oe) < 0.2 * err(ls)
    true_poles = np.sort_complex(np.roots([1.0, -1.2, 0.5]))
    np.testing.assert_allclose(
        np.sort_complex(kind.poles(oe[None])[0]), true_poles, atol=0.05
    )


def test_collinear_and_constant_inputs_are_solvable():
    ramp = np.linspace(-1, 1, 200)
    Zc = np.column_stack([ramp, ramp, np.ones(200)])
    y = 0.5 * np.tanh(Zc[:, 0])
    for kind in (IIRKind(2), ActivationFeedbackKind(1), OutputFeedbackKind(2, 2)):
        p = kind.fit(Zc, y, COMBOS, np.ones(200), np.array([0, 200]), 1e-8)
        assert np.isfinite(p).all()


@settings(max_examples=15, deadline=None)
@given(
    n=st.integers(5, 60),
    m=st.integers(1, 4),
    n_d=st.integers(0, 3),
    kind_name=st.sampled_from(["iir", "act", "of"]),
    seed=st.integers(0, 1000),
)
def test_property_shapes_and_finiteness(n, m, n_d, kind_name, seed):
    rng = np.random.default_rng(seed)
    kind = {
        "iir": IIRKind(n_d),
        "act": ActivationFeedbackKind(n_d),
        "of": OutputFeedbackKind(n_d, degree=2),
    }[kind_name]
    Zr = rng.standard_normal((n, m)) * 10.0 ** rng.integers(-3, 4)
    y = rng.uniform(-0.8, 0.8, n)
    q = min(2, m)
    combos = np.array([[i, (i + 1) % m] if q == 2 else [i] for i in range(m)])
    cut = int(rng.integers(0, n + 1))
    seg = np.array([0, cut, n]) if 0 < cut < n else np.array([0, n])
    params = kind.fit(Zr, y, combos, np.ones(n), seg, 1e-8)
    assert params.shape == (m, kind.n_params(q))
    out = kind.evaluate(Zr, combos, params, seg)
    assert out.shape == (n, m)
    assert np.isfinite(out).all()
    assert np.abs(out).max() <= 1.0


# --------------------------------------------------------------------------
# polynomial NARX neuron


def _narx_plant(Z, activation):
    """y(k) = act(0.5 y(k-1) + 0.4 u1(k) - 0.3 u1(k-1) y(k-1) + 0.1 u2(k)^2 + 0.05)."""
    y = np.zeros(Z.shape[0])
    act = np.tanh if activation == "tanh" else (lambda v: np.clip(v, -1, 1))
    prev_u, prev_y = Z[0, 0], 0.0
    # rest state for the held first input
    for _ in range(500):
        prev_y = act(0.5 * prev_y + 0.4 * Z[0, 0] - 0.3 * Z[0, 0] * prev_y
                     + 0.1 * Z[0, 1] ** 2 + 0.05)
    for k in range(Z.shape[0]):
        y[k] = act(0.5 * prev_y + 0.4 * Z[k, 0] - 0.3 * prev_u * prev_y
                   + 0.1 * Z[k, 1] ** 2 + 0.05)
        prev_u, prev_y = Z[k, 0], y[k]
    return y


@pytest.mark.parametrize("activation", ["tanh", "linear"])
def test_narx_recovers_polynomial_plant(Z, activation):
    Z = 0.5 * Z  # keeps the plant inside the linear unit's clip
    y = _narx_plant(Z, activation)
    assert np.abs(y).max() < 0.95
    kind = NARXKind(n_d=1, degree=2, activation=activation)
    # regressors [u1(k), u1(k-1), u2(k), u2(k-1), y(k-1)]: 21 parameters
    assert kind.n_params(2) == 21
    params = kind.fit(Z, y, np.array([[0, 1]]), np.ones(N), SEG, 1e-12)
    terms = [tuple(t[t >= 0]) for t in kind.terms(2)]
    true = np.zeros(21)
    true[terms.index((4,))] = 0.5
    true[terms.index((0,))] = 0.4
    true[terms.index((1, 4))] = -0.3
    true[terms.index((2, 2))] = 0.1
    true[-1] = 0.05
    np.testing.assert_allclose(params[0, :21], true, atol=1e-6)
    assert params[0, 21] == (1.0 if activation == "linear" else 0.0)
    # then the range of each input over the fitted rows (the simulation clip)
    np.testing.assert_allclose(params[0, 22:], [*Z[1:, :2].min(0), *Z[1:, :2].max(0)])
    # "auto" fits both units and keeps the one the plant has
    auto = NARXKind(n_d=1, degree=2, activation="auto")
    np.testing.assert_allclose(
        auto.fit(Z, y, np.array([[0, 1]]), np.ones(N), SEG, 1e-12), params, atol=1e-6
    )
    out = kind.evaluate(Z, np.array([[0, 1]]), params, SEG)[:, 0]
    np.testing.assert_allclose(out, y, atol=1e-5)
    # feedback linearised where every regressor is y*: 0.5 - 0.3 y*, times
    # the tanh slope 1 - y*^2; the worst point of the grid
    g = np.linspace(-0.9, 0.9, 7)
    slope = 1 - g**2 if activation == "tanh" else 1.0
    assert kind.max_pole_modulus(params)[0] == pytest.approx(
        np.max(np.abs((0.5 - 0.3 * g) * slope)), abs=1e-6
    )


def test_narx_linear_clips_to_bounds(Z):
    kind = NARXKind(n_d=1, degree=1, activation="linear", bounds=(-0.2, 0.3))
    # y(k) = 5 u1(k): saturates at both bounds
    params = np.zeros((1, kind.n_params(1) + 1))
    params[0, 0] = 5.0
    params[0, -1] = 1.0  # linear unit
    out = kind.evaluate(Z, np.array([[0]]), params, SEG)[:, 0]
    np.testing.assert_allclose(out, np.clip(5 * Z[:, 0], -0.2, 0.3))


@pytest.mark.parametrize(
    "kind", [NARXKind(1, 2), NARXKind(2, 2, "linear"), NARXKind(1, 3)]
)
def test_narx_causal_prefix_and_segment_reset(Z, kind):
    rng = np.random.default_rng(3)
    params = 0.1 * rng.standard_normal((3, kind.n_params(2) + 1))
    params[:, -1] = [0.0, 1.0, 0.0]  # tanh, linear, tanh
    full = kind.evaluate(Z, COMBOS, params, SEG)
    assert np.all(np.abs(full) <= 1.0)
    assert_causal_and_reset(Z, kind, params, full)


def test_narx_zero_weight_rows_are_ignored(Z):
    y = _narx_plant(Z, "tanh")
    kind = NARXKind(n_d=1, degree=2)
    bad = y.copy()
    bad[1000:1010] = 0.9  # corrupted measurements, weight 0
    w = np.ones(N)
    w[1000:1010] = 0.0
    params = kind.fit(Z, bad, np.array([[0, 1]]), w, SEG, 1e-12)
    ref = kind.fit(Z, y, np.array([[0, 1]]), np.ones(N), SEG, 1e-12)
    np.testing.assert_allclose(params, ref, atol=1e-6)


def test_narx_clips_inputs_to_their_fitted_range(Z):
    kind = NARXKind(n_d=1, degree=3, activation="linear", bounds=(-5.0, 5.0))
    y = np.clip(0.5 * Z[:, 0] ** 3, -1, 1)
    params = kind.fit(Z[:, :1] * 0.5, y, np.array([[0]]), np.ones(N), SEG, 1e-12)
    big = np.full((50, 1), 3.0)  # 6x the fitted range: frozen at its edge
    edge = np.full((50, 1), Z[1:, 0].max() * 0.5)
    np.testing.assert_allclose(
        kind.evaluate(big, np.array([[0]]), params, np.array([0, 50])),
        kind.evaluate(edge, np.array([[0]]), params, np.array([0, 50])),
    )


def test_narx_rejects_bad_activation_and_nonfinite():
    with pytest.raises(ValueError, match="activation"):
        NARXKind(activation="relu")
    kind = NARXKind(1, 2)
    p = np.zeros((2, kind.n_params(2) + 1))
    p[1, 3] = np.nan
    assert kind.admissible(p).tolist() == [True, False]


def test_narx_trap_probe_flags_a_sticky_bound():
    """A run that stays at an output bound once there does not forget it."""
    kind = NARXKind(n_d=1, degree=1, activation="linear", bounds=(-0.8, 0.8))
    n = 400
    seg = np.array([0, n], dtype=np.int64)
    u = 0.1 * np.sin(np.arange(n) / 7.0)
    # y(k) = g y(k-1) + u(k): g = 0.5 contracts, g = 1.5 sticks at a bound
    C = np.zeros((n, 2, 2))
    C[:, :, 0] = [0.5, 1.5]
    C[:, :, 1] = u[:, None]
    terms = kind._split(1)[1]
    lin = np.array([True, True])
    warm = _narx_loop(C, terms, seg, 1, lin, -0.8, 0.8)
    rows = np.arange(0, n, 50, dtype=np.int64)
    ok = _narx_forgets(C, terms, seg, 1, lin, -0.8, 0.8, warm, rows, 60, 0.03)
    assert ok.tolist() == [True, False]


def test_warmup_windows_cover_scored_blocks():
    scored = np.zeros(30, dtype=bool)
    scored[[6, 7, 8, 12, 13, 27, 28, 29]] = True
    rows, seg = _warmup_windows(scored, np.array([0, 20, 30]), 3)
    # 3 rows before each block, blocks closer than that merge, never
    # crossing the segment start at 20
    assert rows.tolist() == [3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 24, 25, 26, 27,
                             28, 29]
    assert seg.tolist() == [0, 11, 17]


def test_narx_screening_keeps_n_jobs_independence():
    """Screened layers (long record) give the same model for any n_jobs."""
    from gmdh_sklearn import DynamicGMDHRegressor

    rng = np.random.default_rng(5)
    n = 9000
    X = np.column_stack([aprbs(n, rng) for _ in range(5)])
    y = np.tanh(0.6 * X[:, 0] - 0.4 * X[:, 2] * X[:, 3])
    y[1:] = 0.5 * y[:-1] + 0.5 * y[1:]
    kw = {"neuron": "narx_auto", "n_d": 1, "degree": 2, "n_select": 2, "max_layers": 2}
    kind = NARXKind(1, 2, "auto")
    assert kind.screen_stride(int(0.7 * n), 2) > 1  # the screening pass runs
    a = DynamicGMDHRegressor(**kw, n_jobs=1).fit(X, y)
    b = DynamicGMDHRegressor(**kw, n_jobs=2).fit(X, y)
    np.testing.assert_array_equal(a.predict(X), b.predict(X))
    assert a.score(X, y) > 0.8


def test_narx_kernels_write_work_buffers_as_fresh_arrays(Z):
    """The design kernels give into a dirty, larger work buffer exactly what
    they return in a fresh array (the fit reuses one buffer per block)."""
    kind = NARXKind(n_d=1, degree=3, activation="auto")
    (parent, factor), y_terms, u_pos, y_pos = kind._split(2)
    starts = segment_starts(N, np.array([0, 1000, N]))
    rows = np.arange(5, N, 7)
    fresh = _input_monomials(Z[:, :2].copy(), starts, 1, parent, factor, rows)
    buf = np.full((rows.size + 9, parent.size + 1), np.nan)
    into = _input_monomials(Z[:, :2].copy(), starts, 1, parent, factor, rows, buf)
    np.testing.assert_array_equal(into, fresh)
    assert np.shares_memory(into, buf)
    Dy = kind._output_monomials(Z[:, 2], np.array([0, 1000, N]), y_terms)
    sw, T = np.linspace(0.5, 1.0, rows.size), np.ones((rows.size, 2))
    local = np.arange(rows.size)
    design = _product_design(fresh, local, Dy, rows, u_pos, y_pos, sw, T)
    pbuf = np.full((rows.size + 3, design.shape[1]), np.nan)
    np.testing.assert_array_equal(
        _product_design(fresh, local, Dy, rows, u_pos, y_pos, sw, T, pbuf), design
    )


def test_workspace_is_kept_per_shape_and_bounded():
    small = _workspace("test", (10, 3))
    assert _workspace("test", (10, 3)) is small  # reused between calls
    assert _workspace("test", (11, 3)) is not small  # a new shape: a new array
    big = (1 << 21) + 1
    assert _workspace("test_big", (big,)) is not _workspace("test_big", (big,))


def test_narx_fit_is_the_same_in_concurrent_threads(Z):
    """The per-thread work space: fits running at once in threads (the
    engine's n_jobs backend) equal the same fits run one after another."""
    from concurrent.futures import ThreadPoolExecutor

    y = _narx_plant(0.5 * Z, "tanh")
    kind = NARXKind(n_d=1, degree=3, activation="auto")
    seg = np.array([0, 1700, N])
    w = np.ones(N)
    w[2400:] = 0.0
    sel = (~(w > 0)).astype(float)[:, None]
    jobs = [
        (np.array([[0, 1]]), 1), (np.array([[0, 2], [1, 2]]), 4),
        (np.array([[0, 1, 2]]), 1), (np.array([[1, 2]]), 4),
    ] * 2

    def run(job):
        combos, stride = job
        return kind.fit_score(0.5 * Z, y, combos, w, sel, seg, 1e-8, row_stride=stride)

    serial = [run(j) for j in jobs]
    with ThreadPoolExecutor(4) as pool:
        threaded = list(pool.map(run, jobs))
    for (p0, s0), (p1, s1) in zip(serial, threaded, strict=True):
        np.testing.assert_array_equal(p0, p1)
        np.testing.assert_array_equal(s0, s1)


def test_narx_degree_selection_margin_and_trap_fallback(Z, monkeypatch):
    """With min_degree < degree a lower degree is kept where its training
    free run is better by _DEGREE_MARGIN, or where every full-degree run is
    trapped; otherwise the full degree stays (the fixed-degree model)."""
    import gmdh_sklearn._neurons.narx as dn

    Z = 0.5 * Z
    rng = np.random.default_rng(3)
    y = np.zeros(N)
    for k in range(1, N):
        y[k] = 0.6 * y[k - 1] + 0.3 * Z[k, 0] - 0.2 * Z[k - 1, 1]
    y += 0.01 * rng.standard_normal(N)
    combo, w = np.array([[0, 1]]), np.ones(N)
    fixed = NARXKind(n_d=1, degree=3, activation="linear")
    p3 = fixed.fit(Z, y, combo, w, SEG, 1e-12)
    two = NARXKind(n_d=1, degree=2, activation="linear")
    p2 = two.fit(Z, y, combo, w, SEG, 1e-12)[0]
    sse = {
        d: float(np.sum((k.evaluate(Z, combo, p, SEG)[:, 0] - y) ** 2))
        for d, k, p in ((3, fixed, p3), (2, two, p2[None]))
    }
    # on this noisy linear plant degree 2 simulates 4-5 % better than 3
    assert sse[2] < (1 - dn._DEGREE_MARGIN) * sse[3]
    assert sse[2] > 0.9 * sse[3]
    terms, low_terms = fixed.terms(2), two.terms(2).shape[0]
    low = (terms >= 0).sum(axis=1) <= 2

    def assert_degree_two(params):
        coef = params[0, : terms.shape[0] + 1]
        np.testing.assert_allclose(coef[:-1][low], p2[:low_terms], atol=1e-10)
        assert np.all(coef[:-1][~low] == 0)
        np.testing.assert_allclose(coef[-1], p2[low_terms], atol=1e-10)

    kind = NARXKind(n_d=1, degree=3, activation="linear", min_degree=2)
    params = kind.fit(Z, y, combo, w, SEG, 1e-12)
    assert kind.describe(params[0], 2)["degree"] == 2
    assert_degree_two(params)
    # a 10 % margin: the gain is a near-tie, the full degree stays
    monkeypatch.setattr(dn, "_DEGREE_MARGIN", 0.1)
    params = kind.fit(Z, y, combo, w, SEG, 1e-12)
    np.testing.assert_array_equal(params, p3)
    # every degree-3 run trapped: the fitted degree-2 neuron is the fallback
    probed = []

    def trapped_at_three(C, out, linear, q, segments):
        probed.append(len(probed))
        return np.array([len(probed) > 1])

    kind._forgets = trapped_at_three
    params = kind.fit(Z, y, combo, w, SEG, 1e-12)
    assert probed == [0, 1]
    assert_degree_two(params)


def test_narx_min_degree_must_lie_in_range():
    with pytest.raises(ValueError, match="min_degree"):
        NARXKind(degree=2, min_degree=3)
    with pytest.raises(ValueError, match="min_degree"):
        NARXKind(degree=2, min_degree=0)
    assert NARXKind(degree=3).min_degree == 3


@pytest.mark.parametrize("order", [1, 2, 3])
def test_all_pole_filter_is_lfilter_bit_for_bit(order):
    # the compiled (GIL-free) recursion of the IIR kinds against
    # scipy.signal.lfilter with the same initial state, per segment
    from itertools import pairwise

    from scipy.signal import lfilter, lfilter_zi

    from gmdh_sklearn._neurons.filters import _all_pole_filter

    rng = np.random.default_rng(order)
    n, c = 3000, 6
    x = rng.normal(size=(n, c))
    den = np.column_stack([np.ones(c), rng.uniform(-0.4, 0.4, size=(c, order))])
    ok = np.ones(c, dtype=bool)
    ok[2] = False
    seg = np.array([0, 700, 700, n])
    zi = np.array([lfilter_zi([1.0], d) for d in den])
    want = np.zeros_like(x)
    for j in np.flatnonzero(ok):
        for a, b in pairwise(seg):
            if b > a:
                want[a:b, j] = lfilter([1.0], den[j], x[a:b, j], zi=zi[j] * x[a, j])[0]
    np.testing.assert_array_equal(_all_pole_filter(x, den, zi, ok, seg), want)
