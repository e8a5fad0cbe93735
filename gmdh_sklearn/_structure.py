"""The dynamic structure chosen by the data: the order ``n_d="auto"``.

GMDH chooses a network's structure by the external criterion; the order
of the dynamic neurons (how many past inputs and outputs each one reads)
is chosen the same way here. For every order of :data:`AUTO_ORDERS`, in
increasing order, the first layer is grown (the engine screens its
candidates as in any layer) and scored by its best neuron's criterion on
the *simulated* output over the selection part; the search stops when
:data:`AUTO_PATIENCE` orders in a row do not lower the best criterion (the
GMDH stopping rule, applied to the order), and the order of the lowest
criterion is kept. An order with no admissible neuron (each one unstable
or trapped at an output bound) is not counted against the patience: it
says nothing about the next order's criterion. The estimator then grows
its network with the kept order. Orders whose neuron would have more than
:data:`AUTO_MAX_PARAMS` parameters are not tried.
"""

import numpy as np

#: Orders tried by ``n_d="auto"``, in this order.
AUTO_ORDERS = (1, 2, 3, 4, 5, 6, 8, 10)
#: Consecutive orders without a lower criterion that end the search.
AUTO_PATIENCE = 2
#: Orders whose neuron would hold more parameters are not tried (the cost
#: of one fit grows with their square: seconds, not minutes); a cubic
#: single-input neuron of order 10 holds 2024.
AUTO_MAX_PARAMS = 2500


def auto_orders(n_params, orders=AUTO_ORDERS, max_params=None):
    """The orders of ``orders`` whose neuron has at most ``max_params``
    (``None``: :data:`AUTO_MAX_PARAMS`) parameters (``n_params(n_d)``), the
    first one always."""
    max_params = AUTO_MAX_PARAMS if max_params is None else max_params
    return tuple(o for i, o in enumerate(orders) if not i or n_params(o) <= max_params)


def choose_order(layer_criterion, orders=AUTO_ORDERS, patience=AUTO_PATIENCE):
    """The order of lowest layer-1 criterion, and every order's criterion.

    Parameters
    ----------
    layer_criterion : callable
        ``layer_criterion(n_d)``: the best layer-1 criterion of a network of
        order ``n_d``; a ``ValueError`` (no admissible neuron, too few
        samples) counts as an infinite criterion, and is raised when no
        order gives a finite one.
    orders : sequence of int
        Orders tried, increasing.
    patience : int
        Consecutive orders without improvement that end the search (orders
        without an admissible network do not count).

    Returns
    -------
    n_d : int
    tried : dict
        ``{order: criterion}`` of every order tried.
    """
    tried, error = {}, None
    best, best_order, misses = np.inf, None, 0
    for n_d in orders:
        try:
            crit = float(layer_criterion(n_d))
        except ValueError as exc:  # no admissible neuron, or too few samples
            error = error or exc
            tried[n_d] = np.inf
            continue
        tried[n_d] = crit
        if not np.isfinite(crit):
            continue
        if crit < best:
            best, best_order, misses = crit, n_d, 0
        else:
            misses += 1
            if misses >= patience:
                break
    if best_order is None:  # nothing admissible at any order: say why
        raise error if error is not None else ValueError(
            f"no order of {tuple(tried)} gives an admissible network"
        )
    return best_order, tried


def search_order(kind_of, layer_criterion, n_inputs):
    """The neuron kind of the order :func:`choose_order` keeps, and every
    tried order's criterion.

    ``kind_of(n_d)`` builds the kind of order ``n_d``;
    ``layer_criterion(kind)`` is the best layer-1 criterion of a network of
    that kind; ``n_inputs`` (inputs per neuron) sizes the neuron for the
    :data:`AUTO_MAX_PARAMS` cap of :func:`auto_orders`.
    """
    orders = auto_orders(lambda o: kind_of(o).n_params(n_inputs))
    n_d, tried = choose_order(lambda o: layer_criterion(kind_of(o)), orders)
    return kind_of(n_d), tried

#: The trap probe's window is at least this many steps (the fixed window it
#: had before it scaled with the data).
MIN_PROBE_WINDOW = 120
#: Fraction of its initial distance a mode decays to within the window.
_PROBE_DECAY = 0.01


def probe_window(X, Y, segments, weight):
    """Steps for the data's slowest mode to decay to 1 %: the trap probe's
    window (:class:`~gmdh_sklearn._dynamic_neurons.NARXKind`).

    The settling of a linear ARX model of second order (each output on its
    two past values and every input at lags 0 to 2, least squares on the
    rows of positive ``weight``), from the modulus of its slowest pole; at
    least :data:`MIN_PROBE_WINDOW`, at most half the longest sequence (a
    pole on or outside the unit circle, an integrator: that half). A fixed
    window rejected every candidate of a plant slower than it.
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float).reshape(X.shape[0], -1)
    seg = np.asarray(segments, dtype=np.intp)
    n = X.shape[0]
    cap = max(MIN_PROBE_WINDOW, int(np.diff(seg).max(initial=0)) // 2)
    starts = np.repeat(seg[:-1], np.diff(seg))
    k = np.arange(n)
    rows = k[(k - starts >= 2) & (np.asarray(weight) > 0)]
    if rows.size < 10 * (3 * X.shape[1] + 3):
        return MIN_PROBE_WINDOW
    window = MIN_PROBE_WINDOW
    for y in Y.T:
        R = np.column_stack(
            [y[rows - 1], y[rows - 2]]
            + [X[rows - j] for j in range(3)]
            + [np.ones(rows.size)]
        )
        theta, *_ = np.linalg.lstsq(R, y[rows], rcond=None)
        if not np.all(np.isfinite(theta)):
            continue
        rho = float(np.max(np.abs(np.roots([1.0, -theta[0], -theta[1]]))))
        steps = cap if rho >= 1.0 else np.log(_PROBE_DECAY) / np.log(max(rho, 1e-12))
        window = max(window, int(min(np.ceil(steps), cap)))
    return window
