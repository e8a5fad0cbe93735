"""Known-answer and property tests of the rational NARX kind (narx_rational)."""

import pickle

import numpy as np
import pytest

from gmdh_sklearn import DynamicGMDHRegressor
from gmdh_sklearn._neurons import kind_names, make_kind
from gmdh_sklearn._neurons.rational import (
    _DEN_MARGIN,
    RationalNARXKind,
    denominator_minimum,
)

N = 3000
SEG = np.array([0, N])


def r2(a, b):
    return 1 - np.sum((a - b) ** 2) / np.sum((b - b.mean()) ** 2)


def rational_plant(u, num, c, e):
    """y(k) = num(u(k), u(k-1), y(k-1)) / (1 + c y(k-1)^2 + e y(k-1))."""
    y = np.zeros(u.size)
    for k in range(1, u.size):
        y1 = y[k - 1]
        y[k] = num(u[k], u[k - 1], y1) / (1 + c * y1**2 + e * y1)
    return y


def num_true(u0, u1, y1):
    # terms of NARXKind(n_d=1, degree=2), q = 1: u(k), u(k-1), y(k-1), then
    # their products; here 0.5 u0 + 0.2 u1 + 0.9 y1 + 0.3 u0 y1 + 0.05
    return 0.5 * u0 + 0.2 * u1 + 0.9 * y1 + 0.3 * u0 * y1 + 0.05


@pytest.fixture(scope="module")
def record():
    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, N)
    y = rational_plant(u, num_true, c=2.0, e=0.4)
    return u[:, None], y


def fit_kind(Z, y, kind, weight=None):
    weight = np.ones(len(y)) if weight is None else weight
    sw = np.ones((len(y), 1))
    params, sse = kind.fit_score(Z, y, np.array([[0]]), weight, sw, SEG, 1e-12)
    return params, sse


def test_known_answer_noise_free(record):
    Z, y = record
    lo, hi = y.min() - 0.01, y.max() + 0.01
    kind = RationalNARXKind(n_d=1, degree=2, bounds=(lo, hi))
    params, sse = fit_kind(Z, y, kind)
    theta = params[0]
    P = kind.n_numerator(1)
    terms = [tuple(t[t >= 0]) for t in kind.terms(1)]
    expected = np.zeros(P)
    for t, v in {(0,): 0.5, (1,): 0.2, (2,): 0.9, (0, 2): 0.3}.items():
        expected[terms.index(t)] = v
    expected[-1] = 0.05
    np.testing.assert_allclose(theta[:P], expected, atol=1e-6)
    np.testing.assert_allclose(theta[P : P + 2], [2.0, 0.4], atol=1e-6)
    out = kind.evaluate(Z, np.array([[0]]), params, SEG)[:, 0]
    # the plant starts at y = 0, the neuron at rest on the first input: the
    # difference dies out within a few steps
    assert r2(out[50:], y[50:]) > 0.999999
    assert sse[0, 0] < 1e-3 * np.sum((y - y.mean()) ** 2)
    assert kind.describe(theta, 1)["activation"] == "rational"


def test_polynomial_narx_cannot_match_it(record):
    """The same record is out of reach of the polynomial NARX kind (the
    reason for the rational one)."""
    Z, y = record
    lo, hi = y.min() - 0.01, y.max() + 0.01
    poly = make_kind("narx_linear", dynamic=True, n_d=1, degree=3, bounds=(lo, hi))
    sw = np.ones((N, 1))
    params, _ = poly.fit_score(Z, y, np.array([[0]]), np.ones(N), sw, SEG, 1e-12)
    out = poly.evaluate(Z, np.array([[0]]), params, SEG)[:, 0]
    rat = RationalNARXKind(n_d=1, degree=2, bounds=(lo, hi))
    rparams, _ = fit_kind(Z, y, rat)
    rout = rat.evaluate(Z, np.array([[0]]), rparams, SEG)[:, 0]
    assert 1 - r2(rout[50:], y[50:]) < 1e-3 * (1 - r2(out[50:], y[50:]))


def test_negative_denominator_is_not_fitted():
    """A plant whose best linearised fit has c < 0 (a denominator that
    vanishes at |y| = 1.1 outside the data): the fit keeps c >= 0 (the
    term is dropped), and every admissible neuron has 1 + D >= the margin."""
    rng = np.random.default_rng(1)
    u = rng.uniform(-1, 1, N)
    y = rational_plant(u, lambda u0, u1, y1: 0.3 * u0 + 0.2 * y1, c=-0.8, e=0.0)
    assert np.abs(y).max() < 0.7
    kind = RationalNARXKind(n_d=1, degree=2, bounds=(-1.0, 1.0))
    params, _ = fit_kind(u[:, None], y, kind)
    P = kind.n_numerator(1)
    c, e = params[0, P], params[0, P + 1]
    assert c >= 0.0
    assert (c, e) == (0.0, 0.0)  # the negative term was dropped
    assert denominator_minimum(params[:, P : P + 2], -1.0, 1.0)[0] >= _DEN_MARGIN
    assert kind.admissible(params).all()


def test_denominator_minimum_is_exact():
    rng = np.random.default_rng(2)
    den = np.column_stack([rng.uniform(0, 2, (50, 2)), rng.uniform(-2, 2, (50, 2))])
    z = np.linspace(-0.8, 0.8, 801)
    Z1, Z2 = np.meshgrid(z, z)
    for row, got in zip(den, denominator_minimum(den, -0.8, 0.8), strict=True):
        c1, c2, e1, e2 = row
        brute = (1 + c1 * Z1**2 + e1 * Z1 + c2 * Z2**2 + e2 * Z2).min()
        assert got <= brute + 1e-12
        assert got == pytest.approx(brute, abs=1e-5)


def test_vanishing_denominator_is_not_admissible():
    kind = RationalNARXKind(n_d=1, degree=1, bounds=(-1.0, 1.0))
    P = kind.n_numerator(1)
    ok = np.zeros(kind.n_params(1) + 1 + 2)
    ok[P:P + 2] = [0.5, 0.2]
    bad = ok.copy()
    bad[P:P + 2] = [0.1, 1.2]  # 1 + 0.1 - 1.2 < 0 at y = -1
    assert kind.admissible(np.vstack([ok, bad])).tolist() == [True, False]
    out = kind.evaluate(np.zeros((20, 1)), np.array([[0], [0]]),
                        np.vstack([ok, bad]), np.array([0, 20]))
    assert np.isfinite(out[:, 0]).all() and np.isnan(out[:, 1]).all()


def test_registered_and_factory():
    assert "narx_rational" in kind_names(dynamic=True)
    kind = make_kind("narx_rational", dynamic=True, n_d=3, degree=(2, 3))
    assert isinstance(kind, RationalNARXKind)
    assert (kind.degree, kind.min_degree, kind.n_d) == (3, 2, 3)
    assert kind.n_params(1) == make_kind(
        "narx_linear", dynamic=True, n_d=3, degree=3
    ).n_params(1) + 6
    with pytest.raises(ValueError, match="does not apply to NARX"):
        make_kind("narx_rational", dynamic=True, refinement="iv")
    assert pickle.loads(pickle.dumps(kind)) == kind
    assert kind != make_kind("narx_linear", dynamic=True, n_d=3, degree=(2, 3))


# --------------------------------------------------------------------------
# the estimator


def np2_step(y, u, k):
    return y[k] * y[k - 1] * (y[k] + 2.5) / (1 + y[k] ** 2 + y[k - 1] ** 2) + u[k]


@pytest.fixture(scope="module")
def np2():
    """Narendra-Parthasarathy example 2, noise-free, 3000 samples."""
    rng = np.random.default_rng(3)
    u = rng.uniform(-2, 2, 3000)
    y = np.zeros(u.size)
    for k in range(1, u.size - 1):
        y[k + 1] = np2_step(y, u, k)
    return u[:, None], y


def test_estimator_on_narendra_example_2(np2):
    U, y = np2
    m = DynamicGMDHRegressor(neuron="narx_rational", n_d=2, degree=3)
    m.fit(U[:2000], y[:2000])
    assert r2(m.predict(U)[2000:], y[2000:]) > 0.99
    poly = DynamicGMDHRegressor(neuron="narx_auto", n_d=2, degree=3)
    poly.fit(U[:2000], y[:2000])
    assert r2(poly.predict(U)[2000:], y[2000:]) < 0.95
    assert m.max_pole_modulus_ < np.inf


def test_predictions_finite_beyond_training_range(np2):
    U, y = np2
    m = DynamicGMDHRegressor(neuron="narx_rational", n_d=2, degree=(2, 3))
    m.fit(U[:2000], y[:2000])
    rng = np.random.default_rng(4)
    for scale in (10.0, 1e3, 1e6):
        pred = m.predict(scale * rng.uniform(-1, 1, (500, 1)))
        assert np.isfinite(pred).all()
        # outputs stay inside the fitted target range (clipped ratio)
        assert pred.min() >= y[:2000].min() - 1e-9
        assert pred.max() <= y[:2000].max() + 1e-9


def test_summary_reports_denominator(np2):
    U, y = np2
    m = DynamicGMDHRegressor(neuron="narx_rational", n_d=2, degree=3)
    m.fit(U[:1000], y[:1000])
    table = m.summary()
    assert "denominator_c" in table.columns
    assert (table["denominator_min"] >= _DEN_MARGIN).all()


# --------------------------------------------------------------------------
# output-error refinement


@pytest.fixture(scope="module")
def np2_noisy(np2):
    U, y = np2
    rng = np.random.default_rng(5)
    return U, y, y + 0.05 * rng.standard_normal(y.size)


@pytest.mark.slow
def test_oe_refinement_removes_the_linearisation_bias(np2_noisy):
    """Under output noise the linearised fit is biased (the noisy y
    multiplies the denominator regressors); the output-error refinement of
    the kept network brings the free run close to the noise-free plant."""
    U, y0, y = np2_noisy
    kw = {"neuron": "narx_rational", "n_d": 2, "degree": 3}
    ls = DynamicGMDHRegressor(**kw).fit(U[:2000], y[:2000])
    oe = DynamicGMDHRegressor(refinement="oe", **kw).fit(U[:2000], y[:2000])
    assert oe.refined_ == [True] and ls.refined_ == [False]
    err_ls = np.mean((ls.predict(U)[2000:] - y0[2000:]) ** 2)
    err_oe = np.mean((oe.predict(U)[2000:] - y0[2000:]) ** 2)
    assert err_oe < 0.5 * err_ls
    assert r2(oe.predict(U)[2000:], y0[2000:]) > 0.995
    table = oe.summary()
    assert (table["denominator_min"] >= _DEN_MARGIN).all()


def test_refine_never_raises_the_error_and_keeps_c_nonnegative(np2_noisy):
    U, _, y = np2_noisy
    lo, hi = y.min(), y.max()
    Z, ys = U / 2, -0.8 + 1.6 * (y - lo) / (hi - lo)
    kind = RationalNARXKind(n_d=2, degree=3, bounds=(-0.8, 0.8))
    w = np.ones(len(y))
    params, _ = fit_kind(Z, ys, kind, w)
    combo = np.array([0])
    seg = np.array([0, len(y)])

    def err(p):
        out = kind.evaluate(Z, combo[None], p[None], seg)[:, 0]
        return np.sum((out[2:] - ys[2:]) ** 2)

    new, improved = kind.refine(Z, ys, combo, params[0], w, seg)
    assert improved and err(new) < err(params[0])
    P = kind.n_numerator(1)
    assert (new[P : P + 2] >= 0).all()
    assert kind.admissible(new[None])[0]
    # a budget of two iterations may not improve: then nothing changes
    again, _ = kind.refine(Z, ys, combo, new, w, seg, max_nfev=2)
    assert err(again) <= err(new)
    # a neuron kept as a polynomial is returned unchanged
    poly = params[0].copy()
    poly[P : P + 4] = 0.0
    same, improved = kind.refine(Z, ys, combo, poly, w, seg)
    assert not improved and np.array_equal(same, poly)


def test_refinement_choices():
    assert make_kind("narx_rational", dynamic=True, refinement="oe").refinements == (
        "none", "oe"
    )
    for bad in ("iv", "iv+oe"):
        with pytest.raises(ValueError, match="does not apply to NARX"):
            make_kind("narx_rational", dynamic=True, refinement=bad)


def test_forward_sensitivity_matches_finite_differences():
    """The Jacobian of the output-error search (forward sensitivity through
    the recursion, the rest state included) against central differences,
    on two segments and a two-input neuron."""
    from gmdh_sklearn._neurons.kernels import segment_starts
    from gmdh_sklearn._neurons.narx import _input_monomials
    from gmdh_sklearn._neurons.rational import _rational_sensitivity

    rng = np.random.default_rng(6)
    n, q = 400, 2
    kind = RationalNARXKind(n_d=2, degree=3, bounds=(-0.8, 0.8))
    P = kind.n_numerator(q)
    theta = np.concatenate(
        [0.05 * rng.standard_normal(P), [0.8, 0.4, 0.1, -0.2]]
    )
    u_chain, y_terms, u_pos, y_pos = kind._split(q)
    seg = np.array([0, 150, n], dtype=np.int64)
    Du = _input_monomials(rng.uniform(-1, 1, (n, q)), segment_starts(n, seg), 2,
                          *u_chain)
    on = np.array([0, 1], dtype=np.int64)

    def run(t):
        return _rational_sensitivity(Du, u_pos, y_pos, y_terms, t[:P], t[P:], on,
                                     seg, 2, -0.8, 0.8)

    out, J = run(theta)
    C = np.zeros((n, 1, y_terms.shape[0] + 1))
    np.add.at(C[:, 0], (slice(None), y_pos), theta[:P] * Du[:, u_pos])
    np.testing.assert_allclose(out, kind._run(C, theta[None], None, q, seg)[0],
                               atol=1e-14)
    h = 1e-6
    for f in [*rng.choice(theta.size, 12, replace=False).tolist(), P, P + 3]:
        tp, tm = theta.copy(), theta.copy()
        tp[f] += h
        tm[f] -= h
        fd = (run(tp)[0] - run(tm)[0]) / (2 * h)
        np.testing.assert_allclose(J[:, f], fd, atol=1e-7)
