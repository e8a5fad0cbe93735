"""The detector's numerics are pinned: outputs of fixed configurations equal
those saved before the detector was split into parts (1e-12)."""

import numpy as np
import pytest
from _detector_reference import CONFIGS, REFERENCE, outputs


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_outputs_equal_the_pinned_reference(name):
    ref = np.load(REFERENCE)
    got = outputs(name)
    for key, value in got.items():
        expected = ref[f"{name}__{key}"]
        np.testing.assert_allclose(
            value, expected, rtol=1e-12, atol=1e-12, err_msg=f"{name}: {key}"
        )
