"""The colour tracker's hand blob merged with a touching static object of the hand's colour is split
with the static background (capture.tracker, capture.static_background)."""

from __future__ import annotations

import cv2
import numpy as np
from trajsig.capture.detect import median_box
from trajsig.capture.tracker import ViewTracker

SKIN = (90, 140, 220)


def _frame(x: float, rect: bool = True) -> np.ndarray:
    """400 x 300 frame: noisy green scene, a static skin-coloured 60 x 60 square at x 110-170 (when
    ``rect``; small in the frame, so the colour model, not the background, segments), and a disk of
    the same colour, radius 12 px, at (x, 80)."""
    rng = np.random.default_rng(int(x * 10))
    img = np.clip(np.full((300, 400, 3), (60, 120, 40), np.float32) + rng.normal(0, 2, (300, 400, 3)),
                  0, 255).astype(np.uint8)
    if rect:
        cv2.rectangle(img, (110, 50), (170, 110), SKIN, -1)
    cv2.circle(img, (round(x), 80), 12, SKIN, -1)
    return img


def _track(rect: bool) -> list[float]:
    """Disk centre errors (px) as it moves right from x = 40 until it touches the square (x = 100:
    its rim 2 px over the square's edge); NaN where the tracker lost it."""
    trk = ViewTracker()
    trk.initialise(_frame(40.0, rect), (26, 66, 28, 28))
    errs = []
    for x in np.arange(44.0, 101.0, 4.0):
        o = trk.update(_frame(x, rect))
        errs.append(float(np.hypot(o.centre[0] - round(x), o.centre[1] - 80.0)))
    return errs


def test_disk_touching_a_static_square_of_its_colour_is_kept() -> None:
    """Without the split (thresholds raised only) the merged blob is lost at x = 100: the square is
    the disk's own colour. With it the disk is tracked to the end, within 1 px (0.5 px at x = 100;
    checked 18 Dec 2026). Farther over the square the disk's pixels there are the square's own grey
    and colour: x = 104 is 2.1 px off, lost from 108 (nothing can tell them apart)."""
    errs = np.array(_track(rect=True))
    assert np.all(np.isfinite(errs)) and errs.max() < 1.0
    assert np.array(_track(rect=False)).max() < 1.0        # the same run without the square


def test_median_box_is_the_roi_grown_by_half_its_larger_side() -> None:
    rows, cols = median_box((50, 40, 20, 30), (120, 100))
    assert (rows.start, rows.stop, cols.start, cols.stop) == (25, 85, 35, 85)
    rows, cols = median_box((2, 2, 4, 4), (10, 10))                     # at least 4 px, clipped
    assert (rows.start, rows.stop, cols.start, cols.stop) == (0, 10, 0, 10)
