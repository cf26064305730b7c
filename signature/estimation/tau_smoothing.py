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
In describe the sample's own bias estimate b is what enters (not the average Σ a b:
docs/estimation.md), and the smoothing's own squared bias B² (:mod:`.tau_smoothing_bias`) is added:
se² = var + b² + B².
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from trajsig.signature.estimation.polyfit import MAX_DERIV, Spec, uniform_weights
from trajsig.signature.estimation.tau_smoothing_bias import FRACTIONS, choose_half_width
from trajsig.signature.estimation.tau_smoothing_inputs import block_inputs, usable
from trajsig.signature.estimation.tau_smoothing_kernel import (
    min_usable_se,
    smooth_compiled,
    use_kernel,
    window_fits,
)

SMOOTH_FRACTION = 0.35
"""Default half-width fraction of :func:`smoothing_half_width` (describe uses
``tau_smoothing_bias.FRACTIONS`` = (0.5,), one candidate, so its MSE rule is skipped:
:func:`smoothed_torsion`)."""

BLOCK = 8192
"""Samples per block (rounded down to a multiple of the grid step): every temporary of
:func:`smooth_by_precision` is O(block × (2h+1)) or smaller, none of length N."""

COMPILED_BLOCK = 1024
"""Samples per block of the compiled path (its (8, block) sums stay in the L2 cache: 2× faster
than 8192-sample blocks, measured)."""

GRID_MIN = 1024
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


def _kernel_rows(h: int, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """kx (5, 2h+1) = K(x) x^k with K(x) = 1 − (x/(h+1))², and R (2h+1, 2h+1) = ρ(|x − y|)."""
    x = np.arange(-h, h + 1, dtype=np.float64)
    kern = 1.0 - (x / (h + 1)) ** 2
    kx = np.stack([kern * x**k for k in range(5)])
    corr = np.asarray(rho, dtype=np.float64)[np.abs(x[:, None] - x[None, :]).astype(np.int64)]
    return kx, corr


@lru_cache(maxsize=64)
def _tau_rows(m: int, p: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_kernel_rows` of half-width h with ρ of τ's interior r‴ weights (m, p), cached."""
    kx, corr = _kernel_rows(h, weight_autocorrelation(uniform_weights(m, p, MAX_DERIV)[m][3], 2 * h))
    kx.flags.writeable = corr.flags.writeable = False
    return kx, corr


def smooth_by_precision(values: np.ndarray, se: np.ndarray, bias: np.ndarray, half_width: int,
                        rho: np.ndarray, edge: int = 0, *, in_place: bool = False,
                        smoothing_bias2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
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
    in_place : write the results into ``values`` and ``se`` (float64 arrays) instead of copies.
    smoothing_bias2 : (N,) the smoothing's own squared bias B² (1/L²,
        :func:`~signature.estimation.tau_smoothing_bias.smoothing_bias2`), added to the smoothed
        value's variance (and so to the comparison with the sample's own se); None: 0.

    Returns
    -------
    smoothed, smoothed_se : (N,) each, in the units of ``values``; a sample without a weighted
    neighbour keeps its value and se.
    """
    values = np.asarray(values, dtype=np.float64)
    se = np.asarray(se, dtype=np.float64)
    out, out_se = (values, se) if in_place else (values.copy(), se.copy())
    h = int(half_width)
    if h > 0:
        extra = (np.zeros(values.shape[0]) if smoothing_bias2 is None
                 else np.asarray(smoothing_bias2, dtype=np.float64))
        _smooth(values, se, np.asarray(bias, dtype=np.float64), extra, h, *_kernel_rows(h, rho), edge,
                out, out_se)
    return out, out_se


def _smooth(values: np.ndarray, se: np.ndarray, bias: np.ndarray, extra2: np.ndarray, h: int,
            kx: np.ndarray, corr: np.ndarray, edge: int, out: np.ndarray, out_se: np.ndarray) -> None:
    """:func:`smooth_by_precision` by blocks into ``out``, ``out_se`` (which may be ``values``,
    ``se``: each block's results are written once the next block has read its inputs)."""
    n = values.shape[0]
    step = 1 if n < GRID_MIN else max(1, (h + 1) // 2)
    block = step * max(1, BLOCK // step)
    if use_kernel(n, 2 * h + 1):
        se_min = min_usable_se.compiled()(values, se, edge)
        if np.isfinite(se_min):
            sub = step * max(1, COMPILED_BLOCK // step)
            smooth_compiled.compiled()(values, se, bias, extra2, h, kx, corr, edge, se_min, step, sub, out,
                                       out_se)
        return
    se_min = min((float(np.min(se[s:s + block], where=usable(values, se, s, s + block, edge),
                                initial=np.inf)) for s in range(0, n, block)), default=np.inf)
    if not np.isfinite(se_min):  # no usable sample
        return
    pending = None  # the previous block's results
    for s in range(0, n, block):
        e = min(s + block, n)
        e_fit = min(e + 1, n) if step > 1 else e  # the next block's first grid sample too
        w, wv, wn, use, b, noise = block_inputs(values, se, bias, s - h, e_fit + h, edge, se_min)
        value, value_se = values[s:e].copy(), se[s:e].copy()
        if pending is not None:
            _write(out, out_se, *pending)
        at = None
        if step > 1:
            at = np.arange(0, e_fit - s, step)
            if e == n and at[-1] != n - 1 - s:
                at = np.r_[at, n - 1 - s]
        fits = np.empty((4, e_fit - s))
        noise_var = np.empty(e_fit - s if at is None else at.size)
        window_fits(w, wv, wn, kx, corr, at, fits, noise_var)
        if at is not None:
            noise_var = np.interp(np.arange(e - s), at, np.nan_to_num(noise_var, nan=np.inf))
        k, own = e - s, min(h, s)  # the block's samples in the inputs start at ``own``
        use, b, noise = use[own:own + k], b[own:own + k], noise[own:own + k]
        smoothed = fits[3, :k]
        with np.errstate(invalid="ignore"):
            smoothed_se = np.sqrt(np.maximum(noise_var[:k], 0.0) + b**2 + extra2[s:e])
            # the sample keeps its own value where the smoothed one is not better determined
            # (the regression extrapolating from far, imprecise samples) or differs from it by
            # more than its noise explains (2 × its noise se: the smoothing's own bias where τ
            # changes fast against the noise, e.g. on clean, coarsely sampled curves)
            ok = (use & np.isfinite(smoothed) & (smoothed_se < value_se)
                  & (np.abs(smoothed - value) <= 2.0 * noise))
        pending = (s, ok, smoothed[ok], smoothed_se[ok])
    _write(out, out_se, *pending)


def _write(out: np.ndarray, out_se: np.ndarray, start: int, ok: np.ndarray, value: np.ndarray,
           value_se: np.ndarray) -> None:
    """Block results into ``out`` and ``out_se`` at samples start + where(ok)."""
    at = start + np.flatnonzero(ok)
    out[at] = value
    out_se[at] = value_se


def smoothed_torsion(tau: np.ndarray, tau_se: np.ndarray, tau_bias: np.ndarray, tau_spec: Spec,
                     edge: int) -> int:
    """describe's τ and its se smoothed in place by :func:`smooth_by_precision` with
    h = round(f·m_τ) (f = 0.5, the one candidate of ``tau_smoothing_bias.FRACTIONS``, so the MSE
    rule of :func:`~signature.estimation.tau_smoothing_bias.choose_half_width` is skipped; with
    several candidates it would choose among them),
    ρ from τ's interior r‴ weights, and the smoothing's own squared bias B² of that h in the se.

    Parameters
    ----------
    tau, tau_se : (N,) float64 τ (1/L) and its standard error (1/L), overwritten.
    tau_bias : (N,) the local bias estimate in ``tau_se`` (1/L; the square root of the τ part
        of :func:`~signature.estimation.uncertainty.standard_errors`' ``bias_channel``).
    tau_spec : (m, p, 3[, m_e, p_e]) τ's r‴ fit.
    edge : samples at each end flagged ``edge`` (left as they are, :func:`smooth_by_precision`).

    Returns
    -------
    h : the half-width used (samples; 0: τ and its se unchanged).
    """
    m, p = int(tau_spec[0]), int(tau_spec[1])
    if tau.shape[0] <= 2 * edge or smoothing_half_width(m, min(FRACTIONS)) == 0:
        return 0
    h, b2 = choose_half_width(tau, tau_se, tau_bias, m, lambda hh: _tau_rows(m, p, hh)[1], edge)
    if h == 0:
        return 0
    _smooth(tau, tau_se, tau_bias, b2, h, *_tau_rows(m, p, h), edge, tau, tau_se)
    return h
