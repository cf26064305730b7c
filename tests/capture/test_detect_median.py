"""capture.detect.median_of_frames equals numpy's per-pixel median for any frame count (the 3- and
5-frame selection networks, the 16- and 32-value sorting networks for 6..32 frames, odd and even
counts, numpy otherwise)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.capture.detect import median_of_frames


@settings(max_examples=60, deadline=None)
@given(k=st.integers(1, 34), seed=st.integers(0, 2**31 - 1), grey=st.booleans())
def test_equals_numpy_median(k: int, seed: int, grey: bool) -> None:
    rng = np.random.default_rng(seed)
    shape = (9, 11) if grey else (9, 11, 3)
    frames = [rng.integers(0, 256, shape, dtype=np.uint8) for _ in range(k)]
    out = median_of_frames(frames)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, np.median(np.stack(frames), axis=0).astype(np.float32))
