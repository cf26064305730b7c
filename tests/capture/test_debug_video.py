"""The debug video's per-view account (capture.debug_video.view_note) and its frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from trajsig.capture.arm_scene import make_converging_rig
from trajsig.capture.debug_video import DebugVideo, view_note
from trajsig.capture.sources import StereoFrame
from trajsig.capture.status import TrackStatus
from trajsig.capture.tracker import Observation

NAN2 = np.full(2, np.nan)


def _obs(lost: bool, search: tuple[int, int, int, int], conf: float, area: float, radius: float = np.nan,
         centre: np.ndarray = NAN2) -> Observation:
    return Observation(centre, centre, None, None, conf, area, lost, search, radius)


def test_view_note_says_why_a_view_is_lost() -> None:
    assert view_note(_obs(True, (0, 0, 0, 0), 0.0, 0.0)).startswith("not found yet")
    assert view_note(_obs(True, (10, 10, 50, 50), 0.0, 0.0)) == "lost: no blob in search box"
    assert view_note(_obs(True, (10, 10, 50, 50), 0.21, 1832.0)) == "rejected: conf 0.21, area 1832 px2"
    assert view_note(_obs(False, (10, 10, 50, 50), 0.874, 855.0, 14.14, np.array([5.0, 6.0]))) == \
        "conf 0.87  area 855 px2  r 14.1 px"


def test_debug_frame_shows_notes_and_the_pair(tmp_path: Path) -> None:
    rig = make_converging_rig(40.0, f_px=300.0, size=(320, 240))
    img = np.full((240, 320, 3), 90, np.uint8)
    ol = _obs(False, (100, 80, 60, 60), 0.9, 800.0, 15.0, np.array([130.0, 110.0]))
    orr = _obs(True, (0, 0, 0, 0), 0.0, 0.0)
    out = tmp_path / "d.avi"
    with DebugVideo(out, rig, fps=10) as dv:
        dv.add(StereoFrame(0, 0.0, img, img), ol, orr, int(TrackStatus.LOST_RIGHT))
    ok, frame = cv2.VideoCapture(str(out)).read()
    assert ok and frame.shape == (240, 640, 3)
    # white label text at the bottom of both views, the search box drawn in the left one only
    assert (frame[215:235, 5:200] > 200).all(axis=2).sum() > 20
    assert (frame[215:235, 325:520] > 200).all(axis=2).sum() > 20
    assert abs(int(frame[80, 130].mean()) - 90) > 15 and abs(int(frame[80, 450].mean()) - 90) < 15
