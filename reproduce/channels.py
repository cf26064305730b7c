"""Conditioning of measured signature channels before integration.

Signatures estimated from real (or resting) hands carry channels that are undefined or
meaningless in places; the integrators need finite, consistent values:

* :func:`fill_torsion` — NaN τ (undefined where κ is within noise of 0, or masked by the
  estimator): 0 before the first defined sample (the describe convention takes the initial
  normal from the first sample where the frame is defined), linear in arc length between defined
  samples, the last defined value after the last one;
* :func:`gate_derivative` — κ_s, τ_s samples that disagree grossly with the change of κ, τ
  themselves (κ_s = κ̇/v blows up where the speed v → 0) become NaN, so the integrators fall back
  to their derivative-free rule there.

Resting samples get speed 0 in :func:`reproduce.speed.clip_rest_speed`.

Units: arc length s in L, κ, τ in 1/L, κ_s, τ_s in 1/L².
"""

from __future__ import annotations

import numpy as np

from reproduce.speed import time_derivative
from signature.signature_type import Signature

DERIVATIVE_TOL = 0.5
"""A derivative sample c_s is dropped where h·|c_s − D| exceeds this × (the range of c over the
5-sample stencil + |c|·1e-6), D being the 5-point difference of c over arc length and h the
local step: there the Hermite slope term would move the mid-step value by more than about
1/16 of the channel's local variation, far beyond a consistent derivative's O(h⁵) disagreement."""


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


def gate_derivative(c: np.ndarray, cs: np.ndarray, s: np.ndarray,
                    tol: float = DERIVATIVE_TOL) -> np.ndarray:
    """Derivative channel cs (M,) with samples inconsistent with c (M,) over arc length s (M,) set
    to NaN (see :data:`DERIVATIVE_TOL`). Needs 5 samples with finite c and increasing s around
    each checked sample; others are left as they are."""
    c = np.asarray(c, dtype=np.float64)
    cs = np.asarray(cs, dtype=np.float64).copy()
    s = np.asarray(s, dtype=np.float64)
    m = c.shape[0]
    if m < 5:
        return cs
    ok = np.isfinite(c) & np.concatenate([[True], np.diff(s) > 0])
    idx = np.flatnonzero(ok)
    if idx.size < 5:
        return cs
    d = time_derivative(s[idx], c[idx], width=5)
    cw = c[idx]
    # local range of c and local step over the 5-sample stencil
    pad = np.pad(cw, 2, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, 5)
    rng = win.max(axis=1) - win.min(axis=1)
    sw = s[idx]
    hl = np.gradient(sw) if sw.size > 1 else np.zeros(1)
    dev = hl * np.abs(cs[idx] - d)
    bad = np.isfinite(cs[idx]) & (dev > tol * (rng + 1e-6 * np.abs(cw)))
    cs[idx[bad]] = np.nan
    return cs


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
        tau_s=gate_derivative(np.where(tau_def, tau, np.nan), tau_s, s),
    )
