"""The debug video's per-view account (capture.debug_video.view_note) and its frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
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


def test_foreground_debug_video_draws_the_palm_and_the_reasons(tmp_path: Path) -> None:
    """Foreground segmentation on a short skin-room forearm scene: one debug frame per pair, the
    palm circle (radius = palm radius) drawn around the truth palm where tracked, the chosen blob
    outlined, and every lost view carries the tracker's reason."""
    from trajsig.capture.arm_scene import ArmConfig, ArmScene
    from trajsig.capture.hand_scene import SceneConfig
    from trajsig.capture.paths import HandPath
    from trajsig.capture.sources import scene_stereo_source
    from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo

    rig = make_converging_rig(74.0, f_px=430.0, size=(480, 480), seed=1)
    n = 24
    sc = ArmScene(rig, SceneConfig(path=HandPath(shape="figure8", center=(0.0, 0.0, 1.0), extent=0.2,
                                                 duration=2.0), n_frames=n, fps=30,
                                   hand_axes=(0.045, 0.05, 0.018), deform=0.03, light_dir=(-0.3, -0.5, -0.8),
                                   supersample=2, occlusion=(12, 3), seed=3),
                 ArmConfig(rig_angle_deg=74.0, skin_room=True))
    out = tmp_path / "fg.avi"
    notes: list[tuple[int, Observation, Observation]] = []

    with DebugVideo(out, rig, fps=10) as dv:
        def on_frame(fr: StereoFrame, ol: Observation, orr: Observation, status: int) -> None:
            notes.append((fr.index, ol, orr))
            dv.add(fr, ol, orr, status)
        tj = track_stereo(scene_stereo_source(sc), rig, StereoTrackingConfig(segmentation="foreground"),
                          on_frame=on_frame).trajectory
    cap = cv2.VideoCapture(str(out))
    frames = []
    while (got := cap.read())[0]:
        frames.append(got[1])
    assert len(frames) == n
    ok = np.flatnonzero(np.all(np.isfinite(tj.xyz), axis=1))
    assert ok.size >= 3 and ok.size < n                      # some tracked, some lost ...
    assert not np.isin(np.flatnonzero(sc.truth.hidden), ok).any()    # ... the card's frames among them
    for _, ol, orr in notes:
        for o in (ol, orr):
            assert o.seen is not None and o.seen.foreground is not None
            assert (o.seen.reason != "") == o.lost
            assert view_note(o).startswith("lost: ") == o.lost
    # a palm of the foreground (not one found by its template) in the left view
    seg = [k for k in ok if not notes[k][1].seen.template]
    k = int(seg[len(seg) // 2])
    _, ol, _ = notes[k]
    r = ol.radius
    assert r == pytest.approx(sc.truth.radius_px[k, 0], rel=0.35)
    # green pixels on the palm circle about the truth palm (left view), none at its centre
    u, v = sc.truth.uv_left[k]
    ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    ring = np.round(np.c_[u + r * np.cos(ang), v + r * np.sin(ang)]).astype(int)
    img = frames[k].astype(int)
    green = (img[..., 1] > 180) & (img[..., 0] < 120) & (img[..., 2] < 120)
    near = [green[y - 2:y + 3, x - 2:x + 3].any() for x, y in ring]
    assert np.mean(near) > 0.8
    assert not green[round(v) - 3:round(v) + 4, round(u) - 3:round(u) + 4].all()
    # the chosen blob's outline (orange) is drawn in the left view
    orange = (np.abs(img[..., 0] - 0) < 60) & (np.abs(img[..., 1] - 165) < 50) & (img[..., 2] > 200)
    assert orange[:, :480].sum() > 50
    # a palm found by its template: the note says so and a white square is drawn about it
    tm = [(i, v) for i in ok for v in (0, 1) if notes[i][1 + v].seen.template]
    assert tm, "no palm found by its template in this scene"
    i, v = tm[0]
    assert view_note(notes[i][1 + v]).endswith("template")
    cx, cy = notes[i][1 + v].centre
    a = round(1.3 * notes[i][1 + v].radius)
    img = frames[i].astype(int)[:, 480 * v:480 * (v + 1)]
    white = (img > 200).all(axis=2)
    assert white[round(cy) - a - 2:round(cy) - a + 3, round(cx) - a // 2:round(cx) + a // 2].sum() > a // 2
