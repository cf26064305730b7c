"""Debug video of stereo tracking: both views side by side with the search regions, CamShift
windows and boxes, sub-pixel centres and the epipolar curve of each centre in the other view.

The file is written to a temporary name and renamed when closed without error (atomic).
Colours (BGR): search region grey, CamShift box yellow, centre green (tracked) or red (the pair
was rejected), epipolar curve of the other view's centre cyan. Each view carries a line saying
why it is where it is (:func:`view_note`): not found yet (still searching, no tracker), lost with no
blob in the search region, rejected (confidence below threshold, with the area), or tracked
(confidence, hand-part area, palm radius); the header gives the pair's epipolar error.

Views of the foreground tracker (``--segmentation foreground``: the observation carries a
:class:`capture.tracker_types.ForegroundView`) also show the whole-frame foreground outline
(magenta), the chosen blob of hand and forearm (orange), the point where the forearm enters (blue
dot), the palm circle of the palm radius (green/red), the palms its tests rejected (thin red
circles), a white square about a palm found by its template instead of the foreground (the
note then ends in ``template``), and for a lost view the tracker's reason
(e.g. ``lost: rejected 1 size`` or ``lost: 2 candidate(s), no epipolar/size match ...``).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np
from trajsig.calibration.projection import project, to_right, undistort_normalized, undistort_pixels
from trajsig.calibration.rig import StereoRig
from trajsig.calibration.triangulate import epipolar_errors
from trajsig.capture.errors import CaptureError
from trajsig.capture.palm_template import HALF_RADII
from trajsig.capture.sources import StereoFrame
from trajsig.capture.status import TrackStatus
from trajsig.capture.tracker import Observation
from trajsig.capture.tracker_types import ForegroundView
from trajsig.signature.atomic import atomic_path


def epipolar_curve(rig: StereoRig, uv: np.ndarray, from_left: bool, depths: np.ndarray | None = None
                   ) -> np.ndarray:
    """(M, 2) distorted pixels in the *other* view of the ray through pixel ``uv``.

    The ray is sampled at ``depths`` (length units along the source camera's z, default 2..60
    baselines in 60 steps, i.e. 0.2..6 m for a 0.1 m rig, in any length unit); points outside the
    other image come back NaN-free but may lie off-image (farther than 10^5 px are dropped).
    """
    d = (np.geomspace(2.0, 60.0, 60) * rig.baseline if depths is None
         else np.asarray(depths, dtype=np.float64))
    src = rig.left if from_left else rig.right
    xy = undistort_normalized(src, np.asarray(uv, dtype=np.float64).reshape(1, 2))[0]
    ray = np.array([xy[0], xy[1], 1.0])
    pts = d[:, None] * ray[None, :]
    if from_left:
        out = project(rig.right, to_right(rig, pts))
    else:
        world = (pts - rig.T) @ rig.R            # R^T (x_r - T), row-wise
        out = project(rig.left, world)
    return out[np.all(np.isfinite(out) & (np.abs(out) < 1e5), axis=1)]


def _bgr(img: np.ndarray | None, size: tuple[int, int]) -> np.ndarray:
    if img is None:
        out = np.zeros((size[1], size[0], 3), np.uint8)
        cv2.putText(out, "unreadable frame", (20, size[1] // 2), cv2.FONT_HERSHEY_SIMPLEX, 1.0,
                    (0, 0, 255), 2)
        return out
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR) if img.ndim == 2 else img.copy()


def view_note(o: Observation) -> str:
    """One-line account of a view's observation for the debug video.

    ``"not found yet"`` (no tracker: the view is still searching for the hand), ``"lost: no blob
    in search box"``, ``"rejected: conf C, area A px2"`` (a blob was measured but failed the
    confidence or area test), or ``"conf C  area A px2  r R px"`` when measured.
    """
    if o.lost and o.seen is not None:
        return f"lost: {o.seen.reason}"
    if o.lost and o.search == (0, 0, 0, 0):
        return "not found yet (searching)"
    if o.lost:
        return f"rejected: conf {o.confidence:.2f}, area {o.area:.0f} px2" if o.area > 0 \
            else "lost: no blob in search box"
    r = f"  r {o.radius:.1f} px" if np.isfinite(o.radius) else ""
    t = "  template" if o.seen is not None and o.seen.template else ""
    return f"conf {o.confidence:.2f}  area {o.area:.0f} px2{r}{t}"


#: BGR colours of the foreground overlay.
FG_OUTLINE, BLOB_OUTLINE, ENTRY_DOT, REJECTED = (255, 0, 255), (0, 165, 255), (255, 0, 0), (0, 0, 255)
TEMPLATE_BOX = (255, 255, 255)


def draw_foreground(img: np.ndarray, seen: ForegroundView, centre: np.ndarray, radius: float,
                    colour: tuple[int, int, int]) -> None:
    """Draw what a foreground tracker saw onto the full-resolution BGR view ``img`` (in place):
    the foreground outline, the chosen blob's outline, the forearm's entry point and the palm
    circle (``centre`` (2,) px, ``radius`` px; skipped when not finite)."""
    h, w = img.shape[:2]
    if seen.foreground is not None:
        fg = cv2.resize(seen.foreground, (w, h), interpolation=cv2.INTER_NEAREST)
        cs, _ = cv2.findContours(fg, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(img, cs, -1, FG_OUTLINE, 1, cv2.LINE_AA)
    if seen.blob is not None:
        cs, _ = cv2.findContours(seen.blob, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE,
                                 offset=seen.blob_origin)
        cv2.drawContours(img, cs, -1, BLOB_OUTLINE, 2, cv2.LINE_AA)
    for x, y, r in seen.rejected:
        cv2.circle(img, (round(x * 16), round(y * 16)), round(r * 16), REJECTED, 1, cv2.LINE_AA, shift=4)
    if seen.entry is not None and np.all(np.isfinite(seen.entry)):
        cv2.circle(img, (round(seen.entry[0]), round(seen.entry[1])), 6, ENTRY_DOT, -1, cv2.LINE_AA)
    if seen.template and np.all(np.isfinite(centre)) and np.isfinite(radius):
        a = HALF_RADII * radius  # the default template's half side
        x, y = round(centre[0]), round(centre[1])
        cv2.rectangle(img, (round(x - a), round(y - a)), (round(x + a), round(y + a)), TEMPLATE_BOX, 2)
    if np.all(np.isfinite(centre)) and np.isfinite(radius):
        cv2.circle(img, (round(centre[0] * 16), round(centre[1] * 16)), round(radius * 16), colour, 2,
                   cv2.LINE_AA, shift=4)


def _label(img: np.ndarray, text: str, y: int) -> None:
    for col, th in (((0, 0, 0), 3), ((255, 255, 255), 1)):
        cv2.putText(img, text, (10, y), cv2.FONT_HERSHEY_SIMPLEX, 0.55, col, th, cv2.LINE_AA)


class DebugVideo:
    """Context manager writing the debug video; call :meth:`add` once per stereo pair."""

    def __init__(self, path: str | os.PathLike[str], rig: StereoRig, fps: float = 25.0) -> None:
        self.path = Path(path)
        self.rig = rig
        self.fps = float(fps)
        self._stack = contextlib.ExitStack()
        self._writer: cv2.VideoWriter | None = None
        self._tmp: Path | None = None
        #: Shown after each frame's title (e.g. the tracker ``--segmentation auto`` chose).
        self.note = ""

    def __enter__(self) -> DebugVideo:
        self._tmp = self._stack.enter_context(atomic_path(self.path))
        w = self.rig.left.image_size[0] + self.rig.right.image_size[0]
        h = max(self.rig.left.image_size[1], self.rig.right.image_size[1])
        ext = self.path.suffix.lower()
        fourcc = cv2.VideoWriter_fourcc(*("MJPG" if ext == ".avi" else "mp4v"))
        self._writer = cv2.VideoWriter(str(self._tmp), fourcc, self.fps, (w, h))
        if not self._writer.isOpened():
            err = CaptureError(f"{self.path}: cannot write a video here (use .mp4 or .avi)")
            self._writer = None
            self._stack.__exit__(CaptureError, err, None)  # as a failure: the temporary file goes
            raise err
        return self

    def add(self, fr: StereoFrame, ol: Observation, orr: Observation, status: int) -> None:
        """Draw one stereo pair with its observations."""
        if self._writer is None:
            raise CaptureError("DebugVideo.add outside its with-block")
        sl, sr = self.rig.left.image_size, self.rig.right.image_size
        views = [_bgr(fr.left, sl), _bgr(fr.right, sr)]
        ok = status == TrackStatus.TRACKED
        for v, (img, o) in enumerate(zip(views, (ol, orr), strict=True)):
            col = (0, 255, 0) if ok else (0, 0, 255)
            if o.seen is not None:
                draw_foreground(img, o.seen, o.centre, o.radius, col)
            x, y, w, h = o.search
            if w > 0 and h > 0 and o.seen is None:
                cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), (128, 128, 128), 1)
            if o.box is not None:
                pts = cv2.boxPoints(o.box).astype(np.int32)
                cv2.polylines(img, [pts], True, (0, 255, 255), 1, cv2.LINE_AA)
            if np.all(np.isfinite(o.centre)):
                c = (round(o.centre[0] * 16), round(o.centre[1] * 16))
                cv2.drawMarker(img, (c[0] // 16, c[1] // 16), col, cv2.MARKER_CROSS, 12, 1)
                cv2.circle(img, c, 3 * 16, col, 1, cv2.LINE_AA, shift=4)
                other = views[1 - v]
                curve = epipolar_curve(self.rig, o.centre, from_left=(v == 0))
                if len(curve) >= 2:
                    cv2.polylines(other, [np.round(curve * 16).astype(np.int32)], False, (255, 255, 0), 1,
                                  cv2.LINE_AA, shift=4)
        for img, o, name in zip(views, (ol, orr), ("L", "R"), strict=True):
            _label(img, f"{name}: {view_note(o)}", img.shape[0] - 12)
        h = max(sl[1], sr[1])
        canvas = np.zeros((h, sl[0] + sr[0], 3), np.uint8)
        canvas[:sl[1], :sl[0]] = views[0]
        canvas[:sr[1], sl[0]:] = views[1]
        text = f"frame {fr.index}  t={fr.t:.3f}s  {TrackStatus(status).short}"
        if not (ol.lost or orr.lost):
            text += f"  epipolar {self._epipolar_px(ol.centre, orr.centre):.2f} px"
        if self.note:
            text += f"  [{self.note}]"
        cv2.putText(canvas, text, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(canvas, text, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 1, cv2.LINE_AA)
        self._writer.write(canvas)

    def _epipolar_px(self, uv_left: np.ndarray, uv_right: np.ndarray) -> float:
        ul = undistort_pixels(self.rig.left, uv_left.reshape(1, 2))
        ur = undistort_pixels(self.rig.right, uv_right.reshape(1, 2))
        return float(epipolar_errors(self.rig, ul, ur)[0])

    def __exit__(self, et: type[BaseException] | None, e: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._stack.__exit__(et, e, tb)
