"""capture.blob_geometry.edge_pixels: a blob's pixels on a window's outline, against the definition
over all of the blob's pixels; and is_blob_end on a blob that runs out of the window."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from trajsig.capture.blob_geometry import edge_pixels, is_blob_end
from trajsig.capture.hand_region import PalmCandidate


@settings(max_examples=300, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 12), st.integers(1, 12)), elements=st.integers(0, 1)),
       st.tuples(st.integers(0, 6), st.integers(0, 6)),
       st.tuples(st.integers(0, 8), st.integers(0, 8), st.integers(1, 20), st.integers(1, 20)))
def test_edge_pixels_are_the_blob_pixels_on_the_outline(mask: np.ndarray, origin: tuple[int, int],
                                                        rect: tuple[int, int, int, int]) -> None:
    x, y, w, h = rect
    ys, xs = np.nonzero(mask)
    xs, ys = xs + origin[0], ys + origin[1]
    on = (xs == x) | (xs == x + w - 1) | (ys == y) | (ys == y + h - 1)
    got_x, got_y = edge_pixels(mask, origin, rect)
    assert set(zip(got_x.tolist(), got_y.tolist(), strict=True)) == set(zip(xs[on].tolist(), ys[on].tolist(),
                                                                             strict=True))


def test_a_blob_leaving_the_window_beyond_the_palm_is_not_its_end() -> None:
    blob = np.zeros((20, 40), np.uint8)
    blob[5:15, :] = 1                        # a band across the window (x 10..49, y 10..29)
    cd = PalmCandidate(centre=np.array([20.0, 20.0]), radius=5.0, area=100.0, arm=True, box=(15, 15, 10, 10),
                       blob=blob, hand=blob, blob_origin=(10, 10), entry=None)
    rect = (10, 10, 40, 20)
    assert not is_blob_end(cd, rect, np.array([10.0, 20.0]))    # runs on out of the far side
    blob[:, 30:] = 0                                             # cut before the far side
    assert is_blob_end(cd, rect, np.array([10.0, 20.0]))
