"""Per-view tracker types: :class:`TrackerConfig`, :class:`Observation` and ROI checks.

Pixel coordinates: origin at the centre of the top-left pixel (OpenCV), x right, y down.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from trajsig.capture.errors import CaptureError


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
        colour_rate: rate per tracked frame at which the hand's colour histogram follows the
            hand pixels just found (0 = fixed model).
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
    colour_rate: float = 0.05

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
        seen: what a foreground tracker saw (:class:`ForegroundView`, debug video), or None.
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
    seen: ForegroundView | None = None


@dataclass(frozen=True, eq=False)
class ForegroundView:
    """What a foreground tracker saw in one view of one frame (drawn by the debug video).

    Attributes:
        foreground: (h, w) uint8 0/1 whole-frame foreground at ``scale`` x full resolution, or None
            (unreadable frame).
        scale: foreground resolution / full resolution.
        blob: (h, w) uint8 0/1 full-resolution mask of the chosen blob (hand and forearm) whose
            top-left pixel is ``blob_origin`` = (x, y), or None (no blob chosen).
        entry: (2,) full-resolution point where the forearm enters (px), or None.
        reason: why the view has no hand this frame ("" when it has one).
        rejected: (x, y, r) px palm circles of the candidates the view's own tests dropped.
        template: the hand is where the palm's template matched (:mod:`capture.palm_template`),
            not a palm of the foreground (``blob`` is then None).
    """

    foreground: np.ndarray | None
    scale: float
    blob: np.ndarray | None = None
    blob_origin: tuple[int, int] = (0, 0)
    entry: np.ndarray | None = None
    reason: str = ""
    rejected: tuple[tuple[float, float, float], ...] = ()
    template: bool = False


def predict_constant_velocity(history: Sequence[tuple[int, np.ndarray]], frame_no: int, max_ahead: int
                              ) -> np.ndarray | None:
    """(2,) position at ``frame_no`` extrapolated from the last two ``(frame, (2,) position)``
    entries of ``history`` (at most ``max_ahead`` frames ahead: a loss is not extrapolated for
    long); the last position with one entry; None with none."""
    if not history:
        return None
    k1, p1 = history[-1]
    if len(history) >= 2:
        k0, p0 = history[-2]
        if k1 > k0:
            return p1 + (p1 - p0) / (k1 - k0) * min(frame_no - k1, max_ahead)
    return p1


def mirrored_history(history: deque[tuple[int, np.ndarray]], frame_no: int
                     ) -> deque[tuple[int, np.ndarray]]:
    """``history`` of a tracker at frame F = ``frame_no`` for a copy run backwards in time from
    frame F - 2: its entries of frames F and F - 1 (the lock), renumbered f -> 2 F - 1 - f (so
    F - 2 is the copy's next frame, F + 1) and in their new time order; the copy's constant-velocity
    prediction (:func:`predict_constant_velocity`) then runs back along the track."""
    pivot = 2 * frame_no - 1
    last_two = [(pivot - f, c) for f, c in reversed(history) if f >= frame_no - 1]
    return deque(last_two, maxlen=history.maxlen)


def clip_rect(x0: float, y0: float, x1: float, y1: float, w: int, h: int) -> tuple[int, int, int, int]:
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
