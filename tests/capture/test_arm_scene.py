"""The forearm scenes (capture.arm_scene) and the palm tracker on them.

Ground truth: the 3-D palm centre and its projections. The palm must be tracked, not the
forearm that runs to the image border, and it must be the same physical point in both views.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from trajsig.capture.arm_scene import ArmConfig, ArmScene, make_converging_rig
from trajsig.capture.hand_scene import SceneConfig
from trajsig.capture.paths import HandPath
from trajsig.capture.sources import scene_stereo_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, StereoTrackingSession
from trajsig.capture.tracker import ViewTracker


@functools.cache
def _scene(angle: float = 74.0, late: float = 0.0, room: bool = False, n: int = 36, distractors: int = 0
           ) -> ArmScene:
    rig = make_converging_rig(angle, f_px=430.0, size=(480, 480), seed=1)
    cfg = SceneConfig(path=HandPath(shape="figure8", center=(0.0, 0.0, 1.0), extent=0.2, duration=2.0),
                      n_frames=n, fps=30, hand_axes=(0.045, 0.05, 0.018), deform=0.03,
                      light_dir=(-0.3, -0.5, -0.8), n_distractors=distractors, supersample=2,
                      occlusion=(26, 3), seed=3)
    sc = ArmScene(rig, cfg, ArmConfig(rig_angle_deg=angle, late_entry=late, skin_room=room))
    sc.render = functools.lru_cache(maxsize=None)(sc.render)
    return sc


@pytest.mark.parametrize("angle", [40.0, 80.0])
def test_converging_rig_has_the_requested_angle(angle: float) -> None:
    rig = make_converging_rig(angle)
    axis_r = rig.R.T @ np.array([0.0, 0.0, 1.0])
    assert np.degrees(np.arccos(axis_r[2])) == pytest.approx(angle, abs=1e-9)
    # both cameras 1 m from the work point
    assert np.linalg.norm(rig.right_center - [0, 0, 1.0]) == pytest.approx(1.0, abs=1e-9)


def test_forearm_reaches_the_border_and_truth_is_the_palm() -> None:
    sc = _scene()
    left, right = sc.render(10)
    for v, img in enumerate((left, right)):
        diff = np.abs(img.astype(np.int16) - sc._bg_out[v].astype(np.int16)).max(axis=2) > 40
        border = np.concatenate([diff[0], diff[-1], diff[:, 0], diff[:, -1]])
        assert border.any(), "the forearm should leave the image"
        # palm silhouette centroid vs projected centre: perspective bias well below a pixel
        uv = (sc.truth.uv_left, sc.truth.uv_right)[v][10]
        assert np.hypot(*(sc.silhouette_centroid(v, 10) - uv)) < 0.5


def test_late_entry_and_white_balance_drift() -> None:
    sc = _scene(late=0.4, room=True, n=30)
    assert sc.visible[0, 0] and not sc.visible[0, 1]
    assert sc.visible[20:26].all()
    assert np.ptp(sc._gains, axis=0).min() > 0.05          # every channel drifts


@pytest.mark.parametrize("view", [0, 1])
def test_view_tracker_follows_the_palm_not_the_arm(view: int) -> None:
    sc = _scene()
    uv = (sc.truth.uv_left, sc.truth.uv_right)[view]
    r = sc.truth.radius_px[4, view]
    x, y = uv[4]
    tr = ViewTracker()
    tr.initialise(sc.render(4)[view], (int(x - r), int(y - r), int(2 * r), int(2 * r)))
    errs = []
    for k in range(5, 26):
        o = tr.update(sc.render(k)[view])
        assert not o.lost, f"lost at frame {k}"
        errs.append(np.hypot(*(o.centre - uv[k])))
        assert o.radius == pytest.approx(r, rel=0.35)
    assert np.median(errs) < 1.0 and max(errs) < 2.5


def test_stereo_palm_accuracy_and_hidden_frames() -> None:
    """``auto`` picks colour here. Before the colour tracker's backward pass (capture.backfill)
    frames 0-4 were lost (0-1 a wrong blob in the right view, 2-4 both views): 28 of 33 visible
    frames; with it 33 of 33 (18 Dec 2026)."""
    sc = _scene()
    res = StereoTrackingSession(scene_stereo_source(sc), sc.rig).run()
    tj = res.trajectory
    ok = np.all(np.isfinite(tj.xyz), axis=1)
    assert not ok[sc.truth.hidden].any()                       # hidden frames NaN
    assert ok[:5].all() and ok[sc.visible.all(axis=1)].mean() >= 0.98
    err = np.linalg.norm(tj.xyz[ok] - sc.truth.xyz[ok], axis=1)
    assert ok.sum() >= 8
    assert np.sqrt(np.mean(err ** 2)) < 0.003                  # <= 3 mm at 1 m
    assert np.all(tj.columns["epipolar_err_px"][ok] < 3.0)


def test_colour_tracker_beside_skin_coloured_static_objects() -> None:
    """The distractor scene's right view: the palm passes over and beside rectangles of its own
    colour. The colour tracker tracked 21 of 33 visible frames on main before 18 Dec 2026; 25 with
    the static-background split of a merged blob (capture.tracker), 28 with the background under
    the detection's median box left unknown until seen (frames 29-35 back); 33 of 33 (session 10)
    with the split comparing colours, not grey levels (frames 0-3: the shaded palm runs through
    the rectangle's grey level, and a grey split cut a band out of it) and the palm rule for a
    blob of palm and fingers whose forearm the split cut off (frame 6: its centroid was 12 px up
    the fingers). Median 1.4 mm, largest 4.8 mm (frame 0, the palm over the rectangle)."""
    sc = _scene(distractors=1)
    tj = StereoTrackingSession(scene_stereo_source(sc), sc.rig,
                               StereoTrackingConfig(segmentation="colour")).run().trajectory
    ok = np.all(np.isfinite(tj.xyz), axis=1)
    vis = sc.visible.all(axis=1)
    assert not ok[sc.truth.hidden].any()
    assert ok[vis].sum() >= 32
    err = np.linalg.norm(tj.xyz[ok] - sc.truth.xyz[ok], axis=1)
    assert np.median(err) < 0.002 and err.max() < 0.006


def test_stereo_coverage_target() -> None:
    """The distractor scene with ``auto`` (it picks colour): 33 of 33 visible frames since 18 Dec
    2026 (28 before; test_colour_tracker_beside_skin_coloured_static_objects)."""
    sc = _scene(distractors=1)
    tj = StereoTrackingSession(scene_stereo_source(sc), sc.rig).run().trajectory
    vis = sc.visible.all(axis=1)
    ok = np.all(np.isfinite(tj.xyz), axis=1)
    assert ok[vis].mean() >= 0.98
    assert not ok[~vis].any()                                  # hidden frames NaN, no false points
    err = np.linalg.norm(tj.xyz[ok] - sc.truth.xyz[ok], axis=1)
    assert np.median(err) < 0.002 and err.max() < 0.006       # measured 1.40 / 4.79 mm


def test_foreground_segmentation_on_the_skin_toned_forearm_scene() -> None:
    """The skin-toned room (wall and desk of skin hue), forearm to the border: the colour tracker
    tracks none of it (tests/capture/test_arm_scene.py, bench/results/tracking_arm.md); the
    foreground tracker measured 15 of 33 visible frames (45 %) before the palm template and the
    locked-view rule, 26 of 33 (79 %) with them, 27 of 33 with the backward pass, which tracks
    frame 0 (always lost before: nothing has moved yet when the search starts) (18 Dec 2026).
    Bounds with a margin; the 98 % target is not met (docs/capture.md)."""
    sc = _scene(room=True)
    tj = StereoTrackingSession(scene_stereo_source(sc), sc.rig,
                               StereoTrackingConfig(segmentation="foreground")).run().trajectory
    ok = np.all(np.isfinite(tj.xyz), axis=1)
    assert not ok[sc.truth.hidden].any()                  # hidden frames NaN
    assert ok[sc.visible.all(axis=1)].mean() >= 0.7
    assert sc.visible[0].all() and ok[0]                  # before the first lock: the backward pass
    err = np.linalg.norm(tj.xyz[ok] - sc.truth.xyz[ok], axis=1)
    assert np.median(err) < 0.004
