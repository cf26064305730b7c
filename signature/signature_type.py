"""The signature type: S = [κ, κ_s, τ, τ_s] per sample (Wu & Li 2010, Eq. 1), plus speed.

Units: κ, τ in 1/L; κ_s, τ_s in 1/L²; ``speed`` = ds/dt in L/s, where L is the trajectory's
length unit (metres by default). NaN marks a value that is undefined at that sample (for
example torsion on a straight stretch, where κ ≈ 0) — never 0, which would mean "planar".
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from trajsig.signature.errors import InputError

CHANNELS = ("kappa", "kappa_s", "tau", "tau_s")
SE_CHANNELS = ("kappa_se", "kappa_s_se", "tau_se", "tau_s_se", "speed_se")
"""Optional per-sample standard errors of κ, κ_s, τ, τ_s and speed, in each channel's units."""


def _ro(a: Any, dtype: type = np.float64) -> np.ndarray:
    arr = np.array(a, dtype=dtype, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Signature:
    """A trajectory's generalized signature, sample by sample.

    Attributes:
        t: (M,) times in seconds of the described samples, strictly increasing.
        kappa, kappa_s, tau, tau_s: (M,) curvature, its arc-length derivative, torsion and its
            arc-length derivative.
        speed: (M,) ds/dt in L/s, or None when unknown (then reproduction must recover it).
        start: (3,) position of the first described sample, or None.
        frame: (3, 3) Frenet frame at the first described sample, columns [T N B], or None.
        estimator: name of the estimator that produced it (``polyfit``, ``joint``, ...).
        params: the estimator's parameters (JSON-serialisable scalars/strings).
        lost_start, lost_end: samples of the source trajectory the estimator could not
            describe at each end.
        flags: optional (M,) bool masks (``corner``, ``stop``, ``edge``, ``tau_undefined``...).
        extras: optional further arrays carried in the NPZ (for example the positions of the
            lost end samples in the local frames, for reproducing the full original length).
        units: length unit L.
        kappa_se, kappa_s_se, tau_se, tau_s_se, speed_se: optional (M,) standard errors of the
            channels in their own units (1/L, 1/L², 1/L, 1/L², L/s), from the estimator's noise
            model; NaN where the channel is NaN or nothing can be said; None when unknown.
    """

    t: np.ndarray
    kappa: np.ndarray
    kappa_s: np.ndarray
    tau: np.ndarray
    tau_s: np.ndarray
    speed: np.ndarray | None = None
    start: np.ndarray | None = None
    frame: np.ndarray | None = None
    estimator: str = "unknown"
    params: Mapping[str, Any] = field(default_factory=dict)
    lost_start: int = 0
    lost_end: int = 0
    flags: Mapping[str, np.ndarray] = field(default_factory=dict)
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)
    units: str = "m"
    kappa_se: np.ndarray | None = None
    kappa_s_se: np.ndarray | None = None
    tau_se: np.ndarray | None = None
    tau_s_se: np.ndarray | None = None
    speed_se: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = _ro(self.t).reshape(-1)
        m = t.shape[0]
        if not np.all(np.isfinite(t)):
            raise InputError("signature times must be finite")
        if m > 1 and np.any(np.diff(t) <= 0):
            raise InputError("signature times must be strictly increasing")
        object.__setattr__(self, "t", t)
        for name in (*CHANNELS, "speed", *SE_CHANNELS):
            v = getattr(self, name)
            if v is None:
                if name == "speed" or name in SE_CHANNELS:
                    continue
                raise InputError(f"signature channel {name!r} is missing")
            arr = _ro(v).reshape(-1)
            if arr.shape[0] != m:
                raise InputError(f"signature channel {name!r} has {arr.shape[0]} values for {m} times")
            if name in SE_CHANNELS and np.any(arr < 0):
                raise InputError(f"signature standard error {name!r} has negative values")
            object.__setattr__(self, name, arr)
        if self.start is not None:
            s = _ro(self.start).reshape(-1)
            if s.shape != (3,) or not np.all(np.isfinite(s)):
                raise InputError("signature start must be 3 finite numbers")
            object.__setattr__(self, "start", s)
        if self.frame is not None:
            f = _ro(self.frame)
            if f.shape != (3, 3) or not np.all(np.isfinite(f)):
                raise InputError("signature frame must be a finite 3x3 matrix [T N B]")
            if np.abs(f.T @ f - np.eye(3)).max() > 1e-6:
                raise InputError("signature frame is not orthonormal")
            object.__setattr__(self, "frame", f)
        if self.lost_start < 0 or self.lost_end < 0:
            raise InputError("lost sample counts must be non-negative")
        flags = {}
        for k, v in self.flags.items():
            arr = _ro(v, bool).reshape(-1)
            if arr.shape[0] != m:
                raise InputError(f"signature flag {k!r} has {arr.shape[0]} values for {m} times")
            flags[k] = arr
        object.__setattr__(self, "flags", MappingProxyType(flags))
        object.__setattr__(self, "extras", MappingProxyType({k: _ro(v, np.asarray(v).dtype.type)
                                                             for k, v in self.extras.items()}))
        params = dict(self.params)
        json.dumps(params)  # must be JSON-serialisable (raises TypeError otherwise)
        object.__setattr__(self, "params", MappingProxyType(params))
        object.__setattr__(self, "lost_start", int(self.lost_start))
        object.__setattr__(self, "lost_end", int(self.lost_end))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def values(self) -> np.ndarray:
        """(M, 4) array of the channels [κ, κ_s, τ, τ_s] (a new array)."""
        return np.column_stack([self.kappa, self.kappa_s, self.tau, self.tau_s])

    @property
    def has_se(self) -> bool:
        """True when the four channels' standard errors are all present."""
        return all(getattr(self, n) is not None for n in SE_CHANNELS[:4])

    @property
    def se_values(self) -> np.ndarray | None:
        """(M, 4) standard errors of [κ, κ_s, τ, τ_s] (a new array), or None if any is unknown."""
        if not self.has_se:
            return None
        return np.column_stack([getattr(self, n) for n in SE_CHANNELS[:4]])

    def replace(self, **changes: Any) -> Signature:
        """A copy with some fields replaced (dataclasses.replace that re-validates)."""
        kwargs = {f: getattr(self, f) for f in self.__dataclass_fields__}
        kwargs.update(changes)
        return Signature(**kwargs)

    def slice(self, start: int, stop: int) -> Signature:
        """Samples ``start:stop`` (per-sample arrays and flags sliced; pose dropped unless
        ``start == 0``)."""
        sl = slice(start, stop)
        keep_pose = (start or 0) == 0
        return self.replace(
            t=self.t[sl], kappa=self.kappa[sl], kappa_s=self.kappa_s[sl], tau=self.tau[sl],
            tau_s=self.tau_s[sl], speed=None if self.speed is None else self.speed[sl],
            start=self.start if keep_pose else None, frame=self.frame if keep_pose else None,
            flags={k: v[sl] for k, v in self.flags.items()},
            **{n: None if getattr(self, n) is None else getattr(self, n)[sl] for n in SE_CHANNELS},
        )
