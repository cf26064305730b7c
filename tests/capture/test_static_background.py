"""capture.static_background: the colour tracker's per-pixel grey background, known mask, gain."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.capture.static_background import StaticBackground, grey_f32


def _scene(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(40, 200, (60, 80)).astype(np.float32)


def test_difference_cancels_a_global_gain_and_shows_the_object() -> None:
    bg = _scene()
    frame = 1.2 * bg                              # auto exposure: 20 % brighter
    frame[20:30, 30:40] = 250.0                   # an object
    model = StaticBackground(bg, np.ones(bg.shape, bool))
    gain, d, known = model.difference(frame, (0, 0, 80, 60))
    assert gain == pytest.approx(1.2, rel=1e-3)
    assert known.all() and d.shape == (60, 80)
    outside = np.ones(bg.shape, bool)
    outside[20:30, 30:40] = False
    assert d[outside].max() < 1e-3 and d[20:30, 30:40].min() > 5.0


def test_from_frame_leaves_the_hand_box_unknown_and_update_learns_it() -> None:
    img = np.repeat(_scene(1).astype(np.uint8)[..., None], 3, axis=2)
    model = StaticBackground.from_frame(img, (30, 20, 8, 8))       # pad 8 // 4 + 2 = 4 px
    assert not model.known[16:32, 26:42].any() and model.known[:15].all() and model.known[:, 43:].all()
    assert np.allclose(model.level, grey_f32(img))
    new = model.level + 10.0
    where = np.zeros((60, 80), bool)
    where[18:22, 28:32] = True
    model.update(new, (0, 0, 80, 60), where, 1.0, 0.5)
    assert model.known[18:22, 28:32].all() and not model.known[23:32, 33:42].any()
    assert np.allclose(model.level[18:22, 28:32], grey_f32(img)[18:22, 28:32] + 5.0)   # half-way
    assert np.allclose(model.level[~where], grey_f32(img)[~where])


def test_colour_background_tells_a_shaded_object_of_its_grey_apart_and_cancels_white_balance() -> None:
    """A shaded skin-coloured ramp over a pink static rectangle: the ramp runs through the
    rectangle's grey level, so a grey background difference is under 8 levels on a band across it
    (the split took that band out of the palm); the colour difference stays far above 8 there. A
    white-balance change (a gain per channel) is cancelled."""
    rect = np.zeros((40, 60, 3), np.uint8)
    rect[:] = (105, 114, 154)                       # BGR, grey 125 (the distractor scene's rectangle)
    shade = np.linspace(1.25, 0.5, 60)[None, :, None]
    skin = np.clip(np.array([88.0, 117.0, 181.0]) * shade, 0, 255) * np.ones((40, 1, 1))
    frame = rect.astype(np.float32).copy()
    frame[14:26] = skin[14:26]
    wb = np.array([1.1, 1.0, 0.9], np.float32)      # white balance drifts between the two
    known = np.ones((40, 60), bool)
    grey_model = StaticBackground(grey_f32(rect), known)
    colour_model = StaticBackground(rect.astype(np.float32), known)
    assert colour_model.colour and not grey_model.colour
    _, d_grey, _ = grey_model.difference(grey_f32(frame.astype(np.uint8)), (0, 0, 60, 40))
    assert (d_grey[14:26] < 8).any()                # a band of the ramp has the rectangle's grey
    gain, d_col, _ = colour_model.difference(frame * wb, (0, 0, 60, 40))
    assert np.allclose(gain, wb, rtol=1e-3)         # the rectangle is 70 % of the crop
    assert d_col[14:26].min() > 12 and d_col[:14].max() < 1e-3
    colour_model.update(frame * wb, (0, 0, 60, 40), np.ones((40, 60), bool), gain, 1.0)
    assert np.allclose(colour_model.level, frame, atol=1e-3)     # learnt without the white balance


def test_gain_needs_sampled_known_pixels_and_update_ignores_a_bad_gain() -> None:
    """Known pixels that all miss the every-third-row-and-column sample (a 30 x 30 crop known on
    rows 1, 2, 4, 5, ...): the gain is 1, not the NaN median of nothing, and the background stays
    finite; an update with a non-finite gain changes nothing."""
    bg = _scene(2)[:30, :30]
    known = np.ones((30, 30), bool)
    known[::3, :] = False                                     # every sampled row unknown
    model = StaticBackground(bg, known)
    gain, d, _ = model.difference(1.1 * bg, (0, 0, 30, 30))
    assert gain == 1.0 and np.all(np.isfinite(d))
    model.update(1.1 * bg, (0, 0, 30, 30), np.ones((30, 30), bool), gain, 0.5)
    assert np.all(np.isfinite(model.level))
    before = model.level.copy()
    model.update(bg, (0, 0, 30, 30), np.ones((30, 30), bool), float("nan"), 0.5)
    assert np.array_equal(model.level, before)
