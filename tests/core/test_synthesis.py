"""The synthesis engine: candidates, criteria, selection, stopping, pruning."""

import pickle
from contextlib import ExitStack
from math import comb

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.base import clone

from gmdh_sklearn import DynamicGMDHRegressor, GMDHRegressor
from gmdh_sklearn._neurons import NeuronKind
from gmdh_sklearn._neurons.static import (
    LinearNeuron,
    QuadraticNeuron,
)
from gmdh_sklearn._synthesis import (
    Network,
    candidate_combos,
    grow_network,
    layer_outputs,
    predict_network,
    select_neurons,
)


class PlainLinear(NeuronKind):
    """A kind implementing only the required methods (like a dynamic kind
    that keeps the defaults): exercises the generic contract path."""

    name = "plain_linear"

    def __init__(self):
        self.seen_segments = []

    def n_params(self, q):
        return q + 1

    def fit(self, Z, y, combos, weight, segments, alpha):
        self.seen_segments.append(segments)
        sw = np.sqrt(weight)
        out = []
        for combo in combos:
            D = np.column_stack([np.ones(len(Z)), Z[:, combo]])
            out.append(np.linalg.lstsq(D * sw[:, None], y * sw, rcond=None)[0])
        return np.array(out)

    def evaluate(self, Z, combos, params, segments):
        self.seen_segments.append(segments)
        return np.column_stack(
            [p[0] + Z[:, c] @ p[1:] for c, p in zip(combos, params, strict=True)]
        )


class RejectAll(PlainLinear):
    name = "reject_all"

    def admissible(self, params):
        return np.zeros(len(params), dtype=bool)


def _split(n, frac=0.3, seed=0):
    rng = np.random.RandomState(seed)
    sel = np.zeros(n, dtype=bool)
    sel[rng.permutation(n)[: int(frac * n)]] = True
    return (~sel).astype(float), sel


@pytest.fixture
def poly_data():
    rng = np.random.RandomState(0)
    Z = rng.uniform(-1, 1, size=(400, 6))
    y = 1 + 2 * Z[:, 1] - Z[:, 4] + 0.5 * Z[:, 1] ** 2 + 3 * Z[:, 1] * Z[:, 4]
    return Z, y


@pytest.fixture
def friedman():
    from sklearn.datasets import make_friedman1

    X, y = make_friedman1(n_samples=600, n_features=8, noise=0.5, random_state=0)
    X = (X - X.mean(0)) / X.std(0)
    return X, (y - y.mean()) / y.std()


def test_candidate_combos():
    assert candidate_combos(5, 2).shape == (comb(5, 2), 2)
    assert candidate_combos(6, 3).shape == (comb(6, 3), 3)
    # fewer inputs than p: one neuron takes them all
    np.testing.assert_array_equal(candidate_combos(1, 2), [[0]])
    np.testing.assert_array_equal(candidate_combos(2, 3), [[0, 1]])
    # admixed layer: 3 neurons + 4 features, no feature-only combination
    combos = candidate_combos(7, 2, n_neurons=3)
    assert len(combos) == comb(7, 2) - comb(4, 2)
    assert np.all(combos.min(axis=1) < 3)


def test_select_constant_and_optimal():
    crit = np.array([5.0, 1.0, np.inf, 1.05, 3.0, 1.2, np.nan])
    rng = np.random.RandomState(0)
    np.testing.assert_array_equal(select_neurons(crit, "constant", 3, rng), [1, 3, 5])
    np.testing.assert_array_equal(select_neurons(crit, "constant", 10, rng),
                                  [1, 3, 5, 4, 0])
    # optimal: within 10 % of the best (1.0 -> <= 1.1), capped at n_select
    np.testing.assert_array_equal(select_neurons(crit, "optimal", 10, rng), [1, 3])
    np.testing.assert_array_equal(select_neurons(crit, "optimal", 1, rng), [1])
    np.testing.assert_array_equal(
        select_neurons(crit, "optimal", 10, rng, selection_tol=0.25), [1, 3, 5]
    )


def test_select_soft_is_elitist_seeded_tournament():
    crit = np.arange(20, dtype=float)[::-1]  # candidate 19 is the best
    picks = [
        select_neurons(crit, "soft", 5, np.random.RandomState(s)) for s in range(30)
    ]
    for kept in picks:
        assert kept[0] == 19  # the best always survives
        assert len(set(kept)) == 5
        assert np.all(np.diff(crit[kept]) >= 0)  # ordered best first
    # seeded: same seed, same result; different seeds differ
    np.testing.assert_array_equal(picks[0], select_neurons(crit, "soft", 5,
                                                           np.random.RandomState(0)))
    assert len({tuple(k) for k in picks}) > 1
    # binary tournaments favour good candidates: mean rank beats uniform
    ranks = np.concatenate([19 - k[1:] for k in picks])
    assert ranks.mean() < 8.0
    # inadmissible (inf) candidates never enter
    crit2 = np.r_[np.full(5, np.inf), 1.0, 2.0]
    assert set(select_neurons(crit2, "soft", 5, np.random.RandomState(0))) == {5, 6}


def test_known_polynomial_is_recovered_in_one_layer(poly_data):
    Z, y = poly_data
    w, s = _split(len(y))
    net = grow_network(Z, y, QuadraticNeuron(), train_weight=w, select_mask=s)
    assert net.n_layers == 1
    assert net.layers[-1].n_neurons == 1
    np.testing.assert_array_equal(net.layers[-1].sources[0], [[0, 1], [0, 4]])
    rng = np.random.RandomState(9)
    Zt = rng.uniform(-1, 1, size=(200, 6))
    yt = 1 + 2 * Zt[:, 1] - Zt[:, 4] + 0.5 * Zt[:, 1] ** 2 + 3 * Zt[:, 1] * Zt[:, 4]
    np.testing.assert_allclose(predict_network(net, QuadraticNeuron(), Zt), yt,
                               atol=1e-6)


def test_regularity_criterion_is_selection_sse(friedman):
    Z, y = friedman
    w, s = _split(len(y))
    kind = PlainLinear()
    net = grow_network(Z, y, kind, train_weight=w, select_mask=s, max_layers=1)
    out = layer_outputs(net, kind, Z)[-1][:, 0]
    assert net.layers[0].criteria[0] == pytest.approx(s @ (y - out) ** 2, rel=1e-10)
    assert net.layer_criteria[0] == net.output_criterion


def test_symmetric_regularity_formula(friedman):
    Z, y = friedman
    w, s = _split(len(y))
    kind = LinearNeuron(clip_margin=None)
    net = grow_network(Z, y, kind, train_weight=w, select_mask=s, max_layers=1,
                       criterion="symmetric_regularity", alpha=0.0)
    combo = net.layers[0].sources[0][:, 1][None, :]
    pa = kind.fit(Z, y, combo, w, None, 0.0)
    pb = kind.fit(Z, y, combo, s.astype(float), None, 0.0)
    qa = s @ (y - kind.evaluate(Z, combo, pa, None)[:, 0]) ** 2
    qb = w @ (y - kind.evaluate(Z, combo, pb, None)[:, 0]) ** 2
    assert net.output_criterion == pytest.approx(qa + qb, rel=1e-8)
    np.testing.assert_allclose(net.layers[0].params[0], pa[0])


def test_press_uses_all_data_and_loo(friedman):
    Z, y = friedman
    kind = LinearNeuron()
    w = np.ones(len(y))
    net = grow_network(Z, y, kind, train_weight=w, criterion="press", max_layers=1)
    combo = net.layers[0].sources[0][:, 1][None, :]
    loo = kind.loo_residuals(Z, y, combo, w, None, 1e-8)[:, 0]
    assert net.output_criterion == pytest.approx(loo @ loo, rel=1e-8)


@pytest.mark.parametrize("admix", [False, True])
@pytest.mark.parametrize("selection", ["constant", "optimal", "soft"])
def test_growth_stopping_and_pruning(friedman, admix, selection):
    Z, y = friedman
    w, s = _split(len(y))
    kind = QuadraticNeuron()
    net = grow_network(Z, y, kind, train_weight=w, select_mask=s, n_select=6,
                       max_layers=6, admix_inputs=admix, selection=selection,
                       random_state=0)
    L = net.n_layers
    crit = net.layer_criteria
    assert 1 <= L <= 6 and len(crit) in (L, L + 1)
    # the output layer is the best one; layers before it improved
    assert net.output_criterion == pytest.approx(crit[:L].min())
    assert np.all(np.diff(crit[:L]) < 0)
    if len(crit) == L + 1:  # the layer that stopped growth did not improve
        assert crit[L] >= crit[L - 1] - 1e-9 * np.sum(s * y**2)
    assert net.layers[-1].n_neurons == 1
    # pruning: every kept neuron feeds the next layer; refs are valid
    for li, layer in enumerate(net.layers):
        for src, idx in layer.sources.reshape(-1, 2):
            if src == 0:
                assert 0 <= idx < Z.shape[1]
            else:
                assert src == li and idx < net.layers[src - 1].n_neurons
                assert admix or src == li
        if li + 1 < L:
            used = {
                int(i) for sl, i in net.layers[li + 1].sources.reshape(-1, 2)
                if sl == li + 1
            }
            assert used == set(range(layer.n_neurons))
    if not admix:
        for layer in net.layers[1:]:
            assert np.all(layer.sources[:, :, 0] > 0)
    outs = layer_outputs(net, kind, Z)
    assert [o.shape for o in outs] == [(len(y), ly.n_neurons) for ly in net.layers]
    np.testing.assert_array_equal(outs[-1][:, 0], predict_network(net, kind, Z))
    pred = predict_network(net, kind, Z)
    r2 = 1 - np.sum((y - pred) ** 2) / np.sum((y - y.mean()) ** 2)
    assert r2 > (0.8 if admix else 0.45)


def test_tol_stops_earlier(friedman):
    Z, y = friedman
    w, s = _split(len(y))
    deep = grow_network(Z, y, QuadraticNeuron(), train_weight=w, select_mask=s,
                        max_layers=8, tol=0.0)
    shallow = grow_network(Z, y, QuadraticNeuron(), train_weight=w, select_mask=s,
                           max_layers=8, tol=0.2)
    assert shallow.n_layers < deep.n_layers
    c = shallow.layer_criteria
    # the stopping layer did not improve by 20 %
    assert c[-1] >= c[shallow.n_layers - 1] * 0.8


def test_results_do_not_depend_on_n_jobs(friedman):
    Z, y = friedman
    Z = np.hstack([Z, Z[:, :6] ** 2])  # 14 inputs -> several chunks per layer
    w, s = _split(len(y))
    kw = {"train_weight": w, "select_mask": s, "n_select": 8, "max_layers": 3}
    kw["p"] = 3
    a = grow_network(Z, y, QuadraticNeuron(), **kw)
    b = grow_network(Z, y, QuadraticNeuron(), n_jobs=2, **kw)
    for la, lb in zip(a.layers, b.layers, strict=True):
        np.testing.assert_array_equal(la.sources, lb.sources)
        np.testing.assert_array_equal(la.params, lb.params)
    np.testing.assert_array_equal(a.layer_criteria, b.layer_criteria)


def test_generic_kind_and_segments_pass_through(friedman):
    Z, y = friedman
    w, s = _split(len(y))
    kind = PlainLinear()
    seg = np.array([0, 250, len(y)])
    net = grow_network(Z, y, kind, train_weight=w, select_mask=s, segments=seg,
                       n_select=4, max_layers=3)
    assert kind.seen_segments and all(
        np.array_equal(g, seg) for g in kind.seen_segments
    )
    np.testing.assert_allclose(
        predict_network(net, kind, Z, seg), layer_outputs(net, kind, Z, seg)[-1][:, 0]
    )


def test_parameters_are_checked_once_by_the_estimators(friedman):
    # the engine trusts its parameters; the estimators' constraints and
    # _BaseGMDH's checks reject bad ones before any work
    Z, y = friedman
    for est in (GMDHRegressor(), DynamicGMDHRegressor(n_d=1)):
        for bad in ({"criterion": "aic"}, {"selection": "best"}, {"alpha": -1.0},
                    {"tol": -1.0}, {"n_select": 0}, {"max_layers": 0}):
            with pytest.raises(ValueError, match=next(iter(bad))):
                clone(est).set_params(**bad).fit(Z[:200], y[:200])
    with pytest.raises(ValueError, match="criterion='press' is not available"):
        GMDHRegressor(neuron="tanh", criterion="press").fit(Z, y)
    with pytest.raises(ValueError, match="criterion='press' is not available"):
        DynamicGMDHRegressor(criterion="press").fit(Z[:200], y[:200])


def test_errors_say_what_to_change(friedman):
    Z, y = friedman
    w, s = _split(len(y))
    # the reason is named per kind of rejection, with its fix
    with pytest.raises(ValueError, match=r"no admissible .* \d+ unstable .*lower n_d"):
        grow_network(Z, y, RejectAll(), train_weight=w, select_mask=s)
    few = np.zeros(len(y))
    few[:4] = 1
    with pytest.raises(ValueError, match="6 parameters but only 4 samples"):
        grow_network(Z, y, QuadraticNeuron(), train_weight=few, select_mask=s)
    with pytest.raises(ValueError, match="selection part is empty"):
        grow_network(Z, y, QuadraticNeuron(), train_weight=w,
                     select_mask=np.zeros(len(y)))
    with pytest.raises(ValueError, match="shape"):
        grow_network(Z, y[:-1], QuadraticNeuron(), train_weight=w, select_mask=s)
    net = grow_network(Z, y, QuadraticNeuron(), train_weight=w, select_mask=s,
                       max_layers=1)
    with pytest.raises(ValueError, match="shape"):
        predict_network(net, QuadraticNeuron(), Z[:, :3])


def test_network_is_small_plain_picklable_data(friedman, capsys):
    Z, y = friedman
    w, s = _split(len(y))
    net = grow_network(Z, y, QuadraticNeuron(), train_weight=w, select_mask=s,
                       verbose=1, max_layers=4)
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(net.history) and "candidates" in lines[0]
    assert [h["layer"] for h in net.history] == list(range(1, len(lines) + 1))
    blob = pickle.dumps(net)
    assert len(blob) < 20_000
    back = pickle.loads(blob)
    assert isinstance(back, Network)
    np.testing.assert_array_equal(predict_network(back, QuadraticNeuron(), Z),
                                  predict_network(net, QuadraticNeuron(), Z))


def test_inputs_are_not_modified(friedman):
    Z, y = friedman
    w, s = _split(len(y))
    copies = [a.copy() for a in (Z, y, w, s)]
    grow_network(Z, y, QuadraticNeuron(), train_weight=w, select_mask=s,
                 admix_inputs=True, max_layers=3)
    for a, b in zip((Z, y, w, s), copies, strict=True):
        np.testing.assert_array_equal(a, b)


@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(
    data=st.data(),
    n=st.integers(3, 30),
    m=st.integers(1, 5),
    p=st.integers(1, 4),
    criterion=st.sampled_from(["regularity", "symmetric_regularity", "press"]),
    selection=st.sampled_from(["constant", "optimal", "soft"]),
    admix=st.booleans(),
)
def test_property_grow_on_odd_inputs(data, n, m, p, criterion, selection, admix):
    finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
    Z = data.draw(arrays(np.float64, (n, m), elements=finite))
    y = data.draw(arrays(np.float64, (n,), elements=finite))
    sel = np.zeros(n, dtype=bool)
    sel[data.draw(st.integers(0, n - 1))] = True
    w = (~sel).astype(float)
    if criterion == "press":
        w = np.ones(n)
    kind = QuadraticNeuron()
    try:
        net = grow_network(Z, y, kind, train_weight=w, select_mask=sel, p=p,
                           criterion=criterion, selection=selection, n_select=3,
                           max_layers=3, admix_inputs=admix, random_state=0)
    except ValueError as exc:
        assert "parameters but only" in str(exc)
        assert np.count_nonzero(w) < kind.n_params(min(p, m))
        return
    pred = predict_network(net, kind, Z)
    assert pred.shape == (n,) and np.all(np.isfinite(pred))
    assert 1 <= net.n_layers <= 3 and net.layers[-1].n_neurons == 1
    assert np.all(np.isfinite(net.layer_criteria))


def test_parallel_screening_chunks_and_evaluation_do_not_change_the_model(
    monkeypatch,
):
    # a screened layer (p=3, stride 2: the screening runs on the row
    # subsample) and the kept neurons evaluated in parts (threshold lowered
    # to reach them on small data): the model is the same for every n_jobs,
    # and screening on the subsample gives the kind's own row_stride criteria
    from gmdh_sklearn import _synthesis

    rng = np.random.RandomState(0)
    X = rng.uniform(-1, 1, size=(6000, 8))
    y = X[:, 0] * X[:, 3] - X[:, 5] ** 2 * X[:, 1] + 0.05 * rng.normal(size=6000)
    def fit(n_jobs):
        return GMDHRegressor(p=3, n_select=4, max_layers=3, n_jobs=n_jobs,
                             random_state=0).fit(X, y)

    whole = fit(1).predict(X)  # default threshold: evaluated in one part here
    monkeypatch.setattr(_synthesis, "_PARALLEL_ELEMENTS", 1000)
    # screens in worker processes even on data this small
    monkeypatch.setattr(_synthesis, "_SCREEN_POOL_ELEMENTS", 1)
    fits = [fit(n) for n in (1, 2)]
    # in parts or whole, one worker or two: the same model
    np.testing.assert_array_equal(fits[0].predict(X), whole)
    np.testing.assert_array_equal(fits[0].predict(X), fits[1].predict(X))
    assert fits[0].network_.history[0]["n_candidates"] == comb(8, 3)
    kind, w = QuadraticNeuron(), np.r_[np.ones(4000), np.zeros(2000)]
    Z, s = (X - X.mean(0)) / X.std(0), 1.0 - w
    combos = _synthesis.candidate_combos(8, 3)
    seg = np.array([0, 6000])
    with ExitStack() as stack:
        kept = _synthesis._screen(_synthesis._Pools(2, stack), kind, Z, y, combos,
                                  w, s, seg, 1e-4, "regularity", 4000, 4)
    _, sse = kind.fit_score(Z, y, combos, w, s[:, None], seg, 1e-4, row_stride=2)
    best = np.sort(np.argsort(sse[0], kind="stable")[: _synthesis.shortlist_size(4)])
    np.testing.assert_array_equal(kept, best)


def test_single_chunk_shortlist_fits_on_row_threads(monkeypatch):
    # a screened layer's shortlist is one chunk: with n_jobs=2 the kind
    # fits it on two threads over row blocks (small blocks to have several
    # on small data), and the model is bitwise that of n_jobs=1
    from gmdh_sklearn._neurons import static as _static_neurons

    rng = np.random.RandomState(1)
    X = rng.uniform(-1, 1, size=(6000, 7))
    y = X[:, 1] * X[:, 4] - X[:, 6] ** 2 * X[:, 0] + 0.05 * rng.normal(size=6000)
    monkeypatch.setattr(_static_neurons, "_ROW_BLOCK", 700)
    seen = []
    real = _static_neurons._map_blocks

    def spy(func, blocks, n_threads):
        seen.append((n_threads, len(blocks)))
        return real(func, blocks, n_threads)

    monkeypatch.setattr(_static_neurons, "_map_blocks", spy)
    fits = [GMDHRegressor(p=3, n_select=4, max_layers=3, n_jobs=n, random_state=0)
            .fit(X, y) for n in (1, 2)]
    np.testing.assert_array_equal(fits[0].predict(X), fits[1].predict(X))
    assert fits[0].network_.history == [
        {**h, "time": fits[0].network_.history[i]["time"]}
        for i, h in enumerate(fits[1].network_.history)
    ]
    assert any(k == 2 and b > 1 for k, b in seen)


class BlasThreadsSeen(PlainLinear):
    """Records the BLAS threads each ``evaluate`` call runs with."""

    name = "blas_threads_seen"

    def __init__(self):
        super().__init__()
        self.threads = []

    def evaluate(self, Z, combos, params, segments):
        from threadpoolctl import threadpool_info

        self.threads.append(
            max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")
        )
        return super().evaluate(Z, combos, params, segments)


def test_prediction_runs_blas_on_one_thread(friedman):
    """The neurons' small GEMMs run on one BLAS thread at prediction, as in
    the fit: a second one stalled every call on a busy machine, slowing
    the DAMADICS detector's ``monitor`` several times."""
    from threadpoolctl import threadpool_info, threadpool_limits

    Z, y = friedman
    w, s = _split(len(y))
    kind = BlasThreadsSeen()
    net = grow_network(Z, y, kind, train_weight=w, select_mask=s, n_select=4,
                       max_layers=2)

    def blas_threads():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    with threadpool_limits(limits=2, user_api="blas"):
        if not blas_threads() or max(blas_threads()) < 2:
            pytest.skip("BLAS cannot run two threads here")
        kind.threads.clear()
        pred = predict_network(net, kind, Z)
        assert kind.threads == [1] * net.n_layers
        assert max(blas_threads()) == 2  # restored after the call
    np.testing.assert_array_equal(pred, predict_network(net, kind, Z))
