"""Per-sample standard errors of the polyfit invariants (first-order / delta method).

Every derivative estimate of :func:`signature.estimation.polyfit.fit_columns` is linear in the
positions: column k at sample i is Σ_l W[i, k, l] x_l (the same weights for x, y and z;
:func:`signature.estimation.linear_weights.column_weights`). For white, isotropic position noise
of standard deviation σ per coordinate the derivative errors are Gaussian with covariance
cov(δd_a, δd_b) = σ² ⟨W_a, W_b⟩ I₃ (the Gram matrix ⟨W_a, W_b⟩ includes the correlation of
different orders and windows). Each invariant f(r′, r″, r‴, r⁗) (docs/estimation.md, polyfit;
κ = |r′×r″|/|r′|³ etc.) is linearised at the estimate: var f ≈ σ² Σ_ab ⟨W_a, W_b⟩ (∇_a f · ∇_b f),
with the gradients ∇_a f (3-vectors) written out analytically
(:mod:`signature.estimation.delta_method`).

The linearisation fails where the invariant is strongly nonlinear on the scale of the noise:
τ = (r′×r″)·r‴/|r′×r″|² when |r′×r″| is not well above its own noise (κ → 0, stops), where the
error distribution of τ has heavy tails; the describe rule ``max_rel_se`` marks τ undefined
there. The fit's bias is not in the delta method: :mod:`signature.estimation.bias_term`
estimates its square for κ and τ (bench/results/uncertainty.md measures the calibration).

Units: the standard errors are in the channel's units (κ, τ: 1/L; κ_s, τ_s: 1/L²; speed L/s).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from trajsig.signature.estimation.bias_term import bias_at, local_positions, projected_bias2, reference_spec
from trajsig.signature.estimation.delta_method import delta_var, same_views
from trajsig.signature.estimation.polyfit import Spec, is_uniform, span
from trajsig.signature.estimation.se_gram import invariant_var_at, uniform_gram
from trajsig.signature.estimation.se_grid import (
    fast_change,
    grid_end,
    grid_samples,
    grid_step,
    interpolate_grid,
    take_grid,
)

SHARED_GRAM_MIN = 4096
"""Above this many evaluated samples :func:`invariant_var` passes the interior with its one
shared Gram matrix (scalar coefficients) and the edge samples separately; below, one pass over
all of them with a Gram matrix per sample costs less than three passes."""


def invariant_var(t: np.ndarray, derivs: np.ndarray | Sequence[np.ndarray], specs: Sequence[Spec],
                  sigma: float, step: int = 1, close: bool = False,
                  uniform: bool | None = None) -> np.ndarray:
    """Delta-method variances of κ, κ_s, τ, τ_s and speed, (5, b) (C-contiguous rows), at the samples
    :func:`~signature.estimation.se_grid.grid_samples` (N, R, ``step``, ``close``)
    (R = :func:`span`; step 1: every sample, b = N).

    Args:
        t: (N,) times, s (``step`` > 1 only for uniform times).
        derivs: (N, 5, 3) the derivative estimates the invariants were computed from, columns
            [r′, r″, r‴, r⁗, r‴ used for τ] (L/s^j), or those five (N, 3) arrays.
        specs: the five :data:`~signature.estimation.polyfit.Spec` that produced those columns.
        sigma: position-noise σ per coordinate, L.
        step, close: the grid (:func:`~signature.estimation.se_grid.grid_samples`).
        uniform: whether ``t`` is uniform (:func:`~signature.estimation.polyfit.is_uniform`), if
            the caller knows; None: tested here.
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    d = [derivs[:, k] for k in range(5)] if isinstance(derivs, np.ndarray) else list(derivs)
    big = span(specs)
    uniform = is_uniform(t) if uniform is None else uniform
    gram = uniform_gram(specs, (t[-1] - t[0]) / (n - 1)) if n > 2 * big + 1 and uniform else None
    at = grid_samples(n, big, step, close)
    if gram is None or at.size <= SHARED_GRAM_MIN:  # short: one pass with a Gram matrix per sample
        return invariant_var_at(t, d, specs, sigma, at, gram)
    # the regular interior grid shares one Gram matrix; the edge samples (and the closing
    # interior sample) are passed with their own rows
    out = np.empty((5, at.size))
    end = grid_end(n, big, close)
    k = at.size - big - (n - end)
    parts = ((slice(0, big), slice(0, big), gram[:, :, :big]),
             (slice(big, end, step), slice(big, big + k), gram[:, :, big]),
             (slice(end, n), slice(big + k, at.size), gram[:, :, big + 1 - int(close):]))
    for src, dst, g in parts:
        delta_var(same_views(d, src), g, sigma, out[:, dst])
    return out


GRID_MIN = 1500
"""From this many samples on :func:`standard_errors` uses the grid; below, evaluating every
sample costs less than the grid's fixed overhead (a timing loop, scaled helix, load ~10, grid /
every sample: 100 samples 3.2 / 2.3 ms, 1000: 3.3 / 3.1 ms, 2000: 3.7 / 4.9 ms, 2·10⁴: 10.6 /
15.3 ms) and the values are exactly those of every sample."""

BiasTerm = tuple[int, np.ndarray, np.ndarray, Spec, float]
"""A squared-bias term of :func:`standard_errors`: (channel k of the (·, 5) standard errors,
axis (N, 3), scale (N,), fit spec, margin), the arguments of :func:`projected_bias2`."""


def standard_errors(t: np.ndarray, xyz: np.ndarray, derivs: Sequence[np.ndarray], specs: Sequence[Spec],
                    bias: Sequence[BiasTerm], sigma: float, bias_factor: float = 1.0,
                    step: int | None = None,
                    bias_channel: int | None = None) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(N, 5) standard errors of κ, κ_s, τ, τ_s and speed: the delta method
    (:func:`invariant_var`) with the squared-bias terms ``bias`` × ``bias_factor`` added to the
    variances of their channels (a NaN bias counts as 0). Uniform times: the delta method on
    the grid of :mod:`signature.estimation.se_grid` (closed: its last interior sample too) and
    every sample of its fast-changing intervals, the variances interpolated linearly in between;
    a bias term on the same grid is added there, one on another grid is interpolated from its
    own (the values of evaluating every sample, up to the interpolation of the delta method).

    Args:
        t: (N,) times, s; xyz: (N, 3) positions, L.
        derivs: the five (N, 3) derivative columns of :func:`invariant_var`; specs: their specs.
        bias: the bias terms (:data:`BiasTerm`).
        sigma: position-noise σ per coordinate, L.
        bias_factor: the weight of the squared-bias terms.
        step: the delta method's grid step (samples); None: :func:`grid_step` of the smallest
            half-width of ``specs`` from :data:`GRID_MIN` samples on, 1 below; 1 evaluates every
            sample (the reference).
        bias_channel: also return the squared-bias part of this channel's variance (0..4).

    Returns:
        se (N, 5), a transposed view of C-contiguous (5, N) rows (each channel's column is
        contiguous); with ``bias_channel`` k also b2 (N,): the squared-bias terms ×
        ``bias_factor`` in se[:, k]² at each sample (interpolated like the variances; 0 for a
        channel without one), so that se[:, k]² − b2 is the delta-method part.
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    big = span(specs)
    if step is None:
        step = grid_step(min(int(s[0]) for s in specs)) if n >= GRID_MIN else 1
    uniform = is_uniform(t)
    step = step if n > 2 * big + 1 and uniform else 1
    at = grid_samples(n, big, step, close=True)
    step = step if at.size < n else 1
    var = invariant_var(t, derivs, specs, sigma, step, close=True, uniform=uniform)  # (5, b)
    # the bias terms are linear in between; the speed's variance σ²·G₀₀ is one constant on the
    # regular grid, never a fast change
    extra = fast_change(at, var[:4]) if step > 1 else at[:0]
    local = local_positions(xyz)
    b2s = projected_bias2(t, local, [term[1:] for term in bias], sigma, uniform)
    grids = [(k, at_b, b2, scale, spec) for (k, _, scale, spec, _), (at_b, b2) in zip(bias, b2s, strict=True)]
    apart = []  # the bias terms on another grid: interpolated from their own to every sample
    b2_grid = None if bias_channel is None else np.zeros(var.shape[1])  # the bias part of ``var``
    for k, at_b, b2, scale, spec in grids:
        if step == 1 or (grid_step(int(spec[0])) == step and span([spec, reference_spec(spec)]) == big):
            # the scale's finite flags gathered (1 byte a sample), not the scale itself
            add = bias_factor * bias_at(at, at_b, b2, take_grid(np.isfinite(scale), big, step, close=True))
            var[k] += add
            if k == bias_channel:
                b2_grid += add
        else:
            apart.append((k, bias_factor * bias_at(np.arange(n), at_b, b2, np.isfinite(scale))))
    if step == 1:
        se = np.sqrt(var, out=var).T
        return (se, b2_grid) if b2_grid is not None else se
    # the square roots taken while interpolating, unless a bias term must be added first
    out = interpolate_grid(var, n, big, step, close=True, root=not apart)
    b2_out = interpolate_grid(b2_grid, n, big, step, close=True) if b2_grid is not None else None
    if apart:
        for k, b2_all in apart:
            out[k] += b2_all
            if k == bias_channel:
                b2_out += b2_all
        np.sqrt(out, out=out)
    if extra.size:  # every sample of those intervals evaluated: exact there
        gram = uniform_gram(specs, (t[-1] - t[0]) / (n - 1))
        ve = invariant_var_at(t, derivs, specs, sigma, extra, gram)
        be = np.zeros(ve.shape)
        for k, at_b, b2, scale, _ in grids:
            be[k] += bias_factor * bias_at(extra, at_b, b2, np.isfinite(scale[extra]))
        ve += be
        out[:, extra] = np.sqrt(ve, out=ve)
        if b2_out is not None:
            b2_out[extra] = be[bias_channel]
    return (out.T, b2_out) if b2_out is not None else out.T
