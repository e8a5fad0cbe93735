"""The NARX fit template's option choice (``_pick_option``)."""

import numpy as np

from gmdh_sklearn._neurons.narx import (
    _degree_penalty,
    _pick_option,
)


def test_pick_option_probes_best_first_and_skips_trapped():
    err = np.array([3.0, 1.0, np.nan, 2.0])
    probed = []

    def probe(j):
        probed.append(int(j))
        return j != 1  # option 1 (the best) is trapped

    assert _pick_option(err, np.ones(4), probe) == (3, False)
    assert probed == [1, 3]  # lazily, best first; 0 never probed


def test_pick_option_all_trapped_returns_best_trapped():
    err = np.array([3.0, 1.0, np.inf])
    assert _pick_option(err, np.ones(3), lambda j: False) == (1, True)


def test_degree_penalty_lower_degree_needs_margin():
    penalty = _degree_penalty([0, 0, 1, 1], 2)
    assert penalty[2] == penalty[3] == 1.0 and penalty[0] > 1.0
    # degree-major options: a lower degree 1 % better still loses
    err = np.array([0.99, 5.0, 1.0, 5.0])
    assert _pick_option(err, penalty, lambda j: True) == (2, False)
