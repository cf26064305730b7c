"""capture.detect.channel_max equals numpy's maximum over the channel axis bit for bit (float32 and
uint8 images, contiguous or strided views), as the colour tracker's differences rely on."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.capture.detect import channel_max


@settings(max_examples=60, deadline=None)
@given(h=st.integers(1, 40), w=st.integers(1, 40), seed=st.integers(0, 2**31 - 1), strided=st.booleans(),
       f32=st.booleans())
def test_equals_numpy_max_over_channels(h: int, w: int, seed: int, strided: bool, f32: bool) -> None:
    rng = np.random.default_rng(seed)
    img = (np.abs(rng.normal(0, 60, (2 * h, 3 * w, 3))).astype(np.float32) if f32
           else rng.integers(0, 256, (2 * h, 3 * w, 3), dtype=np.uint8))
    if strided:
        img = img[::2, 1::3]
    out = channel_max(img)
    assert out.dtype == img.dtype and out.shape == img.shape[:2]
    np.testing.assert_array_equal(out, img.max(axis=2))
