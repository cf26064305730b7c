"""Geometry of a foreground blob in a search window (used by :mod:`capture.fg_tracker`): whether
its palm is the blob's end away from the forearm, its pixels on the window's outline, a
dilation computed only in the box of a small mask, and masks carried between the half-resolution
whole frame and full-resolution crops. Pure functions; image px, origin at the centre of the
top-left pixel."""

from __future__ import annotations

import cv2
import numpy as np
from trajsig.capture.hand_region import PalmCandidate

_K3 = np.ones((3, 3), np.uint8)


def is_blob_end(cd: PalmCandidate, rect: tuple[int, int, int, int], entry: np.ndarray) -> bool:
    """Whether the palm of ``cd`` is the end of its blob away from the forearm's ``entry`` (px):
    the blob does not run on out of the window ``rect`` = (x, y, w, h) beyond the palm (else it is a
    piece of the forearm, which pairs between the views as well as the palm does)."""
    xs, ys = edge_pixels(cd.blob, cd.blob_origin, rect)
    if not xs.size:
        return True
    reach = float(np.hypot(*(cd.centre - entry))) + cd.radius
    d = np.hypot(xs - entry[0], ys - entry[1])
    return bool(np.all(d <= reach))


def edge_pixels(mask: np.ndarray, origin: tuple[int, int], rect: tuple[int, int, int, int]
                ) -> tuple[np.ndarray, np.ndarray]:
    """The nonzero pixels of a crop mask that lie on the outline of a rectangle.

    Parameters
    ----------
    mask : ndarray, shape (h, w)
        Blob mask (nonzero = blob) whose top-left pixel is image pixel ``origin`` = (x, y).
    origin : (int, int)
        Image px of the mask's top-left pixel.
    rect : (x, y, w, h)
        Image px rectangle; its outline is its first and last column and row.

    Returns
    -------
    (xs, ys) : ndarray of int, shape (n,) each
        Image px of the mask's nonzero pixels on the outline (a corner pixel may be listed
        twice). Only those rows and columns of the mask are read.
    """
    x, y, w, h = rect
    bx, by = origin
    mh, mw = mask.shape
    xs, ys = [], []
    for col in {x - bx, x + w - 1 - bx}:
        if 0 <= col < mw:
            rows = np.flatnonzero(mask[:, col])
            xs.append(np.full(rows.size, col + bx))
            ys.append(rows + by)
    for row in {y - by, y + h - 1 - by}:
        if 0 <= row < mh:
            cols = np.flatnonzero(mask[row])
            xs.append(cols + bx)
            ys.append(np.full(cols.size, row + by))
    if not xs:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    return np.concatenate(xs), np.concatenate(ys)


def dilated_square(mask: np.ndarray, grow: int) -> np.ndarray:
    """``cv2.dilate(mask, 3x3, iterations=grow)`` of an (H, W) uint8 mask, computed only in the
    box of its nonzero pixels widened by ``grow`` px (the same result, for a small hand mask on a
    whole frame)."""
    x, y, w, h = cv2.boundingRect(mask)
    out = np.zeros_like(mask)
    if w == 0:
        return out
    H, W = mask.shape
    x0, y0, x1, y1 = max(x - grow, 0), max(y - grow, 0), min(x + w + grow, W), min(y + h + grow, H)
    out[y0:y1, x0:x1] = cv2.dilate(mask[y0:y1, x0:x1], _K3, iterations=grow)
    return out


def small_box(rect: tuple[int, int, int, int], scale: float, shape: tuple[int, int]
              ) -> tuple[int, int, int, int]:
    """(sx0, sy0, sx1, sy1): the pixels (columns sx0..sx1 - 1, rows sy0..sy1 - 1) of a whole-frame
    mask of ``shape`` = (H, W) at ``scale`` x full resolution that cover the full-resolution
    window ``rect`` = (x, y, w, h), with one pixel to spare on the far sides (clipped)."""
    x, y, w, h = rect
    sx1 = min(int(np.ceil((x + w) * scale)) + 1, shape[1])
    sy1 = min(int(np.ceil((y + h) * scale)) + 1, shape[0])
    return int(x * scale), int(y * scale), sx1, sy1


def small_mask(m: np.ndarray, origin: tuple[int, int], scale: float, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) = ``shape`` uint8 0/1 whole-frame mask at ``scale`` x full resolution (nearest pixel)
    of a full-resolution crop mask ``m`` whose top-left pixel is ``origin``."""
    x, y = origin
    h, w = m.shape
    sh, sw = shape
    sx, sy = int(x * scale), int(y * scale)
    small = cv2.resize(m, (max(min(round(w * scale), sw - sx), 1), max(min(round(h * scale), sh - sy), 1)),
                       interpolation=cv2.INTER_NEAREST)
    out = np.zeros((sh, sw), np.uint8)
    out[sy:sy + small.shape[0], sx:sx + small.shape[1]] = small
    return out


def full_mask(small: np.ndarray, rect: tuple[int, int, int, int], scale: float) -> np.ndarray:
    """(h, w) uint8 0/1 full-resolution crop at ``rect`` = (x, y, w, h) of a whole-frame bool mask
    at ``scale`` x full resolution (nearest pixel)."""
    x, y, w, h = rect
    xs = np.minimum((np.arange(x, x + w) * scale).astype(np.intp), small.shape[1] - 1)
    ys = np.minimum((np.arange(y, y + h) * scale).astype(np.intp), small.shape[0] - 1)
    return small[np.ix_(ys, xs)].astype(np.uint8)
