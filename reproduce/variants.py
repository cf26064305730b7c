"""Section-4 reproduction variants (Wu & Li 2010, Figs. 14–24) as transforms of the signature or
of the reproduction, whichever is faithful to the paper:

* pose (Section 4.1): start point and initial frame [T N B], validated and orthonormalised;
* scale δ (Section 4.2): κ, τ → κ/δ, τ/δ; κ_s, τ_s → κ_s/δ², τ_s/δ²; speed → δ·speed;
* partial length (Section 4.3): skip the first / last K signature samples;
* reversed direction (Section 4.3): reversed order, κ_s and τ_s change sign;
* speed control Δ(t) (Section 4.4, Eq. 13): per-step gains for the position update only;
* arc-length-preserving speed control (Section 4.4): linear re-interpolation of the
  reproduction with a step of S samples.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
from trajsig.reproduce.integrators import hermite_interp
from trajsig.signature.errors import InputError
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import read_csv_table

FRAME_TOL = 5e-3
"""Tolerance on ‖T‖, ‖N‖ − 1 and T·N of a user frame (the paper prints 3 decimals)."""


def validate_start(start: np.ndarray | list[float] | None) -> np.ndarray | None:
    """A start point as (3,) float64, or None."""
    if start is None:
        return None
    s = np.asarray(start, dtype=np.float64).reshape(-1)
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise InputError(f"start point must be 3 finite numbers X,Y,Z, got {np.asarray(start).tolist()}")
    return s


def frame_from_tn(t_vec: np.ndarray, n_vec: np.ndarray, tol: float = FRAME_TOL) -> np.ndarray:
    """The frame [T N B] (3, 3) from T and N (B = T × N), orthonormality validated.

    ‖T‖, ‖N‖ must be 1 and T·N 0 within ``tol`` (then the frame is re-orthonormalised exactly by
    Gram–Schmidt); T ∥ N is an error.
    """
    t_vec = np.asarray(t_vec, dtype=np.float64).reshape(-1)
    n_vec = np.asarray(n_vec, dtype=np.float64).reshape(-1)
    finite = bool(np.all(np.isfinite(t_vec)) and np.all(np.isfinite(n_vec)))
    if t_vec.shape != (3,) or n_vec.shape != (3,) or not finite:
        raise InputError("initial frame needs 6 finite numbers Tx,Ty,Tz,Nx,Ny,Nz")
    nt, nn = np.linalg.norm(t_vec), np.linalg.norm(n_vec)
    if nt == 0 or nn == 0 or np.linalg.norm(np.cross(t_vec, n_vec)) < 1e-6 * nt * nn:
        raise InputError("initial frame: T and N are parallel (or zero); B = T × N is undefined")
    if abs(nt - 1) > tol or abs(nn - 1) > tol:
        raise InputError(f"initial frame is not orthonormal: |T| = {nt:.6g}, |N| = {nn:.6g} (must be 1)")
    dot = float(t_vec @ n_vec)
    if abs(dot) > tol:
        raise InputError(f"initial frame is not orthonormal: T·N = {dot:.6g} (must be 0)")
    t_hat = t_vec / nt
    n_hat = n_vec - (n_vec @ t_hat) * t_hat
    n_hat /= np.linalg.norm(n_hat)
    return np.column_stack([t_hat, n_hat, np.cross(t_hat, n_hat)])


def validate_frame(frame: np.ndarray | list[float] | None, tol: float = FRAME_TOL) -> np.ndarray | None:
    """An initial frame as an exact rotation (3, 3) with columns [T N B], or None.

    Accepts a (3, 3) matrix of columns [T N B] (orthonormal and right-handed within ``tol``) or
    6 numbers T, N (B = T × N).
    """
    if frame is None:
        return None
    f = np.asarray(frame, dtype=np.float64)
    if f.size == 6:
        return frame_from_tn(f.reshape(-1)[:3], f.reshape(-1)[3:])
    if f.shape != (3, 3) or not np.all(np.isfinite(f)):
        raise InputError("initial frame must be a finite 3x3 matrix [T N B] or 6 numbers T, N")
    if np.linalg.norm(np.cross(f[:, 0], f[:, 1])) < 1e-6:
        raise InputError("initial frame: T and N are parallel (or zero)")
    err = float(np.abs(f.T @ f - np.eye(3)).max())
    if err > tol:
        raise InputError(f"initial frame is not orthonormal (max |FᵀF − I| = {err:.3g})")
    if np.linalg.det(f) < 0:
        raise InputError("initial frame is left-handed: B must equal T × N")
    u, _, vt = np.linalg.svd(f)
    return u @ vt


def check_scale(scale: float) -> float:
    """A scale factor δ > 0 (finite)."""
    s = float(scale)
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"scale must be a positive number, got {scale}")
    return s


def scale_signature(sig: Signature, delta: float) -> Signature:
    """The signature of the curve scaled by δ (Section 4.2; docs/reproduction.md §4).

    κ, τ → κ/δ, τ/δ; κ_s, τ_s → κ_s/δ², τ_s/δ²; speed → δ·speed; the start point is kept (the
    reproduction is scaled about its start).
    """
    d = check_scale(delta)
    if d == 1.0:
        return sig
    return sig.replace(
        kappa=sig.kappa / d, tau=sig.tau / d, kappa_s=sig.kappa_s / d**2, tau_s=sig.tau_s / d**2,
        speed=None if sig.speed is None else sig.speed * d,
    )


def skip_signature(sig: Signature, first: int = 0, last: int = 0) -> Signature:
    """Samples first … M − 1 − last (Section 4.3, Figs. 23–24); the pose is kept.

    By locality the reproduction of the piece equals the matching part of the full reproduction
    up to a rigid motion (it starts at the given or stored start pose).
    """
    m = len(sig)
    for name, k in (("skip-first", first), ("skip-last", last)):
        if int(k) != k or k < 0:
            raise InputError(f"{name} must be a non-negative integer, got {k}")
        if k >= m:
            raise InputError(f"{name} {k} must be smaller than the signature length {m}")
    first, last = int(first), int(last)
    if m - first - last < 2:
        raise InputError(
            f"skipping {first} first and {last} last samples leaves fewer than 2 of the signature's {m}"
        )
    if first == 0 and last == 0:
        return sig
    piece = sig.slice(first, m - last)
    return piece.replace(start=sig.start, frame=sig.frame)


def reverse_signature(sig: Signature) -> Signature:
    """The signature of the reversed traversal (Section 4.3).

    Order reversed; κ, τ unchanged; κ_s, τ_s change sign; speed reversed; times mirrored,
    t'_k = t_0 + t_{M−1} − t_{M−1−k} (the same span and reversed intervals). The pose is dropped
    (it belongs to the other end).
    """
    t = np.asarray(sig.t)
    rev = slice(None, None, -1)
    return sig.replace(
        t=(t[0] + t[-1] - t)[rev], kappa=sig.kappa[rev], tau=sig.tau[rev],
        kappa_s=-sig.kappa_s[rev], tau_s=-sig.tau_s[rev],
        speed=None if sig.speed is None else sig.speed[rev], start=None, frame=None,
        flags={k: v[rev] for k, v in sig.flags.items()},
    )


def reversed_pose(position: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The start pose of the reversed traversal at a point with frame [T N B]: [−T, N, −B]."""
    f = np.asarray(frame, dtype=np.float64)
    return np.asarray(position, dtype=np.float64).copy(), np.column_stack([-f[:, 0], f[:, 1], -f[:, 2]])


def check_gain(gain: float) -> float:
    """A constant speed gain Δ > 0 (finite)."""
    g = float(gain)
    if not (np.isfinite(g) and g > 0):
        raise InputError(f"speed gain must be a positive number, got {gain}")
    return g


def check_profile(profile: tuple[np.ndarray, np.ndarray], t: np.ndarray,
                  name: str = "speed profile") -> tuple[np.ndarray, np.ndarray]:
    """Validate a gain profile (t_p, gain_p) against the signature times ``t`` (must cover them)."""
    tp = np.asarray(profile[0], dtype=np.float64).reshape(-1)
    gp = np.asarray(profile[1], dtype=np.float64).reshape(-1)
    if tp.shape != gp.shape or tp.size < 1:
        raise InputError(f"{name}: needs matching t and gain columns with at least one row")
    if not (np.all(np.isfinite(tp)) and np.all(np.isfinite(gp))):
        raise InputError(f"{name}: t and gain must be finite numbers")
    if tp.size > 1 and np.any(np.diff(tp) <= 0):
        raise InputError(f"{name}: t must be strictly increasing")
    if np.any(gp <= 0):
        raise InputError(f"{name}: gains must be positive")
    eps = 1e-9 * max(1.0, float(np.abs(t).max()))
    if tp[0] > t[0] + eps or tp[-1] < t[-1] - eps:
        raise InputError(
            f"{name}: covers t = {tp[0]:g}..{tp[-1]:g} s but the signature spans "
            f"{t[0]:g}..{t[-1]:g} s"
        )
    return tp, gp


def gain_at(t: np.ndarray, gain: float | None = None,
            profile: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Speed-control function Δ(t) at times ``t`` (M,): constant, or linear in the profile."""
    t = np.asarray(t, dtype=np.float64)
    if gain is not None and profile is not None:
        raise InputError("give a constant speed gain or a speed profile, not both")
    if profile is not None:
        tp, gp = check_profile(profile, t)
        return np.interp(t, tp, gp) if tp.size > 1 else np.full(t.shape, gp[0])
    return np.full(t.shape, 1.0 if gain is None else check_gain(gain))


def load_gain_profile(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Read a gain-profile CSV with columns ``t,gain`` (t in s)."""
    table = read_csv_table(path, ("t", "gain"))
    tp, gp = table["t"], table["gain"]
    if tp.size == 0:
        raise InputError(f"{path}: no rows")
    try:
        order_ok = tp.size < 2 or bool(np.all(np.diff(tp) > 0))
        if not (np.all(np.isfinite(tp)) and np.all(np.isfinite(gp))):
            raise InputError("t and gain must be finite numbers")
        if not order_ok:
            raise InputError("t must be strictly increasing")
        if np.any(gp <= 0):
            raise InputError("gains must be positive")
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    return tp, gp


def check_resample_step(step: float) -> float:
    """A resampling step S > 0 in samples (finite)."""
    s = float(step)
    if not (np.isfinite(s) and s > 0):
        raise InputError(f"resample step must be a positive number of samples, got {step}")
    return s


class ResampleMethod(StrEnum):
    """Interpolation of the arc-length-preserving speed control (:func:`resample`)."""

    LINEAR = "linear"
    HERMITE = "hermite"


def resample(traj: Trajectory, step: float, method: str = "linear", tangents: np.ndarray | None = None,
             step_lengths: np.ndarray | None = None, curvatures: np.ndarray | None = None) -> Trajectory:
    """Arc-length-preserving speed control (Section 4.4, Figs. 21–22).

    Re-interpolation of the reproduction at fractional sample indices u_j = j·S ≤ M − 1
    (S = 0.5 gives 2M − 1 samples; S = 2 about M/2). Played at the original timing, speed scales
    by S: sample j gets time t_0 + (t(u_j) − t_0)/S, with t(u) the original times interpolated
    at u. Extra columns are interpolated linearly.

    ``method``: ``linear`` — the paper's linear interpolation (points on the reproduced
    polyline, so its length is unchanged up to the chords cut by S > 1, but the new points sit on
    chords, which puts kinks into the curve); ``hermite`` — quintic Hermite interpolation along
    the reproduced curve from the unit tangents T (M, 3), the curvature vectors κN (M, 3) and the
    arc length h of each step (M − 1,): value, first (hT) and second (h²κN) derivatives match at
    every sample, so the result is C² and stays on the smooth curve (error O(h⁶)); the fraction
    of each step follows a cubic spline of the cumulative arc length over the sample index, so
    the speed profile stays smooth too.
    """
    s = check_resample_step(step)
    try:
        method = ResampleMethod(method)
    except ValueError:
        raise InputError(f"resample method must be one of {', '.join(ResampleMethod)}, "
                         f"got {method!r}") from None
    m = len(traj)
    if m < 2:
        raise InputError("resampling needs at least 2 samples")
    n = int(np.floor((m - 1) / s + 1e-9)) + 1
    u = np.minimum(np.arange(n) * s, m - 1)
    idx = np.arange(m)
    t_u = np.interp(u, idx, traj.t)
    t_new = traj.t[0] + (t_u - traj.t[0]) / s
    if method == "linear":
        xyz = np.column_stack([np.interp(u, idx, traj.xyz[:, j]) for j in range(3)])
    else:
        if tangents is None or step_lengths is None or curvatures is None:
            raise InputError("hermite resampling needs the tangents, curvatures and step lengths")
        tg = np.asarray(tangents, dtype=np.float64)
        kn = np.asarray(curvatures, dtype=np.float64)
        ln = np.asarray(step_lengths, dtype=np.float64)
        k = np.minimum(np.floor(u).astype(np.int64), m - 2)
        # Position along each step from a smooth (cubic) arc length s(u) over the sample index,
        # so the sample spacing varies smoothly instead of in per-step stairs.
        s_cum = np.concatenate([[0.0], np.cumsum(ln)])
        from scipy.interpolate import CubicSpline  # here: ~0.3 s to import (start-up)

        s_u = CubicSpline(idx, s_cum)(u) if m >= 4 else np.interp(u, idx, s_cum)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(ln[k] > 0, (s_u - s_cum[k]) / ln[k], u - k)
        c = np.clip(frac, 0.0, 1.0)[:, None]
        xyz = hermite_interp(c, traj.xyz[k], traj.xyz[k + 1], tg[k], tg[k + 1], ln[k][:, None],
                             kn[k], kn[k + 1])
    cols = {k_: np.interp(u, idx, v) for k_, v in traj.columns.items()}
    return Trajectory(t_new, xyz, cols)
