"""Rotations for moving-frame integration: Darboux steps, quaternions, their cumulative product,
and the exact helix chord (docs/reproduction.md §2).

Conventions: a Frenet frame is a (3, 3) matrix with columns [T N B]. It obeys F' = F K(s) with
K = hat(w), w = (τ, 0, κ) the Darboux vector in body coordinates. A step with constant κ, τ over
arc length h is the body rotation E = exp(h K), a rotation by θ = h·√(κ² + τ²) about w/|w|, so
F_{k+1} = F_k E_k (right multiplication). Quaternions are (w, x, y, z) arrays, unit norm, and
q_a ⊗ q_b represents R(q_a) R(q_b).
"""

from __future__ import annotations

import numpy as np
from trajsig.signature.lazy_jit import lazy_jit

_SMALL = 1e-2


def hat(w: np.ndarray) -> np.ndarray:
    """Skew matrices of vectors: (..., 3) -> (..., 3, 3) with hat(a) b = a × b."""
    w = np.asarray(w, dtype=np.float64)
    z = np.zeros(w.shape[:-1])
    x, y, c = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([np.stack([z, -c, y], -1), np.stack([c, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def darboux_vector(kappa: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Body Darboux vectors (τ, 0, κ): (n,), (n,) -> (n, 3) in 1/L."""
    kappa = np.asarray(kappa, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    return np.stack([tau, np.zeros_like(kappa), kappa], axis=-1)


def rotvec_to_quat(phi: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (axis · angle, radians): (n, 3) -> (n, 4)."""
    phi = np.asarray(phi, dtype=np.float64)
    px, py, pz = phi[..., 0], phi[..., 1], phi[..., 2]
    theta = np.sqrt(px * px + py * py + pz * pz)
    half = 0.5 * theta
    # sin(θ/2)/θ, with its Taylor series for small angles.
    s_over = 0.5 * np.sinc(half / np.pi)
    q = np.empty((*phi.shape[:-1], 4))
    q[..., 0] = np.cos(half)
    q[..., 1] = px * s_over
    q[..., 2] = py * s_over
    q[..., 3] = pz * s_over
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (..., 4) arrays (broadcasting)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_scan(q: np.ndarray) -> np.ndarray:
    """Inclusive ordered cumulative product P_i = q_0 ⊗ q_1 ⊗ … ⊗ q_i of (n, 4) quaternions.

    Hillis–Steele scan: ⌈log₂ n⌉ vectorised passes P[i] ← P[i − 2^j] ⊗ P[i], keeping the
    (non-commutative) order. The result is renormalised to unit length.
    """
    p = np.array(q, dtype=np.float64, copy=True)
    n = p.shape[0]
    d = 1
    while d < n:
        p[d:] = quat_mul(p[:-d], p[d:])
        d *= 2
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return p


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions: (..., 4) -> (..., 3, 3)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return np.stack([
        np.stack([1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)], -1),
        np.stack([2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)], -1),
        np.stack([2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)], -1),
    ], -2)


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) of a rotation matrix (3, 3) (Shepperd's method)."""
    r = np.asarray(r, dtype=np.float64)
    tr = np.trace(r)
    cands = np.array([tr, r[0, 0], r[1, 1], r[2, 2]])
    i = int(np.argmax(cands))
    if i == 0:
        w = 0.5 * np.sqrt(1 + tr)
        q = [w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)]
    elif i == 1:
        x = 0.5 * np.sqrt(1 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / (4 * x), x, (r[0, 1] + r[1, 0]) / (4 * x), (r[0, 2] + r[2, 0]) / (4 * x)]
    elif i == 2:
        y = 0.5 * np.sqrt(1 - r[0, 0] + r[1, 1] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / (4 * y), (r[0, 1] + r[1, 0]) / (4 * y), y, (r[1, 2] + r[2, 1]) / (4 * y)]
    else:
        z = 0.5 * np.sqrt(1 - r[0, 0] - r[1, 1] + r[2, 2])
        q = [(r[1, 0] - r[0, 1]) / (4 * z), (r[0, 2] + r[2, 0]) / (4 * z), (r[1, 2] + r[2, 1]) / (4 * z), z]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def rodrigues(phi: np.ndarray) -> np.ndarray:
    """Rotation matrices exp(hat(φ)) by Rodrigues' formula: (n, 3) -> (n, 3, 3)."""
    phi = np.asarray(phi, dtype=np.float64)
    theta = np.linalg.norm(phi, axis=-1)
    small = theta < _SMALL
    safe = np.where(small, 1.0, theta)
    t2 = theta * theta
    a = np.where(small, 1 - t2 / 6 + t2 * t2 / 120, np.sin(theta) / safe)
    b = np.where(small, 0.5 - t2 / 24 + t2 * t2 / 720, (1 - np.cos(theta)) / safe**2)
    k = hat(phi)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)


def darboux_rotation(kappa: np.ndarray, tau: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Exact body step E = exp(h K(κ, τ)) for constant κ, τ over length h: (n,) -> (n, 3, 3)."""
    return rodrigues(darboux_vector(kappa, tau) * np.asarray(h, dtype=np.float64)[..., None])


def _f(x: np.ndarray) -> np.ndarray:
    """(x − sin x)/x³ with its series near 0."""
    small = np.abs(x) < _SMALL
    safe = np.where(small, 1.0, x)
    x2 = x * x
    return np.where(small, 1 / 6 - x2 / 120 + x2 * x2 / 5040, (safe - np.sin(safe)) / safe**3)


def _g(x: np.ndarray) -> np.ndarray:
    """(1 − cos x)/x² with its series near 0."""
    small = np.abs(x) < _SMALL
    safe = np.where(small, 1.0, x)
    x2 = x * x
    return np.where(small, 0.5 - x2 / 24 + x2 * x2 / 720, (1 - np.cos(safe)) / safe**2)


def helix_chord(kappa: np.ndarray, tau: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Exact body-frame chord of a helix piece of length h with constant κ, τ: (n,) -> (n, 3).

    d = [h − κ²h³ f(θ), κh² g(θ), κτh³ f(θ)], θ = h√(κ² + τ²); in world coordinates the
    displacement is F_k d. Limits (line, circle, both zero) are exact.
    """
    kappa = np.asarray(kappa, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    theta = h * np.sqrt(kappa * kappa + tau * tau)
    f, g = _f(theta), _g(theta)
    h2 = h * h
    return np.stack([h - kappa * kappa * h2 * h * f, kappa * h2 * g, kappa * tau * h2 * h * f], axis=-1)


@lazy_jit(min_size=30_000, size=lambda q0, q: q.shape[0], cache=True)
def _cumulative_frames(q0: np.ndarray, q: np.ndarray) -> np.ndarray:
    n = q.shape[0]
    out = np.empty((n + 1, 3, 3))
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    for k in range(n + 1):
        if k > 0:
            bw, bx, by, bz = q[k - 1, 0], q[k - 1, 1], q[k - 1, 2], q[k - 1, 3]
            w, x, y, z = (w * bw - x * bx - y * by - z * bz, w * bx + x * bw + y * bz - z * by,
                          w * by - x * bz + y * bw + z * bx, w * bz + x * by - y * bx + z * bw)
            nrm = 1.0 / np.sqrt(w * w + x * x + y * y + z * z)
            w, x, y, z = w * nrm, x * nrm, y * nrm, z * nrm
        xx, yy, zz = x * x, y * y, z * z
        xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
        out[k, 0, 0] = 1 - 2 * (yy + zz)
        out[k, 0, 1] = 2 * (xy - wz)
        out[k, 0, 2] = 2 * (xz + wy)
        out[k, 1, 0] = 2 * (xy + wz)
        out[k, 1, 1] = 1 - 2 * (xx + zz)
        out[k, 1, 2] = 2 * (yz - wx)
        out[k, 2, 0] = 2 * (xz - wy)
        out[k, 2, 1] = 2 * (yz + wx)
        out[k, 2, 2] = 1 - 2 * (xx + yy)
    return out


def accumulate_frames(frame0: np.ndarray, q_steps: np.ndarray, method: str = "loop") -> np.ndarray:
    """Frames F_0 … F_n from F_0 (3, 3) and n body-step quaternions (n, 4): (n + 1, 3, 3).

    F_{k+1} = F_k R(q_k), accumulated as unit quaternions (renormalised every step), so every
    frame is an exact rotation of F_0 (orthonormal to rounding). ``method``: ``loop`` (lazily compiled
    sequential product, the fastest) or ``scan`` (log-depth Hillis–Steele scan in numpy).
    """
    f0 = np.asarray(frame0, dtype=np.float64)
    q0 = matrix_to_quat(f0)
    q_steps = np.ascontiguousarray(q_steps, dtype=np.float64)
    if method == "loop":
        return _cumulative_frames(q0, q_steps)
    if method != "scan":
        raise ValueError(f"method must be 'loop' or 'scan', got {method!r}")
    n = q_steps.shape[0]
    qs = np.empty((n + 1, 4))
    qs[0] = q0
    qs[1:] = q_steps
    return quat_to_matrix(quat_scan(qs))


@lazy_jit(min_size=10_000, cache=True)
def _orthonormality_error(f: np.ndarray) -> np.ndarray:
    n = f.shape[0]
    out = np.empty(n)
    for k in range(n):
        worst = 0.0
        for i in range(3):
            for j in range(i, 3):
                g = f[k, 0, i] * f[k, 0, j] + f[k, 1, i] * f[k, 1, j] + f[k, 2, i] * f[k, 2, j]
                if i == j:
                    g -= 1.0
                if np.isnan(g) or np.isnan(worst):
                    worst = np.nan
                elif abs(g) > worst:
                    worst = abs(g)
        out[k] = worst
    return out


def orthonormality_error(frames: np.ndarray) -> np.ndarray:
    """max |FᵀF − I| per frame: (n, 3, 3) -> (n,) (lazily compiled; FᵀF is symmetric)."""
    return _orthonormality_error(np.ascontiguousarray(frames, dtype=np.float64))
