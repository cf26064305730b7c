"""Stereo rectification (``cv2.stereoRectify``) and rectification maps."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.calibration.rig import StereoRig


@dataclass(frozen=True, eq=False)
class Rectification:
    """``stereoRectify`` products and the remap tables of both cameras.

    Attributes:
        R1, R2: (3, 3) rectifying rotations; P1, P2: (3, 4) rectified projections; Q: (4, 4)
        disparity-to-depth matrix; roi1, roi2: valid pixel rectangles (x, y, w, h);
        map1x, map1y, map2x, map2y: float32 (H, W) maps for ``cv2.remap`` (raw -> rectified).
    """

    R1: np.ndarray
    R2: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    roi1: tuple[int, int, int, int]
    roi2: tuple[int, int, int, int]
    map1x: np.ndarray
    map1y: np.ndarray
    map2x: np.ndarray
    map2y: np.ndarray

    def rectify_pair(self, left: np.ndarray, right: np.ndarray,
                     interpolation: int = cv2.INTER_LINEAR) -> tuple[np.ndarray, np.ndarray]:
        """Rectified copies of a raw image pair."""
        return (cv2.remap(left, self.map1x, self.map1y, interpolation),
                cv2.remap(right, self.map2x, self.map2y, interpolation))


def rectification_products(rig: StereoRig, alpha: float = -1.0) -> dict[str, np.ndarray]:
    """``stereoRectify`` with ``CALIB_ZERO_DISPARITY``: dict of R1, R2, P1, P2, Q.

    ``alpha`` = -1 is OpenCV's default scaling, 0 keeps only valid pixels, 1 keeps all pixels.
    """
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        rig.left.K, rig.left.dist, rig.right.K, rig.right.dist, rig.left.image_size,
        rig.R, rig.T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
    return {"R1": R1, "R2": R2, "P1": P1, "P2": P2, "Q": Q}


def rectify(rig: StereoRig, alpha: float = -1.0) -> Rectification:
    """Rectification of ``rig`` and its ``initUndistortRectifyMap`` tables (float32)."""
    size = rig.left.image_size
    R1, R2, P1, P2, Q, roi1, roi2 = cv2.stereoRectify(
        rig.left.K, rig.left.dist, rig.right.K, rig.right.dist, size,
        rig.R, rig.T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, alpha=alpha)
    m1x, m1y = cv2.initUndistortRectifyMap(rig.left.K, rig.left.dist, R1, P1, size, cv2.CV_32FC1)
    m2x, m2y = cv2.initUndistortRectifyMap(rig.right.K, rig.right.dist, R2, P2,
                                           rig.right.image_size, cv2.CV_32FC1)
    return Rectification(R1, R2, P1, P2, Q, tuple(int(v) for v in roi1), tuple(int(v) for v in roi2),
                         m1x, m1y, m2x, m2y)
