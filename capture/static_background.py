"""The static cameras' background of one view, for the colour (CamShift) tracker.

Per-pixel background levels (float32; grey, or the three colour channels) with a mask of where it
has been observed; a crop of a frame is compared with it after a global gain per channel (the
median frame/background ratio over the known pixels: flicker, auto exposure, white balance), and
it follows the scene (rate per frame) wherever the hand is not. :class:`capture.tracker.ViewTracker`
uses it two ways: on monochrome (or skin-toned) scenes the soft grey difference replaces the
colour back-projection; on colour scenes it only splits a hand blob merged with a touching static
object of the hand's colour (the object is background). The split compares colours, not grey
levels: a shaded hand runs through every grey level from its lit to its dark side, so a band of it
has the grey level of an object of its hue (a hand over a pink rectangle lost a band across the
palm that way), while its colour stays apart from the object's.
"""

from __future__ import annotations

import cv2
import numpy as np
from trajsig.capture.detect import channel_max

Rect = tuple[int, int, int, int]


def grey_f32(img: np.ndarray) -> np.ndarray:
    """(H, W) float32 grey levels of a BGR or grey uint8 image."""
    return (img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)).astype(np.float32)


def levels_f32(img: np.ndarray, colour: bool) -> np.ndarray:
    """float32 levels of a BGR or grey uint8 image: (H, W, 3) colour when ``colour`` and the image
    has channels, else (H, W) grey."""
    return img.astype(np.float32) if colour and img.ndim == 3 else grey_f32(img)


class StaticBackground:
    """Background levels and where they are known (see the module docstring).

    Parameters
    ----------
    level : ndarray
        (H, W) float32 background grey levels, or (H, W, 3) colour levels (copied).
    known : ndarray
        (H, W) bool: where ``level`` shows the background (copied).
    """

    def __init__(self, level: np.ndarray, known: np.ndarray) -> None:
        self.level = np.array(level, dtype=np.float32)
        self.known = np.array(known, dtype=bool)
        if self.level.shape[:2] != self.known.shape or self.level.ndim not in (2, 3):
            raise ValueError("background levels and known mask differ in size")

    @property
    def colour(self) -> bool:
        """True when the levels are colour channels."""
        return self.level.ndim == 3

    @classmethod
    def from_frame(cls, img: np.ndarray, hand: Rect, colour: bool = False) -> StaticBackground:
        """The frame ``img`` itself (its colours when ``colour``, else its grey levels), unknown in
        the ``hand`` box (x, y, w, h) grown by a quarter of its size on each side."""
        H, W = img.shape[:2]
        x, y, w, h = hand
        pad = max(w, h) // 4 + 2
        known = np.ones((H, W), bool)
        known[max(y - pad, 0):y + h + pad, max(x - pad, 0):x + w + pad] = False
        return cls(levels_f32(img, colour), known)

    def difference(self, g: np.ndarray, rect: Rect) -> tuple[float | np.ndarray, np.ndarray, np.ndarray]:
        """Compare the float32 crop ``g`` at ``rect`` = (x, y, w, h) with the background: (h, w)
        grey, or (h, w, 3) colour when the background is colour.

        Returns
        -------
        (gain, (h, w) float32 difference, (h, w) bool known)
            ``gain``: a float (grey) or a (3,) array (one per channel), from the known pixels of
            every third row and column (1 when fewer than 50 of those are known); the difference
            is |g - gain * background|, for colour its largest channel.
        """
        x, y, w, h = rect
        bgc, kn = self.level[y:y + h, x:x + w], self.known[y:y + h, x:x + w]
        gain: float | np.ndarray = np.ones(3, np.float32) if self.colour else 1.0
        ks = kn[::3, ::3]                      # 1/9 of the work
        if np.count_nonzero(ks) > 50:          # the pixels sampled, not all the known ones
            ratio = g[::3, ::3][ks] / np.maximum(bgc[::3, ::3][ks], 8.0)
            gain = np.median(ratio, axis=0).astype(np.float32) if self.colour else float(np.median(ratio))
        d = np.abs(g - gain * bgc)
        return gain, (channel_max(d) if self.colour else d), kn

    def update(self, g: np.ndarray, rect: Rect, where: np.ndarray, gain: float | np.ndarray, rate: float
               ) -> None:
        """Follow the crop ``g`` at ``rect`` (divided by ``gain``, as :meth:`difference` gave it) at
        ``rate`` where the (h, w) bool ``where`` is set (not the hand); those pixels become known.
        A non-finite ``gain`` changes nothing."""
        if not np.all(np.isfinite(gain)):
            return
        x, y, w, h = rect
        bgc = self.level[y:y + h, x:x + w]
        bgc[where] += rate * (g[where] / gain - bgc[where])
        self.known[y:y + h, x:x + w] |= where
