"""Sub-pixel blob centres of a segmented hand: soft-rim area centroid, convex hull of the
pieces of a shaded hand, and an ellipse fitted to the reliable part of its outline.

Pure functions on crop-sized arrays (pixel origin at the centre of the top-left pixel).
"""

from __future__ import annotations

import cv2
import numpy as np

_K3 = np.ones((3, 3), np.uint8)


def moments_centre(bp: np.ndarray, labels: np.ndarray, stats: np.ndarray, best: int):
    """Area centroid of component ``best`` with holes filled; interior weight 1, one-pixel rim
    weighted by its back-projection (anti-aliased edge). Returns (cx, cy) in crop pixels,
    area (px²), the box (x0, y0, x1, y1), the filled mask and the box's back-projection / 255."""
    sh, sw = bp.shape
    bx, by = stats[best, cv2.CC_STAT_LEFT], stats[best, cv2.CC_STAT_TOP]
    bw, bh = stats[best, cv2.CC_STAT_WIDTH], stats[best, cv2.CC_STAT_HEIGHT]
    comp = (labels[by:by + bh, bx:bx + bw] == best).astype(np.uint8)
    pad = 2
    comp = cv2.copyMakeBorder(comp, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
    comp = cv2.morphologyEx(comp, cv2.MORPH_CLOSE, _K3)
    filled = fill_holes(comp)
    ox, oy = bx - pad, by - pad
    x0, y0 = max(ox, 0), max(oy, 0)
    x1, y1 = min(ox + filled.shape[1], sw), min(oy + filled.shape[0], sh)
    filled = filled[y0 - oy:y1 - oy, x0 - ox:x1 - ox]
    inner = cv2.erode(filled, _K3)
    rim = cv2.dilate(filled, _K3) - inner
    bps = bp[y0:y1, x0:x1].astype(np.float64) / 255.0
    soft = np.clip((bps - 0.1) / 0.8, 0.0, 1.0)
    wgt = inner.astype(np.float64) + (rim > 0) * soft
    m = float(wgt.sum())
    if m <= 0:
        return np.nan, np.nan, 0.0, (x0, y0, x1, y1), filled, bps
    yy, xx = np.mgrid[y0:y1, x0:x1]
    return float((wgt * xx).sum() / m), float((wgt * yy).sum() / m), m, (x0, y0, x1, y1), filled, bps



def hull_blob(labels: np.ndarray, stats: np.ndarray, cents: np.ndarray, best: int, ref: float):
    """The hand as the convex hull of component ``best`` and the nearby pieces it was split into.

    With a background model, the band of the shaded hand whose brightness matches the background
    is missed, cutting the blob into pieces or nibbling its outline; the silhouette of a hand
    (an ellipsoid) is convex, so the convex hull of the pieces recovers it. Returns the hull's
    centroid (x, y) in crop pixels, its area (px²), the box (x0, y0, x1, y1), the hull mask in that
    box, or None.
    """
    h, w = labels.shape
    a_best = float(stats[best, cv2.CC_STAT_AREA])
    r = np.sqrt((ref if np.isfinite(ref) else a_best) / np.pi)
    c0 = cents[best]
    near = [i for i in range(1, len(stats)) if np.hypot(*(cents[i] - c0)) < 1.6 * r
            and stats[i, cv2.CC_STAT_AREA] >= 4]
    x0 = max(int(np.floor(c0[0] - 1.5 * r)) - 2, 0)
    y0 = max(int(np.floor(c0[1] - 1.5 * r)) - 2, 0)
    x1 = min(int(np.ceil(c0[0] + 1.5 * r)) + 3, w)
    y1 = min(int(np.ceil(c0[1] + 1.5 * r)) + 3, h)
    sub = np.isin(labels[y0:y1, x0:x1], near)
    ys, xs = np.nonzero(sub)
    if xs.size < 5:
        return None
    pts = np.column_stack([xs, ys]).astype(np.int32)
    hull = cv2.convexHull(pts)
    mom = cv2.moments(hull.astype(np.float32))
    if mom["m00"] <= 0:
        return None
    # The hull runs through the centres of the boundary pixels: grow its area by half a pixel
    # along the perimeter for the silhouette area (the centroid is unaffected).
    area = float(mom["m00"] + 0.5 * cv2.arcLength(hull, True) + np.pi * 0.25)
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillConvexPoly(mask, hull, 1)
    return (mom["m10"] / mom["m00"] + x0, mom["m01"] / mom["m00"] + y0), area, (x0, y0, x1, y1), mask


def edge_ellipse(mask: np.ndarray, d: np.ndarray, centre: tuple[float, float], thr: float, ref: float
                  ) -> tuple[float, float] | None:
    """Centre (x, y) of an ellipse fitted to the *reliable* part of a blob's outline, or None.

    An outline point is a true silhouette edge when the background difference ``d`` changes there
    as a step (gradient >= ``thr`` per px and >= 0.4 x the typical outline gradient); where the
    hand's shade meets a background of the same brightness the outline is a cut through the
    shading instead (a slow fade), which would pull the centroid towards the lit side. None when
    the whole outline is reliable (the area centroid is then the better estimate) or when too
    little of it is.
    """
    cnts, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cnts:
        return None
    pts = max(cnts, key=len)[:, 0, :].astype(np.float64)
    if len(pts) < 20:
        return None
    # Edge strength: the background difference's gradient across the outline. A silhouette edge
    # is a step (|grad d| of the order of the contrast per pixel); a cut through the shading is a
    # slow fade (|grad d| = the shading gradient, a few grey levels per pixel).
    gx = cv2.Sobel(d, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(d, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    gm = cv2.dilate(np.hypot(gx, gy), np.ones((3, 3), np.uint8))
    q = pts.astype(int)
    g = gm[q[:, 1], q[:, 0]]
    strong = g >= max(thr, 0.4 * float(np.percentile(g, 80)))
    frac = float(strong.mean())
    if frac >= 0.95 or strong.sum() < 20 or frac < 0.4:
        return None
    (ex, ey), (a, b), _ = cv2.fitEllipseDirect(pts[strong].astype(np.float32))
    if not (np.isfinite(ex) and np.isfinite(ey)) or min(a, b) <= 0 or max(a, b) > 2.5 * min(a, b):
        return None
    area_e = np.pi / 4 * (a + 1) * (b + 1)
    area_m = float(np.count_nonzero(mask))
    if not (0.9 * area_m <= area_e <= 2.0 * area_m):
        return None
    if np.isfinite(ref) and not (0.7 * ref <= area_e <= 1.5 * ref):
        return None
    if np.hypot(ex - centre[0], ey - centre[1]) > 0.5 * np.sqrt(area_m):
        return None
    return float(ex), float(ey)


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """Binary mask (uint8 0/1, zero border) with interior holes filled."""
    h, w = mask.shape
    ff = mask.copy() * 255
    m2 = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(ff, m2, (0, 0), 128)
    return (ff != 128).astype(np.uint8)
