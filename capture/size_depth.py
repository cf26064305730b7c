"""Depth from a ball's apparent size, against its triangulated depth (a check without ground truth).

A sphere of diameter D at depth Z (along a camera's optical axis) images as a disk of diameter
d = f D / Z (f the focal length in px, d in undistorted px), so ``Z_size = f D / d`` per camera.
Triangulation gives the depth in each camera's frame (left: z of the point; right: z of R X + T).
The two are independent measurements of the same depth: their relative difference along the track
checks calibration, synchronisation, correspondence and the blob's size at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.calibration.projection import to_right
from trajsig.calibration.rig import StereoRig
from trajsig.capture.errors import CaptureError
from trajsig.signature.trajectory import Trajectory

__all__ = ["SizeDepth", "size_depth", "size_depth_summary"]

#: Official baseball diameter (inches; 9 to 9.25 in circumference).
BASEBALL_DIAMETER_IN = 2.9


@dataclass(frozen=True)
class SizeDepth:
    """Per-sample depths of a ball track (rig length units; NaN where not tracked).

    Attributes:
        z_left, z_right: triangulated depth in the left / right camera frame, (N,).
        z_size_left, z_size_right: ``f D / d`` per camera, (N,).
        diameter: the ball's diameter D used (rig units).
    """

    z_left: np.ndarray
    z_right: np.ndarray
    z_size_left: np.ndarray
    z_size_right: np.ndarray
    diameter: float

    @property
    def rel_left(self) -> np.ndarray:
        """(N,) (Z_tri - Z_size) / Z_size of the left camera."""
        return (self.z_left - self.z_size_left) / self.z_size_left

    @property
    def rel_right(self) -> np.ndarray:
        """(N,) (Z_tri - Z_size) / Z_size of the right camera."""
        return (self.z_right - self.z_size_right) / self.z_size_right

    def implied_diameter(self) -> np.ndarray:
        """(N,) ball diameter (rig units) that would make both depths agree, mean of the views."""
        return 0.5 * self.diameter * (self.z_left / self.z_size_left + self.z_right / self.z_size_right)


def size_depth(traj: Trajectory, rig: StereoRig, diameter: float) -> SizeDepth:
    """Triangulated and size-based depths of a ball trajectory.

    Parameters
    ----------
    traj : Trajectory
        From :func:`capture.ball.track_ball` (columns ``diameter_left``, ``diameter_right``, px).
    rig : StereoRig
        The rig it was tracked with.
    diameter : float
        The ball's true diameter, rig length units (a baseball: 2.9 in).

    Returns
    -------
    SizeDepth
    """
    if not diameter > 0:
        raise CaptureError("the ball diameter must be positive")
    cols = traj.columns
    if "diameter_left" not in cols or "diameter_right" not in cols:
        raise CaptureError("the trajectory has no diameter_left / diameter_right columns (track with "
                           "--target ball)")
    xyz = np.asarray(traj.xyz, dtype=np.float64)
    zr = np.full(len(traj), np.nan)
    ok = np.all(np.isfinite(xyz), axis=1)
    if np.any(ok):
        zr[ok] = to_right(rig, xyz[ok])[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        zsl = rig.left.fx * diameter / np.asarray(cols["diameter_left"], dtype=np.float64)
        zsr = rig.right.fx * diameter / np.asarray(cols["diameter_right"], dtype=np.float64)
    return SizeDepth(z_left=np.where(ok, xyz[:, 2], np.nan), z_right=zr,
                     z_size_left=np.where(ok, zsl, np.nan), z_size_right=np.where(ok, zsr, np.nan),
                     diameter=float(diameter))


def size_depth_summary(sd: SizeDepth) -> dict[str, float | int | None]:
    """JSON-ready figures: samples, median / 90th percentile of |Z_tri - Z_size| / Z_size over both
    views, per view, the median signed difference and the median implied diameter."""
    rel = np.concatenate([sd.rel_left, sd.rel_right])
    rel = rel[np.isfinite(rel)]

    def med(a: np.ndarray, q: float = 50.0) -> float | None:
        a = a[np.isfinite(a)]
        return float(np.percentile(a, q)) if a.size else None

    return {"n": int(np.sum(np.isfinite(sd.rel_left))), "diameter": sd.diameter,
            "median_abs_rel": med(np.abs(rel)), "p90_abs_rel": med(np.abs(rel), 90.0),
            "median_abs_rel_left": med(np.abs(sd.rel_left)),
            "median_abs_rel_right": med(np.abs(sd.rel_right)),
            "median_rel": med(rel), "median_implied_diameter": med(sd.implied_diameter())}
