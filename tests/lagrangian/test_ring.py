"""The ring's neighbours are ``np.roll``'s, bit for bit, on every shape a membrane uses."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lagrangian.ring import following, preceding

shapes = st.one_of(st.tuples(st.integers(1, 40)), st.tuples(st.integers(1, 40), st.just(2)))
values = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(arrays(np.float64, shapes, elements=values))
def test_the_neighbours_are_np_roll_s_along_the_first_axis(a):
    # Both only move data, so the comparison is of bits (NaN included), with no tolerance.
    assert np.array_equal(following(a), np.roll(a, -1, axis=0), equal_nan=True)
    assert np.array_equal(preceding(a), np.roll(a, 1, axis=0), equal_nan=True)
    assert following(a).dtype == a.dtype and preceding(a).shape == a.shape


def test_an_integer_ring_s_neighbours_close_the_loop():
    ring = np.arange(5)
    assert following(ring).tolist() == [1, 2, 3, 4, 0]
    assert preceding(ring).tolist() == [4, 0, 1, 2, 3]
