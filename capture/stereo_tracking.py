"""Stereo hand tracking: two view trackers → epipolar check → triangulation → Trajectory.

Streaming: frames are processed one pair at a time; only the first ``init_frames`` pairs are
held while the hand is found automatically (motion + skin colour, :mod:`capture.detect`), after
which the trackers are run backwards through those frames to the first one and then forwards
over the whole stream. Per-frame results are a few numbers (:class:`capture.records.FrameRecord`),
so memory does not grow with the video beyond O(N) scalars.

The work is done by a :class:`StereoTrackingSession` with named steps (size check, ROI or
automatic initialisation, one step per pair, the result); :func:`track_stereo` runs one.

Output :class:`signature.Trajectory` (world = left camera frame, rig length units): one row per
frame; lost frames keep their row with NaN coordinates. Columns: ``frame``, ``u_left``,
``v_left``, ``u_right``, ``v_right`` (sub-pixel centres, distorted px), ``conf_left``,
``conf_right`` (0..1), ``area_left``, ``area_right`` (px²), ``reproj_err_px``,
``epipolar_err_px``, ``status`` (:class:`capture.status.TrackStatus`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator

import numpy as np
from trajsig.calibration.projection import undistort_pixels
from trajsig.calibration.rig import StereoRig
from trajsig.calibration.triangulate import epipolar_errors, triangulate
from trajsig.capture.backfill import BackwardPass
from trajsig.capture.background_frames import decoded_once
from trajsig.capture.detect import Candidate, clean_background, detect_candidates, downscaled
from trajsig.capture.errors import CaptureError
from trajsig.capture.fg_session import ForegroundStereo
from trajsig.capture.gating import CENTRE_FRACTION, COLOUR_CENTRE_FRACTION, blob_radius_px, epipolar_gate_px
from trajsig.capture.opencv_threads import opencv_threads
from trajsig.capture.pairing import (
    choose_pair,
    detections_agree,
    epipolar_error_px,
    hand_pixels,
    update_pair,
)
from trajsig.capture.records import FrameRecord, RecordTable
from trajsig.capture.sources import StereoFrame, StereoSource
from trajsig.capture.status import TrackStatus
from trajsig.capture.tracker import Observation, ViewTracker, check_roi
from trajsig.capture.tracking_config import SEGMENTATIONS, Roi, StereoTrackingConfig, TrackingResult
from trajsig.capture.view_search import ViewSearch
from trajsig.signature.trajectory import Trajectory

__all__ = ["SEGMENTATIONS", "StereoTrackingConfig", "StereoTrackingSession", "TrackingResult", "choose_pair",
           "epipolar_error_px", "track_stereo"]

FrameCallback = Callable[[StereoFrame, Observation, Observation, int], None]

_NAN2 = np.full(2, np.nan)
_NO_OBS = Observation(_NAN2, _NAN2, None, None, 0.0, 0.0, True, (0, 0, 0, 0))


class StereoTrackingSession:
    """One stereo tracking run over a :class:`StereoSource`, in named steps.

    Parameters
    ----------
    source : StereoSource
        Synchronised stereo frames.
    rig : StereoRig
        The calibrated rig (its image sizes must match the streams).
    config : StereoTrackingConfig, optional
    progress : callable, optional
        Called with 1 after each processed pair.
    on_frame : callable, optional
        Called per processed pair with ``(frame, left obs, right obs, status)`` (debug video).
    on_choice : callable, optional
        With ``segmentation="auto"``: called with the choice in words before the full run.
    """

    def __init__(self, source: StereoSource, rig: StereoRig, config: StereoTrackingConfig | None = None,
                 progress: Callable[[int], None] | None = None,
                 on_frame: FrameCallback | None = None,
                 on_choice: Callable[[str], None] | None = None) -> None:
        self.source, self.rig = source, rig
        self.cfg = config or StereoTrackingConfig()
        self.progress, self.on_frame, self.on_choice = progress, on_frame, on_choice
        self.left, self.right = ViewTracker(self.cfg.tracker), ViewTracker(self.cfg.tracker)
        self.records = RecordTable()
        self.n_unreadable = 0
        self.init_frame = 0
        self.init_rois: tuple[Roi, Roi] = ((0, 0, 0, 0), (0, 0, 0, 0))
        self._checked = [False, False]
        self._n_epi_fail = 0
        self._search: list[ViewSearch] | None = None
        self._foreground = False
        self._tol = epipolar_gate_px(rig, (), self.centre_fraction)
        self.back = BackwardPass()

    # --- steps ----------------------------------------------------------------------------------
    def check_sizes(self, fr: StereoFrame) -> None:
        """Raise :class:`CaptureError` when a view's frame size differs from its rig camera."""
        for v, img in enumerate((fr.left, fr.right)):
            if img is None or self._checked[v]:
                continue
            cam = self.rig.left if v == 0 else self.rig.right
            name = self.source.left.name if v == 0 else self.source.right.name
            view = "left" if v == 0 else "right"
            if (img.shape[1], img.shape[0]) != tuple(cam.image_size):
                raise CaptureError(f"{view} stream {name} has {img.shape[1]}x{img.shape[0]} frames but the "
                                   f"rig's {view} camera is {cam.image_size[0]}x{cam.image_size[1]}")
            self._checked[v] = True

    def frames(self) -> Iterator[StereoFrame]:
        """The source's pairs, each size-checked."""
        for fr in self.source:
            self.check_sizes(fr)
            yield fr

    @property
    def centre_fraction(self) -> float:
        """The tracker's palm-centre error per axis in palm radii (:mod:`capture.gating`)."""
        return CENTRE_FRACTION if self._foreground else COLOUR_CENTRE_FRACTION

    def tolerance(self, ol: Observation, orr: Observation) -> float:
        """Epipolar tolerance (undistorted px) for a pair: the user's, else from the rig's RMS and
        the palm radii (:func:`capture.gating.epipolar_gate_px`); remembered for the next frame."""
        if self.cfg.epipolar_tol_px is not None:
            return self.cfg.epipolar_tol_px
        radii = [blob_radius_px(o.radius, o.area) for o in (ol, orr) if not o.lost]
        if radii:
            self._tol = epipolar_gate_px(self.rig, radii, self.centre_fraction)
        return self._tol

    def status_of(self, fr: StereoFrame, ol: Observation, orr: Observation) -> TrackStatus:
        """The pair's :class:`TrackStatus` (the only place it is computed)."""
        if fr.left is None or fr.right is None:
            return TrackStatus.UNREADABLE
        st = TrackStatus.of_views(ol.lost, orr.lost)
        tol = self.tolerance(ol, orr)
        if st == TrackStatus.TRACKED and epipolar_error_px(self.rig, ol.centre, orr.centre) > tol:
            return TrackStatus.EPIPOLAR
        return st

    @staticmethod
    def frame_record(fr: StereoFrame, ol: Observation, orr: Observation, status: TrackStatus) -> FrameRecord:
        """The :class:`FrameRecord` of one pair's observations."""
        return FrameRecord(
            t=fr.t, frame=fr.index, u_left=ol.centre[0], v_left=ol.centre[1], u_right=orr.centre[0],
            v_right=orr.centre[1], conf_left=ol.confidence, conf_right=orr.confidence, area_left=ol.area,
            area_right=orr.area, radius_left=ol.radius, radius_right=orr.radius, status=status)

    def record(self, fr: StereoFrame, ol: Observation, orr: Observation, status: TrackStatus) -> None:
        """Store one pair's result and notify the callbacks."""
        if status == TrackStatus.UNREADABLE:
            self.n_unreadable += 1
        self.records.add(self.frame_record(fr, ol, orr, status))
        if self.on_frame is not None:
            self.on_frame(fr, ol, orr, int(status))
        if self.progress is not None:
            self.progress(1)

    def record_unreadable(self, fr: StereoFrame) -> None:
        """Record a pair before the first readable one (no observation)."""
        self.record(fr, _NO_OBS, _NO_OBS, TrackStatus.UNREADABLE)

    def step(self, fr: StereoFrame, windows: tuple[Roi, Roi] | None = None) -> TrackStatus:
        """Track one pair (restart both views at ``windows`` when given) and record it."""
        if windows is not None and fr.left is not None and fr.right is not None:
            ol, orr = self.left.restart(fr.left, windows[0]), self.right.restart(fr.right, windows[1])
        elif self._search is not None:
            ol, orr = self.search_step(fr)
        else:
            ol, orr = update_pair(self.rig, self.left, self.right, fr, self._tol)
        status = self.status_of(fr, ol, orr)
        self._n_epi_fail = self._n_epi_fail + 1 if status == TrackStatus.EPIPOLAR else 0
        if self._n_epi_fail >= 2:
            # One view follows something else: re-acquire both under the stereo constraint.
            self.left.mark_lost()
            self.right.mark_lost()
        row = len(self.records)
        self.record(fr, ol, orr, status)
        if self.back.lock_reached(row, fr, status):
            self.backward()
        return status

    def backward(self) -> None:
        """The backward pass (:mod:`capture.backfill`) through the lost pairs before a lock, with
        time-reversed copies of the two view trackers (the trackers themselves are not changed)."""
        ahead, tol = (self.left, self.right), self._tol
        self.left, self.right = self.left.reversed_in_time(), self.right.reversed_in_time()
        try:
            self.back.run(self, lambda fr: update_pair(self.rig, self.left, self.right, fr, self._tol))
        finally:
            (self.left, self.right), self._tol = ahead, tol

    def initialise_from_rois(self, frames: Iterator[StereoFrame], roi_left: tuple[float, ...],
                             roi_right: tuple[float, ...]) -> None:
        """Initialise both views from given boxes in the first readable pair of ``frames``."""
        pending: list[StereoFrame] = []
        for fr in frames:
            if fr.left is not None and fr.right is not None:
                rl = check_roi(roi_left, self.rig.left.image_size, "--roi-left")
                rr = check_roi(roi_right, self.rig.right.image_size, "--roi-right")
                for p in pending:
                    self.record_unreadable(p)
                ol, orr = self.left.initialise(fr.left, rl), self.right.initialise(fr.right, rr)
                self.init_frame, self.init_rois = fr.index, (rl, rr)
                self.record(fr, ol, orr, self.status_of(fr, ol, orr))
                return
            pending.append(fr)
        raise CaptureError("no readable stereo pair in the streams")

    def detect(self, frames: Iterator[StereoFrame]
               ) -> tuple[list[StereoFrame], tuple[Candidate, Candidate] | None, int]:
        """Buffer up to ``init_frames`` pairs until a moving hand is found in both views.

        Returns
        -------
        (buffer, (left candidate, right candidate) or None, index in the buffer of the detection)
        """
        cfg = self.cfg
        buf: list[StereoFrame] = []
        small: list[tuple[np.ndarray | None, np.ndarray | None]] = []
        prev = prev2 = last = None
        last_i = -1
        for fr in frames:
            buf.append(fr)
            small.append((downscaled(fr.left, cfg.detect), downscaled(fr.right, cfg.detect)))
            n = len(buf)
            if n >= cfg.init_min_frames and fr.left is not None and fr.right is not None and (
                    n % 3 == 0 or n == cfg.init_frames):
                cl = detect_candidates([s[0] for s in small], cfg.detect, self.rig.left.image_size)
                cr = detect_candidates([s[1] for s in small], cfg.detect, self.rig.right.image_size)
                pair = choose_pair(self.rig, cl, cr, cfg.epipolar_tol_px)
                confirmed = detections_agree(prev, pair) and detections_agree(prev2, prev)
                if pair is not None and (n >= cfg.init_frames or confirmed):
                    return buf, pair, n - 1
                if pair is not None:
                    prev2, prev = prev, pair
                    last, last_i = pair, n - 1
                else:
                    prev2 = prev = None
            if n >= cfg.init_frames:
                break
        if not buf:
            raise CaptureError("the streams contain no frames")
        # buffer full or stream ended: the last detection, even if not yet confirmed (None: none)
        return buf, last, last_i

    def initialise_automatic(self, frames: Iterator[StereoFrame]) -> None:
        """Find the hand, learn its model, run back to the first frame and track the buffer.

        When no stereo pair of detections is found in the buffer (the hand enters one view late,
        or not at all yet), each view searches on its own (:meth:`search_step`)."""
        buf, pair, k = self.detect(frames)
        if pair is None:
            self.start_view_search(buf)
            return
        (a, b), det, dcfg = pair, buf[k], self.cfg.detect
        self.init_frame, self.init_rois = det.index, (a.roi, b.roi)
        self.left.initialise(det.left, a.roi, hand_pixels(det.left, a, dcfg),
                             background=clean_background([bf.left for bf in buf[:k + 1]], a))
        self.right.initialise(det.right, b.roi, hand_pixels(det.right, b, dcfg),
                              background=clean_background([bf.right for bf in buf[:k + 1]], b))
        # Backward pass through the buffer to find the hand in the first frame.
        w_first = [self.left.window, self.right.window]
        for bf in reversed(buf[:k]):
            ol, orr = self.left.update(bf.left), self.right.update(bf.right)
            if not ol.lost:
                w_first[0] = ol.window
            if not orr.lost:
                w_first[1] = orr.window
        start = next(i for i, bf in enumerate(buf) if bf.left is not None and bf.right is not None)
        for bf in buf[:start]:
            self.record_unreadable(bf)
        self.step(buf[start], windows=(w_first[0], w_first[1]))
        for bf in buf[start + 1:]:
            self.step(bf)

    def start_view_search(self, buf: list[StereoFrame]) -> None:
        """Search each view independently from here on, seeded with the buffered frames; the
        buffered pairs are recorded as they are tracked."""
        sizes = (self.rig.left.image_size, self.rig.right.image_size)
        self._search = [ViewSearch(self.cfg.detect, sizes[v], self.cfg.init_frames) for v in (0, 1)]
        for fr in buf:
            self.step(fr)

    def _accept_near(self, v: int, other: Observation) -> Callable[[Candidate], bool] | None:
        if other.lost:
            return None
        gate = 4.0 * self._tol
        if v == 0:
            return lambda c: epipolar_error_px(self.rig, c.centre, other.centre) <= gate
        return lambda c: epipolar_error_px(self.rig, other.centre, c.centre) <= gate

    def search_step(self, fr: StereoFrame) -> tuple[Observation, Observation]:
        """One pair while at least one view has not found the hand yet: tracked views update,
        the others push the frame into their :class:`ViewSearch` and start tracking once a
        detection is confirmed (near the epipolar line of the other view's hand if it has one)."""
        trackers, imgs = (self.left, self.right), (fr.left, fr.right)
        obs = [trk.update(img) if trk.initialised else _NO_OBS
               for trk, img in zip(trackers, imgs, strict=True)]
        for v in (0, 1):
            if trackers[v].initialised or imgs[v] is None:
                continue
            srch = self._search[v]
            srch.push(imgs[v])
            cand = srch.detect(self._accept_near(v, obs[1 - v]))
            if cand is not None:
                if not trackers[1 - v].initialised:
                    self.init_frame = fr.index
                hand = hand_pixels(imgs[v], cand, self.cfg.detect)
                obs[v] = trackers[v].initialise(imgs[v], cand.roi, hand, background=srch.background(cand))
                rois = list(self.init_rois)
                rois[v] = cand.roi
                self.init_rois = (rois[0], rois[1])
        if self.left.initialised and self.right.initialised:
            self._search = None
        return obs[0], obs[1]

    def run(self, roi_left: tuple[float, ...] | None = None, roi_right: tuple[float, ...] | None = None
            ) -> TrackingResult:
        """Initialise (from ROIs or automatically), track every remaining pair, return the result
        (with OpenCV's pool at ``config.opencv_threads`` meanwhile, and the videos decoded once when
        the foreground tracker may run: ``config.keep_decoded_mb``)."""
        keep = self.cfg.keep_decoded_mb if roi_left is None and self.cfg.segmentation != "colour" else 0
        with opencv_threads(self.cfg.opencv_threads), decoded_once(self.source, keep << 19):
            return self._run(roi_left, roi_right)

    def _run(self, roi_left: tuple[float, ...] | None, roi_right: tuple[float, ...] | None) -> TrackingResult:
        if (roi_left is None) != (roi_right is None):
            raise CaptureError("give both --roi-left and --roi-right, or neither")
        if roi_left is None and self.cfg.segmentation == "auto":
            from trajsig.capture.segmentation_choice import track_auto

            return track_auto(self.source, self.rig, self.cfg, self.progress, self.on_frame, self.on_choice)
        frames = self.frames()
        if roi_left is not None:
            self.initialise_from_rois(frames, roi_left, roi_right)
        elif self.cfg.segmentation == "foreground":
            return self.run_foreground(list(itertools.islice(frames, self.cfg.init_frames)), frames)
        else:
            self.initialise_automatic(frames)
        for fr in frames:
            self.step(fr)
        if not (self.left.initialised or self.right.initialised):
            raise CaptureError(f"could not find a moving hand in the {len(self.records)} frames of either "
                               "view; give --roi-left and --roi-right")
        return self.result()

    def run_foreground(self, buf: list[StereoFrame], frames: Iterator[StereoFrame]) -> TrackingResult:
        """Track ``buf`` and the rest of ``frames`` with the foreground trackers (capture.fg_session)."""
        if not buf:
            raise CaptureError("the streams contain no frames")
        self._foreground = True
        fs = ForegroundStereo(self, buf, self.cfg.foreground, self.cfg.parallel_views)
        fs.run(itertools.chain(buf, frames))
        if not any(st == TrackStatus.TRACKED for st in self.records.column("status")):
            raise CaptureError(f"could not find a moving hand in the {len(self.records)} frames of both "
                               "views; give --roi-left and --roi-right")
        return self.result()

    def result(self) -> TrackingResult:
        """Triangulate the tracked pairs and build the :class:`TrackingResult`."""
        traj = records_to_trajectory(self.records, self.rig, self.cfg.refine)
        rl, rr = self.init_rois
        return TrackingResult(trajectory=traj, init_frame=int(self.init_frame),
                              init_rois=(tuple(int(v) for v in rl), tuple(int(v) for v in rr)),
                              n_frames=len(self.records), n_unreadable=int(self.n_unreadable),
                              segmentation="foreground" if self._foreground else "colour")


def records_to_trajectory(rec: RecordTable, rig: StereoRig, refine: bool = True) -> Trajectory:
    """Triangulate the ``TRACKED`` rows of ``rec`` into a :class:`Trajectory` with all columns.

    The epipolar error is reported for every pair measured in both views (rejected ones too);
    the reprojection error only for triangulated ones.
    """
    t, status = rec.column("t"), rec.column("status")
    uvl, uvr = rec.uv("left"), rec.uv("right")
    use = status == TrackStatus.TRACKED
    xyz = np.full((t.size, 3), np.nan)
    rep = np.full(t.size, np.nan)
    epi = np.full(t.size, np.nan)
    if np.any(use):
        tri = triangulate(rig, np.where(use[:, None], uvl, np.nan), np.where(use[:, None], uvr, np.nan),
                          refine=refine)
        xyz, rep, epi = tri.xyz.copy(), tri.reproj_err_px.copy(), tri.epipolar_err_px.copy()
    both = np.all(np.isfinite(uvl), axis=1) & np.all(np.isfinite(uvr), axis=1) & ~use
    if np.any(both):
        epi[both] = epipolar_errors(rig, undistort_pixels(rig.left, uvl[both]),
                                    undistort_pixels(rig.right, uvr[both]))
    cols = {"frame": rec.column("frame"), "u_left": uvl[:, 0], "v_left": uvl[:, 1], "u_right": uvr[:, 0],
            "v_right": uvr[:, 1], **{k: rec.column(k) for k in ("conf_left", "conf_right", "area_left",
                                                                 "area_right")},
            "reproj_err_px": rep, "epipolar_err_px": epi, "status": status}
    return Trajectory(t, xyz, cols)


def track_stereo(source: StereoSource, rig: StereoRig, config: StereoTrackingConfig | None = None,
                 roi_left: tuple[float, float, float, float] | None = None,
                 roi_right: tuple[float, float, float, float] | None = None,
                 progress: Callable[[int], None] | None = None,
                 on_frame: FrameCallback | None = None,
                 on_choice: Callable[[str], None] | None = None) -> TrackingResult:
    """Track the hand in both views of ``source`` and triangulate it.

    Parameters
    ----------
    source : StereoSource
        Synchronised stereo frames.
    rig : StereoRig
        The calibrated rig (its image sizes must match the streams).
    config : StereoTrackingConfig, optional
    roi_left, roi_right : (x, y, w, h), optional
        Initial hand boxes (px) in the first readable frame; both or neither (then the hand is
        found automatically).
    progress : callable, optional
        Called with 1 after each processed pair.
    on_frame : callable, optional
        Called per processed pair with the observations and status (debug video).
    on_choice : callable, optional
        With ``segmentation="auto"``: called with the chosen tracker and why, in words.

    Returns
    -------
    TrackingResult

    Raises
    ------
    CaptureError
        Frame sizes differing from the rig, bad ROIs, no hand found, no readable pair.
    """
    return StereoTrackingSession(source, rig, config, progress, on_frame, on_choice).run(roi_left, roi_right)
