"""Precision-weighted local-polynomial smoothing of the polyfit torsion (:func:`smooth_by_precision`).

The standard error of τ = (r′×r″)·r‴/|r′×r″|² varies by orders of magnitude between neighbouring
samples: it scales like 1/|r′×r″| ∝ 1/(κ v³), so where a hand slows down (a minimum-jerk profile
near its ends) or the curve straightens, within a few samples the τ estimate goes from good to
useless. One window per curve cannot follow that, and a window per sample gains little even
when chosen with the truth (docs/estimation.md). Instead each τ is replaced by the weighted
local quadratic regression of the τ estimates on the sample index over ± h samples, weights
1/se² times an Epanechnikov kernel: a poorly determined τ borrows from its well-determined
neighbours, a well-determined one is nearly unchanged, and the quadratic keeps the smoothing's
own bias of third order in h. bench/results/uncertainty.md and tau_error.md measure the effect.

Standard error. The smoothed value is Σ_x a(x) τ_{i+x} with known weights a. Its se has two
parts: the local bias estimate in each τ's se (it is the same systematic error at neighbouring
samples, so it adds linearly: |Σ a_x b_{i+x}|) and the noise part n = √(se² − b²). The noise of
τ is linear in the positions through the fits, dominated by τ's r‴ fit, so the noise of two
samples d apart is correlated like that fit's weights, ρ(d) = ⟨w, w shifted by d⟩/‖w‖²
(:func:`weight_autocorrelation`; Monte Carlo on the held-out curves: ρ falls to ≈ 0 at d ≈ m/6
and is negative near m/3, like the measured correlation): var = Σ_{x,y} a_x n_{i+x} a_y n_{i+y} ρ(x−y).
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import correlate1d
from trajsig.signature.estimation.polyfit import MAX_DERIV, Spec, uniform_weights

SMOOTH_FRACTION = 0.35
"""Half-width of the smoothing as a fraction of τ's r‴ half-width m_τ: h = round(fraction·m_τ)."""

_DET_RTOL = 1e-9
"""A sample's quadratic (linear) fit is used when its moment determinant exceeds this × the
product of the diagonal moments; otherwise the next lower degree."""

_BLOCK = 16384
"""Samples per block of the (block, 2h+1) noise-variance arrays."""

GRID_MIN = 4096
"""From this many samples on the noise variance of the smoothed τ is evaluated on a grid of
every ⌈h/2⌉-th sample and interpolated linearly (below, at every sample)."""


def smoothing_half_width(tau_half_width: int, fraction: float = SMOOTH_FRACTION) -> int:
    """h = round(fraction × m_τ) samples (0: no smoothing)."""
    return round(fraction * int(tau_half_width))


def weight_autocorrelation(taps: np.ndarray, max_lag: int) -> np.ndarray:
    """(max_lag + 1,) ρ(d) = ⟨w, w shifted by d⟩ / ‖w‖² of a fit's weight row ``taps`` (L,)
    (0 beyond the row's length)."""
    taps = np.asarray(taps, dtype=np.float64)
    full = np.correlate(taps, taps, mode="full")[taps.size - 1:]
    out = np.zeros(max_lag + 1)
    k = min(max_lag + 1, full.size)
    out[:k] = full[:k] / full[0]
    return out


def _local_sums(a: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """(N,) Σ_x kernel[x + h]·a[i + x] over x = −h..h (zero beyond the ends)."""
    return correlate1d(a, kernel, mode="constant", cval=0.0)


def _first_row(s: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row 0 of the inverse of the moment matrices [[S0, S1, S2], [S1, S2, S3], [S2, S3, S4]]
    (N each): the coefficients (c0, c1, c2) of the regression weights a(x) = w K (c0 + c1x + c2x²);
    the linear, then constant fit where the quadratic (linear) one is degenerate."""
    s0, s1, s2, s3, s4 = s
    with np.errstate(divide="ignore", invalid="ignore"):
        m00, m01, m02 = s2 * s4 - s3 * s3, s2 * s3 - s1 * s4, s1 * s3 - s2 * s2
        det = s0 * m00 + s1 * m01 + s2 * m02
        quad = det > _DET_RTOL * s0 * s2 * s4
        det1 = s0 * s2 - s1 * s1
        lin = ~quad & (det1 > _DET_RTOL * s0 * s2)
        zero = np.zeros_like(s0)
        c0 = np.where(quad, m00 / det, np.where(lin, s2 / det1, 1.0 / s0))
        c1 = np.where(quad, m01 / det, np.where(lin, -s1 / det1, zero))
        c2 = np.where(quad, m02 / det, zero)
    return c0, c1, c2


def smooth_by_precision(values: np.ndarray, se: np.ndarray, bias: np.ndarray, half_width: int,
                        rho: np.ndarray, edge: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Weighted local quadratic regression of ``values`` over ± ``half_width`` samples, weights
    1/se² × (1 − (x/(h+1))²), and its standard errors (module docstring).

    Parameters
    ----------
    values : (N,) estimates (here τ, 1/L); NaN where undefined: they stay NaN and get no weight.
    se : (N,) their standard errors (same units); a non-finite or zero se gets no weight.
    bias : (N,) the part of ``se`` that is a local bias estimate (same units, ≤ se).
    half_width : h, samples; 0 returns copies of the inputs.
    rho : (≥ 2h + 1,) correlation of the noise of two samples d = 0, 1, ... apart (ρ(0) = 1).
    edge : the first and last ``edge`` samples (shifted, extrapolating fits: another, larger
        bias that their local estimate only averages among themselves) keep their values and
        give no weight.

    Returns
    -------
    smoothed, smoothed_se : (N,) each, in the units of ``values``; a sample without a weighted
    neighbour keeps its value and se.
    """
    values = np.asarray(values, dtype=np.float64)
    se = np.asarray(se, dtype=np.float64)
    h, n = int(half_width), values.size
    out, out_se = values.copy(), se.copy()
    usable = np.isfinite(values) & np.isfinite(se) & (se > 0)
    usable[:edge] = False
    usable[n - edge if edge else n:] = False
    if h <= 0 or not usable.any():
        return out, out_se
    w = np.zeros(n)
    b = np.where(usable, np.minimum(np.nan_to_num(np.asarray(bias, dtype=np.float64)), se), 0.0)
    noise = np.where(usable, np.sqrt(np.maximum(se * se - b * b, 0.0)), 0.0)
    w[usable] = (float(np.min(se[usable])) / se[usable]) ** 2  # relative precisions, in (0, 1]
    x = np.arange(-h, h + 1, dtype=np.float64)
    kern = 1.0 - (x / (h + 1)) ** 2
    kx = [kern * x**k for k in range(5)]
    c = _first_row([_local_sums(w, k) for k in kx])  # inf/NaN only where no weight at all
    wv = w * np.where(usable, values, 0.0)
    corr = np.asarray(rho, dtype=np.float64)[np.abs(x[:, None] - x[None, :]).astype(np.int64)]
    wn = sliding_window_view(np.concatenate([np.zeros(h), w * noise, np.zeros(h)]), 2 * h + 1)
    # the noise variance at every sample below GRID_MIN samples, else on every ⌈h/2⌉-th
    # sample (and the last), linear in between
    at = np.arange(n) if n < GRID_MIN else np.unique(np.r_[np.arange(0, n, max(1, (h + 1) // 2)), n - 1])
    noise_var = np.empty(at.size)
    with np.errstate(invalid="ignore"):
        smoothed = sum(ck * _local_sums(wv, kk) for ck, kk in zip(c, kx, strict=False))
        for s in range(0, at.size, _BLOCK):
            rows = at[s:s + _BLOCK]
            f = wn[rows] * kern * (c[0][rows, None] + x * (c[1][rows, None] + x * c[2][rows, None]))
            noise_var[s:s + _BLOCK] = np.einsum("bx,bx->b", f @ corr, f)
    if at.size < n:
        noise_var = np.interp(np.arange(n), at, np.nan_to_num(noise_var, nan=np.inf))
    smoothed_se = np.sqrt(np.maximum(noise_var, 0.0) + b * b)
    # the sample keeps its own value where the smoothed one is not better determined (the
    # regression extrapolating from far, imprecise samples) or differs from it by more than its
    # noise explains (2 × its noise se: the smoothing's own bias where τ changes fast against
    # the noise, e.g. on clean, coarsely sampled curves)
    with np.errstate(invalid="ignore"):
        ok = usable & np.isfinite(smoothed) & (smoothed_se < se) & (np.abs(smoothed - values) <= 2.0 * noise)
    out[ok] = smoothed[ok]
    out_se[ok] = smoothed_se[ok]
    return out, out_se


def smoothed_torsion(tau: np.ndarray, tau_se: np.ndarray, tau_bias: np.ndarray, tau_spec: Spec,
                     edge: int) -> tuple[np.ndarray, np.ndarray, int]:
    """describe's τ and its se after :func:`smooth_by_precision` with h = :func:`smoothing_half_width`
    of τ's r‴ half-width and ρ from that fit's interior weights.

    Parameters
    ----------
    tau, tau_se : (N,) τ (1/L) and its standard error (1/L) before smoothing.
    tau_bias : (N,) the local bias estimate in ``tau_se`` (1/L; the square root of the τ column
        of :func:`~signature.estimation.uncertainty.standard_errors`' squared-bias part).
    tau_spec : (m, p, 3[, m_e, p_e]) τ's r‴ fit.
    edge : samples at each end flagged ``edge`` (left as they are, :func:`smooth_by_precision`).

    Returns
    -------
    tau, tau_se : (N,) smoothed; h : the half-width used (samples; 0: unchanged copies).
    """
    m, p = int(tau_spec[0]), int(tau_spec[1])
    h = smoothing_half_width(m)
    if h == 0 or tau.shape[0] <= 2 * edge:
        return np.array(tau), np.array(tau_se), 0
    rho = weight_autocorrelation(uniform_weights(m, p, MAX_DERIV)[m][3], 2 * h)
    return (*smooth_by_precision(tau, tau_se, tau_bias, h, rho, edge), h)
