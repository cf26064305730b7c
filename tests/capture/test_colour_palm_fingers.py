"""The colour tracker's centre is the palm's, also for a hand whose blob is palm and spread
fingers without a forearm (the forearm cut off by the static-background split, or out of view)."""

from __future__ import annotations

import cv2
import numpy as np
from trajsig.capture.tracker import ViewTracker

SKIN = (90, 140, 220)


def _frame(x: float, y: float) -> np.ndarray:
    """320 x 240 noisy green frame with a skin palm (ellipse 14 x 16 px) centred at (x, y) and
    four fingers (4 x 20 px) spread above it; no forearm."""
    rng = np.random.default_rng(int(10 * x + y))
    img = np.clip(np.full((240, 320, 3), (60, 120, 40), np.float32) + rng.normal(0, 2, (240, 320, 3)),
                  0, 255).astype(np.uint8)
    cx, cy = round(x), round(y)
    cv2.ellipse(img, (cx, cy), (14, 16), 0, 0, 360, SKIN, -1)
    for dx in (-9, -3, 3, 9):
        cv2.line(img, (cx + dx, cy - 10), (cx + int(1.5 * dx), cy - 34), SKIN, 4)
    return img


def test_palm_with_spread_fingers_is_tracked_at_the_palm() -> None:
    """The fingers hold ~1/3 of the blob, ~20 px above the palm centre: the blob's centroid is
    ~7 px up (the old rule kept it for a blob that neither reaches the border nor is too large:
    the distractor scene's frame 6, 12 px off). The palm rule is within 1 px."""
    trk = ViewTracker()
    trk.initialise(_frame(80.0, 120.0), (62, 80, 36, 58))
    errs, lift = [], []
    for k in range(1, 15):
        x, y = 80.0 + 6 * k, 120.0 + 2 * k
        o = trk.update(_frame(x, y))
        assert not o.lost
        errs.append(np.hypot(o.centre[0] - round(x), o.centre[1] - round(y)))
        m = cv2.inRange(_frame(x, y), (80, 130, 200), (100, 150, 240)) > 0
        lift.append(round(y) - np.nonzero(m)[0].mean())      # the blob centroid's offset (px)
    assert min(lift) > 5.0                                   # the centroid would be far off
    assert max(errs) < 1.0
