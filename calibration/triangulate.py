"""Stereo triangulation of matched raw-image points, with per-point quality measures.

Pipeline (vectorised over N points): undistort both points to normalised coordinates (iterated
to convergence), linear (DLT) triangulation with P1 = [I | 0], P2 = [R | T], then optionally a
per-point Levenberg-Marquardt refinement that minimises the reprojection error in the *distorted*
pixel coordinates of both images (the quantity that is actually measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.calibration.projection import as_points, project, to_right, undistort_normalized
from trajsig.calibration.rig import RigError, StereoRig


@dataclass(frozen=True, eq=False)
class TriangulationResult:
    """Triangulated points and their errors.

    Attributes:
        xyz: (N, 3) points in the world (= left camera) frame, rig length units. NaN where an
            input point is NaN or the point triangulates behind either camera.
        reproj_err_px: (N,) RMS over the two views of the reprojection error of ``xyz`` (px).
        epipolar_err_px: (N,) mean of the distances of each undistorted point to the epipolar
            line of the other one (px, each in its own image).
        reproj_left_px, reproj_right_px: (N,) reprojection error in each view (px).
    """

    xyz: np.ndarray
    reproj_err_px: np.ndarray
    epipolar_err_px: np.ndarray
    reproj_left_px: np.ndarray
    reproj_right_px: np.ndarray

    def __post_init__(self) -> None:
        for name in ("xyz", "reproj_err_px", "epipolar_err_px", "reproj_left_px", "reproj_right_px"):
            a = np.array(getattr(self, name), dtype=np.float64, copy=True)
            a.setflags(write=False)
            object.__setattr__(self, name, a)


def linear_triangulation(R: np.ndarray, T: np.ndarray, xy_left: np.ndarray, xy_right: np.ndarray
                         ) -> np.ndarray:
    """DLT triangulation from normalised image coordinates.

    Args:
        R, T: right-from-left rotation (3, 3) and translation (3,).
        xy_left, xy_right: (N, 2) normalised (undistorted) image coordinates.

    Returns:
        (N, 3) points in the left frame (NaN where an input is NaN).
    """
    P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
    P2 = np.hstack([np.asarray(R, float), np.asarray(T, float).reshape(3, 1)])
    n = xy_left.shape[0]
    out = np.full((n, 3), np.nan)
    ok = np.all(np.isfinite(xy_left), axis=1) & np.all(np.isfinite(xy_right), axis=1)
    if not np.any(ok):
        return out
    xl, xr = xy_left[ok], xy_right[ok]
    A = np.stack([xl[:, :1] * P1[2] - P1[0], xl[:, 1:2] * P1[2] - P1[1],
                  xr[:, :1] * P2[2] - P2[0], xr[:, 1:2] * P2[2] - P2[1]], axis=1)  # (M, 4, 4)
    A /= np.linalg.norm(A, axis=2, keepdims=True)
    _, _, vt = np.linalg.svd(A)
    h = vt[:, -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        out[ok] = h[:, :3] / h[:, 3:4]
    return out


def _residuals(rig: StereoRig, X: np.ndarray, pl: np.ndarray, pr: np.ndarray,
               jac: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """Stacked residuals (N, 4) [left dx, dy, right dx, dy] and Jacobians (N, 4, 3)."""
    if jac:
        ql, jl = project(rig.left, X, with_jacobian=True)
        qr, jr = project(rig.right, to_right(rig, X), with_jacobian=True)
        J = np.concatenate([jl, jr @ rig.R], axis=1)
    else:
        ql = project(rig.left, X)
        qr = project(rig.right, to_right(rig, X))
        J = None
    return np.concatenate([ql - pl, qr - pr], axis=1), J


def refine_points(rig: StereoRig, X0: np.ndarray, pts_left: np.ndarray, pts_right: np.ndarray,
                  max_iter: int = 20, tol_px: float = 1e-10) -> np.ndarray:
    """Levenberg-Marquardt refinement of (N, 3) points minimising the distorted-pixel
    reprojection error in both views. Rows of ``X0`` that are NaN stay NaN."""
    X = X0.copy()
    active = np.all(np.isfinite(X), axis=1)
    lam = np.full(X.shape[0], 1e-3)
    for _ in range(max_iter):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        r, J = _residuals(rig, X[idx], pts_left[idx], pts_right[idx], jac=True)
        cost = np.sum(r * r, axis=1)
        good = np.all(np.isfinite(J), axis=(1, 2)) & np.isfinite(cost)
        JtJ = np.einsum("nki,nkj->nij", J, J)
        g = np.einsum("nki,nk->ni", J, r)
        damp = JtJ + lam[idx, None, None] * np.eye(3) * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] / 3
        damp[~good] = np.eye(3)
        g[~good] = 0.0
        step = -np.linalg.solve(damp, g[..., None])[..., 0]
        Xn = X[idx] + step
        rn, _ = _residuals(rig, Xn, pts_left[idx], pts_right[idx], jac=False)
        cost_n = np.sum(rn * rn, axis=1)
        better = good & np.isfinite(cost_n) & (cost_n <= cost)
        X[idx[better]] = Xn[better]
        lam[idx[better]] = np.maximum(lam[idx[better]] / 10, 1e-12)
        lam[idx[~better]] *= 10
        converged = (~good) | (better & (np.abs(cost - cost_n) <= tol_px * np.maximum(cost, 1e-12))) \
            | (lam[idx] > 1e8) | (np.linalg.norm(step, axis=1) <= 1e-14 * np.linalg.norm(Xn, axis=1))
        active[idx[converged]] = False
    return X


def epipolar_errors(rig: StereoRig, und_left_px: np.ndarray, und_right_px: np.ndarray) -> np.ndarray:
    """(N,) mean distance (px) of each undistorted point to the other's epipolar line."""
    F = np.linalg.inv(rig.right.K).T @ rig.E @ np.linalg.inv(rig.left.K)
    hl = np.column_stack([und_left_px, np.ones(len(und_left_px))])
    hr = np.column_stack([und_right_px, np.ones(len(und_right_px))])
    lr = hl @ F.T            # epipolar lines in the right image, (N, 3)
    ll = hr @ F              # epipolar lines in the left image
    alg = np.sum(hr * lr, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        d_r = np.abs(alg) / np.hypot(lr[:, 0], lr[:, 1])
        d_l = np.abs(alg) / np.hypot(ll[:, 0], ll[:, 1])
    return 0.5 * (d_l + d_r)


def _norm_to_px(K: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return np.column_stack([K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2], K[1, 1] * xy[:, 1] + K[1, 2]])


def triangulate(rig: StereoRig, pts_left: np.ndarray, pts_right: np.ndarray, refine: bool = True
                ) -> TriangulationResult:
    """Triangulate matched points given in raw (distorted) pixel coordinates.

    Args:
        rig: the calibrated stereo rig.
        pts_left, pts_right: (N, 2) distorted pixel coordinates; NaN rows are lost points.
        refine: minimise the reprojection error in both images after the linear solution.

    Returns:
        :class:`TriangulationResult`; ``xyz`` in the left (world) frame, rig length units.
    """
    pl = as_points(pts_left, 2, "pts_left")
    pr = as_points(pts_right, 2, "pts_right")
    if pl.shape != pr.shape:
        raise RigError(f"pts_left and pts_right differ in shape: {pl.shape} vs {pr.shape}")
    ok = np.all(np.isfinite(pl), axis=1) & np.all(np.isfinite(pr), axis=1)
    pl = np.where(ok[:, None], pl, np.nan)
    pr = np.where(ok[:, None], pr, np.nan)
    xl = undistort_normalized(rig.left, pl)
    xr = undistort_normalized(rig.right, pr)
    X = linear_triangulation(rig.R, rig.T, xl, xr)
    with np.errstate(invalid="ignore"):
        in_front = (X[:, 2] > 0) & (to_right(rig, X)[:, 2] > 0)
    X[~in_front] = np.nan
    if refine and np.any(in_front):
        X = refine_points(rig, X, pl, pr)
    r, _ = _residuals(rig, X, pl, pr, jac=False)
    el = np.hypot(r[:, 0], r[:, 1])
    er = np.hypot(r[:, 2], r[:, 3])
    epi = epipolar_errors(rig, _norm_to_px(rig.left.K, xl), _norm_to_px(rig.right.K, xr))
    epi[~ok] = np.nan
    return TriangulationResult(xyz=X, reproj_err_px=np.sqrt(0.5 * (el**2 + er**2)),
                               epipolar_err_px=epi, reproj_left_px=el, reproj_right_px=er)
