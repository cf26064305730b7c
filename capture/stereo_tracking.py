"""Stereo hand tracking: two CamShift trackers → epipolar check → triangulation → Trajectory.

Streaming: frames are processed one pair at a time; only the first ``init_frames`` pairs are
held while the hand is found automatically (motion + skin colour, :mod:`capture.detect`), after
which the trackers are run backwards through those frames to the first one and then forwards
over the whole stream. Per-frame results are a few numbers, so memory does not grow with the
video beyond O(N) scalars.

Output :class:`signature.Trajectory` (world = left camera frame, rig length units): one row per
frame; lost frames keep their row with NaN coordinates. Columns: ``frame``, ``u_left``,
``v_left``, ``u_right``, ``v_right`` (sub-pixel centres, distorted px), ``conf_left``,
``conf_right`` (0..1), ``area_left``, ``area_right`` (px²), ``reproj_err_px``,
``epipolar_err_px``, ``status`` (see :data:`STATUS`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from trajsig.calibration.projection import undistort_pixels
from trajsig.calibration.rig import StereoRig
from trajsig.calibration.triangulate import epipolar_errors, triangulate
from trajsig.capture.detect import (
    Candidate,
    DetectConfig,
    clean_background,
    detect_candidates,
    downscaled,
    skin_mask,
)
from trajsig.capture.errors import CaptureError
from trajsig.capture.sources import StereoFrame, StereoSource
from trajsig.capture.tracker import Observation, TrackerConfig, ViewTracker, check_roi
from trajsig.signature.trajectory import Trajectory

#: ``status`` column codes.
STATUS = {0: "tracked", 1: "lost in left view", 2: "lost in right view", 3: "lost in both views",
          4: "epipolar constraint broken", 5: "frame unreadable"}


@dataclass(frozen=True)
class StereoTrackingConfig:
    """Stereo tracking parameters.

    Attributes:
        tracker: per-view tracker parameters; detect: automatic-initialisation parameters.
        epipolar_tol_px: a pair whose centres are farther than this from each other's epipolar
            lines (mean of the two distances, undistorted px) is lost in that frame.
        init_frames: most frames buffered while looking for the hand automatically.
        init_min_frames: first frame count at which detection is tried.
        refine: refine each triangulated point by minimising the reprojection error.
    """

    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    detect: DetectConfig = field(default_factory=DetectConfig)
    epipolar_tol_px: float = 3.0
    init_frames: int = 40
    init_min_frames: int = 6
    refine: bool = True

    def __post_init__(self) -> None:
        if not self.epipolar_tol_px > 0:
            raise CaptureError("epipolar tolerance must be positive")
        if not 3 <= self.init_min_frames <= self.init_frames:
            raise CaptureError("need 3 <= init_min_frames <= init_frames")


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """Result of :func:`track_stereo`.

    Attributes:
        trajectory: the 3-D trajectory with its per-sample columns.
        init_frame: frame index at which the hand was found (0 with given ROIs).
        init_rois: ((x, y, w, h) left, (x, y, w, h) right) at ``init_frame``.
        n_frames: frames processed; n_unreadable: frames with an unreadable image.
    """

    trajectory: Trajectory
    init_frame: int
    init_rois: tuple[tuple[int, int, int, int], tuple[int, int, int, int]]
    n_frames: int
    n_unreadable: int


FrameCallback = Callable[[StereoFrame, Observation, Observation, int], None]


def _check_size(img: np.ndarray, rig_size: tuple[int, int], view: str, name: str) -> None:
    if (img.shape[1], img.shape[0]) != tuple(rig_size):
        raise CaptureError(f"{view} stream {name} has {img.shape[1]}x{img.shape[0]} frames but the rig's "
                           f"{view} camera is {rig_size[0]}x{rig_size[1]}")


def epipolar_error_px(rig: StereoRig, uv_left: np.ndarray, uv_right: np.ndarray) -> float:
    """Epipolar distance (undistorted px) of one pair of distorted pixel points."""
    ul = undistort_pixels(rig.left, np.asarray(uv_left, dtype=np.float64).reshape(1, 2))
    ur = undistort_pixels(rig.right, np.asarray(uv_right, dtype=np.float64).reshape(1, 2))
    return float(epipolar_errors(rig, ul, ur)[0])


def choose_pair(rig: StereoRig, left: list[Candidate], right: list[Candidate], tol_px: float
                ) -> tuple[Candidate, Candidate] | None:
    """The left/right candidate pair with the best score among epipolar-consistent pairs."""
    best, best_s = None, -np.inf
    for a in left:
        for b in right:
            e = epipolar_error_px(rig, a.centre, b.centre)
            # blob centroids at detection are rough (motion blur, partial masks): allow 4x tol
            if e <= 4 * tol_px:
                s = a.score * b.score / (1.0 + e)
                if s > best_s:
                    best, best_s = (a, b), s
    return best


class _Recorder:
    """Per-frame results, appended as scalars (O(N) floats)."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []

    def add(self, fr: StereoFrame, ol: Observation, orr: Observation, status: int) -> None:
        self.rows.append((fr.t, fr.index, *ol.centre, *orr.centre, ol.confidence, orr.confidence,
                          ol.area, orr.area, status))


def track_stereo(source: StereoSource, rig: StereoRig, config: StereoTrackingConfig | None = None,
                 roi_left: tuple[float, float, float, float] | None = None,
                 roi_right: tuple[float, float, float, float] | None = None,
                 progress: Callable[[int], None] | None = None,
                 on_frame: FrameCallback | None = None) -> TrackingResult:
    """Track the hand in both views of ``source`` and triangulate it.

    Args:
        source: synchronised stereo frames.
        rig: the calibrated rig (its image sizes must match the streams).
        config: parameters.
        roi_left, roi_right: initial hand boxes (x, y, w, h) in the first readable frame; both
            or neither (then the hand is found automatically).
        progress: called with 1 after each processed pair.
        on_frame: called per processed pair with the observations and status (debug video).

    Returns:
        :class:`TrackingResult`.
    """
    cfg = config or StereoTrackingConfig()
    if (roi_left is None) != (roi_right is None):
        raise CaptureError("give both --roi-left and --roi-right, or neither")
    tl, tr = ViewTracker(cfg.tracker), ViewTracker(cfg.tracker)
    rec = _Recorder()
    n_bad = 0
    checked = [False, False]

    def check(fr: StereoFrame) -> None:
        for v, img in enumerate((fr.left, fr.right)):
            if img is not None and not checked[v]:
                cam = rig.left if v == 0 else rig.right
                name = source.left.name if v == 0 else source.right.name
                _check_size(img, cam.image_size, "left" if v == 0 else "right", name)
                checked[v] = True

    n_epi_fail = 0

    def step(fr: StereoFrame, first: bool = False, windows: tuple | None = None) -> None:
        nonlocal n_bad, n_epi_fail
        if fr.left is None or fr.right is None:
            n_bad += 1
        if first and windows is not None and fr.left is not None and fr.right is not None:
            ol, orr = tl.restart(fr.left, windows[0]), tr.restart(fr.right, windows[1])
        else:
            ol, orr = _update_pair(rig, tl, tr, fr, cfg.epipolar_tol_px)
        status = 0
        if fr.left is None or fr.right is None:
            status = 5
        elif ol.lost or orr.lost:
            status = 3 if (ol.lost and orr.lost) else (1 if ol.lost else 2)
        elif epipolar_error_px(rig, ol.centre, orr.centre) > cfg.epipolar_tol_px:
            status = 4
        n_epi_fail = n_epi_fail + 1 if status == 4 else 0
        if n_epi_fail >= 2:
            # One view follows something else: re-acquire both under the stereo constraint.
            tl.mark_lost()
            tr.mark_lost()
        rec.add(fr, ol, orr, status)
        if on_frame is not None:
            on_frame(fr, ol, orr, status)
        if progress is not None:
            progress(1)

    it = iter(source)
    init_frame = 0
    if roi_left is not None:
        # Frames before the first readable pair are lost; initialise on the first readable one.
        pending: list[StereoFrame] = []
        for fr in it:
            check(fr)
            if fr.left is not None and fr.right is not None:
                rl = check_roi(roi_left, rig.left.image_size, "--roi-left")
                rr = check_roi(roi_right, rig.right.image_size, "--roi-right")
                for p in pending:
                    _record_unreadable(rec, p, on_frame, progress)
                    n_bad += 1
                ol, orr = tl.initialise(fr.left, rl), tr.initialise(fr.right, rr)
                init_frame = fr.index
                rois = (rl, rr)
                _finish_first(rec, fr, ol, orr, rig, cfg, on_frame, progress)
                break
            pending.append(fr)
        else:
            raise CaptureError("no readable stereo pair in the streams")
    else:
        buf: list[StereoFrame] = []
        small: list[tuple[np.ndarray | None, np.ndarray | None]] = []
        found = prev = prev2 = None
        found_i = prev_i = -1
        for fr in it:
            check(fr)
            buf.append(fr)
            small.append((downscaled(fr.left, cfg.detect), downscaled(fr.right, cfg.detect)))
            n = len(buf)
            if n >= cfg.init_min_frames and fr.left is not None and fr.right is not None and (
                    n % 3 == 0 or n == cfg.init_frames):
                cl = detect_candidates([s[0] for s in small], cfg.detect, rig.left.image_size)
                cr = detect_candidates([s[1] for s in small], cfg.detect, rig.right.image_size)
                pair = choose_pair(rig, cl, cr, cfg.epipolar_tol_px)
                confirmed = _stable(prev, pair) and _stable(prev2, prev)
                if pair is not None and (n >= cfg.init_frames or confirmed):
                    found, found_i = pair, n - 1
                    break
                if pair is not None:
                    prev2, prev, prev_i = prev, pair, n - 1
                else:
                    prev2 = prev = None
            if n >= cfg.init_frames:
                break
        if not buf:
            raise CaptureError("the streams contain no frames")
        if found is None and prev is not None:
            # buffer full or stream ended: the last detection, even if not yet confirmed
            found, found_i = prev, prev_i
        if found is None:
            raise CaptureError(f"could not find a moving hand in the first {len(buf)} frames of both views; "
                               "give --roi-left and --roi-right")
        a, b = found
        det = buf[found_i]
        init_frame = det.index
        rois = (a.roi, b.roi)
        tl.initialise(det.left, a.roi, _hand_pixels(det.left, a, cfg.detect),
                      background=clean_background([bf.left for bf in buf[:found_i + 1]], a))
        tr.initialise(det.right, b.roi, _hand_pixels(det.right, b, cfg.detect),
                      background=clean_background([bf.right for bf in buf[:found_i + 1]], b))
        # Backward pass through the buffer to find the hand in the first frame.
        w_first = [tl.window, tr.window]
        for bf in reversed(buf[:found_i]):
            ol, orr = tl.update(bf.left), tr.update(bf.right)
            if not ol.lost:
                w_first[0] = ol.window
            if not orr.lost:
                w_first[1] = orr.window
        start = next((i for i, bf in enumerate(buf) if bf.left is not None and bf.right is not None), None)
        for bf in buf[:start]:
            _record_unreadable(rec, bf, on_frame, progress)
            n_bad += 1
        step(buf[start], first=True, windows=(w_first[0], w_first[1]))
        for bf in buf[start + 1:]:
            step(bf)
        del buf, small
    for fr in it:
        check(fr)
        step(fr)
    return _result(rec, rig, cfg, init_frame, rois, n_bad)


def _update_pair(rig: StereoRig, tl: ViewTracker, tr: ViewTracker, fr: StereoFrame, tol: float
                 ) -> tuple[Observation, Observation]:
    """Update both trackers; a view that is re-acquiring is constrained by the other view.

    A lost view only accepts blobs near the epipolar line of the other view's centre; when both
    are lost, the pair of candidate blobs that satisfies the epipolar constraint and lies
    nearest to both predictions is taken.
    """
    if fr.left is None or fr.right is None:
        return tl.update(fr.left), tr.update(fr.right)
    lost_l, lost_r = tl.n_lost > 0, tr.n_lost > 0
    gate = 2.0 * tol

    def near_line(other: np.ndarray, other_is_left: bool):
        if other_is_left:
            return lambda c: epipolar_error_px(rig, other, c) <= gate
        return lambda c: epipolar_error_px(rig, c, other) <= gate

    if not lost_l and not lost_r:
        return tl.update(fr.left), tr.update(fr.right)
    if lost_l and not lost_r:
        orr = tr.update(fr.right)
        ol = tl.update(fr.left, accept=None if orr.lost else near_line(orr.centre, False))
        return ol, orr
    if lost_r and not lost_l:
        ol = tl.update(fr.left)
        orr = tr.update(fr.right, accept=None if ol.lost else near_line(ol.centre, True))
        return ol, orr
    pl, pr = tl.propose(fr.left), tr.propose(fr.right)
    best, best_d = None, np.inf
    for cl, dl in pl[:6]:
        for cr, dr in pr[:6]:
            if dl + dr < best_d and epipolar_error_px(rig, cl, cr) <= gate:
                best, best_d = (cl, cr), dl + dr
    if best is None:
        return tl.update(fr.left, accept=lambda c: False), tr.update(fr.right, accept=lambda c: False)
    cl, cr = best
    return (tl.update(fr.left, accept=lambda c: bool(np.hypot(*(c - cl)) < 0.5)),
            tr.update(fr.right, accept=lambda c: bool(np.hypot(*(c - cr)) < 0.5)))


def _stable(prev: tuple[Candidate, Candidate] | None, cur: tuple[Candidate, Candidate] | None) -> bool:
    """Two successive detections agree: in both views a compact blob of similar area that has
    moved, but by less than a few blob sizes (the same object). A hand still merged with its
    "ghost" in the median background (where it rested at the start) grows from one detection to
    the next and is not compact; the tracker waits until three detections agree."""
    if prev is None or cur is None:
        return False
    for a, b in zip(prev, cur, strict=True):
        size = np.sqrt(b.area)
        d = float(np.hypot(*(b.centre - a.centre)))
        if not (0.8 <= b.area / a.area <= 1.25 and 0.2 * size <= d <= 3.0 * size):
            return False
        if min(a.compactness, b.compactness) < 0.7:
            return False
    return True


def _hand_pixels(img: np.ndarray, cand: Candidate, dcfg: DetectConfig) -> np.ndarray:
    """The candidate's mask restricted to skin-coloured pixels (colour frames), for the histogram."""
    if img.ndim != 3:
        return cand.mask
    x, y, w, h = cand.roi
    m = cand.mask & skin_mask(img[y:y + h, x:x + w], dcfg)
    return m if np.count_nonzero(m) >= 20 else cand.mask


def _record_unreadable(rec: _Recorder, fr: StereoFrame, on_frame: FrameCallback | None,
                       progress: Callable[[int], None] | None) -> None:
    nan = np.full(2, np.nan)
    o = Observation(nan, nan, None, None, 0.0, 0.0, True, (0, 0, 0, 0))
    rec.add(fr, o, o, 5)
    if on_frame is not None:
        on_frame(fr, o, o, 5)
    if progress is not None:
        progress(1)


def _finish_first(rec: _Recorder, fr: StereoFrame, ol: Observation, orr: Observation, rig: StereoRig,
                  cfg: StereoTrackingConfig, on_frame: FrameCallback | None,
                  progress: Callable[[int], None] | None) -> None:
    status = 0
    if ol.lost or orr.lost:
        status = 3 if (ol.lost and orr.lost) else (1 if ol.lost else 2)
    elif epipolar_error_px(rig, ol.centre, orr.centre) > cfg.epipolar_tol_px:
        status = 4
    rec.add(fr, ol, orr, status)
    if on_frame is not None:
        on_frame(fr, ol, orr, status)
    if progress is not None:
        progress(1)


def _result(rec: _Recorder, rig: StereoRig, cfg: StereoTrackingConfig, init_frame: int,
            rois: tuple, n_bad: int) -> TrackingResult:
    a = np.array(rec.rows, dtype=np.float64).reshape(-1, 11)
    t, frame = a[:, 0], a[:, 1]
    uvl, uvr = a[:, 2:4].copy(), a[:, 4:6].copy()
    status = a[:, 10]
    use = status == 0
    pl = np.where(use[:, None], uvl, np.nan)
    pr = np.where(use[:, None], uvr, np.nan)
    if np.any(use):
        tri = triangulate(rig, pl, pr, refine=cfg.refine)
        xyz, rep, epi = tri.xyz.copy(), tri.reproj_err_px.copy(), tri.epipolar_err_px.copy()
    else:
        xyz = np.full((t.size, 3), np.nan)
        rep = np.full(t.size, np.nan)
        epi = np.full(t.size, np.nan)
    # The epipolar error of rejected pairs is informative too: report it for every measured pair.
    both = np.all(np.isfinite(uvl), axis=1) & np.all(np.isfinite(uvr), axis=1) & ~use
    if np.any(both):
        ul = undistort_pixels(rig.left, uvl[both])
        ur = undistort_pixels(rig.right, uvr[both])
        epi[both] = epipolar_errors(rig, ul, ur)
    cols = {"frame": frame, "u_left": uvl[:, 0], "v_left": uvl[:, 1], "u_right": uvr[:, 0],
            "v_right": uvr[:, 1], "conf_left": a[:, 6], "conf_right": a[:, 7], "area_left": a[:, 8],
            "area_right": a[:, 9], "reproj_err_px": rep, "epipolar_err_px": epi, "status": status}
    traj = Trajectory(t, xyz, cols)
    return TrackingResult(trajectory=traj, init_frame=int(init_frame),
                          init_rois=(tuple(int(v) for v in rois[0]), tuple(int(v) for v in rois[1])),
                          n_frames=int(t.size), n_unreadable=int(n_bad))
