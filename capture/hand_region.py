"""Palm candidates of a foreground mask: each moving blob's palm (hand end, forearm cut away).

A foreground blob of a hand with its forearm runs on to the image border (or out of the region
searched). Its palm is found by :func:`capture.palm.palm_of_mask`: the distance-transform peak at
the blob's end away from where it enters the region, and the DT-weighted centre of the inner set
about it, so the point is the palm centre in every view, not the centroid of arm plus hand.
No compactness threshold is involved: an open hand with its forearm is far from compact.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.capture.blob_centre import fill_holes
from trajsig.capture.blob_labels import components_with_stats
from trajsig.capture.palm import border_entry, palms_of_mask


@dataclass(frozen=True, eq=False)
class PalmCandidate:
    """The palm of one foreground blob.

    Attributes:
        centre: (2,) palm centre (full-resolution px, origin at the centre of the top-left pixel).
        radius: palm radius (full-resolution px: the blob's distance-transform peak).
        area: hand-part area (full-resolution px²; the blob inside 1.6 palm radii of the centre).
        arm: the blob runs on to the border of the region searched (a forearm).
        box: (x, y, w, h) full-resolution box of the hand part.
        blob: (h, w) uint8 0/1 mask of the whole blob (hand and forearm) in the searched region's
            pixels, at ``blob_origin`` = (x, y) of that region.
        hand: (h, w) uint8 0/1 mask of the hand part, same frame as ``blob``.
        entry: (2,) full-resolution image point where the forearm enters, or None.
        from_template: the centre is where the palm's appearance matched
            (:mod:`capture.palm_template`), not a palm of the foreground; ``blob`` and ``hand`` are
            then the disk of the palm radius.
        weak: a template match accepted only because the track by appearance goes on (its score
            below the template's ``min_score``, at least its ``keep_score``): the stereo choice
            takes it only when no pair without weak matches passes.
        second: the blob's second palm (:func:`capture.palm.palms_of_mask`: the peak within reach
            of the blob's far end, the blob's widest part lying farther from it).
    """

    centre: np.ndarray
    radius: float
    area: float
    arm: bool
    box: tuple[int, int, int, int]
    blob: np.ndarray
    hand: np.ndarray
    blob_origin: tuple[int, int]
    entry: np.ndarray | None
    from_template: bool = False
    weak: bool = False
    second: bool = False


def palm_candidates(fg: np.ndarray, origin: tuple[int, int], scale: float = 1.0, min_area: int = 30,
                    max_candidates: int = 6, entry: np.ndarray | None = None,
                    near: tuple[np.ndarray, float] | None = None, hand_reach: float | None = None
                    ) -> list[PalmCandidate]:
    """Palm candidates of the blobs of a foreground mask, largest palm first.

    Parameters
    ----------
    fg : ndarray, shape (h, w)
        uint8 0/1 foreground of a region whose top-left pixel is ``origin`` = (x, y) of the image,
        at the mask's resolution. The region's edges count as where a forearm enters (the image
        border for a whole-frame mask, the search window's edge for a crop).
    scale : float
        Mask resolution / full resolution (0.5 for a half-size mask); results are at full resolution.
    min_area : int
        Smallest blob (mask px²).
    max_candidates : int
        Most candidates returned.
    entry : ndarray, shape (2,), optional
        Where the forearm enters (full-resolution image px), e.g. found on a whole-frame mask;
        given, it is used for every blob instead of the region's edges (a crop cuts the blob on
        several sides).
    near : (point, distance), optional
        Only blobs whose bounding box comes within ``distance`` of ``point`` (both full-resolution
        px) are looked at (while tracking: a palm beyond the jump gate is of no use).
    hand_reach : float, optional
        A blob whose palm lies farther than this many of its radii from the blob's far end gives a
        second candidate, the palm within that reach (:func:`capture.palm.palms_of_mask`).

    Returns
    -------
    list of PalmCandidate
        Sorted by decreasing palm radius.
    """
    _, labels, stats, _ = components_with_stats(fg)
    h, w = fg.shape
    ox, oy = origin
    order = np.argsort(-stats[1:, cv2.CC_STAT_AREA])[: 3 * max_candidates] + 1
    out = []
    for i in order:
        bx, by, bw, bh, a = (int(v) for v in stats[i])
        if a < min_area:
            break
        if near is not None and _box_distance((bx + ox, by + oy, bw, bh), near[0], scale) > near[1]:
            continue
        comp = (labels[by:by + bh, bx:bx + bw] == i).astype(np.uint8)
        comp = fill_holes(cv2.copyMakeBorder(comp, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0))[1:-1, 1:-1]
        # The forearm enters where the blob meets the region's edge (the image border or the
        # edge of the region searched, beyond which it runs on).
        k = 1.0 / scale
        if entry is None:
            at = border_entry(comp, (bx, by), (w, h))
            entry_img = None if at is None else (at + (ox + bx, oy + by) + 0.5) * k - 0.5
        else:
            at, entry_img = (np.asarray(entry) + 0.5) * scale - 0.5 - (ox + bx, oy + by), np.asarray(entry)
        for n_palm, palm in enumerate(palms_of_mask(comp, at, hand_reach=hand_reach)):
            if palm.radius < 1.5:
                continue
            hx, hy, hw, hh = cv2.boundingRect(palm.hand)     # the hand part's pixels' box
            box = (int((ox + bx + hx) * k), int((oy + by + hy) * k), int(np.ceil(hw * k)),
                   int(np.ceil(hh * k)))
            centre = (palm.centre + (ox + bx, oy + by) + 0.5) * k - 0.5
            out.append(PalmCandidate(centre=centre, radius=palm.radius * k, area=palm.area * k * k,
                                     arm=at is not None and palm.cut, box=box, blob=comp, hand=palm.hand,
                                     blob_origin=(ox + bx, oy + by), entry=entry_img, second=n_palm > 0))
    out.sort(key=lambda c: -c.radius)
    return out[:max_candidates]


def _box_distance(box: tuple[int, int, int, int], point: np.ndarray, scale: float) -> float:
    """Distance (full-resolution px) from ``point`` to a mask-resolution box (x, y, w, h)."""
    x, y, w, h = (v / scale for v in box)
    dx = max(x - point[0], 0.0, point[0] - (x + w))
    dy = max(y - point[1], 0.0, point[1] - (y + h))
    return float(np.hypot(dx, dy))
