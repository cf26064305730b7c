"""Shared synthetic scenes for the capture tests (rendered once per test process; no tests here)."""

from __future__ import annotations

import functools

from trajsig.calibration.synthetic import make_tm765_rig
from trajsig.capture.hand_scene import HandScene, SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import scene_stereo_source
from trajsig.capture.stereo_tracking import TrackingResult, track_stereo


@functools.cache
def scene(kind: str) -> HandScene:
    """Named test scenes: 768x576 TM-765-like rig, hand about 1 m away, 0.2 m baseline."""
    if kind == "colour":
        return HandScene(make_tm765_rig(seed=0), SceneConfig(n_frames=80, seed=11))
    if kind == "occluded":
        return HandScene(make_tm765_rig(seed=3), SceneConfig(
            path=HandPath(shape="loop", extent=0.22, duration=3.2), n_frames=80, occlusion=(45, 6), seed=12))
    if kind == "mono":
        return HandScene(make_tm765_rig(seed=1), SceneConfig(
            path=HandPath(shape="s", extent=0.25, duration=4.0), n_frames=80, monochrome=True, seed=13))
    if kind == "short":
        sc = HandScene(make_tm765_rig(seed=0), SceneConfig(n_frames=30, seed=14))
        sc.render = functools.lru_cache(maxsize=None)(sc.render)    # reused by many tests
        return sc
    raise KeyError(kind)


@functools.cache
def tracked(kind: str) -> TrackingResult:
    """Automatic stereo tracking of :func:`scene` ``kind``."""
    sc = scene(kind)
    return track_stereo(scene_stereo_source(sc), sc.rig)
