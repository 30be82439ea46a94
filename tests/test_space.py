"""The one minimum-image rule (jamming.packings.space): range, agreement with rounding
to the nearest integer away from ties, dtypes, and the compiled scalar helpers."""

import numpy as np
import pytest
from numba import njit

from jamming.packings.space import (
    image_count,
    minimum_image,
    minimum_image_component,
    nearest_image,
)


@njit
def _wrap_all(values, box_length):
    inverse_box = 1.0 / box_length
    out = np.empty_like(values)
    counts = np.empty_like(values)
    for q in range(values.shape[0]):
        out[q] = minimum_image_component(values[q], box_length, inverse_box)
        counts[q] = image_count(values[q], inverse_box)
    return out, counts


@pytest.mark.parametrize("box_length", [1.0, 3.7, 13.30886868980215])
def test_minimum_image_range_and_rounding(box_length):
    rng = np.random.default_rng(0)
    t = rng.uniform(-3.2 * box_length, 3.2 * box_length, size=(2000, 3))
    wrapped = minimum_image(t, box_length)
    assert wrapped.shape == t.shape and wrapped.dtype == np.float64
    assert np.all(wrapped >= -0.5 * box_length) and np.all(wrapped < 0.5 * box_length)
    # an integer number of boxes away from the input, the nearest one
    boxes = (t - wrapped) / box_length
    np.testing.assert_allclose(boxes, np.round(boxes), atol=1e-9)
    np.testing.assert_array_equal(nearest_image(t, box_length), np.round(t / box_length))
    # the wrap is exact: the same as subtracting the nearest multiple of L
    np.testing.assert_array_equal(wrapped, t - box_length * np.round(t / box_length))


def test_ties_go_up_and_the_range_is_half_open():
    t = np.array([-1.5, -0.5, 0.5, 1.5, 2.5])
    np.testing.assert_array_equal(minimum_image(t, 1.0), [-0.5, -0.5, -0.5, -0.5, -0.5])


def test_longdouble_stays_longdouble():
    t = np.array([0.7, -1.3], dtype=np.longdouble)
    wrapped = minimum_image(t, np.longdouble(1.0))
    assert wrapped.dtype == np.longdouble
    np.testing.assert_array_equal(
        wrapped, np.array([0.7, -1.3], dtype=np.longdouble) - np.array([1, -1])
    )


def test_compiled_helpers_agree_with_numpy_bitwise():
    rng = np.random.default_rng(1)
    box_length = 4.37
    t = rng.uniform(-2 * box_length, 2 * box_length, size=5000)
    wrapped, counts = _wrap_all(t, box_length)
    np.testing.assert_array_equal(wrapped, minimum_image(t, box_length))
    np.testing.assert_array_equal(counts, nearest_image(t, box_length))


def test_numba_helpers_are_inlined():
    # inlined at Numba IR level: a called helper made the d = 5 Verlet build 1.5x slower
    assert minimum_image_component.targetoptions["inline"] == "always"
    assert image_count.targetoptions["inline"] == "always"
