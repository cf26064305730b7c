"""Checkerboard model and corner detection.

A board is described by its number of *inner* corners (``cols`` x ``rows``, OpenCV's
``patternSize``) and its square size (length units). Object points lie in the board plane z = 0,
ordered row by row (x fastest), as OpenCV returns image corners.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np


class BoardError(ValueError):
    """An invalid board description."""


@dataclass(frozen=True)
class Board:
    """A planar checkerboard.

    Attributes:
        cols, rows: inner corners per row and per column (e.g. 9 x 6).
        square: square side length in length units (metres by default; 1.0 = "squares").
        margin: white border around the outer squares, in squares (rendering only).
    """

    cols: int
    rows: int
    square: float = 1.0
    margin: float = 0.5

    def __post_init__(self) -> None:
        if int(self.cols) < 2 or int(self.rows) < 2:
            raise BoardError(f"board needs at least 2x2 inner corners, got {self.cols}x{self.rows}")
        if not (np.isfinite(self.square) and self.square > 0):
            raise BoardError(f"board square size must be positive, got {self.square}")
        object.__setattr__(self, "cols", int(self.cols))
        object.__setattr__(self, "rows", int(self.rows))
        object.__setattr__(self, "square", float(self.square))

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV ``patternSize`` (cols, rows)."""
        return (self.cols, self.rows)

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """(cols*rows, 3) float64 inner-corner coordinates in the board frame (z = 0)."""
        j, i = np.mgrid[0:self.rows, 0:self.cols]
        return np.column_stack([i.ravel() * self.square, j.ravel() * self.square,
                                np.zeros(i.size)]).astype(np.float64)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """Board outline (x0, y0, x1, y1) in the board frame, squares plus margin (length units)."""
        s, m = self.square, self.margin
        return (-(1 + m) * s, -(1 + m) * s, (self.cols + m) * s, (self.rows + m) * s)

    @classmethod
    def parse(cls, text: str, square: float = 1.0) -> Board:
        """Parse ``"9x6"`` (inner corners) into a board."""
        m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*", text)
        if not m:
            raise BoardError(f"board size must look like 9x6 (inner corners), got {text!r}")
        return cls(int(m.group(1)), int(m.group(2)), square)


# --------------------------------------------------------------------------- detection

#: Half-size of the ``cornerSubPix`` search window as a fraction of the smallest corner spacing
#: in the image. Measured on the OpenCV 9x6 stereo set (13 pairs, stereo RMS after mono+stereo
#: calibration): 0.15 -> 0.224 px, 0.25 -> 0.202, 0.30 -> 0.197, 0.35 -> 0.194, 0.40 -> 0.342
#: (the window starts to reach neighbouring corners), 0.5 -> 1.31. 0.30 keeps a safety margin.
SUBPIX_WINDOW_FRACTION = 0.30
#: A board is "blurred" when its mean edge width (``estimateChessboardSharpness``) exceeds both
#: ``max_sharpness_px`` and this fraction of the smallest corner spacing. Measured edge widths:
#: OpenCV 9x6 set 2.5-3.6 px (spacing 19-37 px, 8-19 %); renders 1.9-2.6 px (6-11 %); renders
#: defocused by sigma 4.7 px: 12 px (36 %); the OpenCV set blurred by sigma 2 / 3 px: 6.2 / 8.5 px.
BLUR_SPACING_FRACTION = 0.25
#: Images at least this wide are first searched at half resolution (a failed full-resolution
#: search of a 768x576 image costs 0.6-0.8 s, at half resolution 0.07 s).
HALF_SCALE_MIN_WIDTH = 700


@dataclass(frozen=True, eq=False)
class Detection:
    """The board found (or not) in one image.

    Attributes:
        found: the full board was detected.
        corners: (n, 2) float64 refined corner positions (distorted pixels), board order; None if
            not found.
        method: "classic" (findChessboardCorners + cornerSubPix) or "sb" (findChessboardCornersSB).
        sharpness_px: mean edge width from ``cv2.estimateChessboardSharpness`` (px; NaN if not found).
            Sharp images measure about 2-3.5 px.
        window: cornerSubPix half-window used (px; 0 for "sb").
        reason: "" or why the detection is unusable ("board not found", "blurred ...").
    """

    found: bool
    corners: np.ndarray | None
    method: str = ""
    sharpness_px: float = float("nan")
    window: int = 0
    reason: str = ""

    @property
    def usable(self) -> bool:
        return self.found and not self.reason


def grid_spacing(corners: np.ndarray, board: Board) -> float:
    """Smallest distance (px) between neighbouring corners of a detected grid."""
    g = np.asarray(corners, dtype=np.float64).reshape(board.rows, board.cols, 2)
    d1 = np.linalg.norm(np.diff(g, axis=0), axis=2).min()
    d2 = np.linalg.norm(np.diff(g, axis=1), axis=2).min()
    return float(min(d1, d2))


def detect_board(img: np.ndarray, board: Board, *, max_sharpness_px: float = 6.0, use_sb: bool = True,
                 fast_check: bool = False) -> Detection:
    """Find and refine the board's inner corners in a grey (H, W) uint8 image.

    ``findChessboardCorners`` (adaptive threshold, normalised image; images at least
    :data:`HALF_SCALE_MIN_WIDTH` wide are first tested at half resolution); if that fails and
    ``use_sb``, ``findChessboardCornersSB`` (exhaustive, accuracy flags). The corners are then refined
    with ``cornerSubPix`` using a half-window of :data:`SUBPIX_WINDOW_FRACTION` x the smallest
    corner spacing (3..15 px).
    A found board whose edges are wider than ``max_sharpness_px`` and than
    :data:`BLUR_SPACING_FRACTION` x the corner spacing (defocus / motion blur) is
    returned with ``reason="blurred ..."``.
    """
    if img.ndim != 2 or img.dtype != np.uint8:
        raise BoardError(f"detect_board needs a grey uint8 image, got {img.dtype} {img.shape}")
    pat = board.pattern_size
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    if fast_check:
        flags |= cv2.CALIB_CB_FAST_CHECK
    h, w = img.shape
    ok, c, method = False, None, "classic"
    if w >= HALF_SCALE_MIN_WIDTH:
        # Presence test at half resolution: ~10x cheaper when the board is absent or cut off.
        half = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        ok_half, c_half = cv2.findChessboardCorners(half, pat, flags=flags)
        if ok_half:
            ok, c = cv2.findChessboardCorners(img, pat, flags=flags)
            if not ok:  # rare: use the half-resolution corners as the starting point
                ok, c = True, ((c_half.reshape(-1, 2) + 0.5) * (w / (w // 2)) - 0.5).astype(np.float32)
    else:
        ok, c = cv2.findChessboardCorners(img, pat, flags=flags)
    if not ok and use_sb:
        ok, c = cv2.findChessboardCornersSB(
            img, pat, flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
        method = "sb"
    if not ok or c is None or len(c) != board.n_corners:
        return Detection(found=False, corners=None, method="", reason="board not found")
    window = int(np.clip(round(SUBPIX_WINDOW_FRACTION * grid_spacing(c, board)), 3, 15))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-4)
    c = cv2.cornerSubPix(img, np.asarray(c, np.float32).reshape(-1, 1, 2), (window, window), (-1, -1), crit)
    corners = np.asarray(c, dtype=np.float64).reshape(-1, 2)
    if not (np.all(np.isfinite(corners)) and corners[:, 0].min() >= 0 and corners[:, 1].min() >= 0
            and corners[:, 0].max() <= w - 1 and corners[:, 1].max() <= h - 1):
        return Detection(found=False, corners=None, method=method, reason="board not found")
    # Both detectors also accept sub-grids of a larger board and, rarely, grids of non-corners:
    # verify that every corner is a checker X-corner and that the pattern stops at the grid edge.
    is_board, n_fail = grid_is_checkerboard(img, corners, board)
    if not is_board:
        return Detection(found=False, corners=None, method=method,
                         reason=f"board not found ({n_fail} of {board.n_corners} grid points are not "
                                "checker corners)")
    sides = pattern_continues(img, corners, board)
    if sides:
        return Detection(found=False, corners=None, method=method,
                         reason=f"board larger than {board.cols}x{board.rows} "
                                f"(the pattern continues at the {'/'.join(sides)} edge)")
    try:
        est = cv2.estimateChessboardSharpness(img, pat, corners.reshape(-1, 1, 2).astype(np.float32))
        sharp = float(est[0][0])
    except cv2.error:
        sharp = float("nan")
    reason = ""
    spacing = grid_spacing(corners, board)
    if np.isfinite(sharp) and sharp > max_sharpness_px and sharp > BLUR_SPACING_FRACTION * spacing:
        reason = (f"blurred (edge width {sharp:.1f} px > {max_sharpness_px:g} px and > "
                  f"{BLUR_SPACING_FRACTION:g} x the {spacing:.0f} px corner spacing)")
    return Detection(found=True, corners=corners, method=method, sharpness_px=sharp, window=window,
                     reason=reason)


def grid_orderings(corners: np.ndarray, board: Board) -> list[np.ndarray]:
    """The four orderings of a detected grid that map it onto the same board (identity, 180 deg,
    and the two mirrors that a planar board seen from behind would give), each (n, 2)."""
    g = np.asarray(corners).reshape(board.rows, board.cols, 2)
    return [g.reshape(-1, 2), g[::-1, ::-1].reshape(-1, 2), g[:, ::-1].reshape(-1, 2),
            g[::-1, :].reshape(-1, 2)]


def align_ordering(ref: np.ndarray, other: np.ndarray, board: Board) -> np.ndarray:
    """``other`` re-ordered to correspond corner by corner with ``ref`` (e.g. right to left
    view of a stereo pair): the ordering whose centred layout is closest to ``ref``'s."""
    r = np.asarray(ref, dtype=np.float64).reshape(-1, 2)
    r = r - r.mean(axis=0)
    best, best_cost = None, np.inf
    for cand in grid_orderings(other, board):
        c = cand - cand.mean(axis=0)
        cost = float(np.sum((c - r) ** 2))
        if cost < best_cost:
            best, best_cost = cand, cost
    return np.ascontiguousarray(best)


def _xcorner_scores(img: np.ndarray, p: np.ndarray, u: np.ndarray, v: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Checker X-corner evidence at points p (n, 2) with local grid steps u, v (n, 2) (px).

    Samples the four quadrant centres p + 0.3 (+-u +-v) (3x3 box-averaged) and returns
    (contrast, inconsistency): contrast = |(q1 + q3) - (q2 + q4)| / 2 (large at an X-corner),
    inconsistency = |q1 - q3| + |q2 - q4| (small at an X-corner, large on a board edge).
    """
    sm = cv2.blur(img, (3, 3)).astype(np.float32)
    offs = [(1, 1), (1, -1), (-1, -1), (-1, 1)]
    q = []
    for a, b in offs:
        pts = (p + 0.3 * (a * u + b * v)).astype(np.float32)
        q.append(cv2.remap(sm, pts[:, 0].reshape(-1, 1), pts[:, 1].reshape(-1, 1), cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan).ravel())
    q1, q2, q3, q4 = q
    return np.abs((q1 + q3) - (q2 + q4)) / 2, np.abs(q1 - q3) + np.abs(q2 - q4)


def xcorner_mask(img: np.ndarray, corners: np.ndarray, board: Board) -> np.ndarray:
    """(rows, cols) bool: which detected corners look like checker X-corners (opposite quadrants
    alike: inconsistency < 0.5 x contrast). On the OpenCV set and on renders every correct corner
    passes (worst inconsistency/contrast 0.19); a row of board-edge points taken for corners fails."""
    g = np.asarray(corners, dtype=np.float64).reshape(board.rows, board.cols, 2)
    du = np.gradient(g, axis=1).reshape(-1, 2)
    dv = np.gradient(g, axis=0).reshape(-1, 2)
    c, inc = _xcorner_scores(img, g.reshape(-1, 2), du, dv)
    with np.errstate(invalid="ignore"):
        return (inc < 0.5 * c).reshape(board.rows, board.cols)


def grid_is_checkerboard(img: np.ndarray, corners: np.ndarray, board: Board) -> tuple[bool, int]:
    """Whether a detected grid is made of checker X-corners: at most max(1, 2 %) corners fail and
    no outer row or column is half made of failures (a shifted grid that took the board edge for a
    row of corners). Returns (ok, number of failing corners)."""
    ok = xcorner_mask(img, corners, board)
    n_fail = int(np.sum(~ok))
    edges = (ok[0], ok[-1], ok[:, 0], ok[:, -1])
    edge_bad = any(np.mean(~e) >= 0.5 for e in edges)
    return (n_fail <= max(1, int(0.02 * ok.size)) and not edge_bad), n_fail


def pattern_continues(img: np.ndarray, corners: np.ndarray, board: Board,
                      min_fraction: float = 0.6) -> list[str]:
    """Sides ("top", "bottom", "left", "right" of the grid) beyond which the checker pattern goes on
    with another row/column of X-corners: the physical board is larger than ``board`` says (the
    detectors also accept a sub-grid of a larger board). Empty for a correctly sized board."""
    g = np.asarray(corners, dtype=np.float64).reshape(board.rows, board.cols, 2)
    # reference contrast at the detected inner corners
    du = np.gradient(g, axis=1).reshape(-1, 2)
    dv = np.gradient(g, axis=0).reshape(-1, 2)
    c_ref, _ = _xcorner_scores(img, g.reshape(-1, 2), du, dv)
    ref = float(np.nanmedian(c_ref))
    if not np.isfinite(ref) or ref <= 0:
        return []
    sides = {"left": g, "right": g[:, ::-1], "top": g.transpose(1, 0, 2),
             "bottom": g[::-1].transpose(1, 0, 2)}
    out = []
    for name, a in sides.items():
        # quadratic extrapolation one step beyond the first column of a (rows of a run outwards)
        p = 3 * a[:, 0] - 3 * a[:, 1] + a[:, 2]
        u = a[:, 0] - a[:, 1]
        v = np.gradient(a[:, 0], axis=0)
        c, inc = _xcorner_scores(img, p, u, v)
        with np.errstate(invalid="ignore"):
            ok = (c > 0.6 * ref) & (inc < 0.4 * c)
        if np.mean(ok) >= min_fraction:
            out.append(name)
    return out
