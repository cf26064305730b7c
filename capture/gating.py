"""Stereo gating tolerances from the rig's own accuracy and each view's palm-centre uncertainty.

Two measured hand centres are the same physical point only up to (a) the rig's calibration
accuracy — its stereo reprojection RMS, σ (px) — and (b) how well each view's segmented shape
defines a point that is the same in both views. The second is a per-view uncertainty that scales
with the apparent hand size in that view (the palm radius r_v, px): a wide-baseline or toed-in
rig sees the palm from directions up to 80° apart, so the palm outline — and the centre derived
from it, or matched by its appearance — is off the true palm centre by a fraction of r_v, per
image axis ``σ_v = f r_v``. The epipolar distance of a true pair sums those independent errors
across its direction, so the tolerance is

    tol = k sqrt(σ² + (f r_left)² + (f r_right)²)      (undistorted px)

with f = :data:`CENTRE_FRACTION` and k = :data:`K_SIGMA`. It holds in any length unit and at any
image resolution, grows with the nearer (larger) view's palm rather than with the mean, and a
user-given tolerance overrides it.

The constants are measured (docs/capture.md, "Gating"): on the four 720x720 forearm scenes of
``bench/bench_tracking.py --scenes arm`` (74° and 80° toed-in rigs, 60 frames each), the palm
candidates within 0.25 r of the true palm centre (304 view-frames, 158 pairs) are off it by
0.047 r per axis (RMS; foreground palms 0.039 r, template matches 0.052 r), and the largest
epipolar distance of such a true pair was 3.96 of its own sigmas; the nearest wrong pair (a palm
on the fingers, a skin-coloured distractor) was at 5.0. The colour tracker's centres (soft-rim
centroid of a compact blob, :mod:`capture.tracker`) are closer: 0.016-0.031 r per axis on the
480x480 forearm test scenes and the cluttered 80° scene, so its f is
:data:`COLOUR_CENTRE_FRACTION`.
"""

from __future__ import annotations

import math

import numpy as np
from trajsig.calibration.rig import StereoRig

#: Assumed calibration RMS (px) of a rig file that does not state one.
DEFAULT_RIG_RMS_PX = 0.5
#: A view's palm-centre error per image axis (1 sigma), as a fraction of its palm radius: the
#: foreground tracker's palms (outline or appearance, :mod:`capture.fg_tracker`) ...
CENTRE_FRACTION = 0.05
#: ... and the colour tracker's centres (:mod:`capture.tracker`; measured 0.016-0.031 r).
COLOUR_CENTRE_FRACTION = 0.03
#: Tolerance in sigmas of the pair's epipolar distance (true pairs measured up to 3.96).
K_SIGMA = 4.0


def blob_radius_px(radius: float, area: float) -> float:
    """Palm radius (px) of an observation: its distance-transform radius, else √(area/π)."""
    if math.isfinite(radius) and radius > 0:
        return float(radius)
    return float(math.sqrt(area / math.pi)) if math.isfinite(area) and area > 0 else 0.0


def centre_sigma_px(radius_px: float, fraction: float = CENTRE_FRACTION) -> float:
    """A view's palm-centre uncertainty per image axis (px, 1 sigma) for a palm radius (px)."""
    return fraction * radius_px if math.isfinite(radius_px) and radius_px > 0 else 0.0


def epipolar_gate_px(rig: StereoRig, radii_px: tuple[float, ...] | np.ndarray,
                     fraction: float = CENTRE_FRACTION) -> float:
    """Epipolar tolerance (undistorted px) for a pair with palm radii ``radii_px`` (px).

    Parameters
    ----------
    rig : StereoRig
        Its ``rms`` (stereo reprojection RMS, px) is the calibration accuracy σ.
    radii_px : sequence of float
        Palm radii of the pair's observations (px), one per view; non-finite or non-positive
        entries (a view without a measured palm) add no uncertainty.
    fraction : float
        The tracker's palm-centre error per axis in palm radii, f (:data:`CENTRE_FRACTION`,
        :data:`COLOUR_CENTRE_FRACTION`).

    Returns
    -------
    float
        ``k sqrt(σ² + Σ_v (f r_v)²)`` (see the module docstring).
    """
    sigma = rig.rms if math.isfinite(rig.rms) and rig.rms > 0 else DEFAULT_RIG_RMS_PX
    radii = np.asarray(radii_px, dtype=np.float64).ravel()
    views = sum(centre_sigma_px(float(r), fraction) ** 2 for r in radii)
    return float(K_SIGMA * math.sqrt(sigma ** 2 + views))
