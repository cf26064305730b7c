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
    got = palms_of_mask(mask, entry, k, reach, peak_fraction)
    return got[0] if got else None


def palms_of_mask(mask: np.ndarray, entry: np.ndarray | None = None, k: float = 0.8, reach: float = 1.6,
                  peak_fraction: float = 0.6, hand_reach: float | None = None) -> list[Palm]:
    """The palm of a blob (:func:`palm_of_mask`) and, with ``hand_reach`` and an ``entry``, a
    second palm when the first may be the forearm.

    The first palm's peak is :func:`palm_of_mask`'s. When it lies farther than ``hand_reach`` of
    its own radii from the blob's far end (its pixel farthest from the entry), a second palm is
    the same choice made among the DT peaks within that reach of the far end (each of at least
    :data:`MIN_PALM_FRACTION` x the global maximum): a forearm seen wider than the palm (near the
    elbow, the palm edge-on) or closed into a wide base lies many of its radii from the
    fingertips. Both are returned because the far end is not always the hand's (a piece of a
    skin-toned scene joined to the blob beyond the palm puts it 5 palm radii from the palm): the
    caller tells them apart by what it knows besides the blob (the palm's size, the other view,
    the prediction).

    Returns
    -------
    list of Palm
        [] for an empty mask; one or two palms, :func:`palm_of_mask`'s first.
    """
    m = (np.asarray(mask) > 0).astype(np.uint8)
    if not m.any():
        return []
    dt = exact_distance_transform(m)
    peaks = _palm_peaks(dt, entry, peak_fraction, hand_reach)
    return [_palm_at(m, dt, peak, k, reach, local=i > 0) for i, peak in enumerate(peaks)]


def _palm_at(m: np.ndarray, dt: np.ndarray, peak: tuple[int, int], k: float, reach: float,
             local: bool = False) -> Palm:
    """The palm about DT peak ``peak`` = (x, y) of blob ``m`` (distance transform ``dt``). ``local``:
    the inner set only within the peak's own radius of it (a peak below the blob's widest part:
    its inner set may run on into the wider part, which would pull the centre there)."""
    r = float(dt[peak[1], peak[0]])
    thr = k * r
    inner = (dt >= thr).astype(np.uint8)
    if local:
        inner = _in_disk(inner, np.asarray(peak, np.float64), r)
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


#: The palm centre lies within this many palm radii of the hand's far end (the fingertips): half
#: the palm's length plus the fingers' is ~3 palm radii on a human hand (palm 8.4 x 10.8 cm, middle
#: finger ~8 cm: (5.4 + 8) / 4.2 = 3.2) and 2.8 on the synthetic scenes' hand (5 + 7.5 cm over a
#: 4.5 cm radius), with a margin for spread fingers.
HAND_REACH_RADII = 4.0
#: A second palm (:func:`palms_of_mask`) is a peak of at least this fraction of the blob's widest
#: part (a forearm seen from nearby is not 3 x the palm's width; a thin strip beyond the hand, whose
#: far end would move the hand's end, has no such peak: no second palm then).
MIN_PALM_FRACTION = 0.3


def _palm_peaks(dt: np.ndarray, entry: np.ndarray | None, peak_fraction: float, hand_reach: float | None
                ) -> list[tuple[int, int]]:
    """(x, y) of the palm's DT peak: the global maximum, or with an arm entry the highest local
    maximum (>= ``peak_fraction`` x the global one) away from the entry; with ``hand_reach``,
    followed by the second peak of :func:`palms_of_mask` when there is one."""
    y, x = np.unravel_index(int(np.argmax(dt)), dt.shape)
    if entry is None:
        return [(int(x), int(y))]
    dmax = float(dt[y, x])
    floor = peak_fraction if hand_reach is None else min(peak_fraction, MIN_PALM_FRACTION)
    local = (dt == cv2.dilate(dt, np.ones((5, 5), np.uint8))) & (dt >= floor * dmax)
    ys, xs = np.nonzero(local)
    if xs.size == 0:
        return [(int(x), int(y))]
    vals = dt[ys, xs]
    first = _far_widest(xs, ys, vals, vals >= peak_fraction * dmax, entry)
    if hand_reach is None:
        return [first]
    bys, bxs = np.nonzero(dt)
    i = int(np.argmax((bxs - entry[0]) ** 2 + (bys - entry[1]) ** 2))     # the far end
    held = np.hypot(xs - bxs[i], ys - bys[i]) <= hand_reach * vals
    if held[(xs == first[0]) & (ys == first[1])].any() or not held.any():
        return [first]
    return [first, _far_widest(xs, ys, vals, held & (vals >= peak_fraction * float(vals[held].max())), entry)]


def _far_widest(xs: np.ndarray, ys: np.ndarray, vals: np.ndarray, sel: np.ndarray, entry: np.ndarray
                ) -> tuple[int, int]:
    """(x, y) of the widest of the selected DT peaks (``sel``; their DT values ``vals``) in the far
    half (from ``entry``) of their range: the palm rather than closed fingers beyond it."""
    xs, ys, vals = xs[sel], ys[sel], vals[sel]
    d = np.hypot(xs - entry[0], ys - entry[1])
    far = d >= 0.5 * d.max()
    i = int(np.flatnonzero(far)[np.argmax(vals[far])])
    return int(xs[i]), int(ys[i])
