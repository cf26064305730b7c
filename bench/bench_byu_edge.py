#!/usr/bin/env python3
"""BYU baseball: the ball's outline measured by a model fit, against the tracker's rule.

Why do the size-based and the triangulated depths disagree (``bench/results/byu_baseball.md``)?
This fits, per tracked pair and view, a **blurred uniform disk** (centre, diameter, Gaussian
blur sigma, contrast, offset; 4x supersampled, ``scipy.optimize.least_squares``) to the signed
difference frame - background (per-pixel median of the first 15 frames) in a box of 1.8
expected radii + 4 px about the tracker's centre. No threshold and no rim level enter it. The
same fit on synthetic blurred disks (known diameter, noise 2 grey levels) checks that it is
unbiased. Reported per pair: the diameter a 2.9 in ball would have at the triangulated depth
(f D / Z_tri, px), the tracker's (``diameter_left/right``, undistorted px) and the fit's, made
undistorted px by the lens's local scale at the centre (:func:`local_scale`: 1.003-1.038 on these
tracks).

Writes ``bench/results/byu_edge_fit.md``. Usage: ``python bench/bench_byu_edge.py``.
"""

from __future__ import annotations

import glob
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from bench_byu import BALL_IN, DATA, ROOT, SEQUENCES, _run
from scipy.ndimage import gaussian_filter
from scipy.optimize import least_squares
from trajsig.calibration.rig_io import load_rig
from trajsig.calibration.triangulate import triangulate
from trajsig.capture.ball import track_ball
from trajsig.capture.size_depth import size_depth
from trajsig.capture.sources import StereoSource, open_source
from trajsig.signature.atomic import atomic_write_text

SUPER = 4


def disk_image(p: np.ndarray, shape: tuple[int, int], origin: tuple[float, float]) -> np.ndarray:
    """(h, w) image of a uniform disk blurred by a Gaussian: p = (cx, cy, radius, sigma, contrast,
    offset) in px / grey levels, pixel (0, 0) of the box at image pixel ``origin`` = (x, y)."""
    cx, cy, r, s, a, b = p
    h, w = shape
    ys = (np.arange(h * SUPER) + 0.5) / SUPER - 0.5 + origin[1]
    xs = (np.arange(w * SUPER) + 0.5) / SUPER - 0.5 + origin[0]
    inside = ((xs[None, :] - cx) ** 2 + (ys[:, None] - cy) ** 2 <= r * r).astype(np.float64)
    blurred = gaussian_filter(inside, abs(s) * SUPER + 1e-3)
    return b + a * blurred.reshape(h, SUPER, w, SUPER).mean(axis=(1, 3))


def local_scale(cam: object, centre: tuple[float, float]) -> float:
    """Undistorted / distorted length of a 10 px segment at ``centre`` (x, y), mean of the x and
    y directions (``cam``: a :class:`trajsig.calibration.Camera`)."""
    x, y = centre
    out = []
    for dx, dy in ((5.0, 0.0), (0.0, 5.0)):
        p = np.array([[[x - dx, y - dy], [x + dx, y + dy]]], np.float64)
        q = cv2.undistortPoints(p, cam.K, cam.dist, P=cam.K).reshape(2, 2)  # type: ignore[attr-defined]
        out.append(float(np.linalg.norm(q[1] - q[0])) / 10.0)
    return float(np.mean(out))


def fit_disk(diff: np.ndarray, centre: tuple[float, float], radius: float) -> tuple[float, float] | None:
    """(diameter px, sigma px) of the blurred disk fitted to the (H, W) signed difference about
    ``centre`` (x, y), starting from ``radius``; None when the box leaves the image."""
    half = int(np.ceil(1.8 * radius + 4))
    x0, y0 = round(centre[0]) - half, round(centre[1]) - half
    patch = diff[y0:y0 + 2 * half + 1, x0:x0 + 2 * half + 1]
    if x0 < 0 or y0 < 0 or patch.shape != (2 * half + 1, 2 * half + 1):
        return None
    core = patch[half - 2:half + 3, half - 2:half + 3].mean()
    p0 = [centre[0], centre[1], 0.9 * radius, 1.2, core, 0.0]
    lo = [centre[0] - 5, centre[1] - 5, 0.5 * radius, 0.2, -400.0, -100.0]
    hi = [centre[0] + 5, centre[1] + 5, 1.6 * radius, 8.0, 400.0, 100.0]
    res = least_squares(lambda p: (disk_image(p, patch.shape, (x0, y0)) - patch).ravel(), p0,
                        bounds=(lo, hi), diff_step=0.02)
    return 2.0 * float(res.x[2]), abs(float(res.x[3]))


def synthetic_rows() -> list[str]:
    """The fit on synthetic blurred disks (8x supersampled truth, Gaussian noise 2 grey levels)."""
    rng = np.random.default_rng(0)
    global SUPER
    rows = []
    for d in (12.0, 18.0, 26.0):
        for s in (1.0, 1.5):
            half = int(np.ceil(0.9 * d + 4))
            SUPER = 8
            img = disk_image(np.array([0.3, -0.2, d / 2, s, 25.0, 0.0]), (2 * half + 1, 2 * half + 1),
                             (-half, -half))
            SUPER = 4
            img = img + rng.normal(0.0, 2.0, img.shape)
            fit = fit_disk(np.pad(img, 8), (half + 8.3, half + 7.8), d / 2)
            assert fit is not None
            rows.append(f"| {d:.0f} | {s:.1f} | {fit[0]:.2f} | {fit[1]:.2f} |")
    return rows


def sequence_rows(rig_path: Path, name: str, pat: str, fps: float) -> tuple[list[str], list[float]]:
    """Per-pair rows for one pitch and the fit's relative deficits (1 - d_fit / d_2.9in)."""
    rig = load_rig(rig_path)
    folder = DATA / name
    src = StereoSource(open_source(str(folder / pat.format("L")), fps),
                       open_source(str(folder / pat.format("R")), fps))
    tj = track_ball(src, rig).trajectory
    sd = size_depth(tj, rig, BALL_IN)
    files = {v: sorted(glob.glob(str(folder / pat.format(v)))) for v in "LR"}

    def grey(f: str) -> np.ndarray:
        return cv2.imread(f, cv2.IMREAD_GRAYSCALE).astype(np.float32)

    bgs = {v: np.median(np.stack([grey(f) for f in files[v][:15]]), axis=0) for v in "LR"}
    c = tj.columns
    rows, deficits = [], []
    for k in np.flatnonzero(np.all(np.isfinite(tj.xyz), axis=1)):
        cells = [f"| {name} | {k}"]
        views = (("L", rig.left, c["u_left"], c["v_left"], c["diameter_left"], sd.z_left),
                 ("R", rig.right, c["u_right"], c["v_right"], c["diameter_right"], sd.z_right))
        for v, cam, u, w, d, z in views:
            expect = cam.fx * BALL_IN / z[k]
            fit = fit_disk(grey(files[v][k]) - bgs[v], (float(u[k]), float(w[k])), 0.5 * expect)
            if fit is None:
                cells.append(f"{expect:.1f} | {d[k]:.1f} | - | -")
                continue
            d_fit = fit[0] * local_scale(cam, (float(u[k]), float(w[k])))
            deficits.append(1.0 - d_fit / expect)
            cells.append(f"{expect:.1f} | {d[k]:.1f} | {d_fit:.1f} | {fit[1]:.2f}")
        rows.append(" | ".join(cells) + " |")
    return rows, deficits


def board_rows(rig_path: Path) -> list[str]:
    """The triangulation's scale at the ball's depths: the board's squares (3.88 in) triangulated
    with the same rig from the calibration pairs where ``findChessboardCornersSB`` finds the
    10 x 7 corners in both images."""
    rig = load_rig(rig_path)
    folder = DATA / "calibration_images"
    zs, squares = [], []
    for k in range(32):
        imgs = [cv2.imread(str(folder / f"{v}{k:02d}.bmp"), cv2.IMREAD_GRAYSCALE) for v in "LR"]
        found = [cv2.findChessboardCornersSB(im, (10, 7)) for im in imgs]
        if not (found[0][0] and found[1][0]):
            continue
        X = triangulate(rig, found[0][1].reshape(-1, 2), found[1][1].reshape(-1, 2)).xyz.reshape(7, 10, 3)
        sq = np.concatenate([np.linalg.norm(np.diff(X, axis=a), axis=2).ravel() for a in (0, 1)])
        zs.append(float(X[..., 2].mean()))
        squares.append(float(np.median(sq)))
    return ["## The triangulation's scale (board squares, 3.88 in)", "",
            f"{len(zs)} calibration pairs, board at Z = {min(zs):.0f}-{max(zs):.0f} in "
            f"(the ball: 88-390 in): median triangulated square {np.median(squares):.3f} in (pairs' range "
            f"{min(squares):.3f}-{max(squares):.3f}). A depth error of x % would scale them by x %.", ""]


def main() -> int:
    t0 = time.perf_counter()
    lines = ["# BYU baseball: the ball's outline by a blurred-disk fit (`bench/bench_byu_edge.py`)", "",
             (__doc__ or "").split("\n\n")[1].replace("\n", " "), "",
             "## The fit on synthetic blurred disks", "",
             "| diameter (px) | sigma (px) | fitted diameter | fitted sigma |", "| --- | --- | --- | --- |"]
    lines += synthetic_rows()
    lines += ["", "## Real pitches (the repository's calibration)", "",
              "| sequence | pair | left: 2.9 in at Z_tri | tracker | fit | fit sigma | "
              "right: 2.9 in at Z_tri | tracker | fit | fit sigma |", "|" + " --- |" * 10]
    summary = []
    with tempfile.TemporaryDirectory() as tmp:
        par, rig_path = DATA / "params", Path(tmp) / "given.yaml"
        rc, msg = _run(["rig", "--left-camera", str(par / "l_camera.yml"), "--right-camera",
                        str(par / "r_camera.yml"), "--params", str(par / "cal_params.yml"), "--size",
                        "640x480", "-o", str(rig_path)])
        if rc:
            print(msg, file=sys.stderr)
            return 1
        board = board_rows(rig_path)
        for name, pat, fps in SEQUENCES:
            rows, deficits = sequence_rows(rig_path, name, pat, fps)
            lines += rows
            summary.append(f"- {name}: the fitted diameter is below f x 2.9 in / Z_tri by a median of "
                           f"{100 * np.median(deficits):.1f} % over {len(deficits)} view-pairs "
                           f"(quartiles {100 * np.percentile(deficits, 25):.1f} / "
                           f"{100 * np.percentile(deficits, 75):.1f} %).")
    lines += ["", *board, "## Summary", "", *summary]
    lines += ["", f"Run {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
              f"{os.getloadavg()[0]:.1f}, {time.perf_counter() - t0:.0f} s wall."]
    atomic_write_text(ROOT / "bench" / "results" / "byu_edge_fit.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    sys.exit(main())
