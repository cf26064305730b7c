"""Frame sources (two videos, two image folders, synthetic renders), the CamShift hand tracker
and stereo tracking into 3-D trajectories.

May import calibration, signature (for the trajectory type) and OpenCV; never Rerun.
See ``docs/capture.md`` for how tracking works, the status codes and the gating.
"""

from trajsig.capture.errors import CaptureError
from trajsig.capture.records import FrameRecord
from trajsig.capture.sources import (
    CaptureWarning,
    StereoFrame,
    StereoSource,
    open_source,
    scene_stereo_source,
)
from trajsig.capture.status import TrackStatus
from trajsig.capture.stereo_tracking import (
    StereoTrackingConfig,
    StereoTrackingSession,
    TrackingResult,
    track_stereo,
)
from trajsig.capture.tracker import Observation, TrackerConfig, ViewTracker

__all__ = ["CaptureError", "CaptureWarning", "FrameRecord", "Observation", "StereoFrame", "StereoSource",
           "StereoTrackingConfig", "StereoTrackingSession", "TrackStatus", "TrackerConfig", "TrackingResult",
           "ViewTracker", "open_source", "scene_stereo_source", "track_stereo"]
