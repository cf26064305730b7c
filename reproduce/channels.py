"""Conditioning of measured signature channels before integration.

Signatures estimated from real (or resting) hands carry channels that are undefined or
meaningless in places; the integrators need finite, consistent values:

* :func:`fill_torsion` — NaN τ (undefined where κ is within noise of 0, or masked by the
  estimator): 0 before the first defined sample (the describe convention takes the initial
  normal from the first sample where the frame is defined), linear in arc length between defined
  samples, the last defined value after the last one;
* :func:`gate_derivative` — κ_s, τ_s samples that disagree grossly with the change of κ, τ
  themselves (h·|c_s| far beyond the local range of c; κ_s = κ̇/v blows up where the speed
  v → 0) become NaN, so the integrators fall back to their derivative-free rule there (darboux:
  linear κ, τ within the step; magnus4: slopes from differences of κ, τ). τ_s, a fourth-derivative
  estimate, must also agree with the 5-point difference of τ (:data:`TAU_FD_TOL`).

Resting samples get speed 0 in :func:`reproduce.speed.clip_rest_speed`.

Units: arc length s in L, κ, τ in 1/L, κ_s, τ_s in 1/L².
"""

from __future__ import annotations

import numpy as np
from trajsig.reproduce.speed import fd_derivative
from trajsig.signature.lazy_jit import lazy_jit
from trajsig.signature.signature_type import Signature

DERIVATIVE_TOL = 3.0
"""A derivative sample c_s is dropped where its step h·|c_s| exceeds this × the range of c over
the 5 samples around it. A consistent derivative changes c by about h·|c_s| per step, within that
range (up to ~2× at the foot of a peak narrower than the sample spacing); κ_s = κ̇/v where the
speed v → 0 gives ratios of 10²–10⁸ (measured on minimum-jerk hand paths)."""


def fill_torsion(tau: np.ndarray, s: np.ndarray) -> np.ndarray:
    """τ (M,) with NaN filled for integration (module docstring rule); all NaN → 0."""
    tau = np.asarray(tau, dtype=np.float64)
    ok = np.isfinite(tau)
    if ok.all():
        return tau
    if not ok.any():
        return np.zeros_like(tau)
    idx = np.flatnonzero(ok)
    s = np.asarray(s, dtype=np.float64)
    out = tau.copy()
    inner = ~ok
    inner[: idx[0]] = False
    inner[idx[-1] + 1:] = False
    if inner.any():
        # arc length may stall at rest samples; np.interp needs non-decreasing abscissae only
        out[inner] = np.interp(s[inner], s[ok], tau[ok])
    out[: idx[0]] = 0.0
    out[idx[-1] + 1:] = tau[idx[-1]]
    return out


TAU_FD_TOL: float | None = 0.25
"""τ_s samples are also dropped where h·|τ_s − D| exceeds this × the local range of τ, D the
5-point difference of τ over arc length (None: no such check). Polyfit τ_s near κ peaks was off
by 3–5× on clean minimum-jerk hand paths; exact τ_s of the analytic test curves passes."""


def gate_derivative(c: np.ndarray, cs: np.ndarray, s: np.ndarray,
                    tol: float | None = None, fd_tol: float | None = None) -> np.ndarray:
    """Derivative channel cs (M,) with implausible samples set to NaN: where h·|c_s| exceeds
    ``tol`` (default :data:`DERIVATIVE_TOL`) × the range of c (M,) over the 5 samples around it
    (+ 1e-9 |c|), h being the local step of the arc length s (M,); with ``fd_tol`` also where
    h·|c_s − D| > fd_tol × that range, D the 5-point difference of c over s. Samples with NaN c
    are not checked."""
    tol = DERIVATIVE_TOL if tol is None else float(tol)
    c = np.asarray(c, dtype=np.float64)
    cs = np.asarray(cs, dtype=np.float64).copy()
    s = np.asarray(s, dtype=np.float64)
    finite = np.isfinite(c)
    if finite.all():  # the usual case: no gathering
        if c.size >= 3:
            cs[_implausible(c, cs, s, tol, -1.0 if fd_tol is None else float(fd_tol))] = np.nan
        return cs
    idx = np.flatnonzero(finite)
    if idx.size < 3:
        return cs
    bad = _implausible(c[idx], cs[idx], s[idx], tol, -1.0 if fd_tol is None else float(fd_tol))
    cs[idx[bad]] = np.nan
    return cs


@lazy_jit(min_size=10_000, cache=True)
def _implausible(c: np.ndarray, cs: np.ndarray, s: np.ndarray, tol: float,
                 fd_tol: float) -> np.ndarray:
    """(n,) bool, the gate of :func:`gate_derivative` on finite c (n ≥ 3); ``fd_tol`` < 0: none.

    Range of c over the 5 samples around each (fewer at the ends, 3 when n < 5), local step
    h = |gradient of s| (central, one-sided at the ends, as ``np.gradient``).
    """
    n = c.shape[0]
    half = min(2, (n - 1) // 2)
    use_fd = fd_tol >= 0.0 and n >= 5
    if use_fd:
        for i in range(n - 1):
            if not s[i + 1] > s[i]:
                use_fd = False
                break
    d = fd_derivative(s, c, 5) if use_fd else np.empty(0)
    bad = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if not np.isfinite(cs[i]):
            continue
        lo, hi = c[max(i - half, 0)], c[max(i - half, 0)]
        for j in range(max(i - half, 0), min(i + half, n - 1) + 1):
            lo = min(lo, c[j])
            hi = max(hi, c[j])
        rng = hi - lo
        if i == 0:
            hl = abs(s[1] - s[0])
        elif i == n - 1:
            hl = abs(s[n - 1] - s[n - 2])
        else:
            hl = abs(0.5 * (s[i + 1] - s[i - 1]))
        floor = 1e-9 * abs(c[i])
        if hl * abs(cs[i]) > tol * rng + floor or (use_fd and hl * abs(cs[i] - d[i]) > fd_tol * rng + floor):
            bad[i] = True
    return bad


def condition_signature(sig: Signature, speed: np.ndarray) -> Signature:
    """The signature with τ filled (:func:`fill_torsion`) and κ_s, τ_s gated
    (:func:`gate_derivative`) over the arc length of ``speed`` (M,) L/s; τ_s is NaN where τ was.

    Applied to the whole signature before any skip, scale or reversal, so those variants see the
    same channels as the full forward reproduction (skip-first K stays the matching piece, reverse
    of reverse the original).
    """
    t = np.asarray(sig.t, dtype=np.float64)
    v = np.nan_to_num(np.asarray(speed, dtype=np.float64), nan=0.0)
    s = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (v[:-1] + v[1:]))])
    kappa = np.asarray(sig.kappa, dtype=np.float64)
    tau = np.asarray(sig.tau, dtype=np.float64)
    tau_def = np.isfinite(tau)
    tau_s = np.where(tau_def, np.asarray(sig.tau_s, dtype=np.float64), np.nan)
    return sig.replace(
        tau=fill_torsion(np.where(np.isinf(tau), np.nan, tau), s),
        kappa_s=gate_derivative(kappa, np.asarray(sig.kappa_s, dtype=np.float64), s),
        tau_s=gate_derivative(np.where(tau_def, tau, np.nan), tau_s, s, fd_tol=TAU_FD_TOL),
    )
