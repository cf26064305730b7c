"""Static-camera background model of one view: the moving foreground (hand and forearm).

The background B (float32, the frame's shape: grey or BGR) starts as the per-pixel median of
frames spread over the whole recording (:mod:`capture.background_frames`; a hand that moves at all
over it is absent from it) or, for a live stream, of a few frames spread over the first second or
so. Per frame ``F``:

1. global gain per channel ``g_c = median(F_c / B_c)`` over a sparse pixel grid (auto exposure,
   white-balance drift, flicker); the hand covers far less than half of the frame;
2. difference ``D = max_c |F_c / g_c - B_c|`` (grey levels); foreground where ``D`` exceeds
   ``k`` times the robust noise level (1.4826 x the median of ``D``, floored at ``min_threshold``);
3. update ``B += rate (F / g - B)`` where the pixel is background. In the foreground:

   - a **ghost** (the background revealed where the hand rested when B was learnt) is copied into
     B at once, ``B = F / g``, once it has stayed unchanged for ``ghost_still`` frames: a
     connected part of the foreground whose outline is an edge of B but not of F (the mean 3x3
     morphological gradient of the grey images along its inner outline, B's over
     ``ghost_edge_ratio`` x F's). A hand resting or moving slowly is not a ghost: its outline is
     an edge of the frame (it stands out against the desk), so it stays foreground however still;
   - any other part that has stayed unchanged for ``absorb_after`` frames (several seconds: an
     object put down) is background then, and the rest of the foreground is learnt very slowly
     (``slow_rate``: flicker on saturated colours, slow lighting changes);
   - pixels the caller marks as hand are never updated (the foreground tracker marks the tracked
     hand, and the rest of its blob only where it moves).

All arrays are at the resolution the model is fed (callers keep a downscaled model for the
whole-frame search and update a full-resolution one only around the hand, :meth:`update_rect`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.capture.detect import channel_max, median_of_frames


@dataclass(frozen=True)
class ForegroundConfig:
    """Background-model parameters.

    Attributes:
        k_sigma: foreground threshold in robust noise levels; min_threshold: its floor (grey levels).
        rate: background update rate per frame (0..1]; slow_rate: the same inside the foreground
            (not under the hand); absorb_after: frames a differing pixel that is not a ghost must
            stay unchanged before it is absorbed (an object put down); still_threshold:
            frame-to-frame change (grey levels) that counts as unchanged, at least (else 3 robust
            frame-to-frame noise levels).
        ghost_edge_ratio: a still foreground part is a ghost when the background's mean edge
            strength along its outline exceeds the frame's by this factor; ghost_still: frames a
            ghost pixel must stay unchanged before it is copied into the background.
        near_rate: update rate of the background pixels within ``near_px`` pixels of the
            foreground or above half its threshold (perhaps a faint part of the hand).
        scale: resolution of the whole-frame search model relative to the frames.
    """

    k_sigma: float = 5.0
    min_threshold: float = 10.0
    rate: float = 0.2
    slow_rate: float = 0.002
    absorb_after: int = 150
    still_threshold: float = 4.0
    scale: float = 0.5
    ghost_edge_ratio: float = 1.5
    ghost_still: int = 2
    near_rate: float = 0.02
    near_px: int = 2


class BackgroundModel:
    """Per-pixel background of one static view (see the module docstring).

    Parameters
    ----------
    frames : sequence of ndarray
        (H, W) grey or (H, W, 3) BGR uint8 frames of the view (oldest first): frames spread over
        the whole recording (``spread=True``, all used) or its first frames (5 spread over them
        used).
    config : ForegroundConfig, optional
    spread : bool
        ``frames`` are spread over the whole recording: the median of all of them.
    """

    def __init__(self, frames: Sequence[np.ndarray], config: ForegroundConfig | None = None,
                 spread: bool = False) -> None:
        good = [np.asarray(f) for f in frames if f is not None]
        if not good:
            raise ValueError("the background model needs at least one frame")
        self.config = config or ForegroundConfig()
        if spread and len(good) >= 3:
            pick = good
        else:
            pick = good[:: max(1, len(good) // 5)][:5] if len(good) >= 5 else good[-1:]
        # Each frame brought to the gain of a reference one first (exposure and white balance drift
        # between them), then the per-pixel median. The reference: the last of a few first frames;
        # of frames spread over a recording, the one of median brightness (a typical exposure: one
        # darker than the rest would compress every later frame's contrast against it).
        ref = pick[-1]
        if spread and len(pick) >= 3:
            level = [float(np.mean(f[::8, ::8])) for f in pick]
            ref = pick[int(np.argsort(level)[len(level) // 2])]
        self.bg = ref.astype(np.float32)
        if len(pick) >= 3:
            self.bg = median_of_frames([self.corrected(f, self.gain(f)) for f in pick]).astype(np.float32)
        self._prev: np.ndarray | None = None
        self._still = np.zeros(self.bg.shape[:2], np.uint8)   # frames each pixel has been unchanged
        self._settled = np.zeros(self.bg.shape[:2], np.uint8)
        self._n_seen = 0
        self.threshold = self.config.min_threshold
        self._bg_u8 = cv2.convertScaleAbs(self.bg)
        self.still_level = self.config.still_threshold

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the model."""
        return self.bg.shape[:2]

    def recently_changed(self, rect: tuple[int, int, int, int], frames: int = 3) -> float:
        """Fraction of the pixels in ``rect`` = (x, y, w, h) that changed within the last
        ``frames`` frames (0 for a ghost or a still object)."""
        if self._n_seen < 2:
            return 0.0                      # no frame-to-frame change seen yet
        x, y, w, h = rect
        st = self._still[y:y + h, x:x + w]
        # a pixel unchanged since the first frame seen has not changed (its count is n_seen - 1)
        return float(np.count_nonzero(st < min(frames, self._n_seen - 1))) / max(st.size, 1)

    def settled(self) -> np.ndarray:
        """(H, W) uint8 0/1: the foreground pixels the last :meth:`foreground` call absorbed (or
        would have, where marked as hand): a ghost unchanged for ``ghost_still`` frames, any other
        part unchanged for ``absorb_after`` frames."""
        return self._settled

    def gain(self, frame: np.ndarray, step: int = 1) -> np.ndarray:
        """(C,) per-channel gain of ``frame`` against the background (sparse-grid median ratio).

        ``frame`` is at the model's resolution, or (``step`` > 1) at ``step`` x it (e.g. the
        full-resolution frame of a half-resolution model, ``step`` 2): it is then sampled at the
        same grid points, one pixel of each ``step`` x ``step`` block instead of their mean.
        """
        g = 6 * step
        f = frame[::g, ::g]
        b = self.bg[::6, ::6][:f.shape[0], :f.shape[1]]
        f = f[:b.shape[0], :b.shape[1]].astype(np.float32)
        f = f.reshape(-1, 1 if frame.ndim == 2 else frame.shape[2])
        b = b.reshape(f.shape)
        ok = b > 12
        # every ratio at once (a pixel's ratio does not depend on the others); only those of the
        # background's bright-enough pixels are used
        ratio = f / np.where(ok, b, 1.0)
        out = np.ones(f.shape[1], np.float32)
        for c in range(f.shape[1]):
            use = ok[:, c]
            if np.count_nonzero(use) > 20:
                out[c] = np.median(ratio[use, c])
        return out

    def corrected(self, frame: np.ndarray, gain: np.ndarray) -> np.ndarray:
        """``frame`` divided by ``gain`` per channel (uint8, through a look-up table); a saturated
        value (>= 250) stays 255, so that :meth:`difference` ignores it."""
        ramp = np.arange(256, dtype=np.float32)[:, None] / np.maximum(gain[None, :], 1e-3)
        lut = np.clip(ramp + 0.5, 0, 255).astype(np.uint8)
        lut[250:] = 255
        return cv2.LUT(frame, lut.reshape(256, 1, -1) if frame.ndim == 3 else lut[:, 0])

    def difference(self, corrected: np.ndarray, rect: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """(h, w) uint8 ``max_c |F / g - B|`` of a :meth:`corrected` frame (or of its crop at
        ``rect`` = (x, y, w, h) when ``corrected`` is that crop)."""
        x, y, w, h = rect if rect is not None else (0, 0, self.bg.shape[1], self.bg.shape[0])
        # Clipped at 245: a saturated channel (flicker, exposure drift) says nothing.
        bg = self._bg_u8[y:y + h, x:x + w]
        d = cv2.absdiff(corrected, bg)
        # A channel saturated in the frame or in the background says nothing (its true value is
        # unknown: flicker, exposure drift on bright colours): 255 where both are below 250.
        unsaturated = cv2.threshold(cv2.max(corrected, bg), 249, 255, cv2.THRESH_BINARY_INV)[1]
        return channel_max(cv2.bitwise_and(d, unsaturated))

    def foreground(self, frame: np.ndarray, hand: np.ndarray | None = None, frames: int = 1
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Foreground of a whole frame, then the background update.

        Parameters
        ----------
        frame : ndarray, shape of the model
        hand : ndarray of bool, shape (H, W), optional
            Pixels not to learn (the tracked hand and forearm).
        frames : int
            Frames since the last call (> 1 when the caller skipped frames, e.g. the foreground
            tracker while its window tracks confidently): a pixel unchanged since then counts as
            unchanged for that many frames.

        Returns
        -------
        (mask, gain)
            (H, W) uint8 0/1 foreground (opened and closed), and the (C,) gain.
        """
        c = self.config
        g = self.gain(frame)
        f = self.corrected(frame, g)
        d = self.difference(f)
        noise = 1.4826 * interpolated_median(d[::4, ::4])
        self.threshold = max(c.min_threshold, c.k_sigma * noise)
        fg = above(d, self.threshold)
        k3 = np.ones((3, 3), np.uint8)
        fg = cv2.morphologyEx(cv2.morphologyEx(fg, cv2.MORPH_OPEN, k3), cv2.MORPH_CLOSE, k3)
        if self._prev is not None:
            moved = channel_max(cv2.absdiff(f, self._prev))
            # unchanged: within 3 robust frame-to-frame noise levels (sensor and compression noise)
            self.still_level = max(c.still_threshold, 3 * 1.4826 * interpolated_median(moved[::4, ::4]))
            # frames unchanged: + 1 (saturating at 255) where unchanged now, else 0
            self._still = cv2.bitwise_and(cv2.add(self._still, max(int(frames), 1)),
                                          below(moved, self.still_level, 255))
        self._prev = f
        self._n_seen += 1 if self._n_seen == 0 else max(int(frames), 1)
        fast = fg == 0
        settled = (self._still >= c.absorb_after) | (self._ghosts(f, fg) & (self._still >= c.ghost_still))
        slow = ~(fast | settled)
        settled &= ~fast
        self._settled = settled.astype(np.uint8)
        # background, but above half the threshold or next to the foreground: perhaps a faint part
        # of the hand (a palm shaded like the desk), learnt at near_rate, not at rate
        unsure = (above(d, 0.5 * self.threshold) | cv2.dilate(fg, k3, iterations=c.near_px)).astype(bool)
        unsure &= fast
        fast &= ~unsure
        if hand is not None:
            fast &= ~hand
            slow &= ~hand
            settled &= ~hand
            unsure &= ~hand
        ok = below(channel_max(f), 250)       # 1 where no channel is saturated
        self._blend(f, unsure, (0, 0), c.near_rate, refresh=False, unsaturated=ok)
        self._blend(f, fast, (0, 0), refresh=False, unsaturated=ok)
        self._blend(f, settled, (0, 0), 1.0, refresh=False, unsaturated=ok)   # a ghost is background now
        self._blend(f, slow, (0, 0), c.slow_rate, unsaturated=ok)
        return fg, g

    def foreground_crop(self, frame: np.ndarray, rect: tuple[int, int, int, int],
                        gain: np.ndarray) -> np.ndarray:
        """Foreground of a part of a frame at the threshold of the last :meth:`foreground` call,
        with no background update (nothing learnt, the frame-to-frame counts not advanced).

        Parameters
        ----------
        frame : ndarray
            The part at ``rect`` = (x, y, w, h) of a frame (the model's resolution).
        rect : (x, y, w, h)
            Where it lies in the model (px).
        gain : ndarray, shape (C,)
            The frame's gain (:meth:`gain`).

        Returns
        -------
        ndarray of uint8, shape (h, w)
            0/1 foreground, opened and closed as :meth:`foreground` does (within the part: a
            blob cut by its edge is opened and closed as cut there).
        """
        d = self.difference(self.corrected(frame, gain), rect)
        fg = above(d, self.threshold)
        return cv2.morphologyEx(cv2.morphologyEx(fg, cv2.MORPH_OPEN, _K3), cv2.MORPH_CLOSE, _K3)

    def _ghosts(self, f: np.ndarray, fg: np.ndarray) -> np.ndarray:
        """(H, W) bool: the foreground parts (8-connected) of the :meth:`corrected` frame ``f``
        whose inner outline is an edge of the background but not of the frame (see the module
        docstring): the background revealed where something rested when it was learnt."""
        if not cv2.countNonZero(cv2.bitwise_and(fg, above(self._still, self.config.ghost_still - 1))):
            return np.zeros(fg.shape, bool)        # no foreground pixel still enough to absorb
        n, lab = cv2.connectedComponents(fg, connectivity=8)
        if n <= 1:
            return np.zeros(fg.shape, bool)
        edge = cv2.subtract(fg, cv2.erode(fg, _K3)) > 0           # inner outline
        ids = lab[edge]
        g_f = cv2.morphologyEx(_grey(f), cv2.MORPH_GRADIENT, _K3)[edge].astype(np.float64)
        g_b = cv2.morphologyEx(_grey(self._bg_u8), cv2.MORPH_GRADIENT, _K3)[edge].astype(np.float64)
        s_f = np.bincount(ids, g_f, minlength=n)
        s_b = np.bincount(ids, g_b, minlength=n)
        ghost = s_b > self.config.ghost_edge_ratio * s_f
        ghost[0] = False
        if not ghost.any():
            return np.zeros(fg.shape, bool)
        return ghost[lab]

    def update_rect(self, corrected: np.ndarray, rect: tuple[int, int, int, int], learn: np.ndarray) -> None:
        """Update the background inside ``rect`` = (x, y, w, h) from the :meth:`corrected` crop
        where ``learn`` ((h, w) bool) holds."""
        self._blend(corrected, learn, rect[:2])

    def _blend(self, f: np.ndarray, learn: np.ndarray, origin: tuple[int, int], rate: float | None = None,
               refresh: bool = True, unsaturated: np.ndarray | None = None) -> None:
        """Blend ``f`` into the background at ``origin`` where ``learn``; ``refresh=False`` leaves
        the uint8 copy to the next blend of the same region (one conversion for two blends)."""
        x, y = origin
        h, w = learn.shape
        b = self.bg[y:y + h, x:x + w]
        # a saturated channel (255 after :meth:`corrected`) is not the background's value: not learnt
        if unsaturated is None:
            unsaturated = below(channel_max(f), 250)
        mask = cv2.bitwise_and(learn.astype(np.uint8), unsaturated)
        cv2.accumulateWeighted(f, b, self.config.rate if rate is None else rate, mask=mask)
        if refresh:
            self._bg_u8[y:y + h, x:x + w] = cv2.convertScaleAbs(b)


_K3 = np.ones((3, 3), np.uint8)


def _grey(img: np.ndarray) -> np.ndarray:
    """(H, W) uint8 grey of a grey or BGR uint8 image."""
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def above(img: np.ndarray, level: float) -> np.ndarray:
    """``img > level`` as uint8 0/1, by ``cv2.threshold`` (bit for bit numpy's ``>``).

    Parameters
    ----------
    img : ndarray of uint8, shape (H, W) (or (H, W, C))
    level : float
        Grey levels; for integer pixel values ``> level`` is ``> floor(level)``, which is how
        OpenCV compares 8-bit images.

    Returns
    -------
    ndarray of uint8, shape of ``img``: 1 where ``img > level``, else 0.
    """
    return cv2.threshold(img, level, 1, cv2.THRESH_BINARY)[1]


def below(img: np.ndarray, level: float, value: int = 1) -> np.ndarray:
    """``img < level`` as uint8 ``value``/0, by ``cv2.threshold`` (bit for bit numpy's ``<``).

    Parameters
    ----------
    img : ndarray of uint8, shape (H, W) (or (H, W, C))
    level : float
        Grey levels; for integer pixel values ``< level`` is ``<= ceil(level) - 1``.
    value : int
        The output where the test holds (1..255).

    Returns
    -------
    ndarray of uint8, shape of ``img``: ``value`` where ``img < level``, else 0.
    """
    return cv2.threshold(img, float(np.ceil(level)) - 1, value, cv2.THRESH_BINARY_INV)[1]


def interpolated_median(img: np.ndarray) -> float:
    """Median of absolute differences in integer grey levels, interpolated within its level.

    The values of a level ``m`` are taken as the rounded values of ``[m - 0.5, m + 0.5)`` spread
    evenly (level 0: of ``[0, 0.5)``, an absolute difference is not negative), and the median is
    where half of all values lie below: ``lo + width (n / 2 - n_below) / n_at``. A difference
    image's median is a small integer (1 or 2 grey levels for H.264 footage, whose noise lies
    between); the plain median jumps between them from frame to frame, and a threshold of 5
    noise levels by 7.4 grey levels with it. On rounded half-normal samples it is within 10 % of
    the continuous median (``tests/capture/test_foreground.py``).

    Parameters
    ----------
    img : ndarray of uint8, any shape
        Absolute differences (grey levels).

    Returns
    -------
    float
        The interpolated median (grey levels; 0 for an empty image).
    """
    n = img.size
    if n == 0:
        return 0.0
    hist = np.bincount(img.ravel(), minlength=256)
    cum = np.cumsum(hist)
    m = int(np.searchsorted(cum, 0.5 * n))       # the first level with at least half at or below it
    below = float(cum[m - 1]) if m > 0 else 0.0
    lo = max(m - 0.5, 0.0)
    return lo + (m + 0.5 - lo) * (0.5 * n - below) / float(hist[m])
