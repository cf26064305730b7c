"""Stereo gating tolerances from the rig's own accuracy and the blob size.

Two measured hand centres are the same physical point only up to (a) the rig's calibration
accuracy — its stereo reprojection RMS, σ (px) — and (b) how well the segmented shape defines a
point that is the same in both views, which scales with the apparent hand size (the palm radius
r, px): a wide-baseline or toed-in rig sees the palm from directions up to 80° apart, so the
palm outline — and the centre derived from it — differs between the views by a fraction of r.
The epipolar tolerance is therefore

    tol = 3 σ + 0.2 r      (undistorted px; σ = 0.5 px when the rig has no RMS)

which holds in any length unit and at any image resolution; a user-given tolerance overrides it.
"""

from __future__ import annotations

import math

import numpy as np
from trajsig.calibration.rig import StereoRig

#: Assumed calibration RMS (px) of a rig file that does not state one.
DEFAULT_RIG_RMS_PX = 0.5
#: Fraction of the palm radius allowed as view-to-view centre disagreement.
SHAPE_FRACTION = 0.2


def blob_radius_px(radius: float, area: float) -> float:
    """Palm radius (px) of an observation: its distance-transform radius, else √(area/π)."""
    if math.isfinite(radius) and radius > 0:
        return float(radius)
    return float(math.sqrt(area / math.pi)) if math.isfinite(area) and area > 0 else 0.0


def epipolar_gate_px(rig: StereoRig, radii_px: tuple[float, ...] | np.ndarray) -> float:
    """Epipolar tolerance (undistorted px) for a pair with palm radii ``radii_px`` (px).

    Parameters
    ----------
    rig : StereoRig
        Its ``rms`` (stereo reprojection RMS, px) is the calibration accuracy σ.
    radii_px : sequence of float
        Palm radii of the two observations (px); non-finite entries are ignored.

    Returns
    -------
    float
        ``3 σ + 0.2 r`` with r the mean finite radius (0 if none).
    """
    sigma = rig.rms if math.isfinite(rig.rms) and rig.rms > 0 else DEFAULT_RIG_RMS_PX
    r = np.asarray(radii_px, dtype=np.float64)
    r = r[np.isfinite(r) & (r > 0)]
    return float(3.0 * sigma + SHAPE_FRACTION * (r.mean() if r.size else 0.0))
