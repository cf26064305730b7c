"""The palm of a skin/foreground blob that may carry a forearm and fingers.

On real footage the hand's blob runs on into the forearm (skin too) up to the image border, and
fingers stick out of it. The palm is the widest part of the hand: its centre is where the blob's
distance transform (DT, distance to the nearest non-blob pixel) peaks, at the end of the blob away
from where the arm enters the frame. For a sub-pixel, shape-symmetric estimate the centre is the
DT-weighted centroid of the *inner set* {DT >= k r} around that peak (r = the peak's DT): for a
centrally symmetric palm outline (an ellipse) the inner set is centrally symmetric about the same
centre, and a forearm or finger narrower than k r does not reach into it.

The hand part is the blob inside the disk of radius ``reach`` x r about the palm centre (the
forearm cut away at the wrist); its area is the hand's area for gating and confidence.

Pure functions on (h, w) uint8 0/1 masks; coordinates in mask pixels (origin at the centre of the
top-left pixel).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.capture.blob_labels import components


@dataclass(frozen=True, eq=False)
class Palm:
    """The palm found in a blob mask.

    Attributes:
        centre: (2,) palm centre (x, y) in mask pixels (sub-pixel).
        radius: palm radius (px): the distance-transform value at the palm peak.
        hand: (h, w) uint8 0/1: the blob inside the hand disk (forearm cut away).
        area: hand-part area (px²).
        cut: True when part of the blob lies outside the hand disk (a forearm or fingers).
    """

    centre: np.ndarray
    radius: float
    hand: np.ndarray
    area: float
    cut: bool


def border_entry(mask: np.ndarray, origin: tuple[int, int], image_size: tuple[int, int]) -> np.ndarray | None:
    """(2,) mean position (mask px) of the blob's pixels on the image border, or None.

    Parameters
    ----------
    mask : ndarray, shape (h, w)
        Blob mask of a crop whose top-left pixel is image pixel ``origin`` = (x, y).
    image_size : (width, height)
        Full image size (px).
    """
    h, w = mask.shape
    ox, oy = origin
    W, H = image_size
    pts = []
    if ox == 0:
        pts += [(0, y) for y in np.flatnonzero(mask[:, 0])]
    if oy == 0:
        pts += [(x, 0) for x in np.flatnonzero(mask[0, :])]
    if ox + w == W:
        pts += [(w - 1, y) for y in np.flatnonzero(mask[:, -1])]
    if oy + h == H:
        pts += [(x, h - 1) for x in np.flatnonzero(mask[-1, :])]
    if not pts:
        return None
    return np.asarray(pts, dtype=np.float64).mean(axis=0)


def palm_of_mask(mask: np.ndarray, entry: np.ndarray | None = None, k: float = 0.8, reach: float = 1.6,
                 peak_fraction: float = 0.6) -> Palm | None:
    """The palm of a blob.

    Parameters
    ----------
    mask : ndarray, shape (h, w)
        Blob mask (nonzero = blob); one connected blob is expected.
    entry : ndarray, shape (2,), optional
        Where the arm enters (e.g. :func:`border_entry`); the palm peak is then the highest DT
        peak (of at least ``peak_fraction`` x the global maximum) in the far half of the peaks
        from it.
    k : float
        Inner-set level (fraction of the peak's DT) for the sub-pixel centre.
    reach : float
        Hand disk radius in palm radii.

    Returns
    -------
    Palm or None
        None for an empty mask.
    """
    m = (np.asarray(mask) > 0).astype(np.uint8)
    if not m.any():
        return None
    dt = exact_distance_transform(m)
    peak = _palm_peak(dt, entry, peak_fraction)
    r = float(dt[peak[1], peak[0]])
    thr = k * r
    inner = (dt >= thr).astype(np.uint8)
    _, lab = components(inner)
    sel = lab == lab[peak[1], peak[0]]
    ys, xs = np.nonzero(sel)
    wgt = dt[ys, xs] - thr + 1e-3
    c = np.array([(wgt * xs).sum() / wgt.sum(), (wgt * ys).sum() / wgt.sum()])
    hand = _in_disk(m, c, reach * r)
    n_blob, n_hand = cv2.countNonZero(m), cv2.countNonZero(hand)
    return Palm(centre=c, radius=r, hand=hand, area=float(n_hand), cut=n_hand < n_blob)


def exact_distance_transform(mask: np.ndarray) -> np.ndarray:
    """(h, w) float32 Euclidean distance (px) from each pixel of ``mask`` (uint8 0/1) to the
    nearest 0 pixel, the area outside the mask counting as 0; the same bits on every call.

    OpenCV's exact transform (``DIST_L2``, ``DIST_MASK_PRECISE``) gives sqrt(k) for an integer
    squared distance k, but its vectorised square root rounds some pixels 1 ulp differently
    depending on the output buffer's address modulo 64 (OpenCV 5.1), so one mask gave two palm
    centres ~1e-7 px apart from run to run, and a tracker decision could flip on it (issue 12).
    The result is therefore rebuilt as ``sqrt(round(d**2))`` (k rounded in float64, the square
    root in float32: IEEE, correctly rounded): exact for k < 2**24, a distance below 4096 px
    (OpenCV's error in d**2 is ~2e-5 on the arm scenes' masks).
    """
    dt = opencv_distance_transform(mask)
    return np.sqrt(np.rint(np.square(dt, dtype=np.float64)).astype(np.float32))


def opencv_distance_transform(mask: np.ndarray) -> np.ndarray:
    """(h, w) float32: OpenCV's exact Euclidean transform of ``mask`` (uint8 0/1) as it comes, the
    area outside the mask counting as 0; its last bits depend on the output buffer's address
    (:func:`exact_distance_transform`, which rebuilds it; kept for bench/check_tracking_repeat.py)."""
    mp = cv2.copyMakeBorder(mask, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    return cv2.distanceTransform(mp, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]


def _in_disk(m: np.ndarray, c: np.ndarray, radius: float) -> np.ndarray:
    """(h, w) uint8 0/1: the pixels of ``m`` whose centres lie within ``radius`` of ``c`` (px);
    only the disk's bounding box is computed."""
    h, w = m.shape
    x0, x1 = max(int(np.floor(c[0] - radius)), 0), min(int(np.ceil(c[0] + radius)) + 1, w)
    y0, y1 = max(int(np.floor(c[1] - radius)), 0), min(int(np.ceil(c[1] + radius)) + 1, h)
    out = np.zeros_like(m)
    if x0 < x1 and y0 < y1:
        # the squared offsets per column and per row, summed by broadcasting (np.ogrid's arrays,
        # without its indexing machinery)
        dx2, dy2 = (np.arange(x0, x1) - c[0]) ** 2, (np.arange(y0, y1) - c[1]) ** 2
        out[y0:y1, x0:x1] = m[y0:y1, x0:x1] & (dx2[None, :] + dy2[:, None] <= radius ** 2)
    return out


def _palm_peak(dt: np.ndarray, entry: np.ndarray | None, peak_fraction: float) -> tuple[int, int]:
    """(x, y) of the palm's DT peak: the global maximum, or with an arm entry the highest local
    maximum (>= ``peak_fraction`` x the global one) away from the entry."""
    y, x = np.unravel_index(int(np.argmax(dt)), dt.shape)
    if entry is None:
        return int(x), int(y)
    dmax = float(dt[y, x])
    local = (dt == cv2.dilate(dt, np.ones((5, 5), np.uint8))) & (dt >= peak_fraction * dmax)
    ys, xs = np.nonzero(local)
    if xs.size == 0:
        return int(x), int(y)
    # The hand's end: peaks in the far half (from the entry) of the peaks' range; of those, the
    # widest (the palm rather than closed fingers beyond it).
    d = np.hypot(xs - entry[0], ys - entry[1])
    far = d >= 0.5 * d.max()
    i = int(np.flatnonzero(far)[np.argmax(dt[ys[far], xs[far]])])
    return int(xs[i]), int(ys[i])
