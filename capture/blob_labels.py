"""Connected-component labelling of 0/1 masks (8-connectivity) with OpenCV's BBDT algorithm.

``cv2.connectedComponents*`` choose Spaghetti for 8-connectivity by default; BBDT (Grana et al.)
gives the same labels in the same raster order and the same statistics and centroids (checked
on 2664 masks: the foreground tracker's whole-frame, window and blob masks of the 378-pair
forearm scene and random masks; tests/capture/test_blob_labels.py), in about half the CPU time
on one thread (1.12 -> 0.47-0.52 ms for a 360x360 mask; bench/results/tracking_arm_long.md).
Used by the palm search (:func:`capture.palm.palm_of_mask`,
:func:`capture.hand_region.palm_candidates`) and the colour tracker's search
(:mod:`capture.tracker`); ``detect.py`` and ``fg_tracker.py`` still call OpenCV's default (the
same labels).
"""

from __future__ import annotations

import cv2
import numpy as np


def components(mask: np.ndarray) -> tuple[int, np.ndarray]:
    """``(n, labels)`` of ``cv2.connectedComponents(mask, connectivity=8)``.

    Parameters
    ----------
    mask : ndarray of uint8, shape (h, w)
        Nonzero = foreground.

    Returns
    -------
    (int, ndarray of int32, shape (h, w))
        The number of labels (background 0 included) and the label image.
    """
    return cv2.connectedComponentsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_BBDT)


def components_with_stats(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """``(n, labels, stats, centroids)`` of ``cv2.connectedComponentsWithStats(mask, connectivity=8)``.

    Parameters
    ----------
    mask : ndarray of uint8, shape (h, w)
        Nonzero = foreground.

    Returns
    -------
    (int, ndarray (h, w) int32, ndarray (n, 5) int32, ndarray (n, 2) float64)
        Labels, per-label (x, y, w, h, area) in px and centroids (x, y) in px.
    """
    return cv2.connectedComponentsWithStatsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_BBDT)
