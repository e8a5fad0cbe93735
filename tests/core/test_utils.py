"""Tests of gmdh_sklearn.utils (excitation signals)."""

import numpy as np
import pytest

from gmdh_sklearn.utils import aprbs


def test_aprbs_levels_and_holds():
    u = aprbs(5000, random_state=0, low=-2.0, high=3.0, hold=(4, 9))
    assert u.shape == (5000,)
    assert u.min() >= -2.0 and u.max() < 3.0
    change = np.flatnonzero(np.diff(u) != 0) + 1
    runs = np.diff(np.r_[0, change, len(u)])
    assert runs[:-1].min() >= 4 and runs.max() <= 8  # the last run may be cut
    assert len(np.unique(u)) == len(runs)


def test_aprbs_seed_and_generator_stream():
    assert np.array_equal(aprbs(300, 1), aprbs(300, 1))
    rng = np.random.default_rng(1)
    a, b = aprbs(300, rng), aprbs(300, rng)
    assert np.array_equal(a, aprbs(300, 1)) and not np.array_equal(a, b)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"n_samples": -1}, "n_samples"), ({"n_samples": 5, "hold": (3, 3)}, "hold")],
)
def test_aprbs_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        aprbs(**kwargs)
