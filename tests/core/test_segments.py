import numpy as np
import pytest
from numpy.testing import assert_array_equal

from gmdh_sklearn._segments import (
    bounds_to_ids,
    check_groups,
    ids_to_bounds,
    segment_bounds,
    segment_pairs,
)


def test_bounds_ids_pairs_round_trip():
    groups = np.array(list("aabbba"))
    bounds = segment_bounds(groups, 6)
    assert_array_equal(bounds, [0, 2, 5, 6])
    assert_array_equal(bounds_to_ids(bounds), [0, 0, 1, 1, 1, 2])
    assert_array_equal(ids_to_bounds(bounds_to_ids(bounds)), bounds)
    assert segment_pairs(bounds) == [(0, 2), (2, 5), (5, 6)]
    assert_array_equal(segment_bounds(None, 4), [0, 4])
    assert_array_equal(segment_bounds(None, 0), [0, 0])


@pytest.mark.parametrize(
    "groups",
    [
        np.r_[np.zeros(3), np.full(3, np.nan)],
        np.array(["a", None, "a", "a", "b", "b"], dtype=object),
        np.r_[np.zeros(5), np.inf],
    ],
)
def test_missing_labels_raise(groups):
    with pytest.raises(ValueError, match="missing"):
        check_groups(groups, 6)


def test_unhashable_and_wrong_length_raise():
    bad = np.empty(2, dtype=object)
    bad[0], bad[1] = [1], [2]
    with pytest.raises(ValueError, match="unhashable"):
        check_groups(bad, 2)
    with pytest.raises(ValueError, match="one label per row"):
        check_groups(np.zeros(3), 4)


def test_check_groups_copies_and_accepts_column():
    g = np.zeros((4, 1))
    out = check_groups(g, 4)
    assert out.shape == (4,)
    out[0] = 5
    assert g[0, 0] == 0
