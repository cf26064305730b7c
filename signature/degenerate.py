"""Degenerate cases of the signature (SIGNATURE_MATH.md §3): straight stretches, inflections,
sharp corners and stops. Pure functions on per-sample arrays.
"""

from __future__ import annotations

import numpy as np

CORNER_ANGLE = 0.5
"""Turning angle per sample (rad) above which a sample is flagged ``corner`` (§3)."""


def tau_undefined(kappa: np.ndarray, kappa_floor: np.ndarray | float) -> np.ndarray:
    """(N,) bool: torsion undefined where κ is not above the curvature noise alone produces.

    NaN κ counts as undefined. ``kappa_floor`` is (N,) or a scalar in 1/L.
    """
    k = np.asarray(kappa, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return ~(np.abs(k) > np.asarray(kappa_floor))


def mask_torsion(tau: np.ndarray, tau_s: np.ndarray, undefined: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """τ and τ_s with NaN where ``undefined`` (never 0: 0 would mean planar).

    τ_s also becomes NaN next to an undefined sample (its stencil/derivative touches it).
    """
    tau = np.where(undefined, np.nan, tau)
    near = undefined.copy()
    near[1:] |= undefined[:-1]
    near[:-1] |= undefined[1:]
    tau_s = np.where(near, np.nan, tau_s)
    return tau, tau_s


def sign_continuous(kappa: np.ndarray, kappa_s: np.ndarray, binormal: np.ndarray,
                    reliable: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed κ that stays continuous through inflections (§3).

    The sign flips wherever the discrete binormal reverses between consecutive reliable
    samples (B_i·B_prev < 0); unreliable samples (|B| ≈ 0, κ below the noise floor) inherit the
    sign of the last reliable one. The global sign makes the first reliable κ positive, so that
    reversal stays canonical. τ is unchanged (N, B → −N, −B with κ → −κ).

    Args:
        kappa, kappa_s: (N,) unsigned curvature and its arc-length derivative.
        binormal: (N, 3) binormal of the unsigned Frenet frame.
        reliable: (N,) bool, samples whose binormal is well defined.

    Returns:
        (signed κ, signed κ_s, sign (N,) of ±1.0).
    """
    n = kappa.shape[0]
    sign = np.ones(n)
    idx = np.flatnonzero(reliable)
    if idx.size >= 2:
        b = binormal[idx]
        flips = np.einsum("ij,ij->i", b[1:], b[:-1]) < 0
        s_rel = np.concatenate([[1.0], np.where(flips, -1.0, 1.0)]).cumprod()
        # samples between reliable ones take the previous reliable sign (first ones the first)
        pos = np.clip(np.searchsorted(idx, np.arange(n), side="right") - 1, 0, idx.size - 1)
        sign = s_rel[pos]
    return kappa * sign, kappa_s * sign, sign


def turning_angles(xyz: np.ndarray) -> np.ndarray:
    """(N,) discrete turning angle (rad) between consecutive chords; NaN at the two ends and
    where a chord has zero length."""
    d = np.ascontiguousarray(np.diff(xyz, axis=0).T)  # (3, N-1)
    a, b = d[:, :-1], d[:, 1:]
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        ang = np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), dot)
    zero = ((a[0] == 0) & (a[1] == 0) & (a[2] == 0)) | ((b[0] == 0) & (b[1] == 0) & (b[2] == 0))
    ang[zero] = np.nan
    return np.concatenate([[np.nan], ang, [np.nan]])


def corner_flags(kappa: np.ndarray, ds: np.ndarray, angle: float = CORNER_ANGLE) -> np.ndarray:
    """(N,) bool: sharp corner where the turning per sample κ·Δs exceeds ``angle`` (rad)."""
    with np.errstate(invalid="ignore"):
        return np.abs(kappa) * ds > angle


def stop_flags(speed: np.ndarray, v_min: float) -> np.ndarray:
    """(N,) bool: the trajectory (nearly) stops, |r'| < v_min (L/s)."""
    with np.errstate(invalid="ignore"):
        return ~(speed >= v_min)


def sample_spacing(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """(N,) arc length per sample ≈ speed × local Δt (centred, one-sided at the ends), L."""
    dt = np.gradient(t) if t.size > 1 else np.ones_like(t)
    return speed * dt
