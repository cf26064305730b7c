"""Public entry point: a trajectory instance from a signature (Wu & Li 2010, Sections 3.1 and 4).

    >>> rep = reproduce(sig)                                  # own pose: gives back the original
    >>> rep = reproduce(sig, Variant(start=(10, 20, 30), frame=np.eye(3), scale=1.7))

Order of operations: the speed profile is resolved on the whole signature (channel, recovery or
Eq. 8; resting samples get speed 0), the channels are conditioned on the whole signature (NaN τ
filled, inconsistent κ_s/τ_s dropped: :mod:`reproduce.channels`); then the partial piece is cut
(``skip_first``/``skip_last``), scaled by δ, reversed if asked, integrated from the pose with the
speed gain Δ(t) in the position update only, and finally re-interpolated with ``resample_step``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from trajsig.reproduce.channels import condition_signature
from trajsig.reproduce.frames import orthonormality_error
from trajsig.reproduce.integrators import Integrator, integrate_darboux, integrate_euler, integrate_magnus4
from trajsig.reproduce.speed import resolve_speed, step_lengths
from trajsig.reproduce.variant import Variant
from trajsig.reproduce.variants import (
    gain_at,
    resample,
    reverse_signature,
    reversed_pose,
    scale_signature,
    skip_signature,
    validate_frame,
    validate_start,
)
from trajsig.signature.errors import InputError
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory


@dataclass(frozen=True, eq=False)
class Reproduction:
    """A reproduction with its integration by-products.

    Attributes:
        trajectory: the output (after resampling), columns ``s`` (arc length from the start, L),
            ``frame_orth_err`` (max |FᵀF − I| of the frame at each sample) and ``sig_index``
            (the index of the input signature's sample each row reproduces; fractional between
            samples after resampling).
        frames: (M, 3, 3) Frenet frames [T N B] at the integrated samples (before resampling).
        s: (M,) cumulative step length in L.
        speed: (M,) speed ds/dt in L/s that drove the frame (scale applied, gain not).
        speed_source: ``channel``, ``recovered`` or ``paper``.
        integrator: integrator name.
        signature: the signature actually integrated (after skip, scale and reversal).
    """

    trajectory: Trajectory
    frames: np.ndarray
    s: np.ndarray
    speed: np.ndarray
    speed_source: str
    integrator: str
    signature: Signature


def _fill_channels(sig: Signature) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """κ, κ_s, τ, τ_s with NaNs handled for integration.

    NaN κ is interpolated from its finite neighbours (error if none); NaN τ left after
    :func:`reproduce.channels.condition_signature` (none) is 0; NaN κ_s, τ_s are left for the
    caller (see :func:`_fill_derivatives`).
    """
    k = np.asarray(sig.kappa, dtype=np.float64)
    ok = np.isfinite(k)
    if not ok.all():
        if not ok.any():
            raise InputError("the signature has no finite curvature values")
        idx = np.arange(len(sig))
        k = np.interp(idx, idx[ok], k[ok])
    tau = np.asarray(sig.tau, dtype=np.float64)
    if not np.isfinite(tau).all():
        tau = np.nan_to_num(tau, nan=0.0, posinf=0.0, neginf=0.0)
    return k, np.asarray(sig.kappa_s, dtype=np.float64), tau, np.asarray(sig.tau_s, dtype=np.float64)


def _fill_derivatives(c: np.ndarray, cs: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Derivative channel with NaNs replaced by differences of ``c`` against arc length s."""
    bad = ~np.isfinite(cs)
    if not bad.any():
        return cs
    out = cs.copy()
    if c.shape[0] >= 2 and np.all(np.diff(s) > 0):
        out[bad] = np.gradient(c, s)[bad]
    else:
        out[bad] = 0.0
    return out


FLAT_TURN = 1e-8
"""Turning per step (rad) below which κ counts as zero and τ as undefined (0/0 estimates)."""


def _mask_flat_torsion(kappa: np.ndarray, tau: np.ndarray, tau_s: np.ndarray,
                       steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """τ → 0 and τ_s → NaN where the turning per step |κ|·h is below :data:`FLAT_TURN`.

    There the osculating plane, and so τ, is undefined: estimators return 0/0 spikes (for
    example |τ| ~ 1e5 at an inflection at the end of a clean curve) that would spin the frame.
    Returns (τ, τ_s, undefined mask).
    """
    if steps.size == 0:
        return tau, tau_s, np.zeros(kappa.shape, dtype=bool)
    hloc = np.concatenate([[steps[0]], 0.5 * (steps[:-1] + steps[1:]), [steps[-1]]])
    flat = np.abs(kappa) * hloc < FLAT_TURN
    if flat.any():
        tau = np.where(flat, 0.0, tau)
        tau_s = np.where(flat, np.nan, tau_s)
    return tau, tau_s, flat


Channels = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
Integrated = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Positions (M, 3), frames (M, 3, 3) and cumulative step length s (M,)."""


def _euler(sig: Signature, ch: Channels, speed: np.ndarray, gain_t: np.ndarray, start: np.ndarray,
           frame: np.ndarray) -> Integrated:
    """Eqs. 7, 9, 12: frame steps v(t₁)Δt, position steps Δ(t₂)v(t₂)Δt."""
    kappa, _, tau, tau_s = ch
    dt = np.diff(np.asarray(sig.t, dtype=np.float64))
    frame_steps = speed[:-1] * dt
    tau, tau_s, _ = _mask_flat_torsion(kappa, tau, tau_s, frame_steps)
    xyz, frames = integrate_euler(kappa, tau, frame_steps, gain_t[1:] * speed[1:] * dt, start, frame)
    return xyz, frames, np.concatenate([[0.0], np.cumsum(frame_steps)])


def _steps_and_gains(sig: Signature, speed: np.ndarray, gain_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Order-4 step lengths h (M − 1,) and the per-step gains g = ∫Δv dt / ∫v dt."""
    t = np.asarray(sig.t, dtype=np.float64)
    h = step_lengths(t, speed, order=4)
    if np.any(h < 0):
        raise InputError("the speed profile gives negative step lengths")
    if np.all(gain_t == gain_t[0]):
        return h, np.full(h.shape, gain_t[0])
    hg = step_lengths(t, gain_t * speed, order=4)
    with np.errstate(divide="ignore", invalid="ignore"):
        return h, np.where(h > 0, hg / h, 0.5 * (gain_t[:-1] + gain_t[1:]))


def _darboux(sig: Signature, ch: Channels, speed: np.ndarray, gain_t: np.ndarray, start: np.ndarray,
             frame: np.ndarray) -> Integrated:
    """Piecewise helices; NaN derivative samples fall back to linear channels inside."""
    kappa, kappa_s, tau, tau_s = ch
    h, g = _steps_and_gains(sig, speed, gain_t)
    tau, tau_s, _ = _mask_flat_torsion(kappa, tau, tau_s, h)
    xyz, frames = integrate_darboux(kappa, tau, h, start, frame, g, kappa_s=kappa_s,
                                    tau_s=np.where(np.isfinite(np.asarray(sig.tau)), tau_s, np.nan))
    return xyz, frames, np.concatenate([[0.0], np.cumsum(h)])


def _magnus4(sig: Signature, ch: Channels, speed: np.ndarray, gain_t: np.ndarray, start: np.ndarray,
             frame: np.ndarray) -> Integrated:
    """Fourth-order Magnus; NaN derivative samples from differences of κ, τ over s."""
    kappa, kappa_s, tau, tau_s = ch
    h, g = _steps_and_gains(sig, speed, gain_t)
    s = np.concatenate([[0.0], np.cumsum(h)])
    tau, tau_s, _ = _mask_flat_torsion(kappa, tau, tau_s, h)
    xyz, frames = integrate_magnus4(kappa, _fill_derivatives(kappa, kappa_s, s), tau,
                                    _fill_derivatives(tau, tau_s, s), h, start, frame, g)
    return xyz, frames, s


INTEGRATE = {Integrator.EULER: _euler, Integrator.DARBOUX: _darboux, Integrator.MAGNUS4: _magnus4}
"""Registry: integrator → its step of :func:`reproduce_full`."""


def _integrate(sig: Signature, speed: np.ndarray, gain_t: np.ndarray, integrator: Integrator,
               start: np.ndarray, frame: np.ndarray) -> Integrated:
    return INTEGRATE[integrator](sig, _fill_channels(sig), speed, gain_t, start, frame)


def _own_pose(piece: Signature) -> tuple[np.ndarray, np.ndarray]:
    start = np.zeros(3) if piece.start is None else np.asarray(piece.start, dtype=np.float64)
    frame = np.eye(3) if piece.frame is None else validate_frame(piece.frame)
    return start, frame


def _reverse_start(piece: Signature, speed: np.ndarray, integrator: Integrator
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Default pose of the reversed traversal: the far end of the forward reproduction."""
    own_start, own_frame = _own_pose(piece)
    xyz_f, frames_f, _ = _integrate(piece, speed, np.ones(len(piece)), integrator, own_start, own_frame)
    end_p, end_f = reversed_pose(xyz_f[-1], frames_f[-1])
    if integrator is Integrator.EULER:  # Eq. 9 frames are not exactly orthonormal
        end_f = validate_frame(end_f, tol=np.inf)
    return end_p, end_f


def _resampled(traj: Trajectory, piece: Signature, xyz: np.ndarray, frames: np.ndarray,
               v: Variant) -> Trajectory:
    """The arc-length-preserving speed control of the reproduction (Section 4.4)."""
    kappa = _fill_channels(piece)[0]
    chord = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    kb = 0.5 * np.abs(kappa[:-1] + kappa[1:])
    arc = chord * (1.0 + (kb * chord) ** 2 / 24.0)  # arc length of a circular step from its chord
    return resample(traj, float(v.resample_step), v.resample_method, frames[:, :, 0], arc,
                    kappa[:, None] * frames[:, :, 1])


class _Integrated(NamedTuple):
    """What :func:`_integrate_variant` gives: the piece integrated, its positions (M, 3), frames
    (M, 3, 3), arc length s (M,) and speed (M,), and where the speed came from."""

    piece: Signature
    xyz: np.ndarray
    frames: np.ndarray
    s: np.ndarray
    speed: np.ndarray
    speed_source: str


def _integrate_variant(sig: Signature, v: Variant) -> _Integrated:
    """Speed, channel conditioning, skip/scale/reversal and pose of ``v``, then the integration."""
    if len(sig) < 2:
        raise InputError(f"a signature needs at least 2 samples to reproduce, got {len(sig)}")
    first, last = v.skip_first, v.skip_last
    skip_signature(sig, first, last)  # validate K before the speed work
    speed_all, source = resolve_speed(sig, v.speed_from, v.length)
    # τ filled, κ_s/τ_s gated on the whole signature, before skip/scale/reverse (channels.py)
    sig = condition_signature(sig, speed_all)
    piece = scale_signature(skip_signature(sig, first, last), v.scale)
    speed = speed_all[first: len(sig) - last] * v.scale
    start_v = validate_start(v.start_array)
    frame_m = validate_frame(v.frame_array)
    if v.reverse:
        if start_v is None or frame_m is None:
            end_p, end_f = _reverse_start(piece, speed, v.integrator)
            start_v = end_p if start_v is None else start_v
            frame_m = end_f if frame_m is None else frame_m
        piece = reverse_signature(piece)
        speed = speed[::-1].copy()
    own_start, own_frame = _own_pose(piece)
    start_v = own_start if start_v is None else start_v
    frame_m = own_frame if frame_m is None else frame_m
    gain_t = gain_at(piece.t, v.speed_gain, v.profile_arrays)
    xyz, frames, s = _integrate(piece, speed, gain_t, v.integrator, start_v, frame_m)
    return _Integrated(piece, xyz, frames, s, speed, source)


def reproduce_positions(sig: Signature, variant: Variant | None = None) -> np.ndarray:
    """The (M, 3) positions of :func:`reproduce` before any resampling, without building the
    output trajectory or its frame check (for the pose fit, :mod:`reproduce.pose`)."""
    return _integrate_variant(sig, variant or Variant()).xyz


def reproduce_full(sig: Signature, variant: Variant | None = None) -> Reproduction:
    """Like :func:`reproduce`, returning the frames, arc lengths and speed used as well."""
    v = variant or Variant()
    piece, xyz, frames, s, speed, source = _integrate_variant(sig, v)
    sig_index = v.expected_order(len(sig)).astype(np.float64)
    traj = Trajectory(piece.t, xyz, {"s": s, "frame_orth_err": orthonormality_error(frames),
                                     "sig_index": sig_index})
    if v.resample_step is not None:
        traj = _resampled(traj, piece, xyz, frames, v)
    return Reproduction(traj, frames, s, speed, source, str(v.integrator), piece)


def reproduce(sig: Signature, variant: Variant | None = None) -> Trajectory:
    """Reproduce a trajectory from a signature (Wu & Li 2010, Section 3.1, with Section 4 variants).

    Parameters
    ----------
    sig : Signature
        M samples; its ``t`` values (s) become the output times (resampling aside).
    variant : Variant, optional
        The Section-4 settings (:class:`reproduce.variant.Variant`); default ``Variant()``, the
        faithful reproduction from the signature's own pose.

    Returns
    -------
    Trajectory
        Positions in the signature's length unit L, with columns ``s`` (arc length, L),
        ``frame_orth_err`` and ``sig_index`` (see :class:`Reproduction`).

    Raises
    ------
    InputError
        Fewer than 2 samples, a skip that leaves fewer than 2, no usable speed, a gain profile
        that does not cover the signature's times.
    """
    return reproduce_full(sig, variant).trajectory
