"""Moving-frame integrators: positions and Frenet frames from κ, τ and step lengths.

* ``euler`` — Wu & Li (2010) Section 3.1 as printed: frame update Eq. 7, per-vector
  normalisation Eq. 9, position update Eq. 12 with its 1/‖T(t₂)‖ factor. First order; the frames
  drift from orthonormality. Kept as the reference.
* ``darboux`` — exact piecewise-helix steps (second order), :data:`DARBOUX_SUBSTEPS` helix pieces
  per sample step, each with constant κ̄, τ̄: the linear interpolant at the piece midpoint (the
  endpoint average for one piece), refined to the cubic-Hermite value where κ_s, τ_s are given; a
  rotation about the Darboux vector (unit quaternions) and the exact helix chord.
* ``magnus4`` — fourth-order Magnus step with Gauss nodes, κ and τ at the nodes by Hermite
  interpolation from the κ_s, τ_s channels; position by a derivative-corrected Simpson rule with
  a half-step frame.

All take per-sample channels (M,), per-step arc lengths h (M − 1,) in L, a start point (3,) and
an initial frame (3, 3) [T N B] and return positions (M, 3) and frames (M, 3, 3). ``gain``
(M − 1,) multiplies each step's displacement only (the paper's speed control, Eq. 13), never
the frame rotation.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
from trajsig.reproduce.frames import (
    _SMALL,
    accumulate_frames,
    darboux_vector,
    matrix_to_quat,
    quat_to_matrix,
    rotvec_to_quat,
)
from trajsig.reproduce.speed import time_derivative
from trajsig.signature.errors import InputError
from trajsig.signature.lazy_jit import lazy_jit


class Integrator(StrEnum):
    """The moving-frame integrators: ``euler`` (the paper's Eqs. 7-12), ``darboux`` (exact
    piecewise helix, 2nd order, the default) and ``magnus4`` (4th-order Magnus)."""

    EULER = "euler"
    DARBOUX = "darboux"
    MAGNUS4 = "magnus4"

_GAUSS = (0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0)


def _gain(gain: np.ndarray | None, n: int) -> np.ndarray:
    if gain is None:
        return np.ones(n)
    g = np.asarray(gain, dtype=np.float64).reshape(-1)
    return np.full(n, g[0]) if g.size == 1 else g


DARBOUX_SUBSTEPS = 2
"""Helix pieces per sample step in :func:`integrate_darboux`. Still second order, but the error
constant falls as 1/substeps² (measured 4.0× smaller with 2 pieces on the curves of
``signature.curves``, minimum-jerk timing, 100–200 samples), for the price of one more helix
step per sample."""


@lazy_jit(cache=True)
def _piece_value(c, y0, y1, d0, d1, h):
    """Channel value at fraction c of a step of length h: cubic Hermite of (y, d = dy/ds) when
    both slopes are finite, else linear."""
    if np.isfinite(d0) and np.isfinite(d1):
        c2 = c * c
        c3 = c2 * c
        return ((2 * c3 - 3 * c2 + 1) * y0 + (c3 - 2 * c2 + c) * h * d0 + (-2 * c3 + 3 * c2) * y1
                + (c3 - c2) * h * d1)
    return y0 + c * (y1 - y0)


@lazy_jit(min_size=5_000, cache=True)
def _darboux_loop(kappa, kappa_s, tau, tau_s, h, gain, q0, start, m):
    """Sequential piecewise-helix integration, m pieces per sample step (see integrate_darboux).
    Returns positions (M, 3) and frames (M, 3, 3) at the samples."""
    n = h.shape[0]
    xyz = np.empty((n + 1, 3))
    frames = np.empty((n + 1, 3, 3))
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    r = start.copy()
    rm = np.empty((3, 3))
    for i in range(n * m + 1):
        # Frame matrix of the current quaternion.
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
        rm[0, 0] = 1 - 2 * (yy + zz)
        rm[0, 1] = 2 * (xy - wz)
        rm[0, 2] = 2 * (xz + wy)
        rm[1, 0] = 2 * (xy + wz)
        rm[1, 1] = 1 - 2 * (xx + zz)
        rm[1, 2] = 2 * (yz - wx)
        rm[2, 0] = 2 * (xz - wy)
        rm[2, 1] = 2 * (yz + wx)
        rm[2, 2] = 1 - 2 * (xx + yy)
        s, j = i // m, i % m
        if j == 0:
            xyz[s] = r
            frames[s] = rm
        if i == n * m:
            break
        c = (j + 0.5) / m
        hs = h[s]
        k = _piece_value(c, kappa[s], kappa[s + 1], kappa_s[s], kappa_s[s + 1], hs)
        t = _piece_value(c, tau[s], tau[s + 1], tau_s[s], tau_s[s + 1], hs)
        hp = hs / m
        theta = hp * np.sqrt(k * k + t * t)
        t2 = theta * theta
        sh, bw = np.sin(0.5 * theta), np.cos(0.5 * theta)  # one sin/cos pair: sin θ = 2 sh bw
        if theta < _SMALL:  # series of (x − sin x)/x³, (1 − cos x)/x², sin(x/2)/x
            f = 1.0 / 6 - t2 / 120 + t2 * t2 / 5040
            g = 0.5 - t2 / 24 + t2 * t2 / 720
            so = 0.5 - t2 / 48 + t2 * t2 / 3840
        else:
            f = (theta - 2.0 * sh * bw) / (theta * t2)
            g = 2.0 * sh * sh / t2  # 1 − cos θ = 2 sin²(θ/2), without cancellation
            so = sh / theta
        h2 = hp * hp
        d0 = hp - k * k * h2 * hp * f     # exact helix chord in the body frame
        d1 = k * h2 * g
        d2 = k * t * h2 * hp * f
        gs = gain[s]
        for a in range(3):
            r[a] += gs * (rm[a, 0] * d0 + rm[a, 1] * d1 + rm[a, 2] * d2)
        # q ← q ⊗ (cos θ/2, sin(θ/2) (τ, 0, κ)/|w|): the body rotation exp(h K̄)
        bx, bz = t * hp * so, k * hp * so
        w, x, y, z = (w * bw - x * bx - z * bz, w * bx + x * bw + y * bz,
                      y * bw + z * bx - x * bz, w * bz - y * bx + z * bw)
        nrm = 1.0 / np.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w * nrm, x * nrm, y * nrm, z * nrm
    return xyz, frames


def integrate_darboux(kappa: np.ndarray, tau: np.ndarray, h: np.ndarray, start: np.ndarray,
                      frame: np.ndarray, gain: np.ndarray | None = None,
                      kappa_s: np.ndarray | None = None, tau_s: np.ndarray | None = None,
                      substeps: int = DARBOUX_SUBSTEPS) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-helix integration, ``substeps`` helix pieces per sample step (second order).

    Each piece (length h_k/substeps) has constant κ̄, τ̄: the channel's value at the piece
    midpoint, cubic Hermite from (κ, κ_s), (τ, τ_s) where both end slopes are finite, else linear
    (with one piece: the endpoint average, or the Hermite midpoint value
    (c_k + c_{k+1})/2 + h(c_s,k − c_s,k+1)/8). The frame turns about the Darboux vector,
    F ← F exp(h K̄) (unit quaternions, renormalised every piece) and the point moves by the exact
    helix chord, r ← r + g_k F d(κ̄, τ̄, h). Exact (to rounding) for constant κ, τ.
    Returns positions (M, 3) and frames (M, 3, 3) at the samples.
    """
    m = int(substeps)
    if m < 1:
        raise InputError(f"substeps must be a positive integer, got {substeps}")
    kappa, tau, h = (np.ascontiguousarray(a, dtype=np.float64) for a in (kappa, tau, h))
    nan = np.full(kappa.shape, np.nan)
    ks = nan if kappa_s is None else np.ascontiguousarray(kappa_s, dtype=np.float64)
    ts = nan if tau_s is None else np.ascontiguousarray(tau_s, dtype=np.float64)
    q0 = matrix_to_quat(np.asarray(frame, dtype=np.float64))
    return _darboux_loop(kappa, ks, tau, ts, h, np.ascontiguousarray(_gain(gain, h.shape[0])), q0,
                         np.asarray(start, dtype=np.float64).reshape(3).copy(), m)


def hermite_interp(c: float | np.ndarray, y0: np.ndarray, y1: np.ndarray, d0: np.ndarray, d1: np.ndarray,
                   h: np.ndarray, a0: np.ndarray | None = None, a1: np.ndarray | None = None) -> np.ndarray:
    """Hermite value at fraction c ∈ [0, 1] of steps of length h: cubic from values y and slopes
    d (per length), quintic when the second derivatives a0, a1 (per length²) are given too.
    All arguments broadcast (e.g. c (n, 1) with y (n, 3))."""
    c2, c3 = c * c, c * c * c
    if a0 is None or a1 is None:
        return ((2 * c3 - 3 * c2 + 1) * y0 + (c3 - 2 * c2 + c) * h * d0 + (-2 * c3 + 3 * c2) * y1
                + (c3 - c2) * h * d1)
    c4, c5 = c3 * c, c3 * c2
    return ((1 - 10 * c3 + 15 * c4 - 6 * c5) * y0 + (c - 6 * c3 + 8 * c4 - 3 * c5) * h * d0
            + 0.5 * (c2 - 3 * c3 + 3 * c4 - c5) * h * h * a0 + 0.5 * (c3 - 2 * c4 + c5) * h * h * a1
            + (-4 * c3 + 7 * c4 - 3 * c5) * h * d1 + (10 * c3 - 15 * c4 + 6 * c5) * y1)


def _second_derivatives(y: np.ndarray, d: np.ndarray,
                        h: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Per-step end second derivatives (a0, a1) (M − 1,) of a channel: 5-point differences of the
    derivative channel d over arc length, replaced by those of the cubic Hermite interpolant
    where not finite (then the quintic reduces to the cubic). None if some step has h ≤ 0 or
    does not advance the cumulative arc length in floating point (the hand at rest)."""
    if y.shape[0] < 5 or not np.all(h > 0):
        return None
    s = np.concatenate([[0.0], np.cumsum(h)])
    if not np.all(np.diff(s) > 0):
        return None
    dd = time_derivative(s, d, width=5)
    a0, a1 = dd[:-1].copy(), dd[1:].copy()
    with np.errstate(invalid="ignore"):
        cub0 = (6 * (y[1:] - y[:-1]) - h * (4 * d[:-1] + 2 * d[1:])) / (h * h)
        cub1 = (-6 * (y[1:] - y[:-1]) + h * (2 * d[:-1] + 4 * d[1:])) / (h * h)
    bad = ~(np.isfinite(a0) & np.isfinite(a1))
    a0[bad] = cub0[bad]
    a1[bad] = cub1[bad]
    return a0, a1


def _magnus4_rotvec(kappa, kappa_s, tau, tau_s, h, frac: float, k2=None, t2=None) -> np.ndarray:
    """Magnus-4 rotation vectors (n, 3) over the first ``frac`` of each step."""
    k0, k1, ks0, ks1 = kappa[:-1], kappa[1:], kappa_s[:-1], kappa_s[1:]
    t0, t1, ts0, ts1 = tau[:-1], tau[1:], tau_s[:-1], tau_s[1:]
    ka0, ka1 = (None, None) if k2 is None else k2
    ta0, ta1 = (None, None) if t2 is None else t2
    hs = h * frac
    w = []
    for c in _GAUSS:
        cc = c * frac
        w.append(darboux_vector(hermite_interp(cc, k0, k1, ks0, ks1, h, ka0, ka1),
                                hermite_interp(cc, t0, t1, ts0, ts1, h, ta0, ta1)))
    comm = (np.sqrt(3.0) / 12.0 * hs * hs)[:, None] * np.cross(w[0], w[1])
    return (0.5 * hs)[:, None] * (w[0] + w[1]) + comm


def integrate_magnus4(kappa: np.ndarray, kappa_s: np.ndarray, tau: np.ndarray, tau_s: np.ndarray,
                      h: np.ndarray, start: np.ndarray, frame: np.ndarray,
                      gain: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Fourth-order Magnus integration (Gauss nodes c = ½ ∓ √3/6).

    Ω = (h/2)(w₁ + w₂) + (√3/12) h² (w₁ × w₂) with w = (τ, 0, κ) at the nodes from Hermite data
    (κ, κ_s), (τ, τ_s) — quintic, with the second derivatives from 5-point differences of κ_s, τ_s
    over arc length (cubic where those are unavailable); F_{k+1} = F_k exp(Ω). Positions by
    Simpson's rule with endpoint derivative correction (exact for quintic T(s); T' = κN):
    r_{k+1} = r_k + g_k [h(7T_k + 16T_{k+½} + 7T_{k+1})/30 + h²(κ_k N_k − κ_{k+1} N_{k+1})/60],
    T_{k+½} from a half-step Magnus-4 frame. Exact to rounding on a helix (constant κ, τ).
    """
    kappa, kappa_s, tau, tau_s, h = (np.asarray(a, dtype=np.float64)
                                     for a in (kappa, kappa_s, tau, tau_s, h))
    k2 = _second_derivatives(kappa, kappa_s, h)
    t2 = _second_derivatives(tau, tau_s, h)
    q_full = rotvec_to_quat(_magnus4_rotvec(kappa, kappa_s, tau, tau_s, h, 1.0, k2, t2))
    q_half = rotvec_to_quat(_magnus4_rotvec(kappa, kappa_s, tau, tau_s, h, 0.5, k2, t2))
    frames = accumulate_frames(frame, q_full)
    # Tangent of the half-step frame: first column of F_k R(q_half).
    t_mid = np.einsum("nij,nj->ni", frames[:-1], quat_to_matrix(q_half)[:, :, 0])
    tang = frames[:, :, 0]
    dtang = kappa[:, None] * frames[:, :, 1]  # T' = κN
    g = _gain(gain, h.shape[0])[:, None]
    steps = g * ((h / 30.0)[:, None] * (7 * tang[:-1] + 16 * t_mid + 7 * tang[1:])
                 + (h * h / 60.0)[:, None] * (dtang[:-1] - dtang[1:]))
    xyz = np.empty((kappa.shape[0], 3))
    xyz[0] = start
    xyz[1:] = np.asarray(start, dtype=np.float64) + np.cumsum(steps, axis=0)
    return xyz, frames


@lazy_jit(min_size=15_000, cache=True)
def _euler_loop(kappa, tau, a, b, start, frame):
    m = kappa.shape[0]
    xyz = np.empty((m, 3))
    frames = np.empty((m, 3, 3))
    tv = frame[:, 0].copy()
    nv = frame[:, 1].copy()
    bv = frame[:, 2].copy()
    r = start.copy()
    xyz[0] = r
    frames[0, :, 0] = tv
    frames[0, :, 1] = nv
    frames[0, :, 2] = bv
    for k in range(m - 1):
        vk = a[k] * kappa[k]
        vt = a[k] * tau[k]
        t2 = tv + vk * nv                      # Eq. 7
        n2 = nv - vk * tv + vt * bv
        b2 = bv - vt * nv
        nt = np.sqrt(t2[0] * t2[0] + t2[1] * t2[1] + t2[2] * t2[2])
        nn = np.sqrt(n2[0] * n2[0] + n2[1] * n2[1] + n2[2] * n2[2])
        nb = np.sqrt(b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2])
        tv = t2 / nt                           # Eq. 9
        nv = n2 / nn
        bv = b2 / nb
        r = r + tv * (b[k] / nt)               # Eq. 12: T̂(t2) v(t2)/‖T(t2)‖
        xyz[k + 1] = r
        frames[k + 1, :, 0] = tv
        frames[k + 1, :, 1] = nv
        frames[k + 1, :, 2] = bv
    return xyz, frames


def integrate_euler(kappa: np.ndarray, tau: np.ndarray, frame_steps: np.ndarray, position_steps: np.ndarray,
                    start: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wu & Li's reproduction (Eqs. 7, 9, 12) as printed.

    ``frame_steps`` (M − 1,): v(t₁)·Δt, the arc length the frame update of Eq. 7 uses (left
    value). ``position_steps`` (M − 1,): Δ(t₂)·v(t₂)·Δt, the length of Eq. 12 (speed control Δ of
    Eq. 13 included). The returned frames are the normalised but non-orthogonal vectors of Eq. 9.
    """
    arrs = (np.ascontiguousarray(a, dtype=np.float64)
            for a in (kappa, tau, frame_steps, position_steps, start, frame))
    return _euler_loop(*arrs)


def euler_python(kappa: np.ndarray, tau: np.ndarray, frame_steps: np.ndarray, position_steps: np.ndarray,
                 start: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Plain-Python loop of the paper's method (positions only): the benchmark's baseline."""
    tv, nv, bv = (list(map(float, frame[:, j])) for j in range(3))
    r = list(map(float, start))
    out = [tuple(r)]
    for k in range(len(kappa) - 1):
        vk = frame_steps[k] * kappa[k]
        vt = frame_steps[k] * tau[k]
        t2 = [tv[i] + vk * nv[i] for i in range(3)]
        n2 = [nv[i] - vk * tv[i] + vt * bv[i] for i in range(3)]
        b2 = [bv[i] - vt * nv[i] for i in range(3)]
        nt = sum(x * x for x in t2) ** 0.5
        nn = sum(x * x for x in n2) ** 0.5
        nb = sum(x * x for x in b2) ** 0.5
        tv = [x / nt for x in t2]
        nv = [x / nn for x in n2]
        bv = [x / nb for x in b2]
        r = [r[i] + tv[i] * position_steps[k] / nt for i in range(3)]
        out.append(tuple(r))
    return np.array(out)

