"""Pieces both estimators' describe paths share (:mod:`.describe`, :mod:`.describe_joint`):
the sample floor, the κ noise-floor factor of the start frame, the Frenet frame at the first
sample, and the standard errors as Signature fields."""

from __future__ import annotations

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.signature_type import SE_CHANNELS

MIN_SAMPLES = 7
KAPPA_FLOOR_FACTOR = 3.0
"""τ is undefined where κ < this × the curvature noise level."""


def _first_frame(frames: np.ndarray, defined: np.ndarray, sign: np.ndarray | None = None,
                 moving: np.ndarray | None = None) -> np.ndarray:
    """[T N B] at sample 0 (module docstring for the κ ≈ 0 rule); ``sign`` (N,) of a signed κ
    flips N and B of each sample's frame. ``moving`` (N,) marks samples that are not at rest: a
    trajectory that starts at a stop takes its tangent from the first moving sample (at rest the
    tangent is undefined, or only noise)."""
    s = np.ones(frames.shape[0]) if sign is None else sign
    ok_t = np.all(np.isfinite(frames[:, :, 0]), axis=1)
    if moving is not None:
        ok_t &= moving
    first = np.flatnonzero(ok_t)
    if first.size == 0:
        raise InputError("the trajectory never moves: its tangent direction is undefined everywhere")
    k0 = int(first[0])
    T = frames[k0][:, 0]
    # a sample's normal can be undefined where its κ is not: an edge κ comes from its own fit
    # (_curvature_edge), and quantised data can make r′ × r″ exactly 0 in the main fit
    defined = defined & np.all(np.isfinite(frames[:, :, 1]), axis=1)
    if defined[k0]:
        f = frames[k0] * np.array([1.0, s[k0], s[k0]])
    else:
        idx = np.flatnonzero(defined[k0:]) + k0
        axis = np.eye(3)[int(np.argmin(np.abs(T)))]  # the coordinate axis farthest from T
        nv = frames[idx[0]][:, 1] * s[idx[0]] if idx.size else axis
        nv = nv - np.dot(nv, T) * T
        if np.linalg.norm(nv) < 1e-6:  # that normal lies along this tangent
            nv = axis - np.dot(axis, T) * T
        nv /= np.linalg.norm(nv)
        f = np.column_stack([T, nv, np.cross(T, nv)])
    # re-orthonormalise against rounding (polar factor)
    u, _, vt = np.linalg.svd(f)
    return u @ vt


def _masked_se(se: np.ndarray, *channels: np.ndarray) -> dict[str, np.ndarray]:
    """The (N, 5) standard errors as Signature fields, NaN where their channel is NaN."""
    return {name: np.where(np.isfinite(ch), se[:, k], np.nan)
            for k, (name, ch) in enumerate(zip(SE_CHANNELS, channels, strict=True))}
