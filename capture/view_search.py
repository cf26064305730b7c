"""Automatic hand search in one view, independently of the other (the hand may enter one view
late, or leave and come back).

A :class:`ViewSearch` keeps the last frames of its view (downscaled for detection, a few at full
resolution for the background behind the hand) and runs :func:`capture.detect.detect_candidates`
every third frame. A detection is *confirmed* when three successive ones agree
(:func:`candidates_agree`: the same compact moving blob, moved a little); an optional ``accept``
filter (the epipolar band of the other view's hand) restricts the candidates.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np
from trajsig.capture.detect import Candidate, DetectConfig, clean_background, detect_candidates, downscaled


def candidates_agree(a: Candidate | None, b: Candidate | None) -> bool:
    """Two successive detections of one view show the same compact blob that moved a little
    (area within -25 %/+33 %, moved by 0.1-3 blob sizes, compactness >= 0.7)."""
    if a is None or b is None:
        return False
    size = np.sqrt(b.area)
    d = float(np.hypot(*(b.centre - a.centre)))
    return (0.75 <= b.area / a.area <= 1.33 and 0.1 * size <= d <= 3.0 * size
            and min(a.compactness, b.compactness) >= 0.7)


class ViewSearch:
    """Rolling-window hand detection for one view.

    Parameters
    ----------
    config : DetectConfig
    image_size : (width, height)
        Full-resolution frame size (px).
    window : int
        Frames kept for the background median.
    """

    def __init__(self, config: DetectConfig, image_size: tuple[int, int], window: int = 30) -> None:
        self.config, self.image_size = config, image_size
        self.small: deque[np.ndarray | None] = deque(maxlen=window)
        self.full: deque[np.ndarray | None] = deque(maxlen=8)
        self._hist: deque[Candidate | None] = deque([None, None], maxlen=2)
        self._n = 0

    def push(self, img: np.ndarray | None) -> None:
        """Add the view's next frame."""
        self.small.append(downscaled(img, self.config))
        self.full.append(img)
        self._n += 1

    def seed(self, frames: list[np.ndarray | None]) -> None:
        """Start from already buffered frames (oldest first)."""
        for f in frames:
            self.push(f)

    def detect(self, accept: Callable[[Candidate], bool] | None = None, force: bool = False
               ) -> Candidate | None:
        """A confirmed detection in the latest frame, or None (tried every third frame)."""
        if self.small[-1] is None or sum(f is not None for f in self.small) < 6:
            return None
        if not force and self._n % 3:
            return None
        cands = detect_candidates(list(self.small), self.config, self.image_size)
        if accept is not None:
            cands = [c for c in cands if accept(c)]
        top = cands[0] if cands else None
        ok = candidates_agree(self._hist[-1], top) and candidates_agree(self._hist[-2], self._hist[-1])
        self._hist.append(top)
        return top if ok else None

    def last(self) -> Candidate | None:
        """The latest (unconfirmed) detection."""
        return self._hist[-1]

    def background(self, cand: Candidate) -> np.ndarray:
        """(H, W) float32 grey background behind ``cand`` from the kept full frames."""
        return clean_background([f for f in self.full if f is not None], cand)
