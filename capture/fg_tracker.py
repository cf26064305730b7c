"""Foreground-first hand tracker of one view: background model -> moving blob -> palm centre.

For static cameras (the usual webcam set-up) the hand with its forearm is the moving foreground.
Per frame:

1. the half-resolution :class:`capture.foreground.BackgroundModel` gives the foreground of the
   whole frame (cheap) and learns the background everywhere except under the tracked hand and
   forearm;
2. while tracking, the foreground is recomputed at full resolution in a window around the
   predicted palm (constant velocity) against a full-resolution background, and the palm of each
   blob there is a candidate (:func:`capture.hand_region.palm_candidates`); while lost, the
   candidates are the palms of the half-resolution blobs of the whole frame, each refined the same
   way at full resolution (no full-resolution whole-frame scan). A blob whose widest part lies
   farther than :data:`capture.palm.HAND_REACH_RADII` of its own radii from the blob's far end
   (a forearm seen wider than the palm) gives the peak within that reach as a second candidate;
   the tests (:mod:`capture.candidate_checks`: size, colour, motion, jump) and the stereo choice pick;
3. colour, where the frames have it, refines: a hue-saturation model of the hand (learnt from the
   palm pixels found, adapted slowly; no fixed hue range) scores each candidate, so a moving object
   of another colour (a card held in front of the hand) is not taken for it. Grey frames rely on the
   foreground and the palm's size alone;
4. the caller (:mod:`capture.fg_session`, with the stereo constraint) picks a candidate and
   :meth:`ForegroundViewTracker.commit` s it (or none: the view is lost);
5. ``cv2.CamShift`` on the hand-part likelihood (foreground x colour) gives the tracked window and
   its rotated box (the debug video draws them); the point is the palm centre.

While the track is confident, most frames are light ones (:mod:`capture.fg_light`): step 2's
window alone, step 1 and the whole-frame palm search skipped; any doubt brings the whole frame back.
Pixel coordinates: origin at the centre of the top-left pixel (OpenCV), x right, y down.
"""

from __future__ import annotations

import copy
from collections import Counter, deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from trajsig.capture import tracker_types
from trajsig.capture.blob_geometry import dilated_square, full_mask, is_blob_end, small_box, small_mask
from trajsig.capture.candidate_checks import CandidateChecks
from trajsig.capture.fg_light import LightConfig, LightFrames
from trajsig.capture.foreground import BackgroundModel, ForegroundConfig, above
from trajsig.capture.hand_colour import ColourConfig, HandColour
from trajsig.capture.hand_region import PalmCandidate, palm_candidates
from trajsig.capture.palm import HAND_REACH_RADII
from trajsig.capture.palm_template import PalmTemplate
from trajsig.capture.sources import looks_grey
from trajsig.capture.tracker_types import ForegroundView, Observation, clip_rect, predict_constant_velocity

_K3 = np.ones((3, 3), np.uint8)
_K5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


@dataclass(frozen=True)
class ForegroundTrackerConfig:
    """Foreground tracker parameters.

    Attributes:
        background: the background model's parameters.
        window_radii: half-size of the full-resolution window around a half-resolution palm, in
            palm radii.
        radius_band: plausible palm radius relative to the running reference (min, max).
        gate_radii: largest jump from the prediction, in palm radii (grows by as much per lost frame).
        min_motion: a candidate found while lost must have this fraction of its hand box changed
            within the last ``motion_frames`` frames (a still object put down has none; a slow
            hand changes along its outline).
        skin_min: a candidate whose colour score is below this fraction of the hand's own is not it.
        colour: the hand's colour model (:mod:`capture.hand_colour`).
        forget_after: lost frames after which the palm-size reference and the colour model are
            forgotten too (the track itself is dropped after 3); until then a candidate found
            again must have the hand's size and colour, so an occluder is not taken for it.
        keep_out_lost: lost frames during which the hand's last region (hand and moving forearm)
            is still kept out of the background (3 s at 30 fps).
        size_memory_band: after that, a candidate's palm radius must lie within this band about
            the median of every palm radius paired so far (the last 300; never forgotten: the
            hand's distance changes its size by far less than 2 x, a card in front of it is larger).
        second_palm_size: a blob's second palm (the DT peak within reach of its far end when its
            widest part lies farther: :func:`capture.palm.palms_of_mask`) must have the palm's
            size within this factor either way (:mod:`capture.candidate_checks`): 1.25 = the true
            palm's upward 99th percentile of radius / reference on the bench scenes (1.20) + 4 %,
            below a blob widened by the scene (1.29-1.45; docs/capture.md "A blob's second palm").
        light: when a frame may be a light one, the window about the prediction only
            (:mod:`capture.fg_light`).
    """

    background: ForegroundConfig = field(default_factory=ForegroundConfig)
    window_radii: float = 4.0
    radius_band: tuple[float, float] = (0.65, 1.5)
    gate_radii: float = 3.0
    min_motion: float = 0.15
    motion_frames: int = 15
    skin_min: float = 0.35
    colour: ColourConfig = field(default_factory=ColourConfig)
    forget_after: int = 8
    size_memory_band: tuple[float, float] = (0.5, 2.0)
    keep_out_lost: int = 90
    second_palm_size: float = 1.25
    light: LightConfig = field(default_factory=LightConfig)


class ForegroundViewTracker(CandidateChecks, LightFrames):
    """Foreground-first palm tracker of one static view (see the module docstring).

    Parameters
    ----------
    frames : sequence of ndarray
        The view's first frames (full resolution, some may be None), to learn the background from.
    config : ForegroundTrackerConfig, optional
    spread : sequence of ndarray, optional
        Frames spread over the whole recording (:mod:`capture.background_frames`): the background
        is learnt from them instead of ``frames``.
    """

    def __init__(self, frames: Sequence[np.ndarray | None], config: ForegroundTrackerConfig | None = None,
                 spread: Sequence[np.ndarray] | None = None) -> None:
        self.config = c = config or ForegroundTrackerConfig()
        good = [f for f in frames if f is not None]
        self.size = (good[0].shape[1], good[0].shape[0])
        self.mono = looks_grey(good[0])
        good = [self._as_view(f) for f in (spread or good)]
        self.scale = c.background.scale
        self.small = BackgroundModel([self._small(f) for f in good], c.background, spread=bool(spread))
        self.full = BackgroundModel(good, c.background, spread=bool(spread))
        self._history: deque[tuple[int, np.ndarray]] = deque(maxlen=3)
        self._radii: deque[float] = deque(maxlen=15)
        # every palm radius paired so far (the last 300), never forgotten: the hand's size band
        # after a long loss, so that an occluder or another object is not taken for it
        self._sizes: deque[float] = deque(maxlen=300)
        self._frame_no = -1
        self.n_lost = 1
        self._exclude: np.ndarray | None = None     # (h, w) bool half-resolution hand+forearm
        self._band = 0
        self.colour = HandColour(c.colour)
        self._hsv: dict[int, tuple[PalmCandidate, np.ndarray]] = {}  # this frame's HSV crops
        self._window: tuple[int, int, int, int] | None = None
        self._entry: np.ndarray | None = None       # where the forearm last entered (px)
        self._last_seen: np.ndarray | None = None   # the last palm committed (px)
        self._cur: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # frame, gain, small fg
        self._rejected: Counter[str] = Counter()    # this frame's candidates dropped, by test
        self._rejected_palms: list[tuple[float, float, float]] = []  # their (x, y, r) px
        self.template = PalmTemplate()

    # --- helpers ----------------------------------------------------------------------------------
    def _as_view(self, img: np.ndarray) -> np.ndarray:
        if self.mono and img.ndim == 3:
            return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        return img

    def _small(self, img: np.ndarray) -> np.ndarray:
        return cv2.resize(img, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_AREA)

    @property
    def reference_radius(self) -> float:
        """Running median palm radius (px), NaN before the first commit."""
        return float(np.median(self._radii)) if self._radii else float("nan")

    @property
    def tracking(self) -> bool:
        return self.n_lost == 0

    def reversed_in_time(self) -> ForegroundViewTracker:
        """A copy of this tracker for a pass run backwards in time, from the frame before the
        last two (F - 2, F the current frame): its palm there is predicted from the palms of
        frames F and F - 1, velocity reversed. The copy's frame numbers f are this tracker's
        ``2 F - 1 - f``; the backgrounds, palm size, colour model and template are this tracker's
        (the copy goes on learning on its own)."""
        twin = copy.deepcopy(self)
        twin._history = tracker_types.mirrored_history(self._history, self._frame_no)
        twin.template.mirror_time(2 * self._frame_no - 1)
        twin._confident = 0                       # a backward pass starts from whole frames
        twin._last_full = twin._read_at_full = -1
        return twin

    def predict(self) -> np.ndarray | None:
        """(2,) predicted palm centre for the current frame (constant velocity), or None."""
        return predict_constant_velocity(self._history, self._frame_no, 5)

    # --- per frame --------------------------------------------------------------------------------
    def observe(self, img: np.ndarray | None) -> list[PalmCandidate]:
        """Candidates of the next frame (``None``: unreadable, none), best guess first."""
        self._frame_no += 1
        self._cur = None
        self._hsv = {}
        self._rejected = Counter()
        self._rejected_palms: list[tuple[float, float, float]] = []
        self.light = False
        if img is None:
            return []
        self._n_read += 1
        img = self._as_view(img)
        pred, ref = self.predict(), self.reference_radius
        got = self.observe_light(img, pred, ref) if self.light_allowed(pred) else None
        return got if got is not None else self._observe_full(img, pred, ref)

    def _observe_full(self, img: np.ndarray, pred: np.ndarray | None, ref: float) -> list[PalmCandidate]:
        """A whole frame's candidates (see the module docstring)."""
        step = self.whole_frame_step()
        fg, gain = self.small.foreground(self._small(img), self._exclude, frames=step)
        self._cur = (img, gain, fg)
        self._learn_band(img, gain, fg)
        # joined across the small gaps noise and a similar background leave, so that a forearm
        # is one blob from the border to the hand (its palm at the far end)
        joined = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, _K5, iterations=2)
        near = pred is not None and np.isfinite(ref) and self.n_lost <= 2
        # while tracking, only blobs that can give a palm within the jump gate (through the window)
        reach = (self.config.gate_radii * (1 + self.n_lost) + self.config.window_radii) * ref + 16
        found = palm_candidates(joined, (0, 0), self.scale, min_area=12,
                                near=(pred, reach) if near else None, hand_reach=HAND_REACH_RADII)
        if near:
            found.sort(key=lambda sc: float(np.hypot(*(sc.centre - pred))))
            found = found[:2]
        else:
            # searching: only blobs that move (not a background change that stays), widest first
            moving = [sc for sc in found if self.motion(sc) >= self.config.min_motion]
            self._rejected["still"] += len(found) - len(moving)
            found = moving
        seeds = [(sc.centre, sc.radius, sc.entry) for sc in found[:4]]
        if near and not any(np.hypot(*(sc.centre - pred)) <= ref for sc in found):
            # no half-resolution palm near the prediction (the blob's widest part lies elsewhere:
            # a forearm seen only along its outline): the window about the prediction itself
            seeds.append((pred, ref, None))
        cands = []
        for centre, radius, sc_entry in seeds:
            # the blob at full resolution around its half-resolution palm, with the forearm's
            # entry found on the whole frame
            x, y = centre
            half = self.config.window_radii * max(radius, ref if np.isfinite(ref) else 0.0) + 16
            # a forearm cut off by a background of its own colour keeps the entry it had
            entry = sc_entry if sc_entry is not None or not near else self._entry
            # only blobs that can hold a palm within 1.5 palm radii of the half-resolution one
            # (the nearest is taken): the window's other blobs are not looked at
            near_palm = (centre, 1.5 * max(radius, ref if np.isfinite(ref) else 0.0))
            rect = clip_rect(x - half, y - half, x + half, y + half, *self.size)
            got = self._refined(rect, entry, near_palm)
            # the nearest of the palm's size (a speck beside the seed is not the palm; one of
            # another size is then dropped by the size test)
            sized = [cd for cd in got if self._plausible_size(cd.radius, ref)] or got
            if sized:
                cd = min(sized, key=lambda cd: float(np.hypot(*(cd.centre - centre))))
                # two half-resolution pieces of one blob give the same palm once
                if all(np.hypot(*(cd.centre - o.centre)) > 0.5 * cd.radius for o in cands):
                    cands.append(cd)
        # the palm's appearance, where its outline in the foreground may have gone: within one
        # palm radius (at least 8 px) of the prediction while the track is near (up to 2 lost
        # frames); otherwise within (1 + lost frames) palm radii (up to 6) of the prediction, or
        # of the last palm when there is no prediction
        tm = None
        if near:
            tm = self._template_candidate(img, pred, max(ref, 8.0))
        elif np.isfinite(ref) and self._last_seen is not None:
            tm = self._template_candidate(img, pred if pred is not None else self._last_seen,
                                          min(1 + self.n_lost, 6) * ref)
        if tm is not None:
            cands.append(tm)
        return self._ranked(cands, pred, ref)

    def _template_candidate(self, img: np.ndarray, at: np.ndarray, reach: float) -> PalmCandidate | None:
        """The palm where its template (:mod:`capture.palm_template`) matches within ``reach`` (px)
        of ``at`` (px), as a candidate whose hand is the palm disk."""
        m = self.template.match(img, at, reach, self._frame_no)
        if m is None:
            return None
        r = m.radius
        W, H = self.size
        x0, y0 = max(int(m.centre[0] - r), 0), max(int(m.centre[1] - r), 0)
        x1, y1 = min(int(np.ceil(m.centre[0] + r)) + 1, W), min(int(np.ceil(m.centre[1] + r)) + 1, H)
        yy, xx = np.ogrid[y0:y1, x0:x1]
        disk = ((xx - m.centre[0]) ** 2 + (yy - m.centre[1]) ** 2 <= r * r).astype(np.uint8)
        return PalmCandidate(centre=m.centre, radius=r, area=float(np.count_nonzero(disk)), arm=False,
                             box=(x0, y0, x1 - x0, y1 - y0), blob=disk, hand=disk, blob_origin=(x0, y0),
                             entry=self._entry, from_template=True, weak=m.score < self.template.min_score)

    def _refined(self, rect: tuple[int, int, int, int], entry: np.ndarray | None,
                 near_palm: tuple[np.ndarray, float] | None = None) -> list[PalmCandidate]:
        """Palm candidates of the full-resolution foreground inside ``rect`` = (x, y, w, h) (of the
        blobs whose box comes within ``near_palm`` = (point, distance) px, when given)."""
        x, y, w, h = rect
        if w < 8 or h < 8 or self._cur is None:
            return []
        img, gain, small_fg = self._cur
        crop = self.full.corrected(img[y:y + h, x:x + w], gain)
        d = self.full.difference(crop, rect)
        # Hysteresis: half the threshold where the half-resolution model (less noisy) sees
        # foreground, so shading that nearly matches the desk does not cut the palm in two.
        k = self.scale
        sx0, sy0, sx1, sy1 = small_box(rect, k, small_fg.shape)
        near = cv2.dilate(small_fg[sy0:sy1, sx0:sx1], _K3)
        near = cv2.resize(near, (round((sx1 - sx0) / k), round((sy1 - sy0) / k)),
                          interpolation=cv2.INTER_NEAREST)
        ox, oy = x - round(sx0 / k), y - round(sy0 / k)
        near = near[oy:oy + h, ox:ox + w]
        thr = self.small.threshold
        fg = above(d, thr)
        nh, nw = near.shape
        fg[:nh, :nw] |= above(d[:nh, :nw], 0.5 * thr) & near      # near: 0/1
        fg = cv2.morphologyEx(cv2.morphologyEx(fg, cv2.MORPH_OPEN, _K3), cv2.MORPH_CLOSE, _K5, iterations=2)
        cands = palm_candidates(fg, (x, y), 1.0, min_area=40, max_candidates=4, entry=entry,
                                near=near_palm, hand_reach=HAND_REACH_RADII)
        ends = [cd for cd in cands if entry is None or is_blob_end(cd, rect, entry)]
        if not cands:
            self._rejected["faint"] += 1
        elif not ends:
            self._rejected["not the blob's end"] += 1
        return ends

    # --- colour -----------------------------------------------------------------------------------
    def _hand_hsv(self, cd: PalmCandidate) -> np.ndarray | None:
        """HSV crop of a full-resolution candidate's blob box (computed once per frame), None for
        grey frames. The crop is divided by the frame's per-channel gain against the background
        first, so the hand's hue does not drift with the white balance and exposure."""
        if self.mono or self._cur is None:
            return None
        if id(cd) not in self._hsv:
            x, y = cd.blob_origin
            h, w = cd.hand.shape
            img, gain, _ = self._cur
            # the candidate is kept with its crop, so that its id is not reused this frame
            self._hsv[id(cd)] = (cd, cv2.cvtColor(self.full.corrected(img[y:y + h, x:x + w], gain),
                                                  cv2.COLOR_BGR2HSV))
        return self._hsv[id(cd)][1]

    def colour_score(self, cd: PalmCandidate) -> float:
        """Mean p(hand | colour) of the candidate's palm pixels (1 without a colour model)."""
        hsv = self._hand_hsv(cd)
        return 1.0 if hsv is None else self.colour.score(hsv, cd.hand)

    def _learn_colour(self, cd: PalmCandidate) -> None:
        """Follow the hand's colour (and, for a palm of the foreground, the scene's around it: a
        template match's box is the palm disk's, too small to say what the scene is)."""
        hsv = self._hand_hsv(cd)
        if hsv is not None:
            self.colour.learn(hsv, cd.hand, cd.blob, scene_too=not cd.from_template)

    def _seen(self, cd: PalmCandidate | None, reason: str) -> ForegroundView:
        fg = None if self._cur is None else self._cur[2]
        if cd is None:
            return ForegroundView(fg, self.scale, reason=reason, rejected=tuple(self._rejected_palms))
        if cd.from_template:
            return ForegroundView(fg, self.scale, None, cd.blob_origin, cd.entry,
                                  rejected=tuple(self._rejected_palms), template=True)
        return ForegroundView(fg, self.scale, cd.blob, cd.blob_origin, cd.entry,
                              rejected=tuple(self._rejected_palms))

    # --- state --------------------------------------------------------------------------------------
    def commit(self, cd: PalmCandidate | None, reason: str = "", paired: bool = False,
               confirmed: bool = False) -> Observation:
        """Take ``cd`` as this frame's hand (None: lost, for ``reason``; default: the tracker's own
        :meth:`rejection_note`) and return the :class:`Observation`. ``paired``: the other view's
        hand was found too and the two agree (the stereo test); only such a palm of the foreground
        is learnt as the palm's template and size (a template match never is)."""
        nan = np.full(2, np.nan)
        self.count_commit(cd, paired, confirmed)
        if cd is None:
            seen = self._seen(None, reason or self.rejection_note())
            self.n_lost += 1
            if self.n_lost > 3:
                # lost for a while: forget the track (the stereo constraint re-acquires the hand
                # afresh) but keep the hand's size and colour, so that what is found again is
                # the hand, not the occluder that hid it
                self._history.clear()
            if self.n_lost > self.config.keep_out_lost and self._exclude is not None:
                # the hand may still be where it was last seen (lost for its outline, not gone):
                # its region is kept out of the background for keep_out_lost frames, so that a
                # resting hand is not learnt meanwhile
                self._exclude = None
            if self.n_lost > self.config.forget_after:
                # lost for long: what was learnt may have been something else
                self._radii.clear()
                self.colour.forget()
            return Observation(nan, nan.copy(), None, None, 0.0, 0.0, True, (0, 0, *self.size), seen=seen)
        self.n_lost = 0
        self._history.append((self._frame_no, cd.centre.copy()))
        self._last_seen = cd.centre.copy()
        self._learn_colour(cd)
        if cd.from_template:
            if confirmed:
                self.template.confirm(self._frame_no)
        else:
            self._radii.append(cd.radius)
            if paired:
                self._sizes.append(cd.radius)
            if cd.entry is not None:
                self._entry = cd.entry
            if paired and self._cur is not None:
                self.template.learn(self._cur[0], cd.centre, cd.radius, self._frame_no)
        self._keep_out(cd)
        box, win = self._camshift(cd)
        self._window = win
        return Observation(cd.centre.copy(), np.array(box[0]), win, box, 1.0, cd.area, False, win,
                           cd.radius, self._seen(cd, ""))

    def _keep_out(self, cd: PalmCandidate) -> None:
        """Keep the hand (a full-resolution candidate's hand part) out of both background models,
        and the rest of its moving blob (the forearm, also beyond the window) while it moves: a part
        of the blob that has stayed unchanged (a ghost of where the hand rested while the
        background was learnt, joined to the hand) is absorbed as background would be. Learn the
        rest of the window at full resolution."""
        x, y = cd.blob_origin
        h, w = cd.blob.shape
        margin = max(int(0.5 * cd.radius), 4)     # the hand's edge is not learnt either
        hand = small_mask(cd.hand, (x, y), self.scale, self.small.shape)
        blob = small_mask(cd.blob, (x, y), self.scale, self.small.shape)
        if self._cur is not None:
            # the whole moving blob the hand belongs to (the forearm beyond the window too)
            n, lab = cv2.connectedComponents(self._cur[2], connectivity=8)
            touched = np.zeros(n, np.uint8)
            touched[lab[(blob > 0) & (lab > 0)]] = 1
            blob |= touched[lab]
        grow = max(margin // 2, 2)
        settled = self.small.settled()
        moving = blob & ~settled
        exclude = dilated_square(hand | moving, grow).astype(bool)
        if self.light and self._exclude is not None:
            # a light frame saw the window only: the forearm beyond it stays where the last
            # whole frame saw it (kept out until the next whole frame)
            exclude |= self._exclude
        self._exclude = exclude
        if self._cur is not None:
            img, gain, _ = self._cur
            crop = self.full.corrected(img[y:y + h, x:x + w], gain)
            keep = cv2.dilate(cd.hand | (cd.blob & ~full_mask(settled, (x, y, w, h), self.scale)),
                              _K3, iterations=margin)
            self.full.update_rect(crop, (x, y, w, h), keep == 0)

    def _learn_band(self, img: np.ndarray, gain: np.ndarray, fg_small: np.ndarray) -> None:
        """Learn one horizontal band of the full-resolution background per frame where the
        half-resolution model sees background (round robin over 8 bands)."""
        W, H = self.size
        y0, y1 = self._band * H // 8, (self._band + 1) * H // 8
        self._band = (self._band + 1) % 8
        ys0, ys1 = int(y0 * self.scale), min(int(np.ceil(y1 * self.scale)) + 1, fg_small.shape[0])
        busy = fg_small[ys0:ys1] if self._exclude is None else fg_small[ys0:ys1] | self._exclude[ys0:ys1]
        busy = cv2.dilate(busy.astype(np.uint8), _K3, iterations=2)
        up = cv2.resize(busy, (W, round((ys1 - ys0) / self.scale)), interpolation=cv2.INTER_NEAREST)
        off = y0 - round(ys0 / self.scale)
        learn = np.zeros((y1 - y0, W), bool)
        part = up[off:off + y1 - y0]
        learn[:part.shape[0]] = part == 0
        self.full.update_rect(self.full.corrected(img[y0:y1], gain), (0, y0, W, y1 - y0), learn)

    def _camshift(self, cd: PalmCandidate) -> tuple[tuple[tuple[float, float], tuple[float, float], float],
                                                     tuple[int, int, int, int]]:
        """CamShift on the hand-part likelihood from the hand box: the rotated box and window."""
        x, y = cd.blob_origin
        bp = 255 * cd.hand
        hsv = self._hand_hsv(cd)
        if hsv is not None and self.colour.known:
            bp[self.colour.likelihood(hsv) < 127.5] = 0     # where the scene's colour is likelier
        bx, by, bw, bh = cd.box
        start = (max(bx - x, 0), max(by - y, 0), max(bw, 1), max(bh, 1))
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 0.1)
        box, win = cv2.CamShift(bp, start, crit)
        gbox = ((float(box[0][0] + x), float(box[0][1] + y)), (float(box[1][0]), float(box[1][1])),
                float(box[2]))
        return gbox, (int(win[0] + x), int(win[1] + y), max(int(win[2]), 4), max(int(win[3]), 4))
