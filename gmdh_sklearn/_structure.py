"""The dynamic structure chosen by the data: the order ``n_d="auto"``.

GMDH chooses a network's structure by the external criterion; the order
of the dynamic neurons (how many past inputs and outputs each one reads)
is chosen the same way here. For every order of :data:`AUTO_ORDERS`, in
increasing order, the first layer is grown (the engine screens its
candidates as in any layer) and scored by its best neuron's criterion on
the *simulated* output over the selection part; the search stops when
:data:`AUTO_PATIENCE` orders in a row do not lower the best criterion (the
GMDH stopping rule, applied to the order), and the order of the lowest
criterion is kept. The estimator then grows its network with that order.
Orders whose neuron would have more than :data:`AUTO_MAX_PARAMS`
parameters are not tried.
"""

import numpy as np

#: Orders tried by ``n_d="auto"``, in this order.
AUTO_ORDERS = (1, 2, 3, 4, 5, 6, 8, 10)
#: Consecutive orders without a lower criterion that end the search.
AUTO_PATIENCE = 2
#: Orders whose neuron would hold more parameters are not tried (the cost
#: of one fit grows with their square: seconds, not minutes).
AUTO_MAX_PARAMS = 1500


def auto_orders(n_params, orders=AUTO_ORDERS, max_params=AUTO_MAX_PARAMS):
    """The orders of ``orders`` whose neuron has at most ``max_params``
    parameters (``n_params(n_d)``), the first one always."""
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
        Consecutive orders without improvement that end the search.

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
            crit = np.inf
        tried[n_d] = crit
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
