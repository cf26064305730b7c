"""The options and the result of a stereo tracking run (:mod:`capture.stereo_tracking`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from trajsig.capture.detect import DetectConfig
from trajsig.capture.errors import CaptureError
from trajsig.capture.fg_session import ForegroundTrackerConfig
from trajsig.capture.tracker import TrackerConfig
from trajsig.signature.trajectory import Trajectory

Roi = tuple[int, int, int, int]
#: Segmentation choices of :class:`StereoTrackingConfig`.
SEGMENTATIONS = ("auto", "colour", "foreground")


@dataclass(frozen=True)
class StereoTrackingConfig:
    """Stereo tracking parameters.

    Attributes:
        tracker, detect, foreground: parameters of the colour tracker, detection, foreground tracker.
        epipolar_tol_px: a pair whose centres are farther than this from each other's epipolar
            lines (mean of the two distances, undistorted px) is lost in that frame; None (default)
            = from the rig's RMS and the palm size (:func:`capture.gating.epipolar_gate_px`).
        init_frames: most frames buffered while looking for the hand automatically.
        init_min_frames: first frame count at which detection is tried.
        refine: refine each triangulated point by minimising the reprojection error.
        segmentation: ``"auto"`` (default: both trackers tried on the first pairs, the one that
            tracks more of them used, :mod:`capture.segmentation_choice`), ``"colour"`` (CamShift
            on the learnt colour histogram, :mod:`capture.tracker`) or ``"foreground"`` (background
            model first, the palm of the moving blob, :mod:`capture.fg_session`; docs/capture.md
            gives the measured figures). Given ROIs always use the colour tracker.
        parallel_views: the foreground tracker does the two views' per-frame work in two threads
            (the same trajectory as one after the other, less wall time on a multi-core machine).
        opencv_threads: OpenCV's thread pool during the run (:mod:`capture.opencv_threads`; the
            same trajectory, less CPU); None leaves it as it is.
        keep_decoded_mb: without ROIs and unless ``segmentation="colour"``, a video file whose
            decoded frames fit in half of this (MiB, per view) is decoded once, ahead of the
            tracking, and its frames kept for the background's frames spread over the recording
            (:func:`capture.background_frames.decoded_once`; the same trajectory, no second
            decoding); 0 reads those frames from the file again.
    """

    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    detect: DetectConfig = field(default_factory=DetectConfig)
    epipolar_tol_px: float | None = None
    init_frames: int = 40
    init_min_frames: int = 6
    refine: bool = True
    segmentation: str = "auto"
    parallel_views: bool = True
    opencv_threads: int | None = 1
    keep_decoded_mb: int = 2048
    foreground: ForegroundTrackerConfig = field(default_factory=ForegroundTrackerConfig)

    def __post_init__(self) -> None:
        if self.segmentation not in SEGMENTATIONS:
            raise CaptureError(f"segmentation must be one of {', '.join(SEGMENTATIONS)}")
        if self.epipolar_tol_px is not None and not self.epipolar_tol_px > 0:
            raise CaptureError("epipolar tolerance must be positive")
        if not 3 <= self.init_min_frames <= self.init_frames:
            raise CaptureError("need 3 <= init_min_frames <= init_frames")
        if self.opencv_threads is not None and self.opencv_threads < 1:
            raise CaptureError("opencv_threads must be at least 1 (or None)")
        if self.keep_decoded_mb < 0:
            raise CaptureError("keep_decoded_mb must be at least 0")


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """Result of :func:`track_stereo`.

    Attributes:
        trajectory: the 3-D trajectory with its per-sample columns.
        init_frame: frame index at which the hand was found (0 with given ROIs).
        init_rois: ((x, y, w, h) left, (x, y, w, h) right) at ``init_frame``.
        n_frames: frames processed; n_unreadable: frames with an unreadable image.
        segmentation: the tracker used (``"colour"`` or ``"foreground"``).
        segmentation_reason: why (``--segmentation auto``: the trial figures; "" when asked for).
    """

    trajectory: Trajectory
    init_frame: int
    init_rois: tuple[Roi, Roi]
    n_frames: int
    n_unreadable: int
    segmentation: str = "colour"
    segmentation_reason: str = ""
