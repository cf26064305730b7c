"""The foreground tracker's window about the prediction (capture.fg_tracker.ForegroundViewTracker
.observe): searched when no half-resolution palm lies near the prediction."""

from __future__ import annotations

import cv2
import numpy as np
from trajsig.capture.fg_tracker import ForegroundViewTracker
from trajsig.capture.hand_region import PalmCandidate

SIZE = 240


def _frame(palm: tuple[float, float] | None, blob: bool, seed: int) -> np.ndarray:
    """(240, 240) grey frame: a flat desk with noise; the palm (a disk of radius 14 px) with its
    forearm (a bar 14 px wide) running down to the bottom border, and, when ``blob``, a wide
    object (radius 30 px) 12 px to the right of the palm: one blob with the hand once the
    half-resolution mask is closed (its closing bridges 16 px), two at full resolution (8 px)."""
    img = np.full((SIZE, SIZE), 100.0)
    if palm is not None:
        x, y = palm
        cv2.rectangle(img, (round(x) - 7, round(y)), (round(x) + 7, SIZE - 1), 160.0, -1)
        cv2.circle(img, (round(x * 16), round(y * 16)), 14 * 16, 160.0, -1, cv2.LINE_AA, 4)
    if blob and palm is not None:
        cv2.circle(img, (round((palm[0] + 14 + 12 + 30) * 16), round(palm[1] * 16)), 30 * 16, 160.0, -1,
                   cv2.LINE_AA, 4)
    img += np.random.default_rng(seed).normal(0.0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_the_window_about_the_prediction_finds_the_palm_beside_a_wider_blob() -> None:
    """Tracking a palm (radius 14 px) whose half-resolution blob merges with a wider object beside
    it: that blob's palm is the object (radius 30 px, 50 px from the prediction, farther than one
    palm radius), so the full-resolution window about the prediction itself is searched as well,
    and the palm is found there (within 0.5 px, its own radius); the object's palm is too large
    for the hand. Without that window the view has no candidate."""
    trk = ForegroundViewTracker([_frame(None, False, s) for s in range(5)])
    path = [(80.0 + 2 * k, 100.0) for k in range(5)]
    for k, p in enumerate(path[:4]):
        got = trk.observe(_frame(p, False, 10 + k))      # the first frame: not moving yet
        best = min(got, key=lambda c: float(np.hypot(*(c.centre - p))), default=None)
        assert best is None or np.hypot(*(best.centre - p)) < 0.5
        trk.commit(best, paired=best is not None)
    assert trk.tracking
    got: list[PalmCandidate] = trk.observe(_frame(path[4], True, 20))
    assert any(np.hypot(*(c.centre - path[4])) < 0.5 and abs(c.radius - 14.0) < 1.0 and not c.from_template
               for c in got), trk.rejection_note()
