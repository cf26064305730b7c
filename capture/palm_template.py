"""The palm found again by its appearance where the foreground loses its outline.

Where the palm's shading matches the background (a skin-toned desk, grey footage) the foreground
mask of the palm is a crescent or falls apart, and a palm centre taken from that outline moves
off the palm. The palm's own image does not depend on the segmentation: a patch about the palm
centre of the last frame the hand was found well (found in both views and paired) is searched for
near the predicted centre with normalised cross-correlation (``cv2.matchTemplate``,
``TM_CCOEFF_NORMED``: insensitive to the exposure's gain and offset), at sub-pixel precision
(parabola through the correlation peak and its neighbours). The template is never learnt from a
centre that the template itself gave, so it cannot drift with its own errors; it is only used
for a few frames after it was learnt (:attr:`PalmTemplate.max_age`), or after its match was last
confirmed by the other view (:meth:`PalmTemplate.confirm`: the other view's hand seen in its
foreground, the pair epipolar-consistent), so that a palm whose outline stays thin in one view is
followed by its look for as long as the other view vouches for it.

Pixel coordinates: origin at the centre of the top-left pixel (OpenCV), x right, y down.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class TemplateMatch:
    """Where the palm template matched.

    Attributes:
        centre: (2,) palm centre (px, sub-pixel).
        score: the normalised correlation at the peak (-1..1).
        radius: the palm radius the template was learnt with (px).
    """

    centre: np.ndarray
    score: float
    radius: float


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def _parabola_offset(lo: float, mid: float, hi: float) -> float:
    """Sub-pixel offset (-0.5..0.5 px) of the vertex of the parabola through three samples."""
    den = lo - 2.0 * mid + hi
    return 0.0 if den >= 0 else float(np.clip(0.5 * (lo - hi) / den, -0.5, 0.5))


HALF_RADII = 1.3
"""Half the side of the default template patch, in palm radii (the debug video draws it)."""
KEEP_SCORE = 0.6
"""Default :attr:`PalmTemplate.keep_score`."""


class PalmTemplate:
    """Appearance of the palm in one view (see the module docstring).

    Parameters
    ----------
    half_radii : float
        Half-size of the template in palm radii (the palm and its outline against the scene).
    max_age : int
        Frames after learning, or after the last :meth:`confirm`, during which the template may
        be used.
    min_score : float
        Smallest normalised correlation accepted.
    keep_score : float
        Smallest normalised correlation accepted on the frame after the template's match was part
        of a stereo pair (:meth:`paired`): the palm's look changes slowly as it turns and moves
        through the light, so a track by appearance goes on while the correlation decays (the
        x264 copy's right view: 0.98 -> 0.76 over 35 frames, still within 1.5 px of the palm);
        a new match, or one just after learning, needs ``min_score``.
    """

    def __init__(self, half_radii: float = HALF_RADII, max_age: int = 15, min_score: float = 0.8,
                 keep_score: float = KEEP_SCORE) -> None:
        self.half_radii = half_radii
        self.max_age = max_age
        self.min_score = min_score
        self.keep_score = keep_score
        self._patch: np.ndarray | None = None
        self._offset = np.zeros(2)          # palm centre - patch centre pixel (px)
        self._radius = float("nan")
        self._learnt_at = -(10 ** 9)
        self._confirmed_at = -(10 ** 9)
        self._matched_at = -(10 ** 9)      # the last frame a match was returned
        self._paired_at = -(10 ** 9)       # the last frame its match was the view's paired hand

    def learn(self, img: np.ndarray, centre: np.ndarray, radius: float, frame_no: int) -> None:
        """Take the patch about ``centre`` (px) of ``img`` (grey or BGR, the whole frame) as the
        palm's appearance at frame ``frame_no``; a patch cut by the image border is not learnt."""
        half = max(int(np.ceil(self.half_radii * radius)), 4)
        cx, cy = (round(float(v)) for v in centre)
        h, w = img.shape[:2]
        if cx - half < 0 or cy - half < 0 or cx + half >= w or cy + half >= h:
            return
        self._patch = _grey(img[cy - half:cy + half + 1, cx - half:cx + half + 1]).copy()
        self._offset = np.asarray(centre, float) - (cx, cy)
        self._radius = float(radius)
        self._learnt_at = frame_no
        self._confirmed_at = frame_no

    def confirm(self, frame_no: int) -> None:
        """The template's match at frame ``frame_no`` was confirmed independently (the other view
        saw the hand in its foreground and the two agree): it may be used for :attr:`max_age`
        frames from then. The patch itself is not changed, so it cannot drift with its own
        matches."""
        self._confirmed_at = max(self._confirmed_at, frame_no)

    def paired(self) -> None:
        """The last match returned is the view's hand of a stereo pair (weak or not): the track by
        appearance goes on at :attr:`keep_score` on the next frame. Unlike :meth:`confirm`, the
        template's age is not renewed."""
        self._paired_at = self._matched_at

    def mirror_time(self, pivot: int) -> None:
        """Renumber for a pass that runs backwards in time: frame ``f`` becomes ``pivot - f``."""
        self._learnt_at = pivot - self._learnt_at
        self._confirmed_at = self._learnt_at
        self._matched_at = self._paired_at = -(10 ** 9)

    def match(self, img: np.ndarray, pred: np.ndarray, reach: float, frame_no: int) -> TemplateMatch | None:
        """The palm near ``pred`` (px) within ``reach`` (px) in ``img`` at frame ``frame_no``, or
        None (no template, too old, or a weak match). The search window is clipped to the image. A
        search wider than the template (after a loss) is made at half resolution first, then
        refined at full resolution within 2 px."""
        if self._patch is None or frame_no <= self._learnt_at or \
                frame_no - max(self._learnt_at, self._confirmed_at) > self.max_age:
            return None
        grey = _grey(img)
        half = self._patch.shape[0] // 2
        at = np.asarray(pred, float)
        if reach > 2 * half:
            small = cv2.resize(self._patch, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
            got = _peak(grey, small, at, reach, 0.5)
            if got is None:
                return None
            at, reach = got[0], 4.0
        got = _peak(grey, self._patch, at, reach, 1.0)
        # hysteresis: a track by appearance (the previous frame's match paired) goes on at
        # keep_score; a weak match just after learning is an abrupt change, not a slow decay
        going_on = frame_no - 1 == self._paired_at
        if got is None or got[1] < (self.keep_score if going_on else self.min_score):
            return None
        self._matched_at = frame_no
        return TemplateMatch(centre=got[0] + self._offset, score=got[1], radius=self._radius)


def _peak(grey: np.ndarray, patch: np.ndarray, at: np.ndarray, reach: float, scale: float
          ) -> tuple[np.ndarray, float] | None:
    """(full-resolution centre of the patch's best match (px, sub-pixel), its score) within
    ``reach`` (full-resolution px) of ``at`` in the whole-frame ``grey`` image, matched at
    ``scale`` (0.5: the image window and ``patch`` both at half resolution): the highest local
    maximum off the edge of the score map; None when the window clipped to the image is smaller
    than the patch or the score map has no local maximum off its edge."""
    half = patch.shape[0] // 2
    h, w = grey.shape
    k = 1.0 / scale
    cx, cy = round(float(at[0])), round(float(at[1]))
    r = int(np.ceil(reach)) + round(k * half)
    x0, y0 = max(cx - r, 0), max(cy - r, 0)
    x1, y1 = min(cx + r + 1, w), min(cy + r + 1, h)
    win = grey[y0:y1, x0:x1]
    if scale != 1.0:
        win = cv2.resize(win, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    if win.shape[0] < patch.shape[0] + 2 or win.shape[1] < patch.shape[1] + 2:
        return None
    score = cv2.matchTemplate(win, patch, cv2.TM_CCOEFF_NORMED)
    # the best local maximum inside the score map: a value on its edge may be a slope that rises
    # beyond the window (and has no neighbours for the sub-pixel fit), and so may one next to the
    # edge; a higher value there (in a wide search: another object at the window's border) does
    # not hide the palm inside
    peaks = (score >= cv2.dilate(score, np.ones((3, 3), np.uint8)))[1:-1, 1:-1]
    if not peaks.any():
        return None
    _, best, _, (px, py) = cv2.minMaxLoc(score[1:-1, 1:-1], peaks.astype(np.uint8))
    px, py = px + 1, py + 1
    dx = _parabola_offset(score[py, px - 1], score[py, px], score[py, px + 1])
    dy = _parabola_offset(score[py - 1, px], score[py, px], score[py + 1, px])
    # patch pixel (half, half) at window pixel (px + half, py + half); window pixel j covers
    # full-resolution pixels [j k, (j + 1) k), centre (j + 0.5) k - 0.5
    centre = np.array([x0 + (px + dx + half + 0.5) * k - 0.5, y0 + (py + dy + half + 0.5) * k - 0.5])
    return centre, float(best)
