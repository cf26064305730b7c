"""DTW features of a signature: the four channels made comparable (docs/matching.md §1–2).

Raw channels have different units — [κ] = [τ] = 1/L, [κ_s] = [τ_s] = 1/L² — so a plain
Euclidean cost is dominated by whichever is numerically largest and changes with the size of the
motion. :func:`signature_features` maps a :class:`~signature.signature_type.Signature` to an
(M, 4) array in four steps, each set by a :class:`FeatureScaling`:

1. **Derivative channels** (``derivative``): ``"signed_sqrt"`` (default) replaces κ_s, τ_s by
   sign(x)·√|x|, which has units 1/L like κ and τ and damps the spikes of the derivative
   channels; ``"linear"`` keeps them.
2. **Length normalisation** (``length``): multiply each channel by ℓ^k, where k makes it
   dimensionless (k = 1 for κ, τ and for the signed-sqrt derivatives, k = 2 for linear κ_s,
   τ_s). ``"arc"`` uses ℓ = the described arc length ∫ speed dt (needs the ``speed`` channel);
   ``"auto"`` (default) is ``"arc"`` when the signature has speed, else ``"none"``; a number is a
   fixed ℓ in L (absolute scale then matters again, in units of that ℓ). Arc-length
   normalisation makes the features similarity-invariant: a copy scaled by δ has the same
   features, so similar shapes of different size match.
3. **Per-channel scale** (``scale``): divide channel c by scale[c]. :func:`fit_channel_scaling`
   sets it to a robust spread (1.4826 · MAD) pooled over a *training set* — never per sequence.
   The default is 1 (after steps 1–2 all channels are dimensionless and of similar size).
4. **Bound** (``bound``): x ↦ x₀ · arctan(x / x₀) with x₀ = ``bound`` — linear for |x| ≪ x₀,
   capped at ±x₀ π/2; it limits the singular spikes near κ → 0 and at corners. Off by default.

NaN (for example τ where κ ≈ 0) stays NaN: the DTW kernel drops such channels per sample pair
and renormalises the weights (:mod:`signature.matching.dtw`). ``weights`` are the per-channel DTW weights.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.signature_type import CHANNELS, Signature

DERIVATIVE_MODES = ("signed_sqrt", "linear")
LENGTH_MODES = ("auto", "arc", "none")


@dataclass(frozen=True)
class FeatureScaling:
    """How a signature becomes DTW features (see the module docstring).

    Attributes:
        length: ``"auto"``, ``"arc"``, ``"none"`` or a fixed ℓ > 0 in the length unit L.
        derivative: ``"signed_sqrt"`` or ``"linear"`` treatment of κ_s and τ_s.
        scale: (4,) positive divisors of the channels [κ, κ_s, τ, τ_s] after steps 1–2.
        bound: arctan cap x₀ (> 0, feature units) or None.
        weights: (4,) non-negative DTW channel weights.
    """

    length: str | float = "auto"
    derivative: str = "signed_sqrt"
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bound: float | None = None
    weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if isinstance(self.length, str):
            if self.length not in LENGTH_MODES:
                raise InputError(f"scaling length must be one of {', '.join(LENGTH_MODES)} or a number, "
                                 f"got {self.length!r}")
        else:
            v = float(self.length)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"scaling length must be positive, got {self.length!r}")
            object.__setattr__(self, "length", v)
        if self.derivative not in DERIVATIVE_MODES:
            raise InputError(f"scaling derivative must be one of {', '.join(DERIVATIVE_MODES)}, "
                             f"got {self.derivative!r}")
        sc = tuple(float(x) for x in self.scale)
        if len(sc) != 4 or not all(math.isfinite(x) and x > 0 for x in sc):
            raise InputError(f"scaling scale must be 4 positive numbers, got {self.scale!r}")
        object.__setattr__(self, "scale", sc)
        w = tuple(float(x) for x in self.weights)
        if len(w) != 4 or not all(math.isfinite(x) and x >= 0 for x in w) or sum(w) <= 0:
            raise InputError(f"scaling weights must be 4 non-negative numbers, not all 0, "
                             f"got {self.weights!r}")
        object.__setattr__(self, "weights", w)
        if self.bound is not None:
            b = float(self.bound)
            if not (math.isfinite(b) and b > 0):
                raise InputError(f"scaling bound must be positive, got {self.bound!r}")
            object.__setattr__(self, "bound", b)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict (round-trips through :meth:`from_dict`)."""
        d = asdict(self)
        d["scale"] = list(self.scale)
        d["weights"] = list(self.weights)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FeatureScaling:
        """Inverse of :meth:`to_dict` (unknown keys are an error)."""
        known = {"length", "derivative", "scale", "bound", "weights"}
        extra = set(d) - known
        if extra:
            raise InputError(f"unknown channel-scaling keys: {', '.join(sorted(extra))}")
        kw = dict(d)
        for k in ("scale", "weights"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)

    def with_(self, **changes: Any) -> FeatureScaling:
        """A copy with some fields replaced."""
        return replace(self, **changes)


DEFAULT_SCALING = FeatureScaling()


def arc_length(sig: Signature) -> float:
    """Described arc length ℓ = ∫ speed dt (trapezoid over the signature samples), in L.

    Raises InputError when the signature has no usable speed channel.
    """
    if sig.speed is None:
        raise InputError("signature has no speed channel, so its arc length is unknown "
                         "(use length='none' or a fixed length)")
    sp = np.asarray(sig.speed, dtype=np.float64)
    ok = np.isfinite(sp)
    if ok.sum() < 2:
        raise InputError("signature speed channel has fewer than 2 finite values")
    ell = float(np.trapezoid(sp[ok], sig.t[ok]))
    if not ell > 0:
        raise InputError(f"signature arc length is not positive ({ell:g})")
    return ell


def resolve_length(sig: Signature, scaling: FeatureScaling, length: float | None = None) -> float | None:
    """The ℓ used for ``sig`` under ``scaling`` (None = no length normalisation)."""
    if length is not None:
        v = float(length)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"length must be positive, got {length!r}")
        return v
    mode = scaling.length
    if isinstance(mode, float):
        return mode
    if mode == "none":
        return None
    if mode == "auto" and sig.speed is None:
        return None
    return arc_length(sig)


def _signed_sqrt(x: np.ndarray) -> np.ndarray:
    return np.sign(x) * np.sqrt(np.abs(x))


def raw_features(sig: Signature, scaling: FeatureScaling | None = None,
                 length: float | None = None) -> np.ndarray:
    """Steps 1–2 only (derivative treatment and length normalisation): (M, 4) float64."""
    sc = DEFAULT_SCALING if scaling is None else scaling
    x = sig.values.astype(np.float64, copy=True)
    powers = np.array([1.0, 2.0, 1.0, 2.0])
    if sc.derivative == "signed_sqrt":
        x[:, 1] = _signed_sqrt(x[:, 1])
        x[:, 3] = _signed_sqrt(x[:, 3])
        powers = np.ones(4)
    ell = resolve_length(sig, sc, length)
    if ell is not None:
        x *= ell ** powers
    return x


def signature_features(sig: Signature, scaling: FeatureScaling | None = None, *,
                       length: float | None = None) -> np.ndarray:
    """DTW features [κ, κ_s, τ, τ_s] of ``sig`` (M, 4) float64, NaN kept (module docstring).

    Args:
        sig: the signature (M samples).
        scaling: the channel scaling; None is :data:`DEFAULT_SCALING` (arc-length normalised
            when ``sig`` has speed, signed-sqrt derivatives, unit scales, no bound).
        length: explicit ℓ (L) for this signature, overriding ``scaling.length``.

    Units: dimensionless when length-normalised; otherwise 1/L for every channel with
    ``signed_sqrt`` (1/L, 1/L², 1/L, 1/L² with ``linear``), divided by ``scaling.scale``.
    """
    sc = DEFAULT_SCALING if scaling is None else scaling
    x = raw_features(sig, sc, length)
    x /= np.asarray(sc.scale)
    if sc.bound is not None:
        x = sc.bound * np.arctan(x / sc.bound)
    return x


def feature_se(sig: Signature, scaling: FeatureScaling | None = None, *,
               length: float | None = None) -> np.ndarray | None:
    """Standard errors of :func:`signature_features` (M, 4), propagated from the signature's
    ``kappa_se`` … ``tau_s_se`` through the same steps (first order; through the signed square
    root as se / (2√|x| + √se), which stays finite at x = 0 where the transform is not
    differentiable); None when the signature carries no standard errors. Feature units."""
    se_raw = [sig.kappa_se, sig.kappa_s_se, sig.tau_se, sig.tau_s_se]
    if any(v is None for v in se_raw):
        return None
    sc = DEFAULT_SCALING if scaling is None else scaling
    se = np.column_stack([np.asarray(v, dtype=np.float64) for v in se_raw])
    x = sig.values.astype(np.float64)
    powers = np.array([1.0, 2.0, 1.0, 2.0])
    if sc.derivative == "signed_sqrt":
        for c in (1, 3):
            se[:, c] = se[:, c] / (2.0 * np.sqrt(np.abs(x[:, c])) + np.sqrt(se[:, c]))
        powers = np.ones(4)
    ell = resolve_length(sig, sc, length)
    if ell is not None:
        se *= ell ** powers
    se /= np.asarray(sc.scale)
    if sc.bound is not None:
        f = signature_features(sig, sc.with_(bound=None), length=length)
        se = se / (1.0 + (f / sc.bound) ** 2)
    return se


def inverse_variance_weights(se_a: np.ndarray, se_b: np.ndarray, base: Sequence[float]) -> np.ndarray:
    """(4,) channel weights base_c / (median se_a,c² + median se_b,c²) for one comparison,
    rescaled to the same sum as ``base`` (so distances stay on the scale of the unweighted ones).
    Channels without a finite se keep their base weight (relative to the mean of the others)."""
    base = np.asarray(base, dtype=np.float64)
    with warnings.catch_warnings():  # a channel without any finite se: NaN, handled below
        warnings.simplefilter("ignore", RuntimeWarning)
        v = np.nanmedian(se_a**2, axis=0) + np.nanmedian(se_b**2, axis=0)
    ok = np.isfinite(v) & (v > 0)
    if not ok.any():
        return base.copy()
    inv = np.where(ok, 1.0 / np.where(ok, v, 1.0), np.mean(1.0 / v[ok]))
    w = base * inv
    return w * (base.sum() / w.sum()) if w.sum() > 0 else base.copy()


def mask_uncertain(features: np.ndarray, se: np.ndarray | None, ratio: float) -> np.ndarray:
    """``features`` (M, 4) with NaN where a value's standard error ``se`` (M, 4, feature units)
    exceeds ``ratio`` × that channel's robust spread in the same signature (1.4826 · MAD of its
    finite values): such a value says nothing about the shape (next to a stop κ can be off by
    10² × its true value). The DTW kernel leaves NaN channels out of the sample pair's cost
    (renormalising the weights); where κ is masked the whole sample is (every sample left then
    has κ, so any two share a channel), and :func:`~signature.matching.compare.compare_signatures`
    drops all-NaN samples. ``se`` None: unchanged."""
    if se is None:
        return features
    out = np.array(features, dtype=np.float64)
    bad = np.zeros(out.shape, dtype=bool)
    for c in range(out.shape[1]):
        v = out[:, c]
        fin = v[np.isfinite(v)]
        if fin.size == 0:
            continue
        spread = 1.4826 * float(np.median(np.abs(fin - np.median(fin))))
        if spread > 0:
            bad[:, c] = se[:, c] > ratio * spread
    out[bad] = np.nan
    out[bad[:, 0] | np.isnan(out[:, 0])] = np.nan
    return out


def resample_arc_length(sig: Signature, n: int | None = None) -> Signature:
    """``sig`` at ``n`` samples (default: as many as it has) uniformly spaced in arc length.

    Arc length is s = ∫ speed dt (trapezoid); samples where s does not advance (stops) are
    merged. Channels, speed and t are interpolated linearly in s; a value next to a NaN stays
    NaN. Start and frame are kept (s = 0 is unchanged); flags and extras are dropped. Uniform
    arc-length sampling removes the timing from the sample index, so DTW paths between shapes
    that differ only in timing stay near the diagonal (docs/matching.md §1–2).
    """
    if sig.speed is None:
        raise InputError("arc-length resampling needs the signature's speed channel")
    sp = np.asarray(sig.speed, dtype=np.float64)
    if not np.all(np.isfinite(sp)):
        raise InputError("arc-length resampling needs a finite speed at every sample")
    m = len(sig)
    n = m if n is None else int(n)
    if n < 2 or m < 2:
        raise InputError(f"arc-length resampling needs at least 2 samples (have {m}, asked for {n})")
    s = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(sig.t) * (sp[:-1] + sp[1:]))])
    keep = np.concatenate([[True], np.diff(s) > 1e-12 * max(s[-1], 1e-300)])
    if keep.sum() < 2:
        raise InputError("arc-length resampling: the signature does not advance (zero arc length)")
    s = s[keep]
    s_new = np.linspace(0.0, s[-1], n)
    k = np.clip(np.searchsorted(s, s_new, side="right"), 1, s.size - 1)
    frac = ((s_new - s[k - 1]) / (s[k] - s[k - 1]))

    def interp(v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)[keep]
        out = (1.0 - frac) * v[k - 1] + frac * v[k]
        out[frac == 0.0] = v[k - 1][frac == 0.0]
        out[frac == 1.0] = v[k][frac == 1.0]
        return out

    t_new = interp(sig.t)
    t_new[0], t_new[-1] = sig.t[keep][0], sig.t[keep][-1]
    params = {**dict(sig.params), "arc_resampled": n}
    return Signature(t=t_new, kappa=interp(sig.kappa), kappa_s=interp(sig.kappa_s), tau=interp(sig.tau),
                     tau_s=interp(sig.tau_s), speed=interp(sp), start=sig.start, frame=sig.frame,
                     estimator=sig.estimator, params=params, lost_start=sig.lost_start,
                     lost_end=sig.lost_end, units=sig.units)


def fit_channel_scaling(signatures: Sequence[Signature], base: FeatureScaling | None = None,
                        bound: float | None = None) -> FeatureScaling:
    """Fit per-channel robust scales over a training set of signatures.

    Each channel's scale is 1.4826 · MAD of the pooled finite feature values (steps 1–2 of
    ``base``); a channel with zero MAD falls back to its standard deviation, then to 1. The
    result keeps ``base``'s other settings; ``bound`` (in the new, scaled units) overrides
    ``base.bound``.
    """
    sc = DEFAULT_SCALING if base is None else base
    if len(signatures) == 0:
        raise InputError("fit_channel_scaling needs at least one signature")
    feats = np.concatenate([raw_features(s, sc) for s in signatures], axis=0)
    scales = []
    for c in range(4):
        v = feats[:, c]
        v = v[np.isfinite(v)]
        if v.size == 0:
            scales.append(1.0)
            continue
        mad = 1.4826 * float(np.median(np.abs(v - np.median(v))))
        if not mad > 1e-12 * max(1.0, float(np.abs(v).max())):
            mad = float(np.std(v))
        scales.append(mad if mad > 0 else 1.0)
    return sc.with_(scale=tuple(scales), bound=sc.bound if bound is None else bound)


__all__ = [
    "CHANNELS", "DEFAULT_SCALING", "FeatureScaling", "arc_length", "feature_se", "fit_channel_scaling",
    "inverse_variance_weights", "mask_uncertain", "raw_features", "resample_arc_length",
    "resolve_length", "signature_features",
]
