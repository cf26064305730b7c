"""Speed for reproduction: the signature's speed channel, arc-length steps at a matching order,
the paper's Eq. 8, and regularised IRLS recovery from κ̇/κ_s and τ̇/τ_s (docs/reproduction.md §3).

Units: t in s, speed v = ds/dt in L/s, step lengths in L.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from trajsig.signature.errors import InputError
from trajsig.signature.lazy_jit import lazy_jit
from trajsig.signature.signature_type import Signature


class SpeedSource(StrEnum):
    """Where the reproduction's speed comes from (:func:`resolve_speed`)."""

    AUTO = "auto"
    CHANNEL = "channel"
    RECOVER = "recover"
    PAPER = "paper"


def fd_weights_derivative(t: np.ndarray, width: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """First-derivative finite-difference weights on non-uniform nodes.

    For every sample i a stencil of ``width`` consecutive samples (centred, shifted inwards at
    the ends) is used; the weights are exact for polynomials of degree ``width − 1``.
    Returns ``idx (M, width)`` and ``w (M, width)`` with y'(t_i) ≈ Σ_j w[i, j] y[idx[i, j]].
    """
    t = np.asarray(t, dtype=np.float64)
    m = t.shape[0]
    width = min(width, m)
    half = width // 2
    first = np.clip(np.arange(m) - half, 0, m - width)
    idx = first[:, None] + np.arange(width)[None, :]
    return idx, _lagrange_weights(t, idx)


@lazy_jit(min_size=7_000, cache=True)
def _lagrange_weights(t: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Derivative at t_i of the Lagrange basis on the stencil idx[i]: w_j = Σ_{m≠j} 1/(x_j − x_m)
    Π_{l≠j,m} (x_0 − x_l)/(x_j − x_l), offsets x = t − t_i scaled to [−1, 1] for conditioning."""
    m, width = idx.shape
    w = np.zeros((m, width))
    x = np.empty(width)
    for i in range(m):
        sc = 0.0
        for j in range(width):
            x[j] = t[idx[i, j]] - t[i]
            sc = max(sc, abs(x[j]))
        if sc == 0.0:
            sc = 1.0
        for j in range(width):
            x[j] /= sc
        for j in range(width):
            den = 1.0
            acc = 0.0
            for mm in range(width):
                if mm == j:
                    continue
                den *= x[j] - x[mm]
                num = 1.0
                for ll in range(width):
                    if ll != j and ll != mm:
                        num *= -x[ll]
                acc += num
            w[i, j] = acc / (den * sc)
    return w


UNIFORM_TOL = 1e-12
"""Sample intervals equal to this relative tolerance (plus the rounding of t itself) count as
uniform (:func:`fd_derivative`)."""
EPS = float(np.finfo(np.float64).eps)


@lazy_jit(min_size=15_000, cache=True)
def fd_derivative(t: np.ndarray, y: np.ndarray, width: int) -> np.ndarray:
    """dy/dt (M,) with :func:`fd_weights_derivative`'s stencils (t (M,) strictly increasing,
    float64 contiguous, 1 ≤ width ≤ M), without storing the weights (compiled from 15 000
    samples on, :mod:`trajsig.signature.lazy_jit`).

    The evaluation point is the stencil's node k (offset x_k = 0), where the Lagrange derivative
    weights reduce to w_j = Π_{l≠j,k}(−x_l) / Π_{l≠j}(x_j − x_l) (j ≠ k) and
    w_k = −Σ_{l≠k} 1/x_l: O(width²) per sample (offsets scaled to [−1, 1] for conditioning).
    """
    m = t.shape[0]
    half = width // 2
    out = np.empty(m)
    x = np.empty(width)
    uniform = width == 5 and m >= 5
    if uniform:  # spacing equal to rounding: the central 5-point weights (1, −8, 0, 8, −1)/12h
        h0 = t[1] - t[0]
        for i in range(m - 1):
            if abs(t[i + 1] - t[i] - h0) > UNIFORM_TOL * abs(h0) + 8.0 * EPS * abs(t[i + 1]):
                uniform = False
                break
    for i in range(m):
        first = min(max(i - half, 0), m - width)
        if uniform and first == i - 2:
            h = 0.25 * (t[i + 2] - t[i - 2])
            out[i] = (y[i - 2] - 8.0 * y[i - 1] + 8.0 * y[i + 1] - y[i + 2]) / (12.0 * h)
            continue
        k = i - first
        sc = 0.0
        for j in range(width):
            x[j] = t[first + j] - t[i]
            sc = max(sc, abs(x[j]))
        if sc == 0.0:
            sc = 1.0
        p = 1.0
        wk = 0.0
        for j in range(width):
            x[j] /= sc
            if j != k:
                p *= -x[j]
                wk -= 1.0 / x[j]
        acc = wk * y[i]
        for j in range(width):
            if j == k:
                continue
            den = 1.0
            for ll in range(width):
                if ll != j:
                    den *= x[j] - x[ll]
            acc += (p / -x[j]) / den * y[first + j]
        out[i] = acc / sc
    return out


def time_derivative(t: np.ndarray, y: np.ndarray, width: int = 5) -> np.ndarray:
    """dy/dt on non-uniform samples with a ``width``-point stencil (order width − 1).

    Parameters
    ----------
    t : (M,) float
        Strictly increasing sample positions (s, or L for derivatives along arc length).
    y : (M,) float
        Values.
    width : int
        Stencil size (capped at M); the result is exact for polynomials of degree width − 1.

    Returns
    -------
    (M,) float
        dy/dt at every sample (:func:`fd_derivative`; the weights of :func:`fd_weights_derivative`).
    """
    t = np.ascontiguousarray(t, dtype=np.float64)
    return fd_derivative(t, np.ascontiguousarray(y, dtype=np.float64), min(int(width), t.shape[0]))


def step_lengths(t: np.ndarray, speed: np.ndarray, order: int = 4) -> np.ndarray:
    """Arc length of each step, ∫ v dt over [t_k, t_{k+1}]: (M,) -> (M − 1,), never negative
    for v ≥ 0.

    ``order=2``: trapezoid rule. ``order=4``: cubic Hermite (corrected trapezoid)
    Δt(v_k + v_{k+1})/2 + Δt²(v'_k − v'_{k+1})/12 with v' from 5-point non-uniform differences,
    so each step is exact for cubic speed profiles. Positivity-preserving: the end slopes are
    limited to v'_k ≥ −3v_k/Δt and v'_{k+1} ≤ 3v_{k+1}/Δt, which keeps the Bernstein coefficients
    of the Hermite cubic, and so the cubic and its integral, non-negative (the step is then at
    least Δt(v_k + v_{k+1})/4). The limiter is inactive on resolved smooth profiles (exactness and
    order are kept) and acts only where the speed falls to 0 within a step or the 5-point
    slopes are noise, e.g. a hand at rest at the ends of a minimum-jerk stroke. A step with zero
    speed at both ends has length 0 (the slopes there only see the neighbouring motion).
    """
    if order not in (2, 4):
        raise InputError(f"step-length order must be 2 or 4, got {order}")
    t = np.ascontiguousarray(t, dtype=np.float64)
    v = np.ascontiguousarray(speed, dtype=np.float64)
    if order == 4 and t.shape[0] >= 3:
        return _hermite_steps(t, v, time_derivative(t, v, width=min(5, t.shape[0])))
    dt = np.diff(t)
    return 0.5 * dt * (v[:-1] + v[1:])


@lazy_jit(cache=True)
def _max_nan(a: float, b: float) -> float:
    """np.maximum: NaN if either is NaN."""
    return a if (a > b or np.isnan(a)) else b


@lazy_jit(cache=True)
def _min_nan(a: float, b: float) -> float:
    """np.minimum: NaN if either is NaN."""
    return a if (a < b or np.isnan(a)) else b


@lazy_jit(min_size=60_000, cache=True)
def _hermite_steps(t: np.ndarray, v: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """The limited cubic-Hermite step lengths of :func:`step_lengths` (order 4), one pass."""
    m = t.shape[0]
    h = np.empty(m - 1)
    for k in range(m - 1):
        dt = t[k + 1] - t[k]
        a, b = v[k], v[k + 1]
        v0 = 0.0 if a < 0.0 else a
        v1 = 0.0 if b < 0.0 else b
        if dt > 0:
            d0 = _max_nan(dv[k], -3.0 * v0 / dt)
            d1 = _min_nan(dv[k + 1], 3.0 * v1 / dt)
        else:
            d0 = d1 = 0.0
        h[k] = 0.0 if (v0 == 0.0 and v1 == 0.0) else 0.5 * dt * (a + b) + dt * dt * (d0 - d1) / 12.0
    return h


def paper_speed(sig: Signature) -> np.ndarray:
    """Wu & Li's Eq. 8, v = (dκ/dt)/κ_s with a central difference of κ, in L/s: (M,).

    On non-uniform times the central difference is (κ_{i+1} − κ_{i−1})/(t_{i+1} − t_{i−1})
    (one-sided at the two ends). Singular wherever κ_s = 0 — raises :class:`InputError` then.
    """
    if len(sig) < 2:
        raise InputError("speed from Eq. 8 needs at least 2 signature samples")
    dk = np.gradient(np.asarray(sig.kappa), np.asarray(sig.t))
    with np.errstate(divide="ignore", invalid="ignore"):
        v = dk / sig.kappa_s
    bad = ~np.isfinite(v)
    if np.any(bad):
        raise InputError(
            f"--speed-from paper: Eq. 8 v = (dκ/dt)/κ_s is undefined at {int(bad.sum())} of "
            f"{v.size} samples (κ_s = 0 or NaN); use the speed channel or --speed-from recover"
        )
    return v


@dataclass(frozen=True)
class SpeedEstimate:
    """A recovered speed profile.

    Attributes:
        speed: (M,) ds/dt in L/s.
        informative: (M,) bool, True where the data term was used (else interpolated).
        weights: (w_κ, w_τ) final IRLS channel weights.
        prior: the prior speed v̄ in L/s.
    """

    speed: np.ndarray
    informative: np.ndarray
    weights: tuple[float, float]
    prior: float


def _mad(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


Channel = tuple[np.ndarray, np.ndarray, np.ndarray]
"""One channel's (ċ (M,) with 0 where undefined, c_s (M,) likewise, defined mask (M,))."""

NO_SPEED_INFO = ("the signature carries no usable speed information (no speed channel, and "
                 "κ_s, τ_s ≈ 0 as on a helix); give the trajectory length (--length) or a "
                 "signature with a speed channel")


def _speed_channels(sig: Signature, t: np.ndarray) -> list[Channel]:
    """(ċ, c_s, defined) of κ and τ, for the channels with at least 5 defined samples."""
    m = t.shape[0]
    width = min(5, m)
    chans = []
    for c, cs in ((sig.kappa, sig.kappa_s), (sig.tau, sig.tau_s)):
        c = np.asarray(c, dtype=np.float64)
        cs = np.asarray(cs, dtype=np.float64)
        ok = np.isfinite(c) & np.isfinite(cs)
        if ok.sum() < width:
            continue
        cdot = np.full(m, np.nan)
        cdot[ok] = time_derivative(t[ok], c[ok], width)
        chans.append((np.where(ok, cdot, 0.0), np.where(ok, cs, 0.0), ok))
    return chans


def _prior_speed(chans: list[Channel], signif: list[np.ndarray], m: int) -> float:
    """v̄: the |c_s|-weighted median of the positive ratios ċ/c_s (InputError if too few)."""
    ratios, wts = [], []
    for (cdot, cs, ok), sg in zip(chans, signif, strict=True):
        use = ok & sg
        ratios.append(cdot[use] / cs[use])
        wts.append(np.abs(cs[use]))
    r = np.concatenate(ratios) if ratios else np.empty(0)
    w = np.concatenate(wts) if wts else np.empty(0)
    good = np.isfinite(r) & (r > 0)
    if good.sum() < max(3, m // 10):
        raise InputError(NO_SPEED_INFO)
    order = np.argsort(r[good])
    cw = np.cumsum(w[good][order])
    return float(r[good][order][np.searchsorted(cw, 0.5 * cw[-1])])


def _channel_weights(chans: list[Channel], signif: list[np.ndarray], v: np.ndarray, vbar: float
                     ) -> list[float]:
    """IRLS weights w_c = 1/MAD(ċ − v c_s)² (floored against an all-exact channel)."""
    weights = []
    for (cdot, cs, ok), sg in zip(chans, signif, strict=True):
        sig_c = _mad((cdot - v * cs)[ok & sg])
        floor = 1e-9 * (np.nanmedian(np.abs(cdot[ok])) + vbar * np.nanmedian(np.abs(cs[ok]))) + 1e-300
        weights.append(1.0 / max(sig_c, floor) ** 2)
    return weights


def _normal_equations(chans: list[Channel], signif: list[np.ndarray], weights: list[float], m: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal a = Σ w c_s² and right-hand side b = Σ w ċ c_s of the data term."""
    a = np.zeros(m)
    b = np.zeros(m)
    for (cdot, cs, ok), sg, wj in zip(chans, signif, weights, strict=True):
        use = ok & sg
        a += np.where(use, wj * cs * cs, 0.0)
        b += np.where(use, wj * cdot * cs, 0.0)
    return a, b


def _solve_speed(a: np.ndarray, b: np.ndarray, vbar: float, ridge: float, smooth: float) -> np.ndarray:
    """v from (a + λ + μ D) v = b + λ v̄ (tridiagonal SPD), clipped at v̄/1000."""
    m = a.shape[0]
    ref = float(np.median(a[a > 0])) if np.any(a > 0) else 1.0
    lam, mu = ridge * ref, smooth * ref
    diag = a + lam
    diag[:-1] += mu
    diag[1:] += mu
    ab = np.zeros((3, m))
    ab[0, 1:] = -mu
    ab[1] = diag
    ab[2, :-1] = -mu
    from scipy.linalg import solve_banded  # here: ~0.2 s to import (start-up)

    return np.maximum(solve_banded((1, 1), ab, b + lam * vbar), vbar * 1e-3)


def recover_speed(sig: Signature, length: float | None = None, *, smooth: float = 0.3,
                  ridge: float = 1e-6, max_rel_se: float = 1.0, passes: int = 3) -> SpeedEstimate:
    """Recover ds/dt from the signature alone (docs/reproduction.md §3).

    Solves min Σ w_κ(κ̇_k − v_k κ_s,k)² + w_τ(τ̇_k − v_k τ_s,k)² + λ(v_k − v̄)² + μ Σ(v_{k+1} − v_k)²
    (a tridiagonal SPD system) with IRLS weights w_c = 1/MAD(ċ − v c_s)², dropping the data term
    where its predicted relative standard error exceeds ``max_rel_se`` and clipping at v̄/1000.
    ``smooth`` (μ) and ``ridge`` (λ) are relative to the median data weight. The brief suggests a
    gate of about 0.3; with one MAD weight per channel that dropped good exact data where κ_s, τ_s
    are small (conical helix tail: speed off by 2.9×), so the default gate is 1.0. With ``length`` L
    the prior is v̄ = L/(t_end − t_0) and the result is rescaled to total length L.

    Raises :class:`InputError` when the signature carries no speed information (constant κ, τ —
    a helix) and no length is given.
    """
    t = np.asarray(sig.t, dtype=np.float64)
    m = t.shape[0]
    if m < 3:
        raise InputError(f"speed recovery needs at least 3 signature samples, got {m}")
    if length is not None and not (np.isfinite(length) and length > 0):
        raise InputError(f"length must be a positive number, got {length}")
    chans = _speed_channels(sig, t)
    # Dimensionless significance of c_s: |c_s| against κ² + τ² (both 1/L²).
    scale2 = np.nanmedian(np.asarray(sig.kappa) ** 2 + np.nan_to_num(np.asarray(sig.tau)) ** 2)
    scale2 = scale2 if np.isfinite(scale2) and scale2 > 0 else 1.0
    signif = [np.abs(cs) > 1e-7 * scale2 for _, cs, _ in chans]
    vbar = float(length) / (t[-1] - t[0]) if length is not None else _prior_speed(chans, signif, m)
    v = np.full(m, vbar)
    weights = [1.0] * len(chans)
    informative = np.zeros(m, dtype=bool)
    for _ in range(max(1, passes)):
        weights = _channel_weights(chans, signif, v, vbar)
        a, b = _normal_equations(chans, signif, weights, m)
        with np.errstate(divide="ignore"):
            informative = 1.0 / (vbar * np.sqrt(a)) <= max_rel_se
        if not informative.any():
            if length is None:
                raise InputError(
                    "the signature carries no usable speed information (κ_s, τ_s too weak "
                    "against their noise); give the trajectory length (--length) or a "
                    "signature with a speed channel"
                )
            v = np.full(m, vbar)
            break
        v = _solve_speed(np.where(informative, a, 0.0), np.where(informative, b, 0.0), vbar, ridge, smooth)
    if length is not None:
        v = v * (float(length) / float(np.sum(step_lengths(t, v, order=4))))
    return SpeedEstimate(v, informative, (float(weights[0]) if weights else 0.0,
                                          float(weights[1]) if len(weights) > 1 else 0.0), vbar)


def rest_mask(sig: Signature, speed: np.ndarray) -> np.ndarray:
    """(M,) bool: samples where the measured speed is within noise of 0.

    With ``params['stop_speed']`` (the polyfit estimator's noise-level speed, L/s): speed below it.
    Otherwise samples flagged ``stop`` whose four channels are NaN (the polyfit stop convention;
    the joint estimator's ``stop`` flag marks merged dwell samples with a real speed and is not
    used). None of these: no sample.
    """
    v = np.asarray(speed, dtype=np.float64)
    floor = sig.params.get("stop_speed") if isinstance(sig.params, dict) else None
    if floor is not None and np.isfinite(float(floor)) and float(floor) > 0:
        return v < float(floor)
    stop = sig.flags.get("stop")
    if stop is None:
        return np.zeros(v.shape, dtype=bool)
    undefined = ~np.isfinite(np.asarray(sig.kappa, dtype=np.float64))
    return np.asarray(stop, dtype=bool) & undefined


def clip_rest_speed(sig: Signature, speed: np.ndarray) -> np.ndarray:
    """Speed (M,) L/s with the samples of :func:`rest_mask` set to 0, and negative values within
    noise of 0 (above −``params['stop_speed']``, else above −1e-9 × max |v|) clipped to 0; larger
    negative values are kept (the caller rejects them)."""
    v = np.asarray(speed, dtype=np.float64).copy()
    floor = sig.params.get("stop_speed") if isinstance(sig.params, dict) else None
    fin = np.isfinite(v)
    tiny = 1e-9 * float(np.abs(v[fin]).max()) if fin.any() else 0.0
    if floor is not None and np.isfinite(float(floor)) and float(floor) > 0:
        tiny = max(tiny, float(floor))
    v[(v < 0) & (v >= -tiny)] = 0.0
    v[rest_mask(sig, v)] = 0.0
    return v


def resolve_speed(sig: Signature, speed_from: str = "auto",
                  length: float | None = None) -> tuple[np.ndarray, str]:
    """The speed profile (M,) in L/s used for reproduction, and where it came from.

    ``auto``: the speed channel when present (NaN samples interpolated, samples at rest set to 0
    by :func:`clip_rest_speed`, rescaled to ``length`` if given), else
    :func:`recover_speed`; ``channel``: require the channel; ``recover``: always recover;
    ``paper``: Eq. 8 as printed.
    """
    try:
        speed_from = SpeedSource(speed_from)
    except ValueError:
        raise InputError(f"speed source must be one of {', '.join(SpeedSource)}, "
                         f"got {speed_from!r}") from None
    if speed_from in ("auto", "channel") and sig.speed is not None:
        v = np.asarray(sig.speed, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            bad = int((~np.isfinite(v)).sum())
            if speed_from == "channel":
                raise InputError(f"the signature's speed channel has {bad} non-finite values")
            ok = np.isfinite(v)
            if ok.sum() < 2:
                raise InputError("the signature's speed channel has no finite values")
            v = np.interp(sig.t, np.asarray(sig.t)[ok], v[ok])
        v = clip_rest_speed(sig, v)
        if np.any(v < 0):
            raise InputError("the signature's speed channel has negative values")
        if length is not None:
            total = float(np.sum(step_lengths(sig.t, v, order=4)))
            if total <= 0:
                raise InputError("the signature's speed channel integrates to zero length")
            v = v * (float(length) / total)
        return v, "channel"
    if speed_from == "channel":
        raise InputError("the signature has no speed channel (use --speed-from recover or paper)")
    if speed_from == "paper":
        v = paper_speed(sig)
        if length is not None:
            total = float(np.sum(step_lengths(sig.t, v, order=4)))
            v = v * (float(length) / total)
        return v, "paper"
    return recover_speed(sig, length).speed, "recovered"
