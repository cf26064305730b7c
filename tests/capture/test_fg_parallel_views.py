"""The foreground tracker's two views in two threads (capture.fg_session, ``parallel_views``): the
same trajectory as one view after the other, and the right view's work really on the worker."""

from __future__ import annotations

import functools
import threading

import cv2
import numpy as np
import pytest
from trajsig.capture.arm_scene import ArmConfig, ArmScene, make_converging_rig
from trajsig.capture.fg_tracker import ForegroundViewTracker
from trajsig.capture.hand_scene import SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import scene_stereo_source
from trajsig.capture.status import TrackStatus
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo


def _scene() -> ArmScene:
    rig = make_converging_rig(74.0, f_px=430.0, size=(480, 480), seed=1)
    cfg = SceneConfig(path=HandPath(shape="figure8", center=(0.0, 0.0, 1.0), extent=0.2, duration=1.0),
                      n_frames=30, fps=30, hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                      light_dir=(-0.3, -0.5, -0.8), n_distractors=0, supersample=2, occlusion=(20, 3), seed=3)
    sc = ArmScene(rig, cfg, ArmConfig(rig_angle_deg=74.0, late_entry=0.2, skin_room=False))
    sc.render = functools.lru_cache(maxsize=None)(sc.render)   # each pair rendered once for both runs
    return sc


def test_parallel_views_give_the_sequential_trajectory(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = _scene()
    threads: set[str] = set()
    pools: set[int] = set()
    observe = ForegroundViewTracker.observe

    def spy(self: ForegroundViewTracker, img: np.ndarray | None) -> list:
        threads.add(threading.current_thread().name)
        pools.add(cv2.getNumThreads())
        return observe(self, img)

    monkeypatch.setattr(ForegroundViewTracker, "observe", spy)
    runs = {}
    before = cv2.getNumThreads()
    for par in (False, True):
        threads.clear()
        cfg = StereoTrackingConfig(segmentation="foreground", parallel_views=par)
        runs[par] = track_stereo(scene_stereo_source(sc), sc.rig, cfg).trajectory
        assert any(t.startswith("fg-right-view") for t in threads) == par
    # OpenCV's own pool is 1 thread during the runs (StereoTrackingConfig.opencv_threads), restored after
    assert pools == {1} and cv2.getNumThreads() == before
    seq, par = runs[False].columns, runs[True].columns
    tracked = seq["status"] == TrackStatus.TRACKED
    assert 10 <= tracked.sum() < tracked.size     # a real track, with lost frames too
    np.testing.assert_array_equal(par["status"], seq["status"])
    for k in ("area_left", "area_right", "conf_left", "conf_right"):
        np.testing.assert_array_equal(par[k], seq[k])
    # the centres bit for bit (issue 12: they differed by up to ~1e-4 px between any two runs, also
    # sequential ones, while the palm's distance transform came straight from OpenCV, whose last
    # bits depend on the output buffer's address; capture.palm.exact_distance_transform)
    for k in ("u_left", "v_left", "u_right", "v_right"):
        np.testing.assert_array_equal(par[k], seq[k])
    np.testing.assert_array_equal(runs[True].xyz, runs[False].xyz)
