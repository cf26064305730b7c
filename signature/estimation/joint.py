"""Joint-invariant (Boutin-style) signature stencils (docs/estimation.md, joint).

Built only from distances and oriented volumes of nearby samples, so exactly rigid-invariant:
Menger curvature (3 points), κ_s (5 points), centred torsion (5 points, mean of the forward and
backward first-order tetrahedron estimates, second order at P_i) and τ_s (7 points). Full
four-channel values exist at samples 3..N−4: three samples are lost at each end, like Wu & Li's
robust signature. These stencils amplify noise like h^−k (k = 2, 3, 3, 4); use them on clean or
pre-smoothed, low-rate data — :mod:`signature.estimation.polyfit` is the default.

Speed: the arc length of each interval is the chord corrected for the mean Menger curvature of
its ends, Δs = c·(1 + κ̄²c²/24) (exact to O(c⁵) on a circle), and the speed at P_i is
(Δs_{i−1} + Δs_i)/(t_{i+1} − t_{i−1}).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from trajsig.signature.errors import TooShortError

LOST = 3
"""Samples lost at each end."""


@dataclass(frozen=True, eq=False)
class JointResult:
    """Channels at samples 3..N−4 (M = N − 6 values each); ``ds`` (M−1,) arc lengths between
    consecutive described samples; ``frame`` (3, 3) [T N B] at sample 3 from the circle through
    samples 2, 3, 4 (NaN N, B if they are collinear); ``kappa_all`` (N,) Menger κ (NaN at ends)."""

    kappa: np.ndarray
    kappa_s: np.ndarray
    tau: np.ndarray
    tau_s: np.ndarray
    speed: np.ndarray
    ds: np.ndarray
    frame: np.ndarray
    kappa_all: np.ndarray
    binormal: np.ndarray
    """(M, 3) unit binormal of the circle through each sample's neighbours (NaN if collinear)."""


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(b - a, axis=-1)


def _tau1(q0: np.ndarray, q1: np.ndarray, q2: np.ndarray, q3: np.ndarray) -> np.ndarray:
    """First-order torsion of the tetrahedron Q0..Q3 (points in curve order), (k,)."""
    e1, e2, e3 = q1 - q0, q2 - q0, q3 - q0
    cr = np.cross(e1, e2)
    det = np.einsum("ij,ij->i", cr, e3)
    area2 = np.linalg.norm(cr, axis=1)  # 2Δ(Q0,Q1,Q2)
    with np.errstate(divide="ignore", invalid="ignore"):
        height = det / area2
        kap = 2.0 * area2 / (_dist(q0, q1) * _dist(q1, q2) * _dist(q0, q2))  # Menger κ of Q0,Q1,Q2
        return 6.0 * height / (_dist(q2, q3) * _dist(q1, q3) * _dist(q0, q3) * kap)


def joint_signature(t: np.ndarray, xyz: np.ndarray) -> JointResult:
    """Joint-invariant κ, κ_s, τ, τ_s and speed at samples 3..N−4.

    Args:
        t: (N,) strictly increasing times, s.
        xyz: (N, 3) finite positions, L, with no two consecutive samples equal (merge first).
    """
    p = np.asarray(xyz, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    n = p.shape[0]
    if n < 2 * LOST + 1:
        raise TooShortError(f"the joint estimator needs at least {2 * LOST + 1} samples, got {n}")
    p = p - p[n // 2]  # local origin against rounding
    chord = _dist(p[:-1], p[1:])  # (N-1,) chord[i] = d_{i,i+1}
    # Menger curvature at 1..N-2
    a, b = chord[:-1], chord[1:]
    c = _dist(p[:-2], p[2:])
    cr = np.cross(p[1:-1] - p[:-2], p[2:] - p[:-2])
    with np.errstate(divide="ignore", invalid="ignore"):
        kap = np.concatenate([[np.nan], 2.0 * np.linalg.norm(cr, axis=1) / (a * b * c), [np.nan]])
    # κ_s at 2..N-3
    i = np.arange(2, n - 2)
    den = 2 * chord[i - 1] + 2 * chord[i] + chord[i + 1] + chord[i - 2]
    ks = np.full(n, np.nan)
    ks[i] = 3.0 * (kap[i + 1] - kap[i - 1]) / den
    # centred torsion at 2..N-3
    tau = np.full(n, np.nan)
    fwd = _tau1(p[i - 1], p[i], p[i + 1], p[i + 2])
    bwd = _tau1(p[i + 1], p[i], p[i - 1], p[i - 2])  # reversed: its O(h) bias has opposite sign
    tau[i] = 0.5 * (fwd + bwd)
    # τ_s at 3..N-4
    j = np.arange(LOST, n - LOST)
    ts = (tau[j + 1] - tau[j - 1]) / (chord[j - 1] + chord[j])
    # speed from curvature-corrected chords
    kbar = 0.5 * (np.nan_to_num(kap[:-1], nan=0.0) + np.nan_to_num(kap[1:], nan=0.0))
    kbar[0], kbar[-1] = np.nan_to_num(kap[1]), np.nan_to_num(kap[-2])
    ds_all = chord * (1.0 + (kbar * chord) ** 2 / 24.0)
    speed = (ds_all[j - 1] + ds_all[j]) / (t[j + 1] - t[j - 1])
    # binormals of the neighbour circles, frame at the first described sample
    with np.errstate(invalid="ignore", divide="ignore"):
        bn = np.cross(p[j] - p[j - 1], p[j + 1] - p[j])
        bn = bn / np.linalg.norm(bn, axis=1)[:, None]
    frame = circle_frame(p[LOST - 1], p[LOST], p[LOST + 1])
    return JointResult(kap[j], ks[j], tau[j], ts, speed, ds_all[LOST:n - LOST - 1], frame, kap, bn)


def circle_frame(pa: np.ndarray, pb: np.ndarray, pc: np.ndarray) -> np.ndarray:
    """[T N B] (columns) at ``pb`` of the circle through three points in curve order.

    The tangent of the circumcircle at the middle point is |B−A|²(C−B) + |C−B|²(B−A) up to
    scale; N points to the centre. For collinear points N and B are NaN.
    """
    u, w = pb - pa, pc - pb
    tang = np.dot(u, u) * w + np.dot(w, w) * u
    tang = tang / np.linalg.norm(tang)
    bvec = np.cross(u, w)
    nb = np.linalg.norm(bvec)
    with np.errstate(invalid="ignore", divide="ignore"):
        bvec = bvec / nb if nb > 0 else np.full(3, np.nan)
    nvec = np.cross(bvec, tang)
    return np.column_stack([tang, nvec, bvec])


def _window_channels(w: np.ndarray, dt2: np.ndarray) -> np.ndarray:
    """(M, 5) [κ, κ_s, τ, τ_s, speed] at the centre of 7-sample windows w (M, 7, 3), exactly as
    :func:`joint_signature` computes them at sample 3 of the window; dt2 (M,) = t₄ − t₂ (s)."""
    chord = _dist(w[:, :-1], w[:, 1:])  # (M, 6)

    def menger(k: int) -> np.ndarray:
        cr = np.cross(w[:, k] - w[:, k - 1], w[:, k + 1] - w[:, k - 1])
        sides = chord[:, k - 1] * chord[:, k] * _dist(w[:, k - 1], w[:, k + 1])
        return 2.0 * np.linalg.norm(cr, axis=1) / sides

    def tors(k: int) -> np.ndarray:
        fwd = _tau1(w[:, k - 1], w[:, k], w[:, k + 1], w[:, k + 2])
        bwd = _tau1(w[:, k + 1], w[:, k], w[:, k - 1], w[:, k - 2])
        return 0.5 * (fwd + bwd)

    with np.errstate(divide="ignore", invalid="ignore"):
        k2, k3, k4 = menger(2), menger(3), menger(4)
        ks = 3.0 * (k4 - k2) / (2 * chord[:, 2] + 2 * chord[:, 3] + chord[:, 4] + chord[:, 1])
        ts = (tors(4) - tors(2)) / (chord[:, 2] + chord[:, 3])
        ds2 = chord[:, 2] * (1.0 + (0.5 * (k2 + k3) * chord[:, 2]) ** 2 / 24.0)
        ds3 = chord[:, 3] * (1.0 + (0.5 * (k3 + k4) * chord[:, 3]) ** 2 / 24.0)
        return np.column_stack([k3, ks, tors(3), ts, (ds2 + ds3) / dt2])


def joint_se(t: np.ndarray, xyz: np.ndarray, sigma: float) -> np.ndarray:
    """(N − 6, 5) standard errors of [κ, κ_s, τ, τ_s, speed] at samples 3..N−4 (delta method).

    Each channel at sample i is a function of the 7 samples i−3..i+3; its gradient with respect
    to those 21 coordinates (central differences, step 1e-6 × the median chord) times white
    isotropic position noise σ (per coordinate, L) gives var = σ²|∇f|². Like the stencils
    themselves (noise gain ∝ h^−k), the linearisation fails where the noise is not small against
    the sample spacing and, for τ, where the neighbours are nearly collinear.
    """
    p = np.asarray(xyz, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    n = p.shape[0]
    if n < 2 * LOST + 1:
        raise TooShortError(f"the joint estimator needs at least {2 * LOST + 1} samples, got {n}")
    p = p - p[n // 2]
    idx = np.arange(LOST, n - LOST)[:, None] + np.arange(-LOST, LOST + 1)[None, :]
    w = p[idx]  # (M, 7, 3)
    dt2 = t[idx[:, 4]] - t[idx[:, 2]]
    h = 1e-6 * float(np.median(_dist(p[:-1], p[1:])))
    var = np.zeros((w.shape[0], 5))
    for k in range(2 * LOST + 1):
        for c in range(3):
            wp, wm = w.copy(), w.copy()
            wp[:, k, c] += h
            wm[:, k, c] -= h
            g = (_window_channels(wp, dt2) - _window_channels(wm, dt2)) / (2 * h)
            var += g**2
    return float(sigma) * np.sqrt(var)
