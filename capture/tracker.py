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

import copy
from collections import deque
from collections.abc import Callable

import cv2
import numpy as np
from trajsig.capture.blob_centre import edge_ellipse, fill_holes, hull_blob, moments_centre
from trajsig.capture.blob_labels import components_with_stats
from trajsig.capture.detect import median_box
from trajsig.capture.errors import CaptureError
from trajsig.capture.palm import Palm, border_entry, palm_of_mask
from trajsig.capture.sources import looks_grey
from trajsig.capture.static_background import StaticBackground, levels_f32
from trajsig.capture.tracker_types import (
    Observation,
    TrackerConfig,
    check_roi,
    clip_rect,
    mirrored_history,
    predict_constant_velocity,
)

__all__ = ["Observation", "TrackerConfig", "ViewTracker", "check_roi"]

#: Plausible hand-part area of a blob with a forearm, relative to the running reference.
ARM_AREA_BAND = (0.4, 2.0)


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
        self._bg: StaticBackground | None = None
        self._use_bg = False                        # the background replaces the colour model
        self._palms: dict[int, tuple[Palm, np.ndarray, bool] | None] = {}
        self._proposed: tuple[np.ndarray, int, tuple] | None = None  # propose()'s measurement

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
        (e.g. from :func:`capture.detect.clean_background`) for the background model; where the
        colour model segments (:meth:`_colour_background`) it is only size-checked (the model is
        this frame in colour, as that background is outside the median box, which stays unknown).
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
        self._k = k = (3, 3) if not self.mono else (5, 1)
        hf = cv2.GaussianBlur(hf.reshape(hf.shape[0], -1) if not self.mono else hf.reshape(1, -1), k, 0)
        hb = cv2.GaussianBlur(hb.reshape(hb.shape[0], -1) if not self.mono else hb.reshape(1, -1), k, 0)
        self._pf, self._pb = hf / hf.sum(), hb / max(hb.sum(), 1.0)
        self._set_lut()
        bg_opt = self.config.background
        self._use_bg = self._needs_background(feat, valid, fg, bg) if bg_opt is None else bg_opt
        self._reset_state(img, (x, y, w, h))
        if background is not None:
            if background.shape != (H, W):
                raise CaptureError("background image size differs from the frame")
            known, colour = np.ones((H, W), bool), self._colour_background()
            if colour:         # only the split of a merged blob uses it, so it must be sure
                known[median_box((x, y, w, h), (H, W))] = False
            self._bg = StaticBackground(levels_f32(img, True) if colour else background, known)
        return self._observe(img, init=True)

    def _set_lut(self) -> None:
        """Look-up table p(hand | colour) from the hand and scene histograms."""
        pf, pb = self._pf, self._pb
        # Bayes ratio with a background prior weight of 2: a colour must be at least twice as
        # typical of the hand as of the scene to count as hand.
        ratio = pf / (pf + 2.0 * pb + 1e-12)
        ratio[pf < 0.02 * pf.max()] = 0.0
        lut = (255.0 * ratio).astype(np.float32)
        self._lut = lut.reshape(-1, 1) if self.mono else lut

    def _adapt_colour(self, crop: np.ndarray, hand: np.ndarray, box: tuple[int, int, int, int]) -> None:
        """Blend the hand's colour histogram slowly (rate ``colour_rate``) towards the hand pixels
        just found (white balance, exposure and shading drift)."""
        rate = self.config.colour_rate
        if rate <= 0 or self.mono or self._use_bg:
            return
        x0, y0, x1, y1 = box
        feat, valid = self._features(crop[y0:y1, x0:x1])
        m = (hand > 0).astype(np.uint8) * 255
        if valid is not None:
            m &= valid
        h = self._hist(feat, m)
        if h.sum() < 20:
            return
        h = cv2.GaussianBlur(h.reshape(h.shape[0], -1), self._k, 0)
        self._pf = (1 - rate) * self._pf + rate * h / h.sum()
        self._set_lut()

    def _needs_background(self, feat: np.ndarray, valid: np.ndarray | None, fg: np.ndarray, bg: np.ndarray
                          ) -> bool:
        """Automatic background-model switch: always for monochrome frames; for colour frames
        when the learnt colour model does not separate the hand from the scene (a skin-toned desk
        or wall: the scene's mean p(hand) exceeds a quarter of the hand's)."""
        if self.mono:
            return True
        bp = self._backproject(feat, valid)
        p_hand = float(bp[fg > 0].mean()) if np.any(fg) else 0.0
        p_scene = float(bp[bg > 0].mean()) if np.any(bg) else 0.0
        return p_scene > 0.25 * p_hand

    def _colour_background(self) -> bool:
        """The one rule: a colour static background where the colour model segments."""
        return not (self.mono or self._use_bg)

    def _init_area_ok(self, a: float) -> bool:
        _, _, w, h = self._window
        return a <= 2.0 * w * h

    def _reset_state(self, img: np.ndarray, window: tuple[int, int, int, int], keep_bg: bool = False
                     ) -> None:
        self._window = window
        if not (keep_bg and self._bg is not None):     # a restart keeps the background model
            self._bg = StaticBackground.from_frame(img, window, self._colour_background())
        if not keep_bg:
            self._areas.clear()             # a restart keeps the hand's reference area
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

    def reversed_in_time(self) -> ViewTracker:
        """A copy of this tracker for a pass run backwards in time (:mod:`capture.backfill`), from
        the frame before the last two: predicted from this tracker's centres of frames F and F - 1
        (F the current frame), velocity reversed (:func:`capture.tracker_types.mirrored_history`);
        the colour model, background, window and reference area are this tracker's (the copy goes
        on learning on its own)."""
        twin = copy.deepcopy(self, {id(self._proposed): None})  # a held frame: stale for the copy
        twin._history = mirrored_history(self._history, self._frame_no)
        return twin

    # --- tracking -------------------------------------------------------------------------
    def predict(self) -> np.ndarray | None:
        """(2,) predicted centre for the current frame (constant velocity), or None."""
        return predict_constant_velocity(self._history, self._frame_no, 8)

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
        # update() of the same frame in the same state reuses it (no second segmentation)
        self._proposed = (img, self._frame_no + 1, m)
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
        return clip_rect(cx - margin, cy - margin, cx + margin, cy + margin, W, H)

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
        g = levels_f32(crop, self._bg.colour)
        gain, d, kn = self._bg.difference(g, search)
        dimg = None
        if self._use_bg:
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
        # component of plausible size separates, as long as something too large was there. First
        # the static object it touches is taken out with the background model (its pixels within
        # bg_threshold of the background), then the threshold is raised.
        split = np.isfinite(ref) and not self._use_bg
        tries = [c.bp_threshold] + ([c.bp_threshold] + [t for t in (160, 192, 224) if t > c.bp_threshold]
                                    if split else [])
        for k, thr in enumerate(tries):
            if k == 1:
                bp = np.where(kn & (d < c.bg_threshold), 0, bp).astype(np.uint8)
            seg = (bp >= thr).astype(np.uint8)
            seg = cv2.morphologyEx(seg, cv2.MORPH_OPEN, self._kernel)
            n, labels, stats, cents = components_with_stats(seg)
            cands = self._candidates(n, labels, stats, cents, (sx, sy), ref, pred, init)
            too_big = np.isfinite(ref) and np.any(stats[1:, cv2.CC_STAT_AREA] > c.area_max_ratio * ref)
            if cands or not too_big:
                break
        return search, crop, bp, g, gain, dimg, labels, stats, cents, cands

    def _candidates(self, n: int, labels: np.ndarray, stats: np.ndarray, cents: np.ndarray,
                    origin: tuple[int, int], ref: float, pred: np.ndarray, init: bool
                    ) -> list[tuple[int, np.ndarray, float]]:
        """Components of plausible area near the prediction: (label, centre px, distance), nearest
        first. A component too large for the hand (a forearm attached) is judged by its palm
        (:mod:`capture.palm`): its centre and hand-part area."""
        c = self.config
        cands = []
        self._palms = {}
        # With the background model a shaded hand may come in pieces: smaller ones pass (hull checked later).
        lo = 0.2 if self._use_bg else c.area_min_ratio
        for i in range(1, n):
            a = float(stats[i, cv2.CC_STAT_AREA])
            if a < c.min_area_px:
                continue
            cent = cents[i] + origin
            too_big = (a > c.area_max_ratio * ref) if np.isfinite(ref) else not self._init_area_ok(a)
            lo_i, hi_i = lo, c.area_max_ratio
            if too_big:
                palm = self._component_palm(labels, stats, i, origin)
                if palm is None or not palm[2]:
                    continue
                # The hand part's area follows the palm radius squared: a wider band.
                a, cent = palm[0].area, palm[0].centre + palm[1] + origin
                lo_i, hi_i = ARM_AREA_BAND
            if np.isfinite(ref) and not (lo_i * ref <= a <= hi_i * ref):
                continue
            if not np.isfinite(ref) and not self._init_area_ok(a):
                continue
            dist = float(np.hypot(cent[0] - pred[0], cent[1] - pred[1]))
            # Gate the jump: the hand cannot be far from the prediction (wider after losses).
            if not init and np.isfinite(ref) and dist > (3.0 + 3.0 * self._n_lost) * np.sqrt(ref):
                continue
            cands.append((i, cent, dist))
        cands.sort(key=lambda cd: cd[2])
        return cands

    def _component_palm(self, labels: np.ndarray, stats: np.ndarray, i: int, origin: tuple[int, int]
                        ) -> tuple[Palm, np.ndarray, bool] | None:
        """Palm of component ``i`` of the search crop (cached per measurement), the (2,) offset
        of its mask in the crop, and whether the blob carries an arm (then the palm is the hand)."""
        if i in self._palms:
            return self._palms[i]
        bx, by, bw, bh = (int(v) for v in stats[i, :4])
        comp = (labels[by:by + bh, bx:bx + bw] == i).astype(np.uint8)
        comp = fill_holes(cv2.copyMakeBorder(cv2.morphologyEx(comp, cv2.MORPH_CLOSE, self._kernel),
                                             1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0))[1:-1, 1:-1]
        # Where the arm enters: the image border, or the search region's edge (the forearm runs
        # on out of the region searched).
        sh, sw = labels.shape
        entry = border_entry(comp, (bx, by), (sw, sh))
        palm = palm_of_mask(comp, entry)
        if palm is None:
            self._palms[i] = None
            return None
        # The palm stands for the hand when part of the blob lies outside the hand disk: with the
        # colour model always (spread fingers, the forearm cut off: their centroid was 12 px off
        # the palm); with the background model (pieces of a shaded hand) only when the blob runs
        # on to the border or is too large for the hand alone (a forearm).
        ref, area, c = self.reference_area, float(comp.sum()), self.config
        too_big = area > c.area_max_ratio * ref if np.isfinite(ref) else not self._init_area_ok(area)
        arm = palm.cut and (entry is not None or too_big or not self._use_bg)
        self._palms[i] = (palm, np.array([bx, by], dtype=np.float64), arm)
        return self._palms[i]

    def _observe(self, img: np.ndarray, init: bool = False,
                 accept: Callable[[np.ndarray], bool] | None = None) -> Observation:
        c = self.config
        pr, self._proposed = self._proposed, None
        m = pr[2] if pr is not None and not init and pr[0] is img and pr[1] == self._frame_no \
            else self._measure(img, init)
        if m is None:
            return self._lost(self._search_rect())
        search, crop, bp, g, gain, dimg, labels, stats, cents, cands = m
        sx, sy = search[:2]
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
        palm = self._component_palm(labels, stats, best, (sx, sy))
        blob = (labels == best).astype(np.uint8)
        radius = float("nan") if palm is None else palm[0].radius
        arm = palm is not None and palm[2]
        if arm:
            # A forearm or fingers attached: the hand is the palm part of the blob.
            pm, (ox, oy) = palm[0], (int(palm[1][0]), int(palm[1][1]))
            hy, hx = np.nonzero(pm.hand)
            x0, y0, x1, y1 = ox + hx.min(), oy + hy.min(), ox + hx.max() + 1, oy + hy.max() + 1
            filled = pm.hand[y0 - oy:y1 - oy, x0 - ox:x1 - ox]
            bpm = np.zeros_like(bp)
            bpm[y0:y1, x0:x1] = bp[y0:y1, x0:x1] * filled
            box, win = cv2.CamShift(bpm, (x0, y0, x1 - x0, y1 - y0), crit)
            (cx, cy), area = pm.centre + palm[1] + (sx, sy), pm.area
            bps = bp[y0:y1, x0:x1].astype(np.float64) / 255.0
            if dimg is not None:
                bps = np.maximum(bps, filled.astype(np.float64))
        else:
            box, win = cv2.CamShift(bpm, (int(bx), int(by), int(bw), int(bh)), crit)
        if not arm and dimg is not None:
            hull = hull_blob(labels, stats, cents, best, ref)
            if hull is None:
                return self._lost(search)
            (cx, cy), area, (x0, y0, x1, y1), filled = hull
            ell = edge_ellipse(filled, dimg[y0:y1, x0:x1], (cx - x0, cy - y0), c.bg_threshold, ref)
            if ell is not None:
                cx, cy = ell[0] + x0, ell[1] + y0
            cx, cy = cx + sx, cy + sy
            bps = bp[y0:y1, x0:x1].astype(np.float64) / 255.0
        elif not arm:
            cx, cy, area, (x0, y0, x1, y1), filled, bps = moments_centre(bp, labels, stats, best)
            if area <= 0:
                return self._lost(search)
            cx, cy = cx + sx, cy + sy
        # Confidence: back-projection mass in the component, area sanity, aspect sanity.
        mass = float(bps[filled > 0].mean()) if np.any(filled) else 0.0
        scale = 0.8 if arm else 0.4
        area_q = 1.0 if not np.isfinite(ref) else float(np.exp(-abs(np.log(area / ref)) / scale))
        (bw_, bh_) = box[1]
        aspect = min(bw_, bh_) / max(bw_, bh_, 1e-6)
        aspect_q = float(np.clip(aspect / 0.3, 0.0, 1.0))
        conf = mass * area_q * aspect_q
        band = ARM_AREA_BAND if arm else (c.area_min_ratio, c.area_max_ratio)
        if np.isfinite(ref) and not (band[0] * ref <= area <= band[1] * ref):
            conf = min(conf, 0.5 * c.min_confidence)
        if conf < c.min_confidence:
            return self._lost(search, conf, area)
        self._n_lost = 0
        # Keep the hand out of the background, and the forearm when it runs to the border.
        at_edge = border_entry(blob, (0, 0), (search[2], search[3])) is not None
        hand = blob.copy() if arm and palm[0].cut and at_edge else np.zeros_like(blob)
        hand[y0:y1, x0:x1] |= filled
        hand = cv2.dilate(hand, np.ones((7, 7), np.uint8), iterations=2)
        self._bg.update(g, search, hand == 0, gain, c.bg_rate)
        self._adapt_colour(crop, filled, (x0, y0, x1, y1))
        self._areas.append(area)
        centre = np.array([cx, cy])
        self._history.append((self._frame_no, centre))
        wx, wy, ww, wh = win
        self._window = (int(wx + sx), int(wy + sy), max(int(ww), 4), max(int(wh), 4))
        gbox = ((float(box[0][0] + sx), float(box[0][1] + sy)), (float(box[1][0]), float(box[1][1])),
                float(box[2]))
        return Observation(centre, np.array(gbox[0]), self._window, gbox, conf, area, False, search, radius)
