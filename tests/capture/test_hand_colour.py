"""The hand's colour model (capture.hand_colour) and the boxed dilation of capture.fg_tracker."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.capture.blob_geometry import dilated_square
from trajsig.capture.hand_colour import HandColour


def _crop(hand_bgr: tuple[int, int, int], scene_bgr: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(HSV crop 40x40, 0/1 mask of its 20x20 centre square) of a hand colour on a scene colour."""
    img = np.full((40, 40, 3), scene_bgr, np.uint8)
    img[10:30, 10:30] = hand_bgr
    mask = np.zeros((40, 40), np.uint8)
    mask[10:30, 10:30] = 1
    return cv2.cvtColor(img, cv2.COLOR_BGR2HSV), mask


def test_the_learnt_hand_scores_high_and_an_other_colour_low() -> None:
    hsv, hand = _crop((80, 120, 200), (200, 120, 60))            # skin-like on blue
    cm = HandColour()
    assert cm.score(hsv, hand) == 1.0 and not cm.known          # no model: nothing is rejected
    cm.learn(hsv, hand, hand)
    assert cm.score(hsv, hand) > 0.95                           # the hand is the hand
    assert cm.reference > 0.95
    card, mask = _crop((60, 200, 60), (200, 120, 60))           # a green card instead
    assert cm.score(card, mask) < 0.05
    scene = 1 - hand
    assert cm.score(hsv, scene) < 0.05                          # the scene is not the hand
    cm.forget()
    assert not cm.known and np.isnan(cm.reference)


def test_a_template_palm_does_not_start_a_model_and_adapts_only_the_hand() -> None:
    hsv, hand = _crop((80, 120, 200), (200, 120, 60))
    cm = HandColour()
    cm.learn(hsv, hand, hand, scene_too=False)
    assert not cm.known
    cm.learn(hsv, hand, hand)
    scene = cm.scene.copy()
    other, _ = _crop((70, 140, 220), (40, 40, 40))
    cm.learn(other, hand, hand, scene_too=False)
    assert np.array_equal(cm.scene, scene)
    assert abs(float(cm.hand.sum()) - 1.0) < 1e-5


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 79), st.integers(0, 59), st.integers(1, 20), st.integers(1, 9))
def test_boxed_dilation_is_the_whole_frame_dilation(x: int, y: int, size: int, grow: int) -> None:
    m = np.zeros((60, 80), np.uint8)
    m[y:y + size, x:x + size // 2 + 1] = 1
    m[max(y - 3, 0), min(x + 5, 79)] = 1
    want = cv2.dilate(m, np.ones((3, 3), np.uint8), iterations=grow)
    assert np.array_equal(dilated_square(m, grow), want)
    assert not dilated_square(np.zeros_like(m), grow).any()
