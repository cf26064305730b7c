"""Synthetic stereo rig like the paper's (two CCIR 768x576 TM-765 cameras, 25 fps) and
checkerboard renders with known truth.

Rendering ray-casts every sub-pixel of the *distorted* image: the sub-pixel centre is undistorted
(iteratively, to 1e-9 px) into its viewing ray, the ray is intersected with the board plane and
the checkerboard is evaluated there; ``supersample`` x ``supersample`` sub-pixels are area
averaged (anti-aliasing). Then exposure (black/white level, vignetting), a mild optical blur,
and Gaussian sensor noise are applied. Everything is deterministic from the seed.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from trajsig.calibration.board import Board
from trajsig.calibration.projection import project
from trajsig.calibration.rig import Camera, StereoRig

#: CCIR frame size of the paper's TM-765 cameras (width, height) and frame rate.
TM765_SIZE = (768, 576)
TM765_FPS = 25.0


def rotation_xyz(rx_deg: float, ry_deg: float, rz_deg: float) -> np.ndarray:
    """(3, 3) rotation Rz @ Ry @ Rx from angles in degrees."""
    ax, ay, az = np.radians([rx_deg, ry_deg, rz_deg])
    Rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    Ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    Rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def make_tm765_camera(rng: np.random.Generator, f_px: float = 1000.0,
                      image_size: tuple[int, int] = TM765_SIZE) -> Camera:
    """A 768x576 camera with f ~ ``f_px`` (+-3 %), square pixels (+-0.2 %), principal point within
    ~12 px of the centre, and radial (k1, k2, k3) + tangential (p1, p2) distortion of a typical
    8-12 mm CCTV lens."""
    w, h = image_size
    fx = f_px * (1 + rng.uniform(-0.03, 0.03))
    fy = fx * (1 + rng.uniform(-0.002, 0.002))
    cx = (w - 1) / 2 + rng.uniform(-12, 12)
    cy = (h - 1) / 2 + rng.uniform(-10, 10)
    dist = np.array([rng.uniform(-0.28, -0.18), rng.uniform(0.08, 0.16), rng.uniform(-1.5e-3, 1.5e-3),
                     rng.uniform(-1.5e-3, 1.5e-3), rng.uniform(-0.06, -0.02)])
    return Camera(K=np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), dist=dist, image_size=(w, h))


def make_tm765_rig(seed: int = 0, baseline: float = 0.2, toe_in_deg: float = 6.0, f_px: float = 1000.0,
                   image_size: tuple[int, int] = TM765_SIZE, square_size: float = 1.0) -> StereoRig:
    """A synthetic stereo pair like the paper's: two 768x576 cameras side by side.

    Args:
        seed: random seed for the small per-camera variations (deterministic).
        baseline: distance between the camera centres (length units, metres); 0.15-0.3 m typical.
        toe_in_deg: convergence angle between the optical axes (the right camera is turned
            towards the left one about its y axis); the axes cross at about baseline / tan(toe_in)
            (1.9 m for the defaults). A small random roll/pitch (<= 0.3 deg) is added.
        f_px: nominal focal length in pixels.
        image_size: (width, height).
        square_size: recorded in the rig (board square size).

    Returns:
        the :class:`StereoRig` (world = left camera frame, x_right = R x_left + T).
    """
    rng = np.random.default_rng(seed)
    left = make_tm765_camera(rng, f_px, image_size)
    right = make_tm765_camera(rng, f_px, image_size)
    # World-from-right rotation: yaw -toe_in (axis turned towards -x) plus small pitch/roll.
    R_wr = rotation_xyz(rng.uniform(-0.3, 0.3), -toe_in_deg, rng.uniform(-0.3, 0.3))
    C = np.array([baseline, rng.uniform(-0.002, 0.002) * baseline, rng.uniform(-0.01, 0.01) * baseline])
    R = R_wr.T
    T = -R @ C
    return StereoRig(left=left, right=right, R=R, T=T, square_size=square_size)


# --------------------------------------------------------------------------- lens model maps

def scaled_camera_matrix(K: np.ndarray, s: int) -> np.ndarray:
    """(3, 3) K of the same camera rendered at ``s`` x the resolution (pixel-centre convention:
    high-res pixel i covers low-res coordinates [(i)/s - 0.5, (i+1)/s - 0.5])."""
    Ks = np.array(K, dtype=np.float64, copy=True)
    Ks[0, 0] *= s
    Ks[0, 1] *= s
    Ks[1, 1] *= s
    Ks[0, 2] = (Ks[0, 2] + 0.5) * s - 0.5
    Ks[1, 2] = (Ks[1, 2] + 0.5) * s - 0.5
    return Ks


_RAY_CACHE: dict[tuple, np.ndarray] = {}


def undistorted_ray_grid(camera: Camera, supersample: int = 1) -> np.ndarray:
    """(H*s, W*s, 2) float32 ideal normalised coordinates (x/z, y/z) of the ray through every
    (sub)pixel centre of the *distorted* image.

    The rays are computed exactly (iterative undistortion converged to 1e-9 px) on a one-pixel
    grid covering the image plus a one-pixel border, and bilinearly interpolated at the sub-pixel
    centres: the lens mapping is smooth, so the interpolation error is below 1e-4 px for
    realistic lenses. Cached per camera (the 4 most recent camera/supersample pairs).
    """
    from trajsig.calibration.projection import UNDISTORT_CRITERIA

    s = int(supersample)
    if s < 1:
        raise ValueError(f"supersample must be >= 1, got {supersample}")
    key = (camera.K.tobytes(), camera.dist.tobytes(), camera.image_size, s)
    hit = _RAY_CACHE.get(key)
    if hit is not None:
        return hit
    w, h = camera.image_size
    gu, gv = np.meshgrid(np.arange(-1, w + 1, dtype=np.float64), np.arange(-1, h + 1, dtype=np.float64))
    pts = np.stack([gu, gv], axis=-1).reshape(-1, 1, 2)
    grid = cv2.undistortPoints(pts, camera.K, camera.dist, criteria=UNDISTORT_CRITERIA)
    grid = grid.reshape(h + 2, w + 2, 2)
    if s == 1:
        rays = grid[1:-1, 1:-1].astype(np.float32)
    else:
        # sub-pixel centre (i + 0.5) / s - 0.5 in pixel units; +1 for the border of the grid
        su = ((np.arange(w * s) + 0.5) / s - 0.5 + 1).astype(np.float32)
        sv = ((np.arange(h * s) + 0.5) / s - 0.5 + 1).astype(np.float32)
        mx, my = np.meshgrid(su, sv)
        # float64 grid -> remap needs float32 images; subtract the pixel-grid rays' linear part
        # first so float32 keeps ~1e-9 relative precision on the small remainder
        lin_x = (gu - camera.K[0, 2]) / camera.K[0, 0]
        lin_y = (gv - camera.K[1, 2]) / camera.K[1, 1]
        rem = np.stack([grid[..., 0] - lin_x, grid[..., 1] - lin_y], axis=-1).astype(np.float32)
        rem_s = cv2.remap(rem, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        ux = (mx.astype(np.float64) - 1 - camera.K[0, 2]) / camera.K[0, 0]
        uy = (my.astype(np.float64) - 1 - camera.K[1, 2]) / camera.K[1, 1]
        rays = np.stack([ux + rem_s[..., 0], uy + rem_s[..., 1]], axis=-1).astype(np.float32)
    rays.setflags(write=False)
    if len(_RAY_CACHE) >= 4:
        _RAY_CACHE.pop(next(iter(_RAY_CACHE)))
    _RAY_CACHE[key] = rays
    return rays


def ideal_to_distorted_maps(camera: Camera, supersample: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` tables turning an ideal pinhole image into the camera's distorted image.

    The ideal image is rendered with no distortion and the camera matrix
    ``scaled_camera_matrix(camera.K, s)`` at size (W*s, H*s). The maps have shape (H*s, W*s):
    ``distorted_s = cv2.remap(ideal_s, map_x, map_y, cv2.INTER_LINEAR)``; with s > 1 area-average
    the result down to (W, H) (``cv2.resize(..., interpolation=cv2.INTER_AREA)``, or
    :func:`distort_ideal_image`) for an anti-aliased camera image.

    Returns:
        (map_x, map_y) float32 arrays of shape (H*s, W*s), ideal-image pixel coordinates.
    """
    s = int(supersample)
    rays = undistorted_ray_grid(camera, s)
    Ks = scaled_camera_matrix(camera.K, s)
    x = rays[..., 0].astype(np.float64)
    y = rays[..., 1].astype(np.float64)
    map_x = (Ks[0, 0] * x + Ks[0, 1] * y + Ks[0, 2]).astype(np.float32)
    map_y = (Ks[1, 1] * y + Ks[1, 2]).astype(np.float32)
    return map_x, map_y


def distort_ideal_image(camera: Camera, ideal: np.ndarray, supersample: int = 1,
                        maps: tuple[np.ndarray, np.ndarray] | None = None,
                        border_value: float = 0.0) -> np.ndarray:
    """The camera's (W, H) distorted image from an ideal pinhole image rendered at ``supersample``
    x resolution with ``scaled_camera_matrix(K, s)``; remap then area-average (anti-aliased).
    Pass precomputed ``maps`` (from :func:`ideal_to_distorted_maps`) to save time."""
    s = int(supersample)
    mx, my = maps if maps is not None else ideal_to_distorted_maps(camera, s)
    out = cv2.remap(ideal, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                    borderValue=border_value)
    if s > 1:
        out = cv2.resize(out, camera.image_size, interpolation=cv2.INTER_AREA)
    return out


def add_sensor_noise(img: np.ndarray, sigma_grey: float, rng: np.random.Generator) -> np.ndarray:
    """``img`` (grey levels, any float or uint8 array) plus Gaussian noise of ``sigma_grey``
    grey levels, rounded and clipped to uint8."""
    noisy = np.asarray(img, dtype=np.float32) + rng.normal(0.0, sigma_grey, np.shape(img)).astype(np.float32)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- board renders

@dataclass(frozen=True, eq=False)
class BoardView:
    """One rendered stereo view of a board with its ground truth.

    Attributes:
        index: view number (0-based).
        left, right: (H, W) uint8 grey images, or (H, W, 3) uint8 BGR when rendered in colour.
        R_board, t_board: board pose in the world (= left camera) frame, X_w = R_board X_b + t_board.
        corners_left, corners_right: (n, 2) true distorted pixel positions of the inner corners
            (board order, row by row), NaN for corners behind a camera.
        in_left, in_right: whether the whole board outline lies inside each image.
        blur_sigma: the Gaussian optical blur applied (px); exposure: (black, white) grey levels.
    """

    index: int
    left: np.ndarray
    right: np.ndarray
    R_board: np.ndarray
    t_board: np.ndarray
    corners_left: np.ndarray
    corners_right: np.ndarray
    in_left: bool
    in_right: bool
    blur_sigma: float = 0.0
    exposure: tuple[float, float] = (0.0, 255.0)
    extras: dict = field(default_factory=dict)


def board_reflectance(board: Board, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Reflectance (0 black .. 1 white; NaN off the board) at board-plane points (u, v)."""
    uv = np.stack([np.asarray(u, np.float32), np.asarray(v, np.float32)], axis=-1) / np.float32(board.square)
    refl = _reflectance_squares(board, np.nan_to_num(uv, nan=-1e6, posinf=1e6, neginf=-1e6))
    return np.where(refl < 0, np.float32(np.nan), refl)


def _reflectance_squares(board: Board, uv: np.ndarray) -> np.ndarray:
    """Reflectance from (..., 2) float32 board coordinates in square units; -1 off the board."""
    x0, y0, x1, y1 = (e / board.square for e in board.extent)
    shape = uv.shape[:-1]
    flat = np.ascontiguousarray(uv.reshape(-1, 1, 2), dtype=np.float32)
    on = cv2.inRange(flat, (x0, y0), (x1, y1)).reshape(shape) > 0
    fl = np.floor(np.clip(flat, -4.0, max(board.cols, board.rows) + 4.0))
    insq = cv2.inRange(fl, (-1.0, -1.0), (board.cols - 1.0, board.rows - 1.0)).reshape(shape) > 0
    parity = (fl[..., 0] + fl[..., 1]).astype(np.int32).reshape(shape) & 1
    refl = np.where(insq & (parity == 0), np.float32(0.0), np.float32(1.0))
    refl[~on] = -1.0
    return refl


def render_board_image(camera: Camera, board: Board, R_cb: np.ndarray, t_cb: np.ndarray,
                       supersample: int = 3, background: float = 0.45) -> np.ndarray:
    """Anti-aliased (H, W) float32 reflectance image (0..1) of the board seen by ``camera``.

    Args:
        R_cb, t_cb: board pose in the camera frame (X_cam = R_cb X_board + t_cb).
        supersample: sub-pixels per pixel side (area averaged).
        background: reflectance off the board (a smooth left-to-right gradient around it).
    """
    s = int(supersample)
    rays = undistorted_ray_grid(camera, s)
    Hm = np.column_stack([R_cb[:, 0], R_cb[:, 1], np.asarray(t_cb, float).reshape(3)])
    Hi = np.linalg.inv(Hm)
    Hi[:2] /= board.square                      # board coordinates in square units
    Hi /= np.abs(Hi[2]).max()
    w, h = camera.image_size
    c = Hi[2, 0] * rays[..., 0] + Hi[2, 1] * rays[..., 1] + np.float32(Hi[2, 2])
    uv = cv2.perspectiveTransform(rays.reshape(-1, 1, 2), Hi).reshape(h * s, w * s, 2)
    refl = _reflectance_squares(board, uv)
    refl[c <= 0] = -1.0                          # behind the camera: not the board
    bg = (background * (0.85 + 0.3 * np.linspace(0, 1, w * s, dtype=np.float32)))[None, :]
    img = np.where(refl < 0, bg, refl).astype(np.float32)
    if s > 1:
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    return img


def expose(refl: np.ndarray, black: float, white: float, vignetting: float = 0.2) -> np.ndarray:
    """Grey levels (float32) from reflectance: black + (white - black) * refl, times a radial
    vignetting falloff 1 - vignetting * (r / r_corner)^2."""
    h, w = refl.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
    return ((black + (white - black) * refl) * (1 - vignetting * r2)).astype(np.float32)


def _outline(board: Board) -> np.ndarray:
    x0, y0, x1, y1 = board.extent
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=np.float64)


def _inside(px: np.ndarray, size: tuple[int, int], margin: float) -> bool:
    w, h = size
    return bool(np.all(np.isfinite(px)) and np.all(px[:, 0] >= margin) and np.all(px[:, 0] <= w - 1 - margin)
                and np.all(px[:, 1] >= margin) and np.all(px[:, 1] <= h - 1 - margin))


def default_board_distance(rig: StereoRig, board: Board) -> tuple[float, float]:
    """Distances (length units) at which the board spans 80 % and 45 % of the image width."""
    x0, _, x1, _ = board.extent
    f = 0.5 * (rig.left.fx + rig.right.fx)
    w = rig.left.image_size[0]
    return (f * (x1 - x0) / (0.8 * w), f * (x1 - x0) / (0.45 * w))


def sample_board_poses(rig: StereoRig, board: Board, n_views: int, rng: np.random.Generator,
                       n_partial: int = 0, distance: tuple[float, float] | None = None,
                       max_tilt_deg: float = 40.0, max_roll_deg: float = 20.0
                       ) -> list[tuple[np.ndarray, np.ndarray, bool]]:
    """Random board poses (R_board, t_board, partial) in the world frame.

    Full views keep the whole board outline inside both images (10 px margin); the last
    ``n_partial`` views put the board partly outside one camera (alternately right and left)
    while keeping it inside the other. ``distance`` (length units) defaults to the range in which
    the board spans 45-80 % of the image width (0.72-1.27 m for a 9x6 board of 40 mm squares).
    """
    distance = distance or default_board_distance(rig, board)
    C_r = rig.right_center
    mid = 0.5 * C_r
    centre_local = np.array([(board.cols - 1) / 2, (board.rows - 1) / 2, 0.0]) * board.square
    out: list[tuple[np.ndarray, np.ndarray, bool]] = []
    outline = _outline(board)
    tries = 0
    while len(out) < n_views:
        tries += 1
        if tries > 5000 * max(n_views, 1):
            raise ValueError(f"could not place the {board.cols}x{board.rows} board (square {board.square:g}) "
                             f"at distances {distance[0]:.3g}-{distance[1]:.3g} in both cameras")
        partial = len(out) >= n_views - n_partial
        d = rng.uniform(*distance)
        spread = 0.35 if not partial else 0.8
        centre = mid + np.array([rng.uniform(-spread, spread) * d * 0.4,
                                 rng.uniform(-spread, spread) * d * 0.3, d])
        R = rotation_xyz(rng.uniform(-max_tilt_deg, max_tilt_deg), rng.uniform(-max_tilt_deg, max_tilt_deg),
                 rng.uniform(-max_roll_deg, max_roll_deg))
        t = centre - R @ centre_local
        Xw = outline @ R.T + t
        pl = project(rig.left, Xw)
        pr = project(rig.right, Xw @ rig.R.T + rig.T)
        inl = _inside(pl, rig.left.image_size, 10)
        inr = _inside(pr, rig.right.image_size, 10)
        # board must face both cameras
        n = R[:, 2]
        if not (n @ (t - 0) > 0 and n @ (t - C_r) > 0):
            continue
        if not partial and inl and inr:
            out.append((R, t, False))
        elif partial:
            # alternately cut the right and the left camera (some inner corners outside it, the
            # board centre inside); prefer the other camera to see the whole board, but accept
            # any cut after many tries (with a small baseline both views nearly coincide)
            cut_right = (n_views - len(out)) % 2 == 1
            cam_cut = rig.right if cut_right else rig.left
            full_ok = (inl if cut_right else inr) or tries % 200 == 0
            pts_w = np.vstack([board.object_points(), centre_local]) @ R.T + t
            pc = project(cam_cut, pts_w @ rig.R.T + rig.T if cut_right else pts_w)
            if full_ok and not _inside(pc[:-1], cam_cut.image_size, 0) \
                    and _inside(pc[-1:], cam_cut.image_size, 0):
                out.append((R, t, True))
    return out


def render_board_views(rig: StereoRig, board: Board, n_views: int, seed: int = 0, monochrome: bool = True,
                       *, n_partial: int = 2, sigma_grey: float = 2.0, supersample: int = 3,
                       blur_sigma: tuple[float, float] = (0.3, 0.7), n_blurred: int = 0,
                       distance: tuple[float, float] | None = None) -> list[BoardView]:
    """Render ``n_views`` stereo views of ``board`` through ``rig`` with known truth.

    Args:
        rig: the stereo rig (e.g. :func:`make_tm765_rig`); lengths in the board's unit.
        board: the board (its ``square`` in the rig's length unit, e.g. 0.04 m).
        n_views: number of stereo pairs, including ``n_partial`` pairs where the board is
            partly outside one camera (calibration must reject them) and ``n_blurred`` pairs
            with heavy defocus (sigma 4-5 px).
        seed: all randomness (poses, exposure, blur, noise) derives from it.
        monochrome: grey (H, W) images like the TM-765; else (H, W, 3) BGR with a colour cast.
        sigma_grey: sensor noise standard deviation in grey levels.
        supersample: anti-aliasing sub-pixels per pixel side.
        blur_sigma: range of the Gaussian optical blur (px) of normal views.
        distance: range of board distances from the rig (length units); default: where the
            board spans 45-80 % of the image width (:func:`default_board_distance`).

    Returns:
        the views, in order; the partial and blurred ones are at the end, shuffled in.
    """
    rng = np.random.default_rng(seed)
    poses = sample_board_poses(rig, board, n_views, rng, n_partial=n_partial, distance=distance)
    order = rng.permutation(n_views)
    blurred = set(order[:n_blurred].tolist()) if n_blurred else set()
    obj = board.object_points()
    views: list[BoardView] = []
    for idx in range(n_views):
        R, t, _partial = poses[order[idx]]
        black = rng.uniform(15, 60)
        white = rng.uniform(165, 240)
        sig = rng.uniform(4.0, 5.0) if idx in blurred else rng.uniform(*blur_sigma)
        imgs = []
        for cam, (Rc, tc) in ((rig.left, (R, t)), (rig.right, (rig.R @ R, rig.R @ t + rig.T))):
            refl = render_board_image(cam, board, Rc, tc, supersample=supersample)
            grey = expose(refl, black * rng.uniform(0.9, 1.1), white * rng.uniform(0.93, 1.07),
                          vignetting=rng.uniform(0.1, 0.3))
            if sig > 0:
                grey = cv2.GaussianBlur(grey, (0, 0), sig)
            if monochrome:
                imgs.append(add_sensor_noise(grey, sigma_grey, rng))
            else:
                cast = np.array([rng.uniform(0.85, 1.0), 1.0, rng.uniform(0.85, 1.0)], dtype=np.float32)
                imgs.append(add_sensor_noise(grey[..., None] * cast, sigma_grey, rng))
        Xw = obj @ R.T + t
        cl = project(rig.left, Xw)
        cr = project(rig.right, Xw @ rig.R.T + rig.T)
        Xo = _outline(board) @ R.T + t
        views.append(BoardView(
            index=idx, left=imgs[0], right=imgs[1], R_board=R, t_board=t,
            corners_left=cl, corners_right=cr,
            in_left=_inside(project(rig.left, Xo), rig.left.image_size, 0),
            in_right=_inside(project(rig.right, Xo @ rig.R.T + rig.T), rig.right.image_size, 0),
            blur_sigma=float(sig), exposure=(float(black), float(white))))
    return views


def write_board_views(views: list[BoardView], out_dir: str | os.PathLike[str],
                      rig: StereoRig | None = None, board: Board | None = None) -> tuple[Path, Path]:
    """Write views as ``out_dir/left/NN.png`` and ``out_dir/right/NN.png`` (NN from 01) plus
    ``out_dir/truth.json`` (poses, true corners, flags; and the rig/board when given).

    Returns:
        (left folder, right folder).
    """
    out = Path(out_dir)
    left, right = out / "left", out / "right"
    left.mkdir(parents=True, exist_ok=True)
    right.mkdir(parents=True, exist_ok=True)
    truth: dict = {"views": []}
    for k, v in enumerate(views, start=1):
        for folder, img in ((left, v.left), (right, v.right)):
            if not cv2.imwrite(str(folder / f"{k:02d}.png"), img):
                raise OSError(f"could not write {folder / f'{k:02d}.png'}")
        truth["views"].append({
            "file": f"{k:02d}.png", "R_board": np.asarray(v.R_board).tolist(),
            "t_board": np.asarray(v.t_board).tolist(), "in_left": v.in_left, "in_right": v.in_right,
            "blur_sigma": v.blur_sigma, "exposure": list(v.exposure),
            "corners_left": np.where(np.isfinite(v.corners_left), v.corners_left, -1).tolist(),
            "corners_right": np.where(np.isfinite(v.corners_right), v.corners_right, -1).tolist()})
    if board is not None:
        truth["board"] = {"cols": board.cols, "rows": board.rows, "square": board.square}
    if rig is not None:
        from trajsig.calibration.rig_io import save_rig

        save_rig(rig, out / "rig_truth.yaml")
        truth["rig"] = "rig_truth.yaml"
    (out / "truth.json").write_text(json.dumps(truth, indent=1) + "\n", encoding="utf-8")
    return left, right
