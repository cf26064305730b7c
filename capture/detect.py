"""Automatic hand detection from motion and skin colour over the first frames of one view.

Given the first K frames (K ≈ 8–30) of a static camera:

1. the per-pixel median of the K frames is the background (a hand that moves more than its own
   size in half of the frames is absent from it); each frame's global gain against it (lighting
   flicker, auto-gain) is divided out;
2. the last frame's difference to the background, thresholded, gives foreground blobs: the hand
   where it is now and, possibly, a "ghost" where it rested during the first frames;
3. each blob is scored by recent motion (the difference between the last two frames around it:
   a ghost is static), compactness and — for colour frames — the fraction of skin-coloured pixels
   (a broad hue–saturation skin model); static skin-coloured objects have no motion, moving
   non-skin objects no skin.

:func:`detect_candidates` returns the scored blobs of the *last* frame (with their pixel masks);
the stereo tracker picks the pair of candidates that best satisfies the epipolar constraint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.capture.blob_centre import fill_holes
from trajsig.capture.errors import CaptureError
from trajsig.capture.palm import border_entry, palm_of_mask
from trajsig.capture.sources import looks_grey


@dataclass(frozen=True)
class DetectConfig:
    """Detection parameters.

    Attributes:
        diff_threshold: foreground threshold on the gain-corrected difference to the background
            (grey levels, max over colour channels).
        min_area_px, max_area_frac: plausible hand area (px², fraction of the frame).
        min_motion: minimum mean frame-to-frame difference (grey levels) around a moving blob.
        skin_hue: (low, high) skin hue range in OpenCV units (0..180, wrapping through 0).
        skin_sat: (low, high) skin saturation range (0..255); skin_val_min: minimum value.
        max_candidates: blobs returned per view.
        scale: detection runs on frames resized by this factor (speed); results are in
            full-resolution pixels.
    """

    diff_threshold: float = 18.0
    min_area_px: int = 60
    max_area_frac: float = 0.05
    min_motion: float = 1.5
    skin_hue: tuple[int, int] = (165, 30)
    skin_sat: tuple[int, int] = (35, 200)
    skin_val_min: int = 50
    max_candidates: int = 4
    scale: float = 0.5


@dataclass(frozen=True, eq=False)
class Candidate:
    """A detected moving blob in the last frame of the detection window.

    Attributes:
        roi: (x, y, w, h) bounding box (px); centre: (2,) area centroid (px); area: px².
        mask: (h, w) uint8 0/255 blob pixels inside ``roi``.
        score: detection score (higher is better); motion, skin, compactness: its factors.
    """

    roi: tuple[int, int, int, int]
    centre: np.ndarray
    area: float
    mask: np.ndarray
    score: float
    motion: float
    skin: float
    compactness: float


def skin_mask(bgr: np.ndarray, config: DetectConfig | None = None) -> np.ndarray:
    """(H, W) uint8 0/255 mask of skin-coloured pixels of a BGR image (broad HSV model)."""
    c = config or DetectConfig()
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    lo, hi = c.skin_hue
    m1 = cv2.inRange(hsv, (lo if lo <= hi else 0, c.skin_sat[0], c.skin_val_min), (hi, c.skin_sat[1], 255))
    if lo > hi:
        m2 = cv2.inRange(hsv, (lo, c.skin_sat[0], c.skin_val_min), (180, c.skin_sat[1], 255))
        m1 = m1 | m2
    return m1


def _as_float(img: np.ndarray) -> np.ndarray:
    return img.astype(np.float32)


def downscaled(frame: np.ndarray | None, config: DetectConfig | None = None) -> np.ndarray | None:
    """``frame`` resized by ``config.scale`` (area averaging), as :func:`detect_candidates` uses it."""
    c = config or DetectConfig()
    if frame is None or c.scale == 1.0:
        return frame
    return cv2.resize(frame, None, fx=c.scale, fy=c.scale, interpolation=cv2.INTER_AREA)


def channel_max(img: np.ndarray) -> np.ndarray:
    """(H, W) largest channel of an (H, W, C) image (the image itself if 2-D): ``img.max(axis=2)``
    bit for bit, through ``cv2.max`` on the split channels (a reduction over the short last axis is
    slow in numpy)."""
    if img.ndim == 2:
        return img
    ch = cv2.split(img)
    out = ch[0]
    for c in ch[1:]:
        out = cv2.max(out, c)
    return out


def _med3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


def _batcher_pairs(n: int) -> list[tuple[int, int]]:
    """Compare-exchange pairs (i < j) of Batcher's odd-even merge sort of ``n`` (a power of 2)
    values: applied in order, each putting the smaller value at i, they sort any input."""
    pairs = []
    p = 1
    while p < n:
        k = p
        while k >= 1:
            for j in range(k % p, n - k, 2 * k):
                for i in range(min(k, n - j - k)):
                    if (i + j) // (2 * p) == (i + j + k) // (2 * p):
                        pairs.append((i + j, i + j + k))
            k //= 2
        p *= 2
    return pairs


#: Batcher's sorting networks of 16 and 32 values (63 and 191 compare-exchanges).
_SORT16 = _batcher_pairs(16)
_SORT32 = _batcher_pairs(32)


def median_of_frames(frames: Sequence[np.ndarray]) -> np.ndarray:
    """Per-pixel median of same-shaped frames as float32 (equal to ``np.median(axis=0)``).

    Three or five frames use a min/max selection network (about 50x faster than ``np.median``
    along the frame axis, which partitions a strided axis); 6..32 uint8 frames are padded to 16 or
    32 with 255 and sorted by Batcher's network (``cv2.min``/``cv2.max``; the padding sorts last,
    so the middle one of the real frames is element (n - 1) / 2, the middle two (n / 2 - 1, n / 2)
    for an even count, whose mean, a multiple of 0.5, is exact in float32): ~13x faster than
    ``np.median`` for 15 720x720 colour frames, 33 against 435 ms CPU in session 10's measurement,
    ~6x for 20 720x720 grey frames (the colour tracker's detection background); other counts fall
    back to ``np.median``.
    """
    if len(frames) == 3:
        return _med3(*frames).astype(np.float32)
    if len(frames) == 5:
        a, b, c, d, e = frames
        return _med3(e, np.maximum(np.minimum(a, b), np.minimum(c, d)),
                     np.minimum(np.maximum(a, b), np.maximum(c, d))).astype(np.float32)
    n = len(frames)
    if 6 <= n <= 32 and all(f.dtype == np.uint8 for f in frames):
        size, net = (16, _SORT16) if n <= 16 else (32, _SORT32)
        v = [np.ascontiguousarray(f) for f in frames] + [np.full_like(frames[0], 255)] * (size - n)
        for i, j in net:
            lo = cv2.min(v[i], v[j])
            v[j] = cv2.max(v[i], v[j])
            v[i] = lo
        if n % 2:
            return v[(n - 1) // 2].astype(np.float32)
        return (v[n // 2 - 1].astype(np.float32) + v[n // 2]) / np.float32(2)
    return np.median(np.stack(frames), axis=0).astype(np.float32)


def detect_candidates(frames: Sequence[np.ndarray | None], config: DetectConfig | None = None,
                      full_size: tuple[int, int] | None = None) -> list[Candidate]:
    """Scored moving-hand candidates in the last frame of ``frames`` (one view, oldest first).

    Args:
        frames: K >= 3 frames, (H, W) grey or (H, W, 3) BGR uint8; ``None`` entries are skipped
            (the last one must be readable).
        config: detection parameters.
        full_size: when given, ``frames`` are already :func:`downscaled` from frames of this
            (width, height) (a caller that keeps a buffer avoids resizing it at every attempt).

    Returns:
        candidates sorted by decreasing score (possibly empty).
    """
    c = config or DetectConfig()
    good = [f for f in frames if f is not None]
    if len(good) < 3 or frames[-1] is None:
        raise CaptureError("automatic initialisation needs at least 3 readable frames, the last one "
                           "readable")
    if c.scale != 1.0:
        # Detect on downscaled frames (speed), report in full-resolution pixels.
        if full_size is None:
            H0, W0 = good[-1].shape[:2]
            small = [downscaled(f, c) for f in good]
        else:
            (W0, H0), small = full_size, good
        sub = DetectConfig(**{**c.__dict__, "scale": 1.0,
                              "min_area_px": max(4, int(c.min_area_px * c.scale**2))})
        out = []
        for cd in detect_candidates(small, sub):
            x, y, w, h = cd.roi
            k = 1.0 / c.scale
            x0, y0 = int(np.floor(x * k)), int(np.floor(y * k))
            x1, y1 = min(int(np.ceil((x + w) * k)), W0), min(int(np.ceil((y + h) * k)), H0)
            mask = cv2.resize(cd.mask, (x1 - x0, y1 - y0), interpolation=cv2.INTER_NEAREST)
            out.append(Candidate((x0, y0, x1 - x0, y1 - y0), (cd.centre + 0.5) * k - 0.5, cd.area * k * k,
                                 mask, cd.score, cd.motion, cd.skin, cd.compactness))
        return out
    last, prev = good[-1], good[-2]
    colour = not looks_grey(last)
    bg = median_of_frames(good[:: max(1, len(good) // 5)][:5])

    def gain(img: np.ndarray) -> np.ndarray:
        """Global gain per channel against the background (exposure and white-balance drift)."""
        nch = 1 if img.ndim == 2 else img.shape[2]
        a = _as_float(img[::8, ::8]).reshape(-1, nch)
        b = bg[::8, ::8].reshape(-1, nch)
        out = np.ones(nch, np.float32)
        for ch in range(nch):
            ok = b[:, ch] > 10
            if np.any(ok):
                out[ch] = np.median(a[ok, ch] / b[ok, ch])
        return out if img.ndim == 3 else out[0]

    fl = _as_float(last) / gain(last)
    fp = _as_float(prev) / gain(prev)
    d = np.abs(fl - bg)
    motion = np.abs(fl - fp)
    if colour:
        d, motion = channel_max(d), channel_max(motion)
    fg = (d > c.diff_threshold).astype(np.uint8)
    k3 = np.ones((3, 3), np.uint8)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, k3)
    fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, k3, iterations=2)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
    skin = skin_mask(last, c) if colour else None
    found = (_component_candidate(labels, stats[i], i, motion, skin, c) for i in range(1, n))
    out = [cd for cd in found if cd is not None]
    out.sort(key=lambda cd: -cd.score)
    return out[: c.max_candidates]


def _component_candidate(labels: np.ndarray, stat: np.ndarray, i: int, motion: np.ndarray,
                         skin: np.ndarray | None, c: DetectConfig) -> Candidate | None:
    """The scored :class:`Candidate` of foreground component ``i`` (its palm part when a forearm
    runs to the border or it is too large for a hand), or None when implausible."""
    H, W = labels.shape
    max_area = c.max_area_frac * H * W
    x, y, w, h, a = (int(v) for v in stat)
    if a < c.min_area_px:
        return None
    comp = labels[y:y + h, x:x + w] == i
    part = _palm_part(comp, (x, y), (W, H))
    if part is None:
        return None
    roundness = min(np.pi * part[2] ** 2 / a, 1.0)
    centre = None
    if a > max_area or border_entry(comp, (x, y), (W, H)) is not None:
        # A hand with its forearm running to the border: the candidate is the palm part.
        (x, y, w, h), comp, r, centre = part
        a = int(comp.sum())
        if a < c.min_area_px or a > max_area:
            return None
        roundness = min(np.pi * r ** 2 / a, 1.0)
    pad = max(2, int(0.3 * max(w, h)))
    x0, y0, x1, y1 = max(x - pad, 0), max(y - pad, 0), min(x + w + pad, W), min(y + h + pad, H)
    mot = float(motion[y0:y1, x0:x1].mean())
    if mot < c.min_motion:
        return None
    sk = float(np.count_nonzero(skin[y:y + h, x:x + w][comp]) / a) if skin is not None else 1.0
    if skin is not None and sk < 0.3:
        return None
    compact = float(a / (np.pi / 4 * w * h))
    # Roundness (inscribed disk / area) prefers the palm to pieces of the forearm.
    score = mot * sk * min(compact, 1.0) * roundness * np.sqrt(a)
    if centre is None:
        ys, xs = np.nonzero(comp)
        centre = np.array([x + xs.mean(), y + ys.mean()])
    return Candidate((x, y, w, h), centre, float(a),
                     comp.astype(np.uint8) * 255, score, mot, sk, compact)


def _palm_part(comp: np.ndarray, origin: tuple[int, int], size: tuple[int, int]
               ) -> tuple[tuple[int, int, int, int], np.ndarray, float, np.ndarray] | None:
    """Box (x, y, w, h), mask, palm radius (px) and (2,) palm centre (image px) of the palm part
    of a blob (forearm cut away), or None."""
    m = fill_holes(cv2.copyMakeBorder(comp.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0))
    m = m[1:-1, 1:-1]
    palm = palm_of_mask(m, border_entry(m, origin, size))
    if palm is None or palm.area < 4:
        return None
    ys, xs = np.nonzero(palm.hand)
    x0, y0, x1, y1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
    box = (int(origin[0] + x0), int(origin[1] + y0), int(x1 - x0), int(y1 - y0))
    return box, palm.hand[y0:y1, x0:x1] > 0, palm.radius, palm.centre + origin


def clean_background(frames: Sequence[np.ndarray | None], cand: Candidate) -> np.ndarray:
    """(H, W) float32 grey background behind the hand, from the detection frames.

    The last frame shows the background everywhere except under the hand (``cand``), where
    the median of the frames does (the hand has moved away from there); the median alone would
    still show the hand where it rested at the start.
    """
    good = [f if f.ndim == 2 else cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames if f is not None]
    last = good[-1].astype(np.float32)
    med = median_of_frames(good[:: max(1, len(good) // 15)])
    a, b = last[::8, ::8].reshape(-1), med[::8, ::8].reshape(-1)
    ok = b > 10
    gain = float(np.median(a[ok] / b[ok])) if np.any(ok) else 1.0
    out = last.copy()
    box = median_box(cand.roi, last.shape)
    out[box] = med[box] * gain
    return out


def median_box(roi: tuple[int, int, int, int], shape: tuple[int, ...]) -> tuple[slice, slice]:
    """(rows, columns) of the box about a detection's ``roi`` (x, y, w, h) where
    :func:`clean_background` shows the median of the frames (grown by half the ROI's larger side,
    at least 4 px, clipped to the (H, W) ``shape``): the background there is not confirmed (the
    hand may have rested in it for most of the frames)."""
    x, y, w, h = roi
    pad = max(4, max(w, h) // 2)
    H, W = shape[:2]
    return slice(max(y - pad, 0), min(y + h + pad, H)), slice(max(x - pad, 0), min(x + w + pad, W))
