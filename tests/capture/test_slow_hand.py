"""A slow hand (the figure-eight of the forearm scenes drawn over 12.6 s, like the user's 378-frame
recording, instead of 2 s): the foreground tracker must still follow the palm and must not pair
a palm with something else in a view the hand has not entered yet.

Session 9 (main e2eef65, default ``auto`` = foreground here): 13 of the 51 pairs visible in both
views tracked, median 3-D error 116 mm (the fingers: the slow palm was part of the background
learnt from the first pairs and absorbed by the still-pixel and slow-rate updates, only the
moving fingers stood out), and 5 of the first 7 pairs, where the hand has not entered the right
view yet, tracked with 371-746 mm errors (ghosts of the hand in the background). Fixed in session
10 (capture/foreground.py: the background from frames spread over the whole recording, ghosts
told from a resting hand by their outline, no learning of saturated values; capture/fg_tracker.py:
motion over 0.5 s, not 3 frames). The 378-pair version at 720x720 is
bench/results/tracking_arm_long.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from trajsig.capture.arm_scene import ArmConfig, ArmScene, make_converging_rig
from trajsig.capture.hand_scene import SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import StereoSource, open_source, scene_stereo_source
from trajsig.capture.stereo_tracking import track_stereo
from trajsig.signature import Trajectory


def _slow_scene() -> ArmScene:
    rig = make_converging_rig(74.0, f_px=430.0, size=(480, 480), seed=1)
    cfg = SceneConfig(path=HandPath(shape="figure8", center=(0.0, 0.0, 1.0), extent=0.22, duration=12.6),
                      n_frames=60, fps=30, hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                      light_dir=(-0.3, -0.5, -0.8), n_distractors=1, supersample=2, occlusion=(42, 4), seed=5)
    return ArmScene(rig, cfg, ArmConfig(rig_angle_deg=74.0, late_entry=0.4, skin_room=True))


class _Rendered:
    """The scene's frames rendered once (both tests track the same frames)."""

    def __init__(self, scene: ArmScene) -> None:
        self.scene, self.config, self.cameras = scene, scene.config, scene.cameras
        self.frames = [scene.render(k) for k in range(scene.config.n_frames)]

    def render(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        return self.frames[k]


@pytest.fixture(scope="module")
def slow() -> _Rendered:
    return _Rendered(_slow_scene())


def _check(tj: Trajectory, sc: ArmScene) -> None:
    ok = np.all(np.isfinite(tj.xyz), axis=1)
    vis = sc.visible.all(axis=1)
    err = np.linalg.norm(tj.xyz - sc.truth.xyz, axis=1)
    assert not ok[~vis].any(), f"tracked where a view does not see the hand: {np.flatnonzero(ok & ~vis)}"
    assert ok[vis].mean() >= 0.9
    assert np.median(err[ok & vis]) <= 0.005


def test_a_slow_hand_is_tracked_at_the_palm_and_only_where_both_views_see_it(slow: _Rendered) -> None:
    _check(track_stereo(scene_stereo_source(slow), slow.scene.rig).trajectory, slow.scene)


def test_the_slow_hand_on_h264_videos(slow: _Rendered, tmp_path: Path) -> None:
    """The same frames as two H.264 MP4 files (libx264's defaults, the user's codec: B-frames,
    smooth low-contrast texture coded as skipped blocks), read back through OpenCV: the same
    targets. Session 11: 47 of the 51 visible pairs tracked, median 2.1 mm (main before the
    H.264 changes: the same; the 378-pair 720x720 copies that those changes fixed are in
    bench/results/tracking_arm_long.md)."""
    from h264_video import write_h264

    left = write_h264(tmp_path / "left.mp4", [f[0] for f in slow.frames])
    right = write_h264(tmp_path / "right.mp4", [f[1] for f in slow.frames])
    src = StereoSource(open_source(left), open_source(right))
    _check(track_stereo(src, slow.scene.rig).trajectory, slow.scene)
