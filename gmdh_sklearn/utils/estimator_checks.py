"""Checks for dynamic (time-series) estimators.

scikit-learn's ``check_methods_sample_order_invariance`` and
``check_methods_subset_invariance`` assume rows are exchangeable; for a model
whose rows are time steps they cannot hold. The checks here state what *does*
hold for a free-run dynamic model ``predict(X, groups=None)``:

* :func:`check_causal_prefix` — the output at time ``k`` depends on inputs up
  to ``k`` only: ``predict(X[:k]) == predict(X)[:k]``;
* :func:`check_groups_reset` — ``groups`` restarts the simulation: predicting
  ``A + B`` with two group labels equals predicting ``A`` and ``B`` apart;
* :func:`check_bounded_output` — bounded input gives bounded, finite output
  over ``10**6`` steps (the network is stable by construction);
* :func:`check_pickle_roundtrip` — a pickled and restored model predicts the
  same, bit for bit;
* :func:`check_nd0_equals_static` — with ``n_d=0`` the dynamic network is the
  static one: exactly the network :class:`~gmdh_sklearn.GMDHRegressor` grows
  with ``neuron="tanh"``, ``shuffle=False`` and the same ``n_select``, ``p``,
  ``validation_fraction``, ``criterion``, ``selection``, ``max_layers``,
  ``tol``, ``admix_inputs`` and ``output_range`` (identical predictions up to
  floating-point rounding; see the check for the exact conditions).

Use them like scikit-learn's: iterate :func:`yield_dynamic_checks` (e.g. in a
``pytest.mark.parametrize``) or call :func:`check_dynamic_estimator`.

Examples
--------
>>> from gmdh_sklearn import DynamicGMDHRegressor
>>> from gmdh_sklearn.utils.estimator_checks import check_dynamic_estimator
>>> check_dynamic_estimator(DynamicGMDHRegressor(n_select=3, max_layers=2))
"""

import pickle

import numpy as np
from scipy.signal import lfilter
from sklearn.base import clone

from ._signals import aprbs

__all__ = [
    "check_bounded_output",
    "check_causal_prefix",
    "check_dynamic_estimator",
    "check_groups_reset",
    "check_nd0_equals_static",
    "check_pickle_roundtrip",
    "make_dynamic_data",
    "yield_dynamic_checks",
]


def make_dynamic_data(n_samples=600, n_features=3, noise=0.01, random_state=0):
    """Step-like inputs and the noisy output of a small Wiener-type plant.

    Returns
    -------
    X : ndarray of shape (n_samples, n_features)
    y : ndarray of shape (n_samples,)
    """
    rng = np.random.default_rng(random_state)
    X = np.column_stack(
        [aprbs(n_samples, rng, hold=(3, 30)) for _ in range(n_features)]
    )
    x = lfilter([0.0, 0.4, 0.2], [1.0, -1.0, 0.3], X[:, 0])
    if n_features > 1:
        x += lfilter([0.0, -0.3], [1.0, -0.7], X[:, 1])
    y = np.tanh(x) + noise * rng.standard_normal(n_samples)
    return X, y


def check_causal_prefix(name, estimator, k=None):
    """``predict(X[:k])`` equals ``predict(X)[:k]`` (no look-ahead)."""
    X, y = make_dynamic_data()
    est = clone(estimator).fit(X, y)
    full = est.predict(X)
    for kk in [k] if k is not None else [1, 37, len(X) // 2]:
        np.testing.assert_allclose(
            est.predict(X[:kk]),
            full[:kk],
            rtol=0,
            atol=1e-12,
            err_msg=f"{name}: predict(X[:{kk}]) differs from predict(X)[:{kk}]",
        )


def check_groups_reset(name, estimator):
    """Two sequences passed with ``groups`` are simulated independently."""
    X, y = make_dynamic_data()
    est = clone(estimator).fit(X, y)
    A, B = X[:250], X[250:]
    groups = np.r_[np.zeros(len(A), int), np.ones(len(B), int)]
    both = est.predict(X, groups=groups)
    apart = np.concatenate([est.predict(A), est.predict(B)])
    np.testing.assert_allclose(
        both, apart, rtol=0, atol=1e-12,
        err_msg=f"{name}: predict(A+B, groups) differs from predict(A), predict(B)",
    )
    # the labels themselves do not matter, only where they change
    labels = np.where(groups, "b", "a")
    np.testing.assert_array_equal(both, est.predict(X, groups=labels))
    # and without groups the second sequence does continue the first
    assert not np.allclose(est.predict(X)[250:260], both[250:260]), (
        f"{name}: groups has no effect at the sequence boundary"
    )
    # at fit time: two identical sequences passed apart give the model fitted
    # on one of them (every equation and criterion term counted twice), which
    # holds only if no equation or simulation reads across the boundary
    X2, y2 = np.vstack([X, X]), np.r_[y, y]
    g2 = np.repeat([0, 1], len(X))
    twice = clone(estimator).fit(X2, y2, groups=g2)
    np.testing.assert_allclose(
        twice.predict(X), est.predict(X), rtol=1e-7, atol=1e-9,
        err_msg=f"{name}: fit on A + A with groups differs from the fit on A",
    )


def check_bounded_output(name, estimator, n_steps=10**6, random_state=0):
    """Bounded input (1.5x the training range) keeps the output bounded."""
    X, y = make_dynamic_data(n_features=2, random_state=random_state)
    est = clone(estimator).fit(X, y)
    rng = np.random.default_rng(random_state)
    # a long step-like input, drawn in 1.5 x the training range
    levels = rng.uniform(-1.5, 1.5, size=(n_steps // 20 + 1, X.shape[1]))
    X_long = np.repeat(levels, 20, axis=0)[:n_steps]
    out = np.asarray(est.predict(X_long))
    assert out.shape[0] == n_steps
    assert np.all(np.isfinite(out)), f"{name}: non-finite output in free run"
    span = np.ptp(y)
    lo, hi = y.min() - 2 * span, y.max() + 2 * span
    assert lo <= out.min() and out.max() <= hi, (
        f"{name}: output left [{lo:.3g}, {hi:.3g}] for bounded input"
    )
    # stability, not just saturation: the last 10 % of the run behaves like
    # the first 10 % (same range of values for the same kind of input)
    head, tail = out[: n_steps // 10], out[-n_steps // 10 :]
    assert abs(np.std(tail) - np.std(head)) <= 0.5 * np.std(head) + 1e-12


def check_pickle_roundtrip(name, estimator):
    """A pickled model predicts exactly as the original."""
    X, y = make_dynamic_data()
    est = clone(estimator).fit(X, y)
    est2 = pickle.loads(pickle.dumps(est))
    np.testing.assert_array_equal(est.predict(X), est2.predict(X))
    groups = np.repeat([0, 1], len(X) // 2)
    np.testing.assert_array_equal(
        est.predict(X, groups=groups), est2.predict(X, groups=groups)
    )


_SHARED = (
    "n_select",
    "p",
    "validation_fraction",
    "criterion",
    "selection",
    "max_layers",
    "tol",
    "output_range",
    "admix_inputs",
)


def check_nd0_equals_static(name, estimator):
    """With ``n_d=0`` the network equals ``GMDHRegressor(neuron="tanh")``.

    Exact equivalence (predictions equal up to floating-point rounding) holds
    under three documented conditions, each removing a difference that is
    deliberate in one of the two estimators:

    * ``shuffle=False`` for the static model (its split is then the same
      contiguous tail as the dynamic model's for one sequence);
    * ``alpha=0`` for both: the ridge term is relative to the scale of each
      neuron's normal equations, and the input scaling differs (the static
      model standardises, the dynamic one maps the training range to
      [-1, 1]); plain least squares of a neuron that is linear in its inputs
      (inside ``atanh``) does not depend on that affine scaling;
    * a selection part whose rows repeat training rows: the static kinds
      clip each neuron input to its range on the fitting rows (a guard for
      polynomials off their support) and the dynamic ones do not (a residual
      generator must see a fault drive its inputs out of range); on such data
      no layer's input leaves that range, so the clipping is inactive;
    * ``output_map="none"`` for the dynamic model, when it has that
      parameter (the static model has no gain and offset after the output
      neuron's activation).

    Applies to estimators with an ``n_d`` parameter whose neuron kind is a
    filter (an ``n_d=0`` NARX neuron is a static polynomial, not ``tanh`` of
    a weighted sum); the static model gets the shared structural parameters
    of the dynamic one.
    """
    from gmdh_sklearn import GMDHRegressor

    params = estimator.get_params()
    if "n_d" not in params or str(params.get("neuron", "")).startswith("narx"):
        return
    X, y = make_dynamic_data()
    n = len(y)
    n_sel = min(max(round(params.get("validation_fraction", 0.3) * n), 1), n - 1)
    repeat = np.arange(n_sel) % (n - n_sel)
    X[n - n_sel :], y[n - n_sel :] = X[repeat], y[repeat]
    dyn = clone(estimator).set_params(n_d=0, alpha=0.0)
    if "output_map" in params:
        dyn.set_params(output_map="none")
    if params.get("input_lags"):  # the static network reads no delayed copies
        dyn.set_params(input_lags=0)
    dyn.fit(X, y)
    static_params = {k: params[k] for k in _SHARED if k in params}
    static = GMDHRegressor(
        neuron="tanh", shuffle=False, alpha=0.0, **static_params
    ).fit(X, y)
    np.testing.assert_allclose(
        dyn.predict(X), static.predict(X), rtol=1e-6, atol=1e-7,
        err_msg=f"{name}(n_d=0) differs from the static tanh GMDH network",
    )
    assert dyn.n_layers_ == static.n_layers_


def yield_dynamic_checks(estimator):
    """Yield ``(estimator, check)`` pairs; call ``check(name, estimator)``."""
    for check in (
        check_causal_prefix,
        check_groups_reset,
        check_bounded_output,
        check_pickle_roundtrip,
        check_nd0_equals_static,
    ):
        yield estimator, check


def check_dynamic_estimator(estimator):
    """Run every dynamic-estimator check on ``estimator`` (raises on failure)."""
    name = type(estimator).__name__
    for est, check in yield_dynamic_checks(estimator):
        check(name, est)

