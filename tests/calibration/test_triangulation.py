"""Triangulation and projection against known geometry (synthetic rig, exact and noisy points)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.calibration.projection import (
    project,
    project_stereo,
    to_right,
    undistort_normalized,
    undistort_pixels,
)
from trajsig.calibration.rig import Camera, RigError, StereoRig
from trajsig.calibration.synthetic import make_tm765_rig, rotation_xyz
from trajsig.calibration.triangulate import linear_triangulation, triangulate


@pytest.fixture(scope="module")
def rig() -> StereoRig:
    return make_tm765_rig(seed=3, baseline=0.25)


def _cloud(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.2, 0.2, n), rng.uniform(0.7, 1.6, n)])


def test_project_matches_manual_distortion_model(rig: StereoRig) -> None:
    X = _cloud(50)
    cam = rig.left
    k1, k2, p1, p2, k3 = cam.dist
    x, y = X[:, 0] / X[:, 2], X[:, 1] / X[:, 2]
    r2 = x * x + y * y
    rad = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    want = np.column_stack([cam.fx * xd + cam.K[0, 2], cam.fy * yd + cam.K[1, 2]])
    np.testing.assert_allclose(project(cam, X), want, atol=1e-9)


def test_project_jacobian_matches_finite_differences(rig: StereoRig) -> None:
    X = _cloud(5, 1)
    _, J = project(rig.right, X, with_jacobian=True)
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        num = (project(rig.right, X + d) - project(rig.right, X - d)) / (2 * h)
        np.testing.assert_allclose(J[:, :, k], num, rtol=1e-5, atol=1e-3)


def test_project_behind_camera_and_nan_give_nan(rig: StereoRig) -> None:
    X = np.array([[0.1, 0.0, 1.0], [0.0, 0.0, -1.0], [np.nan, 0, 1]])
    p = project(rig.left, X)
    assert np.all(np.isfinite(p[0])) and np.all(np.isnan(p[1:]))


def test_undistort_inverts_projection_to_1e6_px(rig: StereoRig) -> None:
    X = _cloud(400, 2)
    px = project(rig.left, X)
    xy = undistort_normalized(rig.left, px)
    np.testing.assert_allclose(xy, X[:, :2] / X[:, 2:], atol=1e-9)
    und = undistort_pixels(rig.left, px)
    ideal = X[:, :2] / X[:, 2:] * [rig.left.fx, rig.left.fy] + rig.left.principal_point
    assert np.abs(und - ideal).max() < 1e-6


def test_exact_points_triangulate_exactly(rig: StereoRig) -> None:
    X = _cloud(1000, 3)
    pl, pr = project_stereo(rig, X)
    for refine in (False, True):
        res = triangulate(rig, pl, pr, refine=refine)
        assert np.abs(res.xyz - X).max() < 1e-9
        assert np.nanmax(res.reproj_err_px) < 1e-7
        assert np.nanmax(res.epipolar_err_px) < 1e-6


def test_nan_inputs_and_shapes(rig: StereoRig) -> None:
    X = _cloud(6, 4)
    pl, pr = project_stereo(rig, X)
    pl[1] = np.nan
    pr[4, 0] = np.nan
    res = triangulate(rig, pl, pr)
    assert res.xyz.shape == (6, 3) and res.reproj_err_px.shape == (6,) and res.epipolar_err_px.shape == (6,)
    bad = np.zeros(6, bool)
    bad[[1, 4]] = True
    assert np.all(np.isnan(res.xyz[bad])) and np.all(np.isfinite(res.xyz[~bad]))
    assert np.all(np.isnan(res.reproj_err_px[bad])) and np.all(np.isnan(res.epipolar_err_px[bad]))
    assert not res.xyz.flags.writeable
    with pytest.raises(RigError):
        triangulate(rig, pl, pr[:5])
    empty = triangulate(rig, np.zeros((0, 2)), np.zeros((0, 2)))
    assert empty.xyz.shape == (0, 3)


def test_epipolar_error_equals_vertical_offset_for_rectified_pair() -> None:
    cam = Camera(np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]]), np.zeros(5), (640, 480))
    rig = StereoRig(cam, cam, np.eye(3), np.array([-0.2, 0.0, 0.0]))
    X = _cloud(20, 5)
    pl, pr = project_stereo(rig, X)
    pr[:, 1] += 1.5  # epipolar lines are image rows: each point is 1.5 px off the other's line
    res = triangulate(rig, pl, pr, refine=False)
    np.testing.assert_allclose(res.epipolar_err_px, 1.5, atol=1e-9)


def test_refinement_lowers_reprojection_error_and_3d_error(rig: StereoRig) -> None:
    rng = np.random.default_rng(6)
    X = _cloud(3000, 6)
    pl, pr = project_stereo(rig, X)
    pl_n = pl + rng.normal(0, 0.5, pl.shape)
    pr_n = pr + rng.normal(0, 0.5, pr.shape)
    lin = triangulate(rig, pl_n, pr_n, refine=False)
    ref = triangulate(rig, pl_n, pr_n, refine=True)
    assert np.all(ref.reproj_err_px <= lin.reproj_err_px + 1e-9)
    # 4 measurements, 3 unknowns: one residual degree of freedom, so E[el^2 + er^2] = sigma^2 and
    # the RMS over both views is sigma / sqrt(2) = 0.354 px
    assert 0.33 < float(np.sqrt(np.mean(ref.reproj_err_px**2))) < 0.38
    e_lin = np.linalg.norm(lin.xyz - X, axis=1).mean()
    e_ref = np.linalg.norm(ref.xyz - X, axis=1).mean()
    assert e_ref <= e_lin
    # depth error of stereo: sigma_z ~ z^2 / (f b) * sigma_disparity (0.5 px * sqrt(2))
    z = X[:, 2]
    sigma_z = z**2 / (rig.left.fx * rig.baseline) * 0.5 * np.sqrt(2)
    ratio = np.sqrt(np.mean(((ref.xyz[:, 2] - z) / sigma_z) ** 2))
    assert 0.6 < ratio < 1.4


def test_linear_triangulation_matches_opencv(rig: StereoRig) -> None:
    X = _cloud(30, 7)
    pl, pr = project_stereo(rig, X)
    xl = undistort_normalized(rig.left, pl)
    xr = undistort_normalized(rig.right, pr)
    P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
    P2 = np.hstack([rig.R, rig.T.reshape(3, 1)])
    h = cv2.triangulatePoints(P1, P2, xl.T, xr.T)
    np.testing.assert_allclose(linear_triangulation(rig.R, rig.T, xl, xr), (h[:3] / h[3]).T, atol=1e-9)


def test_points_behind_a_camera_are_nan() -> None:
    cam = Camera(np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]]), np.zeros(5), (640, 480))
    rig = StereoRig(cam, cam, np.eye(3), np.array([-0.2, 0.0, 0.0]))
    # disparity x_left - x_right = +20 px: in front (z = f b / d = 8 m); -20 px: behind both cameras
    pl = np.array([[400.0, 240.0], [400.0, 240.0]])
    pr = np.array([[380.0, 240.0], [420.0, 240.0]])
    res = triangulate(rig, pl, pr)
    np.testing.assert_allclose(res.xyz[0], [0.8, 0.0, 8.0], atol=1e-9)
    assert np.all(np.isnan(res.xyz[1])) and np.isnan(res.reproj_err_px[1])
    assert res.epipolar_err_px[1] == pytest.approx(0.0, abs=1e-9)  # on the epipolar line all the same


@settings(max_examples=15, deadline=None)
@given(scale=st.floats(0.1, 10.0), rx=st.floats(-20, 20), ry=st.floats(-20, 20), seed=st.integers(0, 10**6))
def test_triangulation_is_equivariant_to_rig_scale_and_pose(scale: float, rx: float, ry: float,
                                                            seed: int) -> None:
    """Scaling the rig and scene by s scales the points by s; pixel errors do not change."""
    base = make_tm765_rig(seed=seed % 7, toe_in_deg=3.0)
    R = rotation_xyz(rx, ry, 0.0) @ base.R
    rig1 = StereoRig(base.left, base.right, R, base.T)
    rig2 = StereoRig(base.left, base.right, R, base.T * scale)
    rng = np.random.default_rng(seed)
    X = _cloud(20, seed)
    X = X[to_right(rig1, X)[:, 2] > 0.2]
    pl, pr = project_stereo(rig1, X)
    pl = pl + rng.normal(0, 0.3, pl.shape)
    pr = pr + rng.normal(0, 0.3, pr.shape)
    a = triangulate(rig1, pl, pr)
    b = triangulate(rig2, pl, pr)
    np.testing.assert_allclose(b.xyz, a.xyz * scale, rtol=1e-6, atol=1e-9 * scale)
    np.testing.assert_allclose(b.reproj_err_px, a.reproj_err_px, atol=1e-6)
    np.testing.assert_allclose(b.epipolar_err_px, a.epipolar_err_px, atol=1e-6)
