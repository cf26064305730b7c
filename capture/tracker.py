"""CamShift hand tracker for one view, with a sub-pixel blob centre, confidence and re-acquisition.

Per frame, inside a search region around the prediction (constant velocity):

1. back-project a *discriminative* histogram — hue–saturation (colour) or intensity (monochrome)
   — learnt at initialisation as p(hand | colour) = h_hand / (h_hand + h_background), masked by
   saturation/value limits as in OpenCV's ``camshift.py`` sample;
2. segment: threshold the back-projection at 1/2, clean it morphologically and take the
   connected components whose area is plausible for the hand (relative to a running reference);
   the component nearest the prediction wins;
3. run ``cv2.CamShift`` from that component's box (the tracked window and its rotated box);
4. sub-pixel centre: the area centroid of the segmented component (holes filled), with a soft
   boundary (partial back-projection values on the one-pixel rim), so shading inside the hand
   does not move it; CamShift's own window centroid is kept as ``camshift_centre`` (it is biased
   towards the lit side of a shaded hand);
5. confidence from the back-projection mass, the area against its running reference and the
   box aspect ratio; below threshold the frame is *lost* (centre NaN), the search region widens
   frame by frame (to the whole image) until the hand is re-detected.

Pixel coordinates: origin at the centre of the top-left pixel (OpenCV), x right, y down.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.capture.blob_centre import edge_ellipse, hull_blob, moments_centre
from trajsig.capture.errors import CaptureError
from trajsig.capture.sources import looks_grey


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker parameters.

    Attributes:
        hue_bins, sat_bins: hue–saturation histogram size (colour); grey_bins: intensity bins (mono).
        s_min, v_min, v_max: saturation/value mask (0..255) for colour frames.
        bp_threshold: back-projection threshold (0..255) for segmentation (128 = p(hand) > 1/2).
        bp_blur: Gaussian sigma (px) applied to the back-projection before segmentation; evens
            out colour noise and the blocky chroma of JPEG/MPEG-compressed video (0 = off).
        search_margin: search region = window grown by this many window sizes on each side.
        lost_growth: window sizes added to the margin per lost frame.
        redetect_after: after this many lost frames the whole frame is searched.
        area_min_ratio, area_max_ratio: plausible component area relative to the reference.
        min_confidence: frames with lower confidence are lost.
        min_area_px: smallest component accepted as a hand (px²).
        camshift_iters: CamShift iterations (criteria count, eps 0.1 px).
        background: use a static-camera background model (difference to a per-pixel background
            learnt where the hand is not) for segmentation where that background is known;
            None = automatic (on for monochrome frames, where an intensity histogram alone cannot
            separate the hand from a grey background of the same brightness).
        bg_threshold: grey-level difference (0..255, after flicker compensation) that counts as
            foreground; bg_rate: background update rate per frame (0..1].
    """

    hue_bins: int = 30
    sat_bins: int = 32
    grey_bins: int = 64
    s_min: int = 30
    v_min: int = 25
    v_max: int = 255
    bp_threshold: int = 128
    bp_blur: float = 1.0
    search_margin: float = 1.0
    lost_growth: float = 0.75
    redetect_after: int = 8
    area_min_ratio: float = 0.6
    area_max_ratio: float = 1.6
    min_confidence: float = 0.35
    min_area_px: int = 40
    camshift_iters: int = 10
    background: bool | None = None
    bg_threshold: float = 8.0
    bg_rate: float = 0.5

    def __post_init__(self) -> None:
        if not 0 < self.bp_threshold < 255:
            raise CaptureError("bp_threshold must be in 1..254")
        if not 0 < self.area_min_ratio < 1 < self.area_max_ratio:
            raise CaptureError("need 0 < area_min_ratio < 1 < area_max_ratio")


@dataclass(frozen=True)
class Observation:
    """The tracker's result for one frame of one view.

    Attributes:
        centre: (2,) sub-pixel hand centre (px), NaN when lost.
        camshift_centre: (2,) CamShift rotated-box centre (px), NaN when lost.
        window: (x, y, w, h) CamShift window (px) or None.
        box: CamShift rotated box ((cx, cy), (w, h), angle_deg) or None.
        confidence: 0..1; area: segmented hand area (px²); lost: no usable measurement.
        search: (x, y, w, h) search region used.
        radius: palm radius (px; the maximum of the blob's distance transform), NaN if unknown.
    """

    centre: np.ndarray
    camshift_centre: np.ndarray
    window: tuple[int, int, int, int] | None
    box: tuple[tuple[float, float], tuple[float, float], float] | None
    confidence: float
    area: float
    lost: bool
    search: tuple[int, int, int, int]
    radius: float = float("nan")


def _clip_rect(x0: float, y0: float, x1: float, y1: float, w: int, h: int) -> tuple[int, int, int, int]:
    a, b = max(int(np.floor(x0)), 0), max(int(np.floor(y0)), 0)
    c, d = min(int(np.ceil(x1)), w), min(int(np.ceil(y1)), h)
    return a, b, max(c - a, 0), max(d - b, 0)


def check_roi(roi: tuple[float, float, float, float], image_size: tuple[int, int], name: str = "ROI"
              ) -> tuple[int, int, int, int]:
    """Validate an (x, y, w, h) ROI against (width, height); raises :class:`CaptureError`."""
    if len(roi) != 4:
        raise CaptureError(f"{name} must be x,y,w,h")
    x, y, w, h = (round(v) for v in roi)
    W, H = image_size
    if w < 4 or h < 4:
        raise CaptureError(f"{name} {x},{y},{w},{h} is smaller than 4x4 pixels")
    if x < 0 or y < 0 or x + w > W or y + h > H:
        raise CaptureError(f"{name} {x},{y},{w},{h} lies outside the {W}x{H} frame")
    return x, y, w, h


class ViewTracker:
    """CamShift tracker of one hand in one view (colour or monochrome frames)."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self._lut: np.ndarray | None = None
        self.mono = False
        self._window: tuple[int, int, int, int] | None = None
        self._areas: deque[float] = deque(maxlen=15)
        self._history: deque[tuple[int, np.ndarray]] = deque(maxlen=3)
        self._frame_no = 0
        self._n_lost = 0
        self._size: tuple[int, int] | None = None
        self._kernel = np.ones((3, 3), np.uint8)
        self._bg: np.ndarray | None = None          # (H, W) float32 background grey levels
        self._known: np.ndarray | None = None       # (H, W) bool: background observed there

    # --- features -------------------------------------------------------------------------
    def _features(self, img: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(feature image for calcBackProject, validity mask or None)."""
        c = self.config
        if self.mono:
            g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            return g, None
        hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
        mask = cv2.inRange(hsv, (0, c.s_min, c.v_min), (180, 255, c.v_max))
        return hsv, mask

    def _hist(self, feat: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        c = self.config
        if self.mono:
            h = cv2.calcHist([feat], [0], mask, [c.grey_bins], [0, 256])
        else:
            h = cv2.calcHist([feat], [0, 1], mask, [c.hue_bins, c.sat_bins], [0, 180, 0, 256])
        return h.astype(np.float64)

    def _backproject(self, feat: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        if self.mono:
            bp = cv2.calcBackProject([feat], [0], self._lut, [0, 256], 1)
        else:
            bp = cv2.calcBackProject([feat], [0, 1], self._lut, [0, 180, 0, 256], 1)
            bp &= mask
        return bp

    # --- initialisation -------------------------------------------------------------------
    def initialise(self, img: np.ndarray, roi: tuple[float, float, float, float],
                   hand_mask: np.ndarray | None = None, background: np.ndarray | None = None) -> Observation:
        """Learn the hand's histogram from ``roi`` = (x, y, w, h) in ``img`` and observe it.

        ``hand_mask`` (same size as the ROI, uint8) optionally selects the hand pixels inside
        the ROI; otherwise the central ellipse of the ROI is used. The background histogram
        is the rest of the frame. ``background`` optionally gives the (H, W) grey background
        (e.g. from :func:`capture.detect.clean_background`) for the background model.
        """
        if img is None or img.ndim not in (2, 3):
            raise CaptureError("cannot initialise the tracker on an empty frame")
        H, W = img.shape[:2]
        self._size = (W, H)
        x, y, w, h = check_roi(roi, (W, H))
        self.mono = looks_grey(img)
        feat, valid = self._features(img)
        fg = np.zeros((H, W), np.uint8)
        if hand_mask is not None:
            fg[y:y + h, x:x + w] = (np.asarray(hand_mask) > 0).astype(np.uint8) * 255
        else:
            cv2.ellipse(fg, (x + w // 2, y + h // 2), (max(w // 2 - 1, 1), max(h // 2 - 1, 1)), 0, 0, 360,
                        255, -1)
        bg = np.full((H, W), 255, np.uint8)
        pad = max(w, h) // 4 + 2
        bg[max(y - pad, 0):y + h + pad, max(x - pad, 0):x + w + pad] = 0
        if valid is not None:
            fg &= valid
            bg &= valid
        hf = self._hist(feat, fg)
        hb = self._hist(feat, bg)
        if hf.sum() < 10:
            raise CaptureError(f"ROI {x},{y},{w},{h} holds no usable hand pixels (too dark or grey)")
        # Smooth both histograms a little (noise, small appearance changes), then Bayes ratio.
        k = (3, 3) if not self.mono else (5, 1)
        hf = cv2.GaussianBlur(hf.reshape(hf.shape[0], -1) if not self.mono else hf.reshape(1, -1), k, 0)
        hb = cv2.GaussianBlur(hb.reshape(hb.shape[0], -1) if not self.mono else hb.reshape(1, -1), k, 0)
        pf = hf / hf.sum()
        pb = hb / max(hb.sum(), 1.0)
        # Bayes ratio with a background prior weight of 2: a colour must be at least twice as
        # typical of the hand as of the scene to count as hand.
        ratio = pf / (pf + 2.0 * pb + 1e-12)
        ratio[pf < 0.02 * pf.max()] = 0.0
        lut = (255.0 * ratio).astype(np.float32)
        self._lut = lut.reshape(-1, 1) if self.mono else lut
        self._reset_state(img, (x, y, w, h))
        if self._bg is not None and background is not None:
            if background.shape != (H, W):
                raise CaptureError("background image size differs from the frame")
            self._bg = np.asarray(background, dtype=np.float32).copy()
            self._known[:] = True
        return self._observe(img, init=True)

    def _init_area_ok(self, a: float) -> bool:
        _, _, w, h = self._window
        return a <= 2.0 * w * h

    def _reset_state(self, img: np.ndarray, window: tuple[int, int, int, int], keep_bg: bool = False
                     ) -> None:
        c = self.config
        H, W = img.shape[:2]
        x, y, w, h = window
        pad = max(w, h) // 4 + 2
        self._window = (x, y, w, h)
        use_bg = self.mono if c.background is None else c.background
        if keep_bg and self._bg is not None:
            pass
        elif use_bg:
            g = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            self._bg = g.astype(np.float32)
            self._known = np.ones((H, W), bool)
            self._known[max(y - pad, 0):y + h + pad, max(x - pad, 0):x + w + pad] = False
        else:
            self._bg = self._known = None
        self._areas.clear()
        self._history.clear()
        self._n_lost = 0
        self._frame_no = 0

    def restart(self, img: np.ndarray, window: tuple[float, float, float, float]) -> Observation:
        """Keep the learnt histogram; restart tracking at ``window`` (x, y, w, h) in ``img``."""
        if self._lut is None:
            raise CaptureError("tracker used before initialise()")
        if (img.shape[1], img.shape[0]) != self._size:
            raise CaptureError(f"frame size {img.shape[1]}x{img.shape[0]} differs from {self._size}")
        self._reset_state(img, check_roi(window, self._size), keep_bg=True)
        return self._observe(img, init=True)

    @property
    def initialised(self) -> bool:
        return self._lut is not None

    @property
    def window(self) -> tuple[int, int, int, int] | None:
        """Current CamShift window (x, y, w, h) in pixels."""
        return self._window

    @property
    def reference_area(self) -> float:
        return float(np.median(self._areas)) if self._areas else float("nan")

    def reset_motion(self) -> None:
        """Forget the motion history (after a time reversal, e.g. a backward pass)."""
        self._history.clear()

    # --- tracking -------------------------------------------------------------------------
    def predict(self) -> np.ndarray | None:
        """(2,) predicted centre for the current frame (constant velocity), or None."""
        if not self._history:
            return None
        k1, p1 = self._history[-1]
        if len(self._history) >= 2:
            k0, p0 = self._history[-2]
            if k1 > k0:
                ahead = min(self._frame_no - k1, 8)     # do not extrapolate a loss for long
                return p1 + (p1 - p0) / (k1 - k0) * ahead
        return p1

    def update(self, img: np.ndarray | None, accept: Callable[[np.ndarray], bool] | None = None
               ) -> Observation:
        """Track in the next frame; ``None`` (an unreadable frame) counts as a lost frame.

        ``accept`` optionally filters candidate blobs by their (2,) centroid (px), e.g. to
        those near the epipolar line of the other view's centre.
        """
        if self._lut is None or self._window is None:
            raise CaptureError("tracker used before initialise()")
        self._frame_no += 1
        if img is None:
            return self._lost(self._search_rect())
        if (img.shape[1], img.shape[0]) != self._size:
            raise CaptureError(f"frame size {img.shape[1]}x{img.shape[0]} differs from {self._size}")
        return self._observe(img, accept=accept)

    @property
    def n_lost(self) -> int:
        """Consecutive lost frames so far (0 while tracking)."""
        return self._n_lost

    def propose(self, img: np.ndarray | None) -> list[tuple[np.ndarray, float]]:
        """Candidate blobs ``(centroid (2,) px, distance to prediction px)`` for the *next* frame
        ``img``, nearest first, without changing the tracker's state."""
        if img is None or self._lut is None:
            return []
        self._frame_no += 1
        try:
            m = self._measure(img, False)
        finally:
            self._frame_no -= 1
        if m is None:
            return []
        return [(cent, d) for _, cent, d in m[-1]]

    def mark_lost(self) -> None:
        """Declare the current target wrong (e.g. it broke the stereo constraint): re-acquire."""
        self._n_lost = max(self._n_lost, 1)
        self._history.clear()

    def _search_rect(self) -> tuple[int, int, int, int]:
        c = self.config
        W, H = self._size
        x, y, w, h = self._window
        pred = self.predict()
        cx, cy = (x + w / 2, y + h / 2) if pred is None else (pred[0], pred[1])
        s = max(w, h)
        # Widen linearly while lost (the hand moves on), then to the whole frame (re-detection).
        margin = s * (0.5 + c.search_margin + c.lost_growth * self._n_lost)
        if self._n_lost > c.redetect_after:
            margin = float(max(W, H))
        return _clip_rect(cx - margin, cy - margin, cx + margin, cy + margin, W, H)

    def _lost(self, search: tuple[int, int, int, int], conf: float = 0.0, area: float = 0.0) -> Observation:
        self._n_lost += 1
        nan = np.full(2, np.nan)
        return Observation(nan, nan.copy(), None, None, conf, area, True, search)

    def _measure(self, img: np.ndarray, init: bool):
        """Search region, back-projection, labels, stats, and gated candidates (nearest first)."""
        c = self.config
        sx, sy, sw, sh = search = self._search_rect()
        if sw < 4 or sh < 4:
            return None
        crop = img[sy:sy + sh, sx:sx + sw]
        feat, valid = self._features(crop)
        bp = self._backproject(feat, valid)
        if c.bp_blur > 0:
            bp = cv2.GaussianBlur(bp, (0, 0), c.bp_blur)
        gain, g, dimg = 1.0, None, None
        if self._bg is not None:
            g = (crop if crop.ndim == 2 else cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)).astype(np.float32)
            bgc = self._bg[sy:sy + sh, sx:sx + sw]
            kn = self._known[sy:sy + sh, sx:sx + sw]
            if np.count_nonzero(kn) > 50:
                r = g[kn][::3] / np.maximum(bgc[kn][::3], 8.0)
                gain = float(np.median(r))
            d = np.abs(g - gain * bgc)
            soft_bg = np.clip((d - 0.5 * c.bg_threshold) / c.bg_threshold, 0.0, 1.0) * 255.0
            bp = np.where(kn, soft_bg, bp).astype(np.uint8)
            dimg = np.where(kn, d, 0.0).astype(np.float32)
        ref = self.reference_area
        pred = self.predict()
        if pred is None:
            x, y, w, h = self._window
            pred = np.array([x + w / 2, y + h / 2])
        # The hand touching a background region of similar colour merges with it at the base
        # threshold; raise the threshold (the hand's own colours have the highest p(hand)) until a
        # component of plausible size separates, as long as something too large was there.
        thresholds = [c.bp_threshold] + ([t for t in (160, 192, 224) if t > c.bp_threshold]
                                         if np.isfinite(ref) and self._bg is None else [])
        for thr in thresholds:
            seg = (bp >= thr).astype(np.uint8)
            seg = cv2.morphologyEx(seg, cv2.MORPH_OPEN, self._kernel)
            n, labels, stats, cents = cv2.connectedComponentsWithStats(seg, connectivity=8)
            cands = self._candidates(n, stats, cents, (sx, sy), ref, pred, init)
            too_big = np.isfinite(ref) and np.any(stats[1:, cv2.CC_STAT_AREA] > c.area_max_ratio * ref)
            if cands or not too_big:
                break
        return search, crop, bp, g, gain, dimg, labels, stats, cents, cands

    def _candidates(self, n: int, stats: np.ndarray, cents: np.ndarray, origin: tuple[int, int], ref: float,
                    pred: np.ndarray, init: bool) -> list[tuple[int, np.ndarray, float]]:
        """Components of plausible area near the prediction: (label, centroid px, distance), nearest
        first."""
        c = self.config
        cands = []
        # With the background model a shaded hand may come in pieces (joined by a convex hull
        # later): accept smaller pieces here; the hull's area is checked by the confidence.
        lo = c.area_min_ratio if self._bg is None else 0.2
        for i in range(1, n):
            a = float(stats[i, cv2.CC_STAT_AREA])
            if a < c.min_area_px:
                continue
            if np.isfinite(ref) and not (lo * ref <= a <= c.area_max_ratio * ref):
                continue
            if not np.isfinite(ref) and not self._init_area_ok(a):
                continue
            cent = cents[i] + origin
            dist = float(np.hypot(cent[0] - pred[0], cent[1] - pred[1]))
            # Gate the jump: the hand cannot be far from the prediction (wider after losses).
            if not init and np.isfinite(ref) and dist > (3.0 + 3.0 * self._n_lost) * np.sqrt(ref):
                continue
            cands.append((i, cent, dist))
        cands.sort(key=lambda cd: cd[2])
        return cands

    def _observe(self, img: np.ndarray, init: bool = False,
                 accept: Callable[[np.ndarray], bool] | None = None) -> Observation:
        c = self.config
        m = self._measure(img, init)
        if m is None:
            return self._lost(self._search_rect())
        search, _crop, bp, g, gain, dimg, labels, stats, cents, cands = m
        sx, sy, sw, sh = search
        ref = self.reference_area
        if accept is not None:
            cands = [cd for cd in cands if accept(cd[1])]
        if not cands:
            return self._lost(search)
        best = cands[0][0]
        bw, bh = stats[best, cv2.CC_STAT_WIDTH], stats[best, cv2.CC_STAT_HEIGHT]
        bx, by = stats[best, cv2.CC_STAT_LEFT], stats[best, cv2.CC_STAT_TOP]
        # CamShift from the component's box (the tracked window, as in the paper).
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, c.camshift_iters, 0.1)
        bpm = bp.copy()
        bpm[labels != best] = bpm[labels != best] // 4     # de-emphasise other components
        box, win = cv2.CamShift(bpm, (int(bx), int(by), int(bw), int(bh)), crit)
        if dimg is not None:
            hull = hull_blob(labels, stats, cents, best, ref)
            if hull is None:
                return self._lost(search)
            (cx, cy), area, (x0, y0, x1, y1), filled = hull
            ell = edge_ellipse(filled, dimg[y0:y1, x0:x1], (cx - x0, cy - y0), c.bg_threshold, ref)
            if ell is not None:
                cx, cy = ell[0] + x0, ell[1] + y0
            cx, cy = cx + sx, cy + sy
            bps = bp[y0:y1, x0:x1].astype(np.float64) / 255.0
        else:
            cx, cy, area, (x0, y0, x1, y1), filled, bps = moments_centre(bp, labels, stats, best)
            if area <= 0:
                return self._lost(search)
            cx, cy = cx + sx, cy + sy
        # Confidence: back-projection mass in the component, area sanity, aspect sanity.
        mass = float(bps[filled > 0].mean()) if np.any(filled) else 0.0
        area_q = 1.0 if not np.isfinite(ref) else float(np.exp(-abs(np.log(area / ref)) / 0.4))
        (bw_, bh_) = box[1]
        aspect = min(bw_, bh_) / max(bw_, bh_, 1e-6)
        aspect_q = float(np.clip(aspect / 0.3, 0.0, 1.0))
        conf = mass * area_q * aspect_q
        if np.isfinite(ref) and not (c.area_min_ratio * ref <= area <= c.area_max_ratio * ref):
            conf = min(conf, 0.5 * c.min_confidence)
        if conf < c.min_confidence:
            return self._lost(search, conf, area)
        self._n_lost = 0
        if self._bg is not None:
            hand = np.zeros((sh, sw), np.uint8)
            hand[y0:y1, x0:x1] = filled
            hand = cv2.dilate(hand, np.ones((7, 7), np.uint8), iterations=2)
            upd = hand == 0
            bgc = self._bg[sy:sy + sh, sx:sx + sw]
            bgc[upd] += c.bg_rate * (g[upd] / gain - bgc[upd])
            self._known[sy:sy + sh, sx:sx + sw] |= upd
        self._areas.append(area)
        centre = np.array([cx, cy])
        self._history.append((self._frame_no, centre))
        wx, wy, ww, wh = win
        self._window = (int(wx + sx), int(wy + sy), max(int(ww), 4), max(int(wh), 4))
        gbox = ((float(box[0][0] + sx), float(box[0][1] + sy)), (float(box[1][0]), float(box[1][1])),
                float(box[2]))
        return Observation(centre, np.array(gbox[0]), self._window, gbox, conf, area, False, search)
