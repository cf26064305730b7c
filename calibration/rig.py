"""Camera and stereo-rig models.

Conventions (docs/formats.md): world frame = left camera frame (x right, y down, z forward);
``x_right = R @ x_left + T``; lengths in the board's square-size unit (metres by default);
pixel coordinates with the origin at the centre of the top-left pixel (OpenCV).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class RigError(ValueError):
    """An invalid camera or rig description."""


def _ro(a: np.ndarray | list[float], shape: tuple[int, ...] | None = None) -> np.ndarray:
    arr = np.array(a, dtype=np.float64, copy=True)
    if shape is not None:
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera with OpenCV lens distortion.

    Attributes:
        K: (3, 3) intrinsic matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] in pixels.
        dist: (n,) OpenCV distortion coefficients (k1, k2, p1, p2[, k3, ...]); n in {4, 5, 8, 12, 14}.
        image_size: (width, height) in pixels.
    """

    K: np.ndarray
    dist: np.ndarray
    image_size: tuple[int, int]

    def __post_init__(self) -> None:
        K = _ro(self.K, (3, 3))
        dist = _ro(self.dist).reshape(-1)
        if dist.size not in (0, 4, 5, 8, 12, 14):
            raise RigError(f"distortion must have 4, 5, 8, 12 or 14 coefficients, got {dist.size}")
        if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0 and K[2, 2] == 1.0):
            raise RigError("intrinsic matrix must be finite with fx, fy > 0 and K[2,2] = 1")
        w, h = (int(v) for v in self.image_size)
        if w <= 0 or h <= 0:
            raise RigError(f"image size must be positive, got {w}x{h}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist if dist.size else _ro(np.zeros(5)))
        object.__setattr__(self, "image_size", (w, h))

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def principal_point(self) -> np.ndarray:
        """(2,) (cx, cy) in pixels."""
        return self.K[:2, 2].copy()


@dataclass(frozen=True, eq=False)
class StereoRig:
    """Two calibrated cameras; the left camera frame is the world frame.

    Attributes:
        left, right: the cameras.
        R: (3, 3) rotation, right camera from left: x_right = R x_left + T.
        T: (3,) translation in length units (the baseline vector, in the right camera frame).
        square_size: calibration board square size in length units (1.0 when unknown).
        rms: stereo reprojection RMS in pixels (NaN when not from a calibration).
        rectification: optional ``stereoRectify`` products ``R1, R2, P1, P2, Q`` (extra keys).
    """

    left: Camera
    right: Camera
    R: np.ndarray
    T: np.ndarray
    square_size: float = 1.0
    rms: float = float("nan")
    rectification: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        R = _ro(self.R, (3, 3))
        T = _ro(self.T).reshape(3)
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise RigError("R must be a proper rotation matrix")
        if not np.all(np.isfinite(T)) or np.linalg.norm(T) == 0:
            raise RigError("T must be a finite, non-zero baseline vector")
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "T", T)
        object.__setattr__(self, "rectification",
                           {k: _ro(v) for k, v in dict(self.rectification).items()})

    @property
    def baseline(self) -> float:
        """Baseline length |T| in length units."""
        return float(np.linalg.norm(self.T))

    @property
    def right_center(self) -> np.ndarray:
        """(3,) right camera centre in the world (left) frame: C = -Rᵀ T."""
        return -self.R.T @ self.T

    @property
    def E(self) -> np.ndarray:
        """(3, 3) essential matrix [T]ₓ R."""
        tx = np.array([[0, -self.T[2], self.T[1]], [self.T[2], 0, -self.T[0]],
                       [-self.T[1], self.T[0], 0]])
        return tx @ self.R

    @property
    def F(self) -> np.ndarray:
        """(3, 3) fundamental matrix K2⁻ᵀ E K1⁻¹ (x_rᵀ F x_l = 0), normalised to |F|_F = 1."""
        f = np.linalg.inv(self.right.K).T @ self.E @ np.linalg.inv(self.left.K)
        return f / np.linalg.norm(f)

    @property
    def P1(self) -> np.ndarray:
        """(3, 4) left projection matrix K1 [I | 0] (unrectified, before distortion)."""
        return self.left.K @ np.hstack([np.eye(3), np.zeros((3, 1))])

    @property
    def P2(self) -> np.ndarray:
        """(3, 4) right projection matrix K2 [R | T] (unrectified, before distortion)."""
        return self.right.K @ np.hstack([self.R, self.T.reshape(3, 1)])
