"""Static neuron kinds: linear, linear_cov, quadratic and tanh.

Every static kind is linear in its parameters: a neuron of ``q`` inputs
``u_1..u_q`` computes ``g(d(u) @ theta)`` where ``d(u)`` is a short vector of
monomials (the *design row*) and ``g`` is the identity, or ``tanh`` for the
tanh kind (fitted in the inverse-activation space, seed eq. 15).

Kernels are batched over candidates: for a chunk of ``c`` candidates the
design is one ``(c, n, k)`` stack, the weighted normal equations are one
batched ``matmul`` and one batched ``np.linalg.solve``. A ridge term
``lambda = alpha * trace(G) / k`` (relative to the Gram's scale) keeps
collinear or constant inputs solvable, so no ``LinAlgError`` is ever raised.

Design rows (``q = 2`` shown; the kinds generalise to any ``q``)
-----------------------------------------------------------------
linear      ``1, u1, u2``                              (q + 1 parameters)
linear_cov  ``1, u1, u2, u1*u2``                       (1 + q + q(q-1)/2)
quadratic   ``1, u1, u2, u1^2, u2^2, u1*u2``           (Ivakhnenko's polynomial)
tanh        ``tanh(theta0 + theta1*u1 + theta2*u2)``, fitted on ``atanh(y)``
"""

from itertools import combinations

import numpy as np

from ._neurons import NeuronKind

# atanh of values this close to +-1 would dominate the fit; targets of a tanh
# neuron are clipped to this range before the inverse activation.
_TANH_CLIP = 1.0 - 1e-6


def _ridge_solve(G, b, alpha):
    """Solve the stacked systems ``(G + lambda I) theta = b``.

    ``lambda = alpha * trace(G) / k + tiny`` per candidate, so an all-zero
    Gram (all weights zero on a constant column) still yields ``theta = 0``.
    """
    k = G.shape[-1]
    lam = alpha * np.trace(G, axis1=1, axis2=2) / k + np.finfo(float).tiny
    G = G + lam[:, None, None] * np.eye(k)
    return np.linalg.solve(G, b[..., None])[..., 0]


class _LinearInParams(NeuronKind):
    """Shared machinery of the static kinds (subclasses define the design)."""

    supports_press = True
    _terms_cache = None

    def _terms(self, q):
        """List of monomials, each a tuple of input indices (() = bias)."""
        raise NotImplementedError

    def n_params(self, q):
        return len(self._terms(q))

    def _design(self, Z, combos):
        """Stack of design matrices, shape ``(c, n, k)``."""
        U = np.ascontiguousarray(np.moveaxis(Z[:, combos], 0, 1))  # (c, n, q)
        terms = self._terms(combos.shape[1])
        D = np.empty((*U.shape[:2], len(terms)))
        for t, term in enumerate(terms):
            if not term:
                D[:, :, t] = 1.0
            elif len(term) == 1:
                D[:, :, t] = U[:, :, term[0]]
            else:
                np.multiply(U[:, :, term[0]], U[:, :, term[1]], out=D[:, :, t])
        return D

    # The working target and the link: identity except for tanh.
    def _target(self, y):
        return y

    def _link(self, eta):
        return eta

    def _solve(self, D, t, weight, alpha):
        Dw = D * weight[None, :, None]
        G = np.matmul(Dw.transpose(0, 2, 1), D)
        b = np.matmul(Dw.transpose(0, 2, 1), t)  # (c, k)
        return _ridge_solve(G, b, alpha), G

    def fit(self, Z, y, combos, weight, segments, alpha):
        D = self._design(Z, combos)
        params, _ = self._solve(D, self._target(y), weight, alpha)
        return params

    def evaluate(self, Z, combos, params, segments):
        D = self._design(Z, combos)
        return self._link(np.matmul(D, params[:, :, None])[:, :, 0]).T

    def fit_score(self, Z, y, combos, weight, score_weights, segments, alpha):
        # One design build serves both the fit and the score.
        D = self._design(Z, combos)
        params, _ = self._solve(D, self._target(y), weight, alpha)
        out = self._link(np.matmul(D, params[:, :, None])[:, :, 0])
        r2 = np.square(out - y[None, :])
        return params, (r2 @ score_weights).T

    def loo_residuals(self, Z, y, combos, weight, segments, alpha):
        # e_loo_i = e_i / (1 - h_ii), h_ii = w_i d_i^T (G + lambda I)^{-1} d_i:
        # exact for weighted ridge least squares with a fixed lambda.
        D = self._design(Z, combos)
        t = self._target(y)
        params, G = self._solve(D, t, weight, alpha)
        k = G.shape[-1]
        lam = alpha * np.trace(G, axis1=1, axis2=2) / k + np.finfo(float).tiny
        G = G + lam[:, None, None] * np.eye(k)
        X = np.linalg.solve(G, D.transpose(0, 2, 1))  # (c, k, n)
        h = weight[None, :] * np.einsum("cnk,ckn->cn", D, X)
        e = t[None, :] - np.matmul(D, params[:, :, None])[:, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            loo = e / (1.0 - h)
        return loo.T

    def describe(self, params, q):
        names = [f"u{i + 1}" for i in range(q)]
        parts = []
        for coef, term in zip(params, self._terms(q), strict=True):
            mono = "*".join(names[i] for i in term) if term else ""
            mono = mono.replace(f"{names[0]}*{names[0]}", f"{names[0]}^2")
            for nm in names[1:]:
                mono = mono.replace(f"{nm}*{nm}", f"{nm}^2")
            parts.append(f"{coef:+.4g}" + (f"*{mono}" if mono else ""))
        eq = " ".join(parts)
        if self.name == "tanh":
            eq = f"tanh({eq})"
        return {
            "n_params": self.n_params(q),
            "equation": eq,
            "coefficients": tuple(float(c) for c in params),
        }

    def __repr__(self):
        return f"{type(self).__name__}()"

    def __eq__(self, other):
        return type(self) is type(other)

    def __hash__(self):
        return hash(type(self))


class LinearNeuron(_LinearInParams):
    """``y = a0 + sum_i a_i u_i``."""

    name = "linear"

    def _terms(self, q):
        return [(), *((i,) for i in range(q))]


class LinearCovNeuron(_LinearInParams):
    """``y = a0 + sum_i a_i u_i + sum_{i<j} a_ij u_i u_j`` (linear + covariance)."""

    name = "linear_cov"

    def _terms(self, q):
        return [(), *((i,) for i in range(q)), *combinations(range(q), 2)]


class QuadraticNeuron(_LinearInParams):
    """Ivakhnenko's polynomial: bias, linear, squares and cross products."""

    name = "quadratic"

    def _terms(self, q):
        return [
            (),
            *((i,) for i in range(q)),
            *((i, i) for i in range(q)),
            *combinations(range(q), 2),
        ]


class TanhNeuron(_LinearInParams):
    """``y = tanh(a0 + sum_i a_i u_i)``, least squares on ``atanh(y)``.

    The target must lie inside ``(-1, 1)`` (the estimator scales it to
    ``output_range``). Leave-one-out residuals in the activation space are
    not those of the output, so ``press`` is not offered.
    """

    name = "tanh"
    supports_press = False

    def _terms(self, q):
        return [(), *((i,) for i in range(q))]

    def _target(self, y):
        return np.arctanh(np.clip(y, -_TANH_CLIP, _TANH_CLIP))

    def _link(self, eta):
        return np.tanh(eta)

    def loo_residuals(self, Z, y, combos, weight, segments, alpha):
        return NeuronKind.loo_residuals(self, Z, y, combos, weight, segments, alpha)


#: Static kinds by name (the ``neuron`` parameter of GMDHRegressor).
STATIC_KINDS = {
    "linear": LinearNeuron,
    "linear_cov": LinearCovNeuron,
    "quadratic": QuadraticNeuron,
    "tanh": TanhNeuron,
}
