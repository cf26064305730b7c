"""The static cameras' background of one view, for the colour (CamShift) tracker.

A per-pixel grey-level background (float32) with a mask of where it has been observed; a crop of a
frame is compared with it after a global gain (the median frame/background ratio over the known
pixels: flicker, auto exposure), and it follows the scene (rate per frame) wherever the hand is
not. :class:`capture.tracker.ViewTracker` uses it two ways: on monochrome (or skin-toned) scenes
the soft difference replaces the colour back-projection; on colour scenes it only splits a hand
blob merged with a touching static object of the hand's colour (the object is background).
"""

from __future__ import annotations

import cv2
import numpy as np

Rect = tuple[int, int, int, int]


def grey_f32(img: np.ndarray) -> np.ndarray:
    """(H, W) float32 grey levels of a BGR or grey uint8 image."""
    return (img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)).astype(np.float32)


class StaticBackground:
    """Background grey levels and where they are known (see the module docstring).

    Parameters
    ----------
    grey : ndarray
        (H, W) float32 background grey levels (copied).
    known : ndarray
        (H, W) bool: where ``grey`` shows the background (copied).
    """

    def __init__(self, grey: np.ndarray, known: np.ndarray) -> None:
        self.grey = np.array(grey, dtype=np.float32)
        self.known = np.array(known, dtype=bool)

    @classmethod
    def from_frame(cls, img: np.ndarray, hand: Rect) -> StaticBackground:
        """The frame ``img`` itself, unknown in the ``hand`` box (x, y, w, h) grown by a quarter of
        its size on each side."""
        H, W = img.shape[:2]
        x, y, w, h = hand
        pad = max(w, h) // 4 + 2
        known = np.ones((H, W), bool)
        known[max(y - pad, 0):y + h + pad, max(x - pad, 0):x + w + pad] = False
        return cls(grey_f32(img), known)

    def difference(self, g: np.ndarray, rect: Rect) -> tuple[float, np.ndarray, np.ndarray]:
        """Compare the (h, w) float32 grey crop ``g`` at ``rect`` = (x, y, w, h) with the background.

        Returns
        -------
        (gain, (h, w) float32 |g - gain * background|, (h, w) bool known)
            ``gain`` from every third row and column of the known pixels (1 with fewer than 50).
        """
        x, y, w, h = rect
        bgc, kn = self.grey[y:y + h, x:x + w], self.known[y:y + h, x:x + w]
        gain = 1.0
        if np.count_nonzero(kn) > 50:
            ks = kn[::3, ::3]                  # 1/9 of the work
            gain = float(np.median(g[::3, ::3][ks] / np.maximum(bgc[::3, ::3][ks], 8.0)))
        return gain, np.abs(g - gain * bgc), kn

    def update(self, g: np.ndarray, rect: Rect, where: np.ndarray, gain: float, rate: float) -> None:
        """Follow the crop ``g`` at ``rect`` (divided by ``gain``) at ``rate`` where the (h, w) bool
        ``where`` is set (not the hand); those pixels become known."""
        x, y, w, h = rect
        bgc = self.grey[y:y + h, x:x + w]
        bgc[where] += rate * (g[where] / gain - bgc[where])
        self.known[y:y + h, x:x + w] |= where
