"""finite_array: every non-finite entry is found, at any size and position (small arrays take a Python path)."""
import numpy as np
import pytest

from brm_ros.core.validation import finite_array


@pytest.mark.parametrize("size", [1, 2, 3, 9, 15, 16, 17, 40])
def test_every_non_finite_entry_is_rejected_by_name(size):
    for bad in (np.nan, np.inf, -np.inf):
        for position in range(size):
            value = np.full(size, 1.7e308)             # finite extremes: their sum overflows, they pass
            value[position] = bad
            with pytest.raises(ValueError, match="pose: contains NaN or infinite"):
                finite_array("pose", value)
            with pytest.raises(ValueError, match="pose: contains NaN or infinite"):
                finite_array("pose", value.reshape(-1, 1)[::-1])     # not contiguous, 2-D
    good = np.full(size, 1.7e308)
    assert finite_array("pose", good) is good
    assert finite_array("pose", good.tolist()).dtype == np.float64


def test_shape_and_type_errors_name_the_argument():
    with pytest.raises(ValueError, match=r"control: expected shape \(\.\.\., 3\), got \(2,\)"):
        finite_array("control", [1.0, 2.0], trailing_shape=(3,))
    with pytest.raises(ValueError, match="control: not a numeric array"):
        finite_array("control", ["a", 1.0, 2.0])
    assert finite_array("control", np.zeros((0, 3)), trailing_shape=(3,)).shape == (0, 3)
