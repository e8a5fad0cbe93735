"""Static neuron kinds: batched least squares, moments, LOO, bounds."""

import numpy as np
import pytest

from gmdh_sklearn._neurons import NeuronKind
from gmdh_sklearn._neurons.static import (
    STATIC_KINDS,
    LinearCovNeuron,
    LinearNeuron,
    QuadraticNeuron,
    TanhNeuron,
)
from gmdh_sklearn._synthesis import candidate_combos

SEG = np.array([0, 0])  # static kinds ignore segments


def _design(kind, U):
    """Reference design matrix of one candidate, built term by term."""
    cols = []
    for term in kind._terms(U.shape[1]):
        col = np.ones(len(U))
        for i in term:
            col = col * U[:, i]
        cols.append(col)
    return np.column_stack(cols)


def _reference_fit(kind, Z, y, combo, w, alpha):
    D = _design(kind, Z[:, combo])
    G = D.T @ (w[:, None] * D)
    lam = alpha * np.trace(G) / G.shape[0]
    return np.linalg.solve(G + lam * np.eye(len(G)), D.T @ (w * kind._target(y)))


@pytest.fixture
def data():
    rng = np.random.RandomState(0)
    Z = rng.normal(size=(300, 5))
    y = np.tanh(Z[:, 0] - 0.5 * Z[:, 1] * Z[:, 2] + 0.1 * rng.normal(size=300)) * 0.7
    w = (rng.uniform(size=300) < 0.7).astype(float) * rng.uniform(0.5, 2, 300)
    s = (w == 0).astype(float)
    return Z, y, w, s


@pytest.mark.parametrize("name", sorted(STATIC_KINDS))
@pytest.mark.parametrize("q", [1, 2, 3, 4])
def test_fit_and_score_match_reference_least_squares(data, name, q):
    Z, y, w, s = data
    kind = STATIC_KINDS[name]()
    combos = candidate_combos(Z.shape[1], q)
    alpha = 1e-3
    params, sse = kind.fit_score(Z, y, combos, w, s[:, None], SEG, alpha)
    k = kind.n_params(q)
    assert params.shape == (len(combos), k + 2 * q)
    out = kind.evaluate(Z, combos, params, SEG)
    for c, combo in enumerate(combos):
        ref = _reference_fit(kind, Z, y, combo, w, alpha)
        np.testing.assert_allclose(params[c, :k], ref, rtol=1e-7, atol=1e-9)
    # The score is the weighted SSE of the (clipped) evaluated output.
    np.testing.assert_allclose(sse[0], s @ (out - y[:, None]) ** 2, rtol=1e-7)
    np.testing.assert_allclose(kind.fit(Z, y, combos, w, SEG, alpha), params)


def test_quadratic_recovers_exact_polynomial():
    rng = np.random.RandomState(1)
    Z = rng.uniform(-2, 2, size=(50, 2))
    theta = np.array([0.5, -1.0, 2.0, 0.3, -0.7, 1.1])
    y = _design(QuadraticNeuron(), Z) @ theta
    params = QuadraticNeuron().fit(Z, y, np.array([[0, 1]]), np.ones(50), SEG, 0.0)
    np.testing.assert_allclose(params[0, :6], theta, rtol=1e-8, atol=1e-10)


def test_tanh_recovers_exact_neuron():
    rng = np.random.RandomState(2)
    Z = rng.normal(size=(80, 2))
    y = np.tanh(0.2 + 0.6 * Z[:, 0] - 0.3 * Z[:, 1])
    params = TanhNeuron().fit(Z, y, np.array([[0, 1]]), np.ones(80), SEG, 0.0)
    np.testing.assert_allclose(params[0, :3], [0.2, 0.6, -0.3], rtol=1e-8)
    out = TanhNeuron().evaluate(Z, np.array([[0, 1]]), params, SEG)
    np.testing.assert_allclose(out[:, 0], y, atol=1e-10)


@pytest.mark.parametrize("kind", [LinearNeuron(), LinearCovNeuron(), QuadraticNeuron()])
def test_loo_residuals_equal_brute_force(kind):
    rng = np.random.RandomState(3)
    Z = rng.normal(size=(25, 3))
    y = Z[:, 0] + Z[:, 1] * Z[:, 2] + 0.1 * rng.normal(size=25)
    w = rng.uniform(0.5, 2.0, size=25)
    combos = np.array([[0, 1], [1, 2]])
    alpha = 1e-4
    loo = kind.loo_residuals(Z, y, combos, w, SEG, alpha)
    # Brute force with the same (fixed) ridge lambda as the full fit.
    for c, combo in enumerate(combos):
        D = _design(kind, Z[:, combo])
        G = D.T @ (w[:, None] * D)
        lam = alpha * np.trace(G) / len(G)
        for i in range(len(y)):
            keep = np.arange(len(y)) != i
            Dk, wk = D[keep], w[keep]
            theta = np.linalg.solve(
                Dk.T @ (wk[:, None] * Dk) + lam * np.eye(len(G)), Dk.T @ (wk * y[keep])
            )
            np.testing.assert_allclose(loo[i, c], y[i] - D[i] @ theta, rtol=1e-8)


def test_tanh_has_no_press():
    assert not TanhNeuron.supports_press
    with pytest.raises(NotImplementedError, match="PRESS"):
        TanhNeuron().loo_residuals(np.ones((3, 2)), np.zeros(3), np.array([[0, 1]]),
                                   np.ones(3), SEG, 0.0)


def test_inputs_are_clipped_to_the_fitting_range():
    Z = np.linspace(-1, 1, 21)[:, None]
    y = Z[:, 0] ** 2
    kind = QuadraticNeuron(clip_margin=0.0)
    params = kind.fit(Z, y, np.array([[0]]), np.ones(21), SEG, 0.0)
    far = np.array([[-10.0], [0.5], [10.0]])
    out = kind.evaluate(far, np.array([[0]]), params, SEG)[:, 0]
    np.testing.assert_allclose(out, [1.0, 0.25, 1.0], atol=1e-10)
    # With a margin the bound widens by margin * range on each side.
    params = QuadraticNeuron(clip_margin=0.1).fit(Z, y, np.array([[0]]), np.ones(21),
                                                  SEG, 0.0)
    np.testing.assert_allclose(params[0, 3:], [-1.2, 1.2])
    no_clip = QuadraticNeuron(clip_margin=None)
    params = no_clip.fit(Z, y, np.array([[0]]), np.ones(21), SEG, 0.0)
    assert params.shape == (1, 3)
    out = no_clip.evaluate(far, np.array([[0]]), params, SEG)
    assert out[2, 0] == pytest.approx(100)


def test_bounds_come_from_rows_with_positive_weight():
    Z = np.arange(10.0)[:, None]
    w = np.r_[np.ones(5), np.zeros(5)]
    params = LinearNeuron(clip_margin=0.0).fit(Z, Z[:, 0], np.array([[0]]), w, SEG, 0.0)
    np.testing.assert_allclose(params[0, 2:], [0.0, 4.0])


@pytest.mark.parametrize("name", sorted(STATIC_KINDS))
def test_constant_and_collinear_inputs_are_solvable(name):
    rng = np.random.RandomState(4)
    x = rng.normal(size=40)
    Z = np.column_stack([x, 2 * x, np.zeros(40), np.ones(40)])
    y = 0.5 * np.tanh(x)
    kind = STATIC_KINDS[name]()
    combos = candidate_combos(4, 2)
    params, sse = kind.fit_score(Z, y, combos, np.ones(40), np.ones((40, 1)), SEG, 1e-8)
    assert np.all(np.isfinite(params)) and np.all(np.isfinite(sse))
    assert np.all(kind.admissible(params))


def test_inputs_are_not_modified(data):
    Z, y, w, s = data
    copies = [a.copy() for a in (Z, y, w, s)]
    for name in STATIC_KINDS:
        kind = STATIC_KINDS[name]()
        combos = candidate_combos(5, 2)
        params, _ = kind.fit_score(Z, y, combos, w, s[:, None], SEG, 1e-6)
        kind.evaluate(Z, combos, params, SEG)
    for a, b in zip((Z, y, w, s), copies, strict=True):
        np.testing.assert_array_equal(a, b)


def test_describe_reports_equation_and_coefficients():
    params = np.array([1.0, 2.0, -3.0, 0.5, 0.25, -1.0, -5, -5, 5, 5])
    info = QuadraticNeuron().describe(params, 2)
    assert info["n_params"] == 6
    assert info["coefficients"] == (1.0, 2.0, -3.0, 0.5, 0.25, -1.0)
    assert info["equation"] == "+1 +2*u1 -3*u2 +0.5*u1^2 +0.25*u2^2 -1*u1*u2"
    assert TanhNeuron().describe(np.array([0.1, 0.2]), 1)["equation"].startswith(
        "tanh("
    )


def test_parameter_counts():
    assert [LinearNeuron().n_params(q) for q in (1, 2, 3)] == [2, 3, 4]
    assert [LinearCovNeuron().n_params(q) for q in (1, 2, 3)] == [2, 4, 7]
    assert [QuadraticNeuron().n_params(q) for q in (1, 2, 3)] == [3, 6, 10]
    assert all(isinstance(STATIC_KINDS[k](), NeuronKind) for k in STATIC_KINDS)


def test_moment_path_matches_design_path_on_large_chunk():
    # Several row blocks of the moment accumulation against the design path.
    rng = np.random.RandomState(5)
    Z = rng.normal(size=(9000, 6))
    y = Z[:, 0] * Z[:, 1] + Z[:, 2] ** 2 + rng.normal(size=9000)
    w = (rng.uniform(size=9000) < 0.6).astype(float)
    kind = QuadraticNeuron()
    combos = candidate_combos(6, 3)
    p_mom, s_mom = kind.fit_score(Z, y, combos, w, (1 - w)[:, None], SEG, 1e-6)
    kind._moments_ok = lambda q: False  # force the design path
    p_des, s_des = kind.fit_score(Z, y, combos, w, (1 - w)[:, None], SEG, 1e-6)
    np.testing.assert_allclose(p_mom, p_des, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(s_mom, s_des, rtol=1e-8)


@pytest.mark.parametrize("q", [2, 3])
def test_fit_press_equals_weighted_loo_sum(data, q):
    Z, y, w, _ = data
    kind = QuadraticNeuron()
    combos = candidate_combos(5, q)
    params, press = kind.fit_press(Z, y, combos, w, SEG, 1e-6)
    loo = kind.loo_residuals(Z, y, combos, w, SEG, 1e-6)
    np.testing.assert_allclose(press, w @ loo**2, rtol=1e-10)
    np.testing.assert_allclose(params, kind.fit(Z, y, combos, w, SEG, 1e-6))
    # the default (contract) implementation gives the same numbers
    _, press2 = NeuronKind.fit_press(kind, Z, y, combos, w, SEG, 1e-6)
    np.testing.assert_allclose(press2, press, rtol=1e-10)


@pytest.fixture(params=["term_gram", "grouped"])
def moment_kernel(request, monkeypatch):
    """Force one of the two moment kernels of the static kinds."""
    from gmdh_sklearn._neurons import static as _static_neurons

    ratio = np.inf if request.param == "term_gram" else 0.0
    monkeypatch.setattr(_static_neurons, "_TERM_GRAM_RATIO", ratio)
    return request.param


@pytest.mark.parametrize("name", ["linear", "linear_cov", "quadratic"])
@pytest.mark.parametrize("q", [1, 2, 3])
def test_moment_kernels_equal_direct_numpy(moment_kernel, name, q):
    # weights other than 0/1, selection rows beyond the fitting range (so
    # the clipping of the score moments matters): Gram, parameters, bounds
    # and the selection SSE against a per-candidate numpy computation
    rng = np.random.RandomState(7)
    n = 400
    Z = rng.normal(size=(n, 6))
    y = Z[:, 0] - Z[:, 1] * Z[:, 3] + 0.3 * Z[:, 2] ** 2 + 0.1 * rng.normal(size=n)
    fit = rng.uniform(size=n) < 0.6
    Z[~fit] *= 1.5
    w = np.where(fit, rng.uniform(0.2, 3.0, n), 0.0)
    s = np.where(fit, 0.0, rng.uniform(0.2, 3.0, n))
    kind = STATIC_KINDS[name]()
    combos = candidate_combos(6, q)
    k, alpha = kind.n_params(q), 1e-5
    params, G = kind._moment_fit(Z, y, combos, w, None, alpha)
    params_s, sse = kind._moment_fit(Z, y, combos, w, s[:, None], alpha)
    np.testing.assert_array_equal(params_s, params)
    for c, combo in enumerate(combos):
        D = _design(kind, Z[:, combo])
        np.testing.assert_allclose(G[c], D.T @ (w[:, None] * D), rtol=1e-12,
                                   atol=1e-12)
        ref = _reference_fit(kind, Z, y, combo, w, alpha)
        np.testing.assert_allclose(params[c, :k], ref, rtol=1e-9, atol=1e-12)
        lo, hi = Z[fit][:, combo].min(axis=0), Z[fit][:, combo].max(axis=0)
        lo, hi = lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo)
        np.testing.assert_allclose(params[c, k:], np.r_[lo, hi], rtol=1e-15)
        out = _design(kind, np.clip(Z[:, combo], lo, hi)) @ params[c, :k]
        np.testing.assert_allclose(sse[0, c], s @ (y - out) ** 2, rtol=1e-9)


def test_term_gram_kernel_is_chosen_for_dense_chunks():
    # a layer-like chunk (most triples of 18 columns) shares its terms and
    # takes the term Gram; a chunk of a few triples of 40 columns does not
    from gmdh_sklearn._neurons.static import _term_gram_is_cheaper

    kind = QuadraticNeuron()
    groups = kind._moment_plan(3)[2]

    def cheaper(combos):
        cols, pos = np.unique(combos, return_inverse=True)
        pos = pos.reshape(combos.shape)
        n_terms = len(kind._term_plan(pos, len(cols))[0])
        return _term_gram_is_cheaper(n_terms, pos, len(cols), groups)

    dense = candidate_combos(18, 3)
    assert cheaper(dense[dense[:, 0] < 8])
    sparse = candidate_combos(40, 3)
    assert not cheaper(sparse[sparse[:, 0] == 0][:335])


@pytest.mark.parametrize("clip_margin", [0.1, None])
def test_moment_fit_on_threads_is_bitwise_the_same(moment_kernel, clip_margin):
    # several row blocks, split fitting and selection rows: the moments are
    # summed in block order whatever the thread count
    from gmdh_sklearn._neurons import static as _static_neurons

    rng = np.random.RandomState(3)
    n = 3 * _static_neurons._ROW_BLOCK + 123
    Z = rng.normal(size=(n, 6))
    y = Z[:, 0] * Z[:, 2] - Z[:, 4] ** 2 + 0.1 * rng.normal(size=n)
    w = (rng.uniform(size=n) < 0.7).astype(float)
    s = 1.0 - w
    combos = candidate_combos(6, 3)
    kind = QuadraticNeuron(clip_margin=clip_margin)
    seg = np.array([0, n])
    ref = kind.fit_score(Z, y, combos, w, s[:, None], seg, 1e-6)
    for k in (2, 3):
        got = kind.fit_score(Z, y, combos, w, s[:, None], seg, 1e-6, n_threads=k)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
    # and it is the least-squares fit: design path on the same chunk
    D = kind._design(kind._inputs(Z, combos))
    coef, _ = kind._solve_design(D, y, w, 1e-6)
    np.testing.assert_allclose(ref[0][:, : kind.n_params(3)], coef, rtol=1e-7,
                               atol=1e-9)


def test_whole_layer_in_one_chunk_on_threads_is_bitwise_the_same(monkeypatch):
    # a screening pass over a whole layer: one term Gram, its row blocks
    # and candidate blocks on threads; the fit is the least-squares one and
    # no bit depends on the thread count
    from gmdh_sklearn._neurons import static as _static_neurons

    rng = np.random.RandomState(4)
    n, m = 2100, 12
    Z = rng.normal(size=(n, m))
    y = Z[:, 0] * Z[:, 5] - Z[:, 7] ** 2 + 0.1 * rng.normal(size=n)
    w = (rng.uniform(size=n) < 0.7).astype(float)
    s = 1.0 - w
    combos = candidate_combos(m, 3)
    kind = QuadraticNeuron()
    assert kind.fits_in_one_chunk(combos)
    assert _static_neurons._term_block_rows(int(w.sum())) == 512  # 3 blocks
    monkeypatch.setattr(_static_neurons, "_SOLVE_BLOCK", 37)  # 6 blocks
    ref = kind.fit_score(Z, y, combos, w, s[:, None], SEG, 1e-6)
    for k in (2, 3):
        got = kind.fit_score(Z, y, combos, w, s[:, None], SEG, 1e-6, n_threads=k)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
    k_par = kind.n_params(3)
    for c in (0, 100, len(combos) - 1):
        theta = _reference_fit(kind, Z, y, combos[c], w, 1e-6)
        np.testing.assert_allclose(ref[0][c, :k_par], theta, rtol=1e-7, atol=1e-9)


def test_fits_in_one_chunk_only_for_few_shared_terms():
    kind = QuadraticNeuron()
    assert kind.fits_in_one_chunk(candidate_combos(40, 3))  # 861 terms
    # 50 inputs have 1326 distinct terms: too large a Gram for one chunk
    assert not kind.fits_in_one_chunk(candidate_combos(50, 3))
    # four inputs, or tanh, have no moment path
    assert not kind.fits_in_one_chunk(candidate_combos(8, 4))
    assert not TanhNeuron().fits_in_one_chunk(candidate_combos(8, 3))


def test_sum_in_order_is_bitwise_the_same_on_threads():
    from gmdh_sklearn._neurons.static import _sum_in_order

    rng = np.random.RandomState(5)
    parts = [rng.normal(size=(101, 101)) * 10.0 ** rng.randint(-8, 8) for _ in range(7)]
    ref = np.zeros((101, 101))
    for p in parts:
        ref += p
    for k in (1, 2, 3, 8):
        np.testing.assert_array_equal(_sum_in_order(parts, 101, k), ref)
    np.testing.assert_array_equal(_sum_in_order([], 3, 2), np.zeros((3, 3)))


def test_thread_map_keeps_order_and_works_in_a_forked_child():
    import os
    import signal

    from gmdh_sklearn._neurons import thread_map

    assert thread_map(lambda x: x * x, range(10), 3) == [x * x for x in range(10)]
    if not hasattr(os, "fork"):
        pytest.skip("no fork on this platform")
    pid = os.fork()
    if pid == 0:  # the pool of 3 threads exists here, its threads do not
        signal.alarm(20)  # a hang is a failure, not a stuck suite
        ok = thread_map(lambda x: x + 1, range(4), 3) == [1, 2, 3, 4]
        os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
