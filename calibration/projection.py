"""Projection of 3-D points through the OpenCV camera model (pinhole + lens distortion).

Pixel coordinates have the origin at the centre of the top-left pixel (OpenCV). Lengths are in
the rig's unit (the calibration board's square-size unit).
"""

from __future__ import annotations

import cv2
import numpy as np
from trajsig.calibration.rig import Camera, RigError, StereoRig

#: Termination criteria for iterative undistortion: the EPS test is on the reprojection error in
#: pixels (OpenCV >= 4.x), so 1e-9 px / 100 iterations is converged for any realistic lens.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-9)


def as_points(a: np.ndarray, dim: int, name: str) -> np.ndarray:
    """``a`` as a float64 (N, dim) array; raises :class:`RigError` for another shape."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1 and arr.size == dim:
        arr = arr.reshape(1, dim)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise RigError(f"{name} must have shape (N, {dim}), got {arr.shape}")
    return arr


def _rvec(R: np.ndarray) -> np.ndarray:
    rvec, _ = cv2.Rodrigues(np.asarray(R, dtype=np.float64))
    return rvec.reshape(3)


def project(camera: Camera, xyz_cam: np.ndarray, *, with_jacobian: bool = False
            ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Distorted pixel coordinates of points given in the camera's own frame.

    Args:
        camera: the camera.
        xyz_cam: (N, 3) points in the camera frame (length units). Points with NaN
            coordinates or with z <= 0 (behind the camera) project to NaN.
        with_jacobian: also return d(pixel)/d(xyz_cam), shape (N, 2, 3).

    Returns:
        (N, 2) pixel coordinates (float64), and the Jacobian when asked.
    """
    X = as_points(xyz_cam, 3, "xyz_cam")
    n = X.shape[0]
    out = np.full((n, 2), np.nan)
    jac = np.full((n, 2, 3), np.nan)
    ok = np.all(np.isfinite(X), axis=1) & (X[:, 2] > 0) if n else np.zeros(0, bool)
    if np.any(ok):
        pts, j = cv2.projectPoints(X[ok].reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                   camera.K, camera.dist)
        out[ok] = pts.reshape(-1, 2)
        if with_jacobian:
            # With rvec = tvec = 0 a point X projects as proj(X + tvec): d/dX = d/dtvec.
            jac[ok] = j[:, 3:6].reshape(-1, 2, 3)
    return (out, jac) if with_jacobian else out


def to_right(rig: StereoRig, xyz_world: np.ndarray) -> np.ndarray:
    """(N, 3) world (= left camera) points expressed in the right camera frame: R x + T."""
    X = as_points(xyz_world, 3, "xyz_world")
    return X @ rig.R.T + rig.T


def project_stereo(rig: StereoRig, xyz_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distorted pixel coordinates (left (N, 2), right (N, 2)) of world (= left-frame) points."""
    X = as_points(xyz_world, 3, "xyz_world")
    return project(rig.left, X), project(rig.right, to_right(rig, X))


def undistort_normalized(camera: Camera, pts_px: np.ndarray) -> np.ndarray:
    """(N, 2) ideal normalised image coordinates (x/z, y/z) of distorted pixel points.

    Iterates to convergence (:data:`UNDISTORT_CRITERIA`); NaN rows stay NaN.
    """
    P = as_points(pts_px, 2, "pixel points")
    out = np.full(P.shape, np.nan)
    ok = np.all(np.isfinite(P), axis=1)
    if np.any(ok):
        und = cv2.undistortPoints(P[ok].reshape(-1, 1, 2), camera.K, camera.dist,
                                  criteria=UNDISTORT_CRITERIA)
        out[ok] = und.reshape(-1, 2)
    return out


def undistort_pixels(camera: Camera, pts_px: np.ndarray) -> np.ndarray:
    """(N, 2) undistorted pixel coordinates (same K, no distortion) of distorted pixel points."""
    xy = undistort_normalized(camera, pts_px)
    K = camera.K
    return np.column_stack([K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2],
                            K[1, 1] * xy[:, 1] + K[1, 2]])


def rig_rvec(rig: StereoRig) -> np.ndarray:
    """(3,) Rodrigues vector of ``rig.R``."""
    return _rvec(rig.R)
