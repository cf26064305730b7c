"""The background model's per-pixel operations in OpenCV (capture.foreground: above, below,
difference, the frames-unchanged counter, the gain) against their numpy definitions, bit for bit."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from trajsig.capture.foreground import BackgroundModel, above, below

_IMG = arrays(np.uint8, st.tuples(st.integers(1, 9), st.integers(1, 11)))
_LEVEL = st.floats(-3.0, 260.0, allow_nan=False) | st.integers(-2, 257).map(float)


@settings(max_examples=200, deadline=None)
@given(_IMG, _LEVEL)
def test_above_and_below_are_the_numpy_comparisons(img: np.ndarray, level: float) -> None:
    np.testing.assert_array_equal(above(img, level), (img > level).astype(np.uint8))
    np.testing.assert_array_equal(below(img, level), (img < level).astype(np.uint8))
    np.testing.assert_array_equal(below(img, level, 255), 255 * (img < level).astype(np.uint8))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_difference_is_the_channel_max_of_unsaturated_differences(seed: int, colour: bool) -> None:
    rng = np.random.default_rng(seed)
    shape = (7, 9, 3) if colour else (7, 9)
    # values near saturation on purpose: 250 is the edge of "says nothing"
    bg = rng.choice([0, 3, 120, 249, 250, 255], size=shape).astype(np.uint8)
    frame = rng.choice([0, 5, 119, 248, 249, 250, 251], size=shape).astype(np.uint8)
    model = BackgroundModel([bg])
    d = np.abs(frame.astype(int) - bg.astype(int))
    d[np.maximum(frame, bg) >= 250] = 0
    want = d.max(axis=2) if colour else d
    np.testing.assert_array_equal(model.difference(frame), want.astype(np.uint8))


def test_unchanged_counter_and_gain_follow_their_definitions() -> None:
    rng = np.random.default_rng(4)
    bg = rng.integers(20, 230, (30, 40, 3)).astype(np.uint8)
    model = BackgroundModel([bg])
    still = np.zeros((30, 40), np.int64)
    prev = None
    for k in range(300):
        # mostly static with noise, a patch that changes every other frame
        f = np.clip(bg.astype(int) + rng.integers(-2, 3, bg.shape) + (40 if k % 2 else 0) * _patch(), 0, 255)
        f = f.astype(np.uint8)
        b = model.bg[::6, ::6].reshape(-1, 3)
        fs = f[::6, ::6].astype(np.float32).reshape(-1, 3)
        ok = b > 12
        want_gain = np.array([np.median(fs[ok[:, c], c] / b[ok[:, c], c]) for c in range(3)], np.float32)
        _, gain = model.foreground(f)
        np.testing.assert_array_equal(gain, want_gain)
        cor = model.corrected(f, gain)
        if prev is not None:
            moved = np.abs(cor.astype(int) - prev.astype(int)).max(axis=2)
            still = np.where(moved < model.still_level, np.minimum(still, 254) + 1, 0)
        prev = cor
        np.testing.assert_array_equal(model._still, still)
    assert still.max() == 255 and still.min() == 0      # saturated and reset both exercised


def _patch() -> np.ndarray:
    m = np.zeros((30, 40, 1), int)
    m[5:12, 8:20] = 1
    return m
