"""Degenerate cases of the signature (docs/estimation.md, Degeneracies): straight stretches, inflections,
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


def tau_uncertain(kappa: np.ndarray, tau: np.ndarray, tau_se: np.ndarray, max_rel_se: float,
                  kappa_zero: float = 0.0) -> np.ndarray:
    """(N,) bool: torsion undefined or too uncertain to report.

    Undefined where κ ≤ ``kappa_zero`` (1/L; the osculating plane does not exist) or τ, its
    standard error ``tau_se`` are not finite; too uncertain where tau_se > max_rel_se·√(κ² + τ²),
    i.e. where the error bar is wider than the curve's total curvature times ``max_rel_se``
    (there the first-order standard error itself is no longer trustworthy: τ ∝ 1/|r′×r″|).
    """
    k = np.abs(np.asarray(kappa, dtype=np.float64))
    tv = np.asarray(tau, dtype=np.float64)
    se = np.asarray(tau_se, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        ok = (k > kappa_zero) & np.isfinite(tv) & (se <= max_rel_se * np.hypot(k, tv))
    return ~ok


def mask_torsion(tau: np.ndarray, tau_s: np.ndarray, undefined: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """τ and τ_s with NaN where ``undefined`` (never 0: 0 would mean planar).

    τ_s also becomes NaN next to an undefined sample (its stencil/derivative touches it).
    """
    tau_out = np.array(tau, dtype=np.float64)
    tau_s_out = np.array(tau_s, dtype=np.float64)
    bad = np.asarray(undefined, dtype=bool)
    near = bad.copy()
    near[1:] |= bad[:-1]
    near[:-1] |= bad[1:]
    tau_out[bad] = np.nan
    tau_s_out[near] = np.nan
    return tau_out, tau_s_out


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
    x = np.asarray(xyz, dtype=np.float64)
    out = np.full(x.shape[0], np.nan)
    if x.shape[0] < 3:
        return out
    xt = np.ascontiguousarray(x.T)  # coordinate rows: every step below reads contiguous memory
    chords = xt[:, 1:] - xt[:, :-1]
    a0, a1, a2 = chords[:, :-1]
    b0, b1, b2 = chords[:, 1:]
    dot = a0 * b0 + a1 * b1 + a2 * b2
    cx, cy, cz = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    ang = np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), dot)
    zero = ((a0 == 0) & (a1 == 0) & (a2 == 0)) | ((b0 == 0) & (b1 == 0) & (b2 == 0))
    out[1:-1] = np.where(zero, np.nan, ang)
    return out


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
    t = np.ascontiguousarray(t, dtype=np.float64)
    if t.size < 2:
        return np.asarray(speed, dtype=np.float64) * 1.0
    dt = np.empty_like(t)
    dt[0] = t[1] - t[0]
    dt[-1] = t[-1] - t[-2]
    np.subtract(t[2:], t[:-2], out=dt[1:-1])
    dt[1:-1] *= 0.5
    return speed * dt
