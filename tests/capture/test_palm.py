"""Palm centre of a blob with a forearm and fingers (capture.palm) against analytic shapes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from trajsig.capture.palm import (
    HAND_REACH_RADII,
    border_entry,
    exact_distance_transform,
    palm_of_mask,
    palms_of_mask,
)

S = 16  # cv2 drawing shift: sub-pixel positions


def _hand(cx: float, cy: float, a: float, b: float, angle: float, arm: float, fingers: float,
          size: tuple[int, int] = (240, 200)) -> np.ndarray:
    """Ellipse palm at (cx, cy) with a forearm bar to the image border and three fingers."""
    w, h = size
    m = np.zeros((h, w), np.uint8)
    th = np.deg2rad(angle)
    u = np.array([np.cos(th), np.sin(th)])                    # palm axis, fingers along +u
    c = np.array([cx, cy])
    if arm > 0:
        far = c - u * 1000.0
        cv2.line(m, tuple(np.round(c * S).astype(int)), tuple(np.round(far * S).astype(int)), 1,
                 int(2 * arm), cv2.LINE_8, 4)
    for off in (-0.5, 0.0, 0.5):
        if fingers > 0:
            p0 = c + u * 0.8 * a + np.array([-u[1], u[0]]) * off * b
            p1 = p0 + u * fingers
            cv2.line(m, tuple(np.round(p0 * S).astype(int)), tuple(np.round(p1 * S).astype(int)), 1,
                     max(int(0.3 * b), 2), cv2.LINE_8, 4)
    cv2.ellipse(m, (round(cx * S), round(cy * S)), (round(a * S), round(b * S)), angle, 0, 360, 1, -1,
                cv2.LINE_8, 4)
    return m


@settings(max_examples=40, deadline=None)
@given(cx=st.floats(90, 150), cy=st.floats(80, 120), a=st.floats(24, 34), angle=st.floats(0, 360),
       fingers=st.floats(0, 30))
def test_palm_centre_is_the_ellipse_centre_despite_arm_and_fingers(cx, cy, a, angle, fingers) -> None:
    b = 0.85 * a
    m = _hand(cx, cy, a, b, angle, arm=0.6 * b, fingers=fingers)
    palm = palm_of_mask(m, border_entry(m, (0, 0), (m.shape[1], m.shape[0])))
    assert palm is not None and palm.cut
    assert np.hypot(*(palm.centre - [cx, cy])) < 0.5
    assert palm.radius == pytest.approx(b, abs=1.5)
    # the hand part: the palm and fingers, not the forearm (which alone is > 3000 px² here)
    assert 0.95 * np.pi * a * b <= palm.area <= 1.3 * np.pi * a * b + 3 * max(0.3 * b, 2) * fingers


def test_arm_wider_near_the_border_does_not_win() -> None:
    """The forearm grows towards the camera: its DT peak at the border exceeds the palm's; the
    palm is the peak away from where the arm enters the frame."""
    m = _hand(150, 100, 26, 22, 0.0, arm=0.0, fingers=20)
    pts = np.array([[150, 88], [0, 70], [0, 130], [150, 112]], np.float64)
    cv2.fillConvexPoly(m, np.round(pts * S).astype(np.int32), 1, cv2.LINE_8, 4)
    entry = border_entry(m, (0, 0), (m.shape[1], m.shape[0]))
    assert entry is not None and entry[0] == 0
    palm = palm_of_mask(m, entry)
    assert np.hypot(*(palm.centre - [150, 100])) < 3.0
    assert palm_of_mask(m).centre[0] < 60          # without the entry: the wide arm end


def test_plain_ellipse_is_not_cut_and_gives_its_centre() -> None:
    m = _hand(100.3, 90.7, 20, 17, 30.0, arm=0, fingers=0)
    palm = palm_of_mask(m)
    assert not palm.cut and palm.area == m.sum()
    assert np.hypot(*(palm.centre - [100.3, 90.7])) < 0.3
    assert palm_of_mask(np.zeros((5, 5), np.uint8)) is None


def _forearm_mask() -> np.ndarray:
    """A palm with a forearm to the border, fingers and speckle holes (like a foreground crop)."""
    m = _hand(70.4, 52.6, 22, 18, 20.0, arm=11, fingers=14, size=(130, 100))
    holes = np.random.default_rng(4).random(m.shape) < 0.002
    m[holes] = 0
    return m


def test_distance_transform_is_the_exact_euclidean_one_bit_for_bit() -> None:
    """Each pixel's distance is sqrt(k) of the integer squared distance k to the nearest 0 pixel
    (outside the mask counting as 0), correctly rounded to float32: SciPy's exact transform
    gives k. OpenCV's own output is 1 ulp off in some pixels, differently by buffer address."""
    m = _forearm_mask()
    k = np.rint(ndimage.distance_transform_edt(np.pad(m, 1)) ** 2)[1:-1, 1:-1]
    dt = exact_distance_transform(m)
    assert dt.dtype == np.float32 and dt.shape == m.shape
    assert np.array_equal(dt, np.sqrt(k.astype(np.float32)))
    assert dt.max() > 10



def test_a_forearm_wider_than_the_palm_gives_the_palm_as_a_second_palm() -> None:
    """A forearm seen only along its outline on a desk of its colour closes into a blob wider near
    the border (radius 24 px) than the palm (13 px: below 0.6 x the widest peak, so the far-half
    rule alone does not see it). With ``hand_reach`` the blob gives a second palm, the peak within
    HAND_REACH_RADII of its own radius of the blob's far end (the fingertips, ~2 radii beyond the
    palm centre here); the base, ~10 of its radii from them, stays the first."""
    m = _hand(100.0, 50.0, 16, 13, 90.0 + 180.0, arm=7, fingers=14, size=(200, 300))
    cv2.circle(m, (100 * S, 262 * S), 24 * S, 1, -1, cv2.LINE_8, 4)
    entry = border_entry(m, (0, 0), (m.shape[1], m.shape[0]))
    assert entry is not None and entry[1] == m.shape[0] - 1
    assert exact_distance_transform(m).max() > 1 / 0.6 * 13.5      # the base is the widest part by far
    first, second = palms_of_mask(m, entry, hand_reach=HAND_REACH_RADII)
    assert first.centre[1] > 200 and first.radius == pytest.approx(24.0, abs=1.0)   # the base
    assert np.hypot(*(second.centre - [100.0, 50.0])) < 1.0
    assert second.radius == pytest.approx(13.0, abs=1.0)
    np.testing.assert_array_equal(palm_of_mask(m, entry).centre, first.centre)   # without: the base only
    assert len(palms_of_mask(m, entry)) == 1


def test_a_palm_within_reach_of_the_far_end_is_the_only_palm() -> None:
    """A palm whose fingertips lie within HAND_REACH_RADII palm radii (fingers 2 radii long here)
    gives one palm with ``hand_reach``, bit for bit :func:`palm_of_mask`'s; so does a blob without
    an entry."""
    m = _hand(120.0, 90.0, 24, 20, 0.0, arm=12, fingers=40)
    entry = border_entry(m, (0, 0), (m.shape[1], m.shape[0]))
    got = palms_of_mask(m, entry, hand_reach=HAND_REACH_RADII)
    assert len(got) == 1
    np.testing.assert_array_equal(got[0].centre, palm_of_mask(m, entry).centre)
    assert np.hypot(*(got[0].centre - [120.0, 90.0])) < 0.5
    assert len(palms_of_mask(m, None, hand_reach=HAND_REACH_RADII)) == 1


def test_a_piece_of_the_scene_beyond_the_palm_keeps_the_palm_first() -> None:
    """A piece of a skin-toned scene joined to the blob beyond the palm (the 480x480 skin-room
    scene's flap, ~5 palm radii past the palm centre): the far end is then the flap's, not the
    fingertips'; the palm stays the first palm, the flap's peak comes second (the tracker tells
    them apart by size, the other view and the prediction)."""
    m = _hand(120.0, 110.0, 24, 20, 270.0, arm=12, fingers=20)   # fingers up, forearm down
    cv2.rectangle(m, (132, 20), (152, 100), 1, -1)               # a 21 px wide flap, 90 px up
    assert cv2.connectedComponents(m)[0] == 2                    # one blob (and the background)
    entry = border_entry(m, (0, 0), (m.shape[1], m.shape[0]))
    assert entry is not None and entry[1] == m.shape[0] - 1
    got = palms_of_mask(m, entry, hand_reach=HAND_REACH_RADII)
    assert len(got) == 2
    assert np.hypot(*(got[0].centre - [120.0, 110.0])) < 1.0
    assert got[1].centre[1] < 90 and np.hypot(*(got[1].centre - [120.0, 110.0])) > 25   # up the flap
    assert got[1].radius < 0.8 * got[0].radius
