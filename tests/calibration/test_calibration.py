"""Stereo calibration against ground truth: synthetic TM-765 renders and OpenCV's real 9x6 set."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from repo_paths import SHARED_DATA
from trajsig.calibration.board import Board, Detection, align_ordering, detect_board, grid_orderings
from trajsig.calibration.calibrate import (
    CalibrationError,
    CalibrationOptions,
    calibrate_detections,
    calibrate_images,
    format_report,
)
from trajsig.calibration.image_io import expand_source, iter_grey_frames
from trajsig.calibration.synthetic import make_tm765_rig, render_board_views
from trajsig.calibration.triangulate import triangulate

DATA = SHARED_DATA
REAL = DATA / "stereo" / "opencv_9x6"
BOARD = Board(9, 6, 0.04)


def _rot_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    rv, _ = cv2.Rodrigues(Ra @ Rb.T)
    return float(np.degrees(np.linalg.norm(rv)))


@pytest.fixture(scope="module")
def synthetic():
    """16 rendered pairs: 2 with the board partly outside one camera, 1 heavily defocused."""
    rig = make_tm765_rig(seed=2, baseline=0.3, toe_in_deg=8.0)
    views = render_board_views(rig, BOARD, 16, seed=102, n_partial=2, n_blurred=1, sigma_grey=2.0)
    det_l = [detect_board(v.left, BOARD) for v in views]
    det_r = [detect_board(v.right, BOARD) for v in views]
    res = calibrate_detections(det_l, det_r, BOARD, (768, 576))
    return rig, views, det_l, det_r, res


def test_synthetic_targets(synthetic) -> None:
    rig, _views, _dl, _dr, res = synthetic
    est = res.rig
    assert res.n_used >= 12
    for a, b in ((est.left, rig.left), (est.right, rig.right)):
        assert abs(a.fx / b.fx - 1) < 0.003 and abs(a.fy / b.fy - 1) < 0.003
        assert np.all(np.abs(a.principal_point - b.principal_point) < 3.0)
    assert abs(est.baseline / rig.baseline - 1) < 0.005
    assert _rot_deg(est.R, rig.R) < 0.1
    assert res.rms_stereo <= 0.3 and est.rms == res.rms_stereo
    assert res.epipolar_mean_px < 0.2
    assert est.square_size == 0.04 and set(est.rectification) == {"R1", "R2", "P1", "P2", "Q"}


def test_synthetic_rejections_are_explained(synthetic) -> None:
    _rig, views, _dl, _dr, res = synthetic
    for v, rep in zip(views, res.views, strict=True):
        if not (v.in_left and v.in_right):
            side = "left" if not v.in_left else "right"
            assert not rep.used and rep.reason == f"board not found in {side} view"
        elif v.blur_sigma > 3:
            assert not rep.used and ("blurred" in rep.reason or "not found" in rep.reason)
        else:
            assert rep.used, rep.reason
            assert rep.rms_stereo < 0.3 and np.isfinite(rep.sharpness_left)
    table = format_report(res)
    assert "board not found in" in table and f"{res.n_used} of 16 pairs used" in table


def test_triangulated_board_corners(synthetic) -> None:
    """Board corners (boards 0.75-1.3 m away) triangulated with the *estimated* rig."""
    _rig, views, det_l, det_r, res = synthetic
    abs_err, shape_err, spacing = [], [], []
    for i in res.used_indices:
        v = views[i]
        cl = det_l[i].corners
        tri = triangulate(res.rig, cl, align_ordering(cl, det_r[i].corners, BOARD))
        truth = BOARD.object_points() @ v.R_board.T + v.t_board
        X = tri.xyz if np.linalg.norm(cl[0] - v.corners_left[0]) < 2 else tri.xyz[::-1]
        depth = np.linalg.norm(truth, axis=1)
        abs_err.append(np.linalg.norm(X - truth, axis=1) / depth)
        a, b = X - X.mean(0), truth - truth.mean(0)
        U, _, Vt = np.linalg.svd(a.T @ b)
        Rf = U @ np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))]) @ Vt
        shape_err.append(np.linalg.norm(a @ Rf - b, axis=1) / depth)
        g = X.reshape(6, 9, 3)
        spacing.append(np.linalg.norm(np.diff(g, axis=1), axis=2).ravel())
        assert np.all(tri.reproj_err_px < 0.5)
    abs_err, shape_err, spacing = map(np.concatenate, (abs_err, shape_err, spacing))
    # per metre of distance: the board's shape is reproduced within 1 mm (measured 0.3-0.6 mm/m)
    assert np.sqrt(np.mean(shape_err**2)) < 1e-3
    # its position within 1.5 mm: this includes the rotation of the whole world frame that the
    # left principal-point error leaves (~1 mm/m per px; about 1 mm/m here, uniform over views)
    assert np.sqrt(np.mean(abs_err**2)) < 1.5e-3
    assert abs(np.mean(spacing) / BOARD.square - 1) < 0.002


def test_outlier_view_is_removed(synthetic) -> None:
    rig, _views, det_l, det_r, res = synthetic
    bad = res.used_indices[3]
    rng = np.random.default_rng(0)
    corrupted = list(det_r)
    c = det_r[bad].corners + rng.normal(0, 2.0, det_r[bad].corners.shape)
    corrupted[bad] = Detection(True, c, "classic", det_r[bad].sharpness_px)
    res2 = calibrate_detections(det_l, corrupted, BOARD, (768, 576))
    rep = res2.views[bad]
    assert not rep.used and rep.reason.startswith("outlier") and "right" in rep.reason
    assert res2.n_used == res.n_used - 1 and res2.iterations >= 2
    assert abs(res2.rig.baseline / rig.baseline - 1) < 0.005 and res2.rms_stereo < 0.3


def test_too_few_views_is_an_error(synthetic) -> None:
    _rig, _views, det_l, det_r, _res = synthetic
    none = [Detection(False, None, reason="board not found")] * len(det_r)
    with pytest.raises(CalibrationError, match="only 0 of 16 pairs"):
        calibrate_detections(det_l, none, BOARD, (768, 576))


@settings(max_examples=20, deadline=None)
@given(k=st.integers(0, 3), shift=st.floats(-150, 150), angle=st.floats(-15, 15))
def test_align_ordering_recovers_the_left_order(k: int, shift: float, angle: float) -> None:
    board = Board(9, 6)
    j, i = np.mgrid[0:6, 0:9]
    left = np.column_stack([100 + 30 * i.ravel() + 2 * j.ravel(), 80 + 28 * j.ravel()]).astype(float)
    a = np.radians(angle)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    right = left @ R.T + [shift, 3.0]
    scrambled = grid_orderings(right, board)[k]
    np.testing.assert_allclose(align_ordering(left, scrambled, board), right)


@pytest.fixture(scope="module")
def real():
    if not REAL.is_dir():
        pytest.skip("shared data folder absent")
    left, right = expand_source(REAL / "left"), expand_source(REAL / "right")
    return calibrate_images(iter_grey_frames(left), iter_grey_frames(right), Board(9, 6, 1.0))


def test_real_opencv_set_beats_stereo_calib(real) -> None:
    assert real.n_used == 13 == len(real.views)
    assert real.rms_stereo <= 0.5 and real.rms_stereo < 0.605  # stereo_calib.cpp: 0.605 px
    assert 3.2 <= real.rig.baseline <= 3.5
    assert real.epipolar_mean_px < 0.434  # stereo_calib.cpp's average epipolar error
    # the two cameras are nearly parallel and side by side
    assert _rot_deg(real.rig.R, np.eye(3)) < 2 and real.rig.T[0] < -3.2
    for cam in (real.rig.left, real.rig.right):
        assert 500 < cam.fx < 570 and abs(cam.fx / cam.fy - 1) < 0.01


def test_real_set_intrinsics_agree_between_models(real) -> None:
    """The rational model changes the distortion description, not the geometry."""
    left, right = expand_source(REAL / "left"), expand_source(REAL / "right")
    rat = calibrate_images(iter_grey_frames(left), iter_grey_frames(right), Board(9, 6, 1.0),
                           CalibrationOptions(model="rational", stereo_intrinsics="fix"))
    assert rat.rig.left.dist.size == 8 and rat.n_used == 13
    assert rat.rms_stereo <= 0.5
    assert abs(rat.rig.baseline - real.rig.baseline) < 0.02


@pytest.mark.skipif(not REAL.is_dir(), reason="shared data folder absent")
def test_detection_rejects_blur_and_wrong_board_size() -> None:
    img = cv2.imread(str(REAL / "left" / "left02.jpg"), cv2.IMREAD_GRAYSCALE)
    sharp = detect_board(img, Board(9, 6))
    assert sharp.usable and 2.0 < sharp.sharpness_px < 4.0 and sharp.window == 7
    blurred = detect_board(cv2.GaussianBlur(img, (0, 0), 3.0), Board(9, 6))
    assert blurred.found and not blurred.usable and blurred.reason.startswith("blurred")
    assert blurred.sharpness_px > 6
    # a sub-grid of the real 9x6 board: found by OpenCV's detector, refused here
    sub = detect_board(img, Board(8, 6))
    assert not sub.found and "larger than 8x6" in sub.reason
