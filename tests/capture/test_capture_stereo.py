"""Stereo tracking on synthetic scenes with known truth (768x576, hand ~1 m, baseline 0.2 m).

Targets of issue 5: automatic initialisation; 3-D RMS <= 3 mm (colour) / <= 4 mm (monochrome);
>= 98 % of visible frames tracked; an occluded hand gives NaN rows (never invented) and is back
within 2 frames after it reappears.
"""

from __future__ import annotations

import numpy as np
import pytest
from capture_scenes import scene, tracked
from trajsig.calibration.synthetic import make_tm765_rig
from trajsig.capture.errors import CaptureError
from trajsig.capture.sources import scene_stereo_source
from trajsig.capture.stereo_tracking import StereoTrackingConfig, track_stereo


def _errors(kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sc, res = scene(kind), tracked(kind)
    tj = res.trajectory
    e = np.linalg.norm(tj.xyz - sc.truth.xyz, axis=1)
    return tj.valid, e, ~sc.truth.hidden


@pytest.mark.parametrize("kind,limit_mm", [("colour", 3.0), ("mono", 4.0)])
def test_accuracy_and_coverage_with_automatic_initialisation(kind: str, limit_mm: float) -> None:
    ok, e, visible = _errors(kind)
    assert ok[visible].mean() >= 0.98
    rms_mm = 1000 * np.sqrt(np.mean(e[ok] ** 2))
    assert rms_mm <= limit_mm


def test_trajectory_columns_and_quality_measures() -> None:
    sc, res = scene("colour"), tracked("colour")
    tj = res.trajectory
    assert len(tj) == sc.config.n_frames
    np.testing.assert_allclose(tj.t, np.arange(len(tj)) / 25.0)
    np.testing.assert_array_equal(tj.columns["frame"], np.arange(len(tj)))
    for name in ("u_left", "v_left", "u_right", "v_right", "conf_left", "conf_right", "reproj_err_px",
                 "epipolar_err_px", "status"):
        assert name in tj.columns
    ok = tj.valid
    assert np.nanmax(tj.columns["epipolar_err_px"][ok]) < 1.0
    assert np.nanmax(tj.columns["reproj_err_px"][ok]) < 0.5
    du = tj.columns["u_left"][ok] - sc.truth.uv_left[ok, 0]
    assert np.sqrt(np.mean(du**2)) < 0.3


def test_occluded_frames_are_nan_and_tracking_is_back_within_two_frames() -> None:
    sc, res = scene("occluded"), tracked("occluded")
    tj = res.trajectory
    hidden = np.flatnonzero(sc.truth.hidden)
    assert hidden.size == 6
    assert not tj.valid[hidden].any()                                  # NaN, not interpolated
    assert np.all(np.isnan(tj.xyz[hidden]))
    after = hidden[-1] + 1
    assert tj.valid[after + 1: after + 20].all() and tj.valid[after: after + 2].any()
    ok, e, visible = _errors("occluded")
    assert ok[visible].mean() >= 0.98
    assert 1000 * np.sqrt(np.mean(e[ok] ** 2)) <= 3.0


def test_epipolar_constraint_rejects_pairs() -> None:
    # A tolerance far below the tracking error rejects every pair: lost, not triangulated (after
    # two rejections both views re-acquire under the same constraint, and keep failing).
    sc = scene("short")
    cfg = StereoTrackingConfig(epipolar_tol_px=0.002)
    res = track_stereo(scene_stereo_source(sc), sc.rig, cfg,
                       roi_left=_roi(sc.truth.uv_left[0], sc.truth.radius_px[0, 0]),
                       roi_right=_roi(sc.truth.uv_right[0], sc.truth.radius_px[0, 1]))
    st = res.trajectory.columns["status"]
    assert st[0] == 4 and st[1] == 4 and np.all(np.isin(st, (3, 4)))
    assert not res.trajectory.valid.any()
    assert np.all(res.trajectory.columns["epipolar_err_px"][st == 4] > 0.002)


def _roi(uv: np.ndarray, r: float) -> tuple[float, float, float, float]:
    return (uv[0] - r, uv[1] - r, 2 * r, 2 * r)


def test_given_rois_and_rig_size_mismatch() -> None:
    sc = scene("short")
    res = track_stereo(scene_stereo_source(sc), sc.rig,
                       roi_left=_roi(sc.truth.uv_left[0], sc.truth.radius_px[0, 0]),
                       roi_right=_roi(sc.truth.uv_right[0], sc.truth.radius_px[0, 1]))
    assert res.init_frame == 0 and res.trajectory.valid.all()
    e = np.linalg.norm(res.trajectory.xyz - sc.truth.xyz, axis=1)
    assert 1000 * np.sqrt(np.mean(e**2)) < 3.0
    small = make_tm765_rig(seed=0, image_size=(640, 480))
    with pytest.raises(CaptureError, match="640x480"):
        track_stereo(scene_stereo_source(sc), small)
    with pytest.raises(CaptureError, match="both"):
        track_stereo(scene_stereo_source(sc), sc.rig, roi_left=(1, 1, 10, 10))
    with pytest.raises(CaptureError, match="outside"):
        track_stereo(scene_stereo_source(sc), sc.rig, roi_left=(760, 1, 30, 10), roi_right=(1, 1, 10, 10))
