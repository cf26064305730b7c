"""A reproduction variant: every Section-4 setting of Wu & Li (2010) as one frozen value.

    >>> reproduce(sig, Variant(scale=0.5))
    >>> reproduce(sig, Variant(start=(10, 20, 30), frame=np.eye(3), integrator="magnus4"))

The variant knows the signature it asks for (:meth:`Variant.expected_signature`), whether its
reproduction retraces the original in place and time (:attr:`Variant.preserves_pose`), whether it
scales the geometry (:attr:`Variant.scales_geometry`), a short name (:attr:`Variant.name`, used for
``rep_<name>.csv``), the report summary (:meth:`Variant.parameters`) and its JSON form
(:meth:`Variant.to_json` / :meth:`Variant.from_json`). The transforms themselves are in
:mod:`reproduce.variants`; :func:`reproduce.reproduce.reproduce` executes a variant.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
from trajsig.reproduce.integrators import Integrator
from trajsig.reproduce.speed import SpeedSource
from trajsig.reproduce.variants import (
    ResampleMethod,
    check_gain,
    check_resample_step,
    check_scale,
    reverse_signature,
    scale_signature,
    skip_signature,
    validate_frame,
    validate_start,
)
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.options import member
from trajsig.signature.signature_type import Signature

Floats = tuple[float, ...]
JsonScalar = str | int | float | bool | None
VariantJson = dict[str, JsonScalar | list[float] | list[list[float]] | dict[str, list[float]]]
"""The JSON form of a variant (:meth:`Variant.to_json`)."""


def _floats(x: object) -> Floats:
    return tuple(float(v) for v in np.asarray(x, dtype=np.float64).reshape(-1))


def _frame_tuple(x: object) -> Floats | tuple[Floats, ...]:
    a = np.asarray(x, dtype=np.float64)
    if a.shape == (3, 3):
        return tuple(tuple(float(v) for v in row) for row in a)
    return _floats(a)


@dataclass(frozen=True)
class Variant:
    """The settings of one reproduction (Wu & Li 2010, Sections 3.1 and 4).

    Attributes:
        start: (3,) first point in L; None = the signature's own start (origin if none).
        frame: initial frame, (3, 3) columns [T N B] or 6 numbers T, N (B = T × N); None = the
            signature's own frame (identity if none). Orthonormality is validated.
        scale: δ > 0, the curve scaled by δ about its start (Section 4.2).
        speed_gain: constant Δ > 0 in the position update only (Eq. 13; ≡ scale Δ).
        speed_profile: (t (P,) in s, gain (P,)) Δ(t), linear in between; must cover the
            signature's times. Exclusive with ``speed_gain``.
        resample_step: S > 0 samples, arc-length-preserving speed control (Section 4.4; S = 0.5
            halves the speed, 2M − 1 samples).
        resample_method: ``linear`` (the paper's) or ``hermite`` (C² along the curve).
        skip_first, skip_last: samples not reproduced at each end (Section 4.3).
        reverse: reproduce the reversed traversal (Section 4.3); by default from the far end of
            the forward reproduction.
        integrator: ``darboux`` (default), ``magnus4`` or ``euler`` (the paper's Eqs. 7–12).
        speed_from: ``auto`` (speed channel, else recovery), ``channel``, ``recover``, ``paper``.
        length: total arc length in L, for signatures without speed information.
    """

    start: Floats | None = None
    frame: Floats | tuple[Floats, ...] | None = None
    scale: float = 1.0
    speed_gain: float | None = None
    speed_profile: tuple[Floats, Floats] | None = None
    resample_step: float | None = None
    resample_method: ResampleMethod = ResampleMethod.LINEAR
    skip_first: int = 0
    skip_last: int = 0
    reverse: bool = False
    integrator: Integrator = Integrator.DARBOUX
    speed_from: SpeedSource = SpeedSource.AUTO
    length: float | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "integrator", member(Integrator, self.integrator, "integrator"))
        put(self, "speed_from", member(SpeedSource, self.speed_from, "speed source"))
        put(self, "resample_method", member(ResampleMethod, self.resample_method, "resample method"))
        if self.start is not None:
            validate_start(self.start)
            put(self, "start", _floats(self.start))
        if self.frame is not None:
            validate_frame(self.frame)
            put(self, "frame", _frame_tuple(self.frame))
        put(self, "scale", check_scale(self.scale))
        if self.speed_gain is not None and self.speed_profile is not None:
            raise InputError("give a constant speed gain or a speed profile, not both")
        if self.speed_gain is not None:
            put(self, "speed_gain", check_gain(self.speed_gain))
        if self.speed_profile is not None:
            put(self, "speed_profile", (_floats(self.speed_profile[0]), _floats(self.speed_profile[1])))
        if self.resample_step is not None:
            put(self, "resample_step", check_resample_step(self.resample_step))
        for name in ("skip_first", "skip_last"):
            k = getattr(self, name)
            if isinstance(k, bool) or int(k) != k or k < 0:
                raise InputError(f"{name.replace('_', '-')} must be a non-negative integer, got {k}")
            put(self, name, int(k))
        put(self, "reverse", bool(self.reverse))
        if self.length is not None:
            if not (np.isfinite(self.length) and self.length > 0):
                raise InputError(f"length must be a positive number, got {self.length}")
            put(self, "length", float(self.length))

    # ---------------------------------------------------------------- what the variant means

    @property
    def start_array(self) -> np.ndarray | None:
        """(3,) start point, or None."""
        return None if self.start is None else np.asarray(self.start, dtype=np.float64)

    @property
    def frame_array(self) -> np.ndarray | None:
        """The frame as given ((3, 3) or (6,)), or None."""
        return None if self.frame is None else np.asarray(self.frame, dtype=np.float64)

    @property
    def profile_arrays(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The speed profile as (t (P,), gain (P,)) arrays, or None."""
        if self.speed_profile is None:
            return None
        return np.asarray(self.speed_profile[0]), np.asarray(self.speed_profile[1])

    @property
    def geometry_scale(self) -> float:
        """δ · Δ: the factor by which the reproduced geometry is scaled (a constant gain scales
        it like δ; a gain profile is not a uniform scale and counts as 1)."""
        return self.scale * (1.0 if self.speed_gain is None else self.speed_gain)

    @property
    def scales_geometry(self) -> bool:
        """True when the reproduction is a scaled copy (scale, speed gain or a gain profile)."""
        return self.scale != 1.0 or self.speed_gain not in (None, 1.0) or self.speed_profile is not None

    @property
    def preserves_pose(self) -> bool:
        """True when the reproduction should retrace the original point by point in time (own
        pose, no scale, speed control, skip, reversal or resampling)."""
        return (self.start is None and self.frame is None and self.scale == 1.0 and not self.reverse
                and not self.skip_first and not self.skip_last and self.speed_gain in (None, 1.0)
                and self.speed_profile is None and self.resample_step in (None, 1.0))

    def expected_signature(self, sig: Signature) -> Signature:
        """The signature this variant asks for: ``sig`` cut (skip), scaled (δ·Δ) and reversed as
        :func:`reproduce.reproduce.reproduce` does."""
        out = skip_signature(sig, self.skip_first, self.skip_last)
        out = scale_signature(out, self.geometry_scale)
        return reverse_signature(out) if self.reverse else out

    def expected_order(self, n: int) -> np.ndarray:
        """Indices of an n-sample signature in the order the reproduction visits them (K,)."""
        idx = np.arange(self.skip_first, n - self.skip_last)
        return idx[::-1].copy() if self.reverse else idx

    @property
    def name(self) -> str:
        """A short file/entity name of the non-default settings (``faithful`` when none)."""
        parts = []
        if self.start is not None or self.frame is not None:
            parts.append("posed")
        if self.scale != 1.0:
            parts.append(f"scale{self.scale:g}")
        if self.speed_gain is not None:
            parts.append(f"gain{self.speed_gain:g}")
        if self.speed_profile is not None:
            parts.append("profile")
        if self.resample_step is not None:
            parts.append(f"resample{self.resample_step:g}")
        if self.skip_first or self.skip_last:
            parts.append(f"skip{self.skip_first}-{self.skip_last}")
        if self.reverse:
            parts.append("reversed")
        if self.integrator is not Integrator.DARBOUX:
            parts.append(str(self.integrator))
        if self.speed_from is not SpeedSource.AUTO:
            parts.append(f"speed-{self.speed_from}")
        if self.length is not None:
            parts.append(f"length{self.length:g}")
        if self.resample_method is not ResampleMethod.LINEAR:
            parts.append(f"resample-method-{self.resample_method}")
        name = "_".join(parts).replace(".", "p") or "faithful"
        return "".join(c if c.isalnum() or c in "-_" else "-" for c in name)

    # ---------------------------------------------------------------- JSON

    def to_json(self) -> VariantJson:
        """The non-default settings, JSON-ready (the profile in full: ``{"t": [...], "gain": [...]}``);
        :meth:`from_json` gives the variant back."""
        out: VariantJson = {}
        default = Variant()
        for f in fields(self):
            v = getattr(self, f.name)
            if v == getattr(default, f.name):
                continue
            if f.name == "speed_profile":
                out[f.name] = {"t": list(v[0]), "gain": list(v[1])}
            elif f.name == "frame" and isinstance(v[0], tuple):
                out[f.name] = [list(r) for r in v]
            elif isinstance(v, tuple):
                out[f.name] = list(v)
            else:
                out[f.name] = str(v) if isinstance(v, Integrator | SpeedSource | ResampleMethod) else v
        return out

    def parameters(self) -> VariantJson:
        """The report's ``parameters`` entry: :meth:`to_json` with the profile as ``"P knots"``."""
        out = self.to_json()
        if self.speed_profile is not None:
            out["speed_profile"] = f"{len(self.speed_profile[0])} knots"
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, object]) -> Variant:
        """A variant from :meth:`to_json` output (unknown keys raise InputError)."""
        d = dict(data)
        known = {f.name for f in fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise InputError(f"unknown reproduction setting(s): {', '.join(bad)}")
        prof = d.get("speed_profile")
        if isinstance(prof, Mapping):
            d["speed_profile"] = (prof["t"], prof["gain"])
        return cls(**d)  # type: ignore[arg-type]
