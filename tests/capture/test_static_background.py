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
    assert np.allclose(model.grey, grey_f32(img))
    new = model.grey + 10.0
    where = np.zeros((60, 80), bool)
    where[18:22, 28:32] = True
    model.update(new, (0, 0, 80, 60), where, 1.0, 0.5)
    assert model.known[18:22, 28:32].all() and not model.known[23:32, 33:42].any()
    assert np.allclose(model.grey[18:22, 28:32], grey_f32(img)[18:22, 28:32] + 5.0)   # half-way
    assert np.allclose(model.grey[~where], grey_f32(img)[~where])
