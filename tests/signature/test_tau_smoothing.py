"""The precision-weighted τ smoothing (signature.estimation.tau_smoothing): exactness, weighting,
standard errors against analytic cases and Monte Carlo, and its effect on describe's τ."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature import curves
from trajsig.signature.estimation import tau_smoothing
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.estimation.polyfit import uniform_weights
from trajsig.signature.estimation.tau_smoothing import (
    smooth_by_precision,
    smoothing_half_width,
    weight_autocorrelation,
)
from trajsig.signature.trajectory import Trajectory

N = 60


def test_weight_autocorrelation_of_a_known_row() -> None:
    np.testing.assert_allclose(weight_autocorrelation(np.array([1.0, 2.0, 1.0]), 4),
                               [1.0, 4.0 / 6.0, 1.0 / 6.0, 0.0, 0.0])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 8))
def test_a_quadratic_is_reproduced_whatever_the_weights(seed: int, h: int) -> None:
    """Local quadratic regression is exact on a quadratic for any se pattern spanning up to
    10⁴ in precision (at least 3 samples in every window, the ends included)."""
    rng = np.random.default_rng(seed)
    i = np.arange(N, dtype=float)
    values = 0.3 - 0.02 * i + 4e-4 * i * i
    se = 10.0 ** rng.uniform(-1, 1, N)
    out, _ = smooth_by_precision(values, se, np.zeros(N), h, np.ones(2 * h + 1))
    np.testing.assert_allclose(out, values, rtol=0, atol=1e-9)


def test_an_imprecise_sample_borrows_from_its_neighbours() -> None:
    """A τ 1.5 se off with a 100× larger se than its neighbours is pulled back to their line
    (moving them by only ~1e-4 × its error); one 40 se off (no noise explains it: the
    smoothing's own bias, or an outlier) keeps its value; NaN (undefined) stays NaN and does
    not contaminate; the first and last ``edge`` samples are left alone."""
    line = np.linspace(0.1, 0.4, N)
    values, se = line.copy(), np.full(N, 1e-3)
    values[30], se[30] = line[30] + 0.15, 0.1
    values[45], se[45] = line[45] + 4.0, 0.1
    values[10] = np.nan
    values[:3] += 0.01
    out, out_se = smooth_by_precision(values, se, np.zeros(N), 4, np.ones(9), edge=3)
    assert abs(out[30] - line[30]) < 1e-3 and out_se[30] < 2e-3
    assert out[45] == values[45] and out_se[45] == se[45]
    assert np.isnan(out[10]) and np.all(np.isfinite(np.delete(out, 10)))
    np.testing.assert_array_equal(out[:3], values[:3])
    np.testing.assert_allclose(np.delete(out, [10, 30, 45]), np.delete(values, [10, 30, 45]), atol=5e-4)
    np.testing.assert_allclose(out[11:20], line[11:20], atol=1e-12)


def test_standard_error_limits() -> None:
    """Equal se: fully correlated noise (ρ ≡ 1) keeps the se; independent noise (ρ = δ) gives
    √Σa² × se < se; a pure bias part (bias = se) is kept as the sample's own."""
    values = np.zeros(N)
    se = np.full(N, 0.01)
    h = 5
    _, full = smooth_by_precision(values, se, np.zeros(N), h, np.ones(2 * h + 1))
    _, indep = smooth_by_precision(values, se, np.zeros(N), h, np.r_[1.0, np.zeros(2 * h)])
    _, biased = smooth_by_precision(values, se, se, h, np.r_[1.0, np.zeros(2 * h)])
    np.testing.assert_allclose(full, 0.01, rtol=1e-9)
    assert np.all(indep[h:-h] < 0.006) and np.all(indep > 0)
    np.testing.assert_allclose(biased, 0.01, rtol=1e-9)
    out, out_se = smooth_by_precision(values, se, np.zeros(N), 0, np.ones(1))
    np.testing.assert_array_equal(out, values)
    np.testing.assert_array_equal(out_se, se)


def test_monte_carlo_of_the_smoothed_standard_error() -> None:
    """White noise through a fit's r‴ weights (so neighbours are correlated like τ's fit):
    the smoothed value's se against its standard deviation over 400 draws, per sample."""
    rng = np.random.default_rng(3)
    m, p, n, h = 12, 7, 120, smoothing_half_width(12)
    taps = uniform_weights(m, p, 4)[m][3]
    scale = 1.0 + 0.8 * np.sin(np.linspace(0, 3, n - 2 * m))  # se varying along the curve
    draws, ses = [], []
    for _ in range(400):
        e = np.convolve(rng.normal(size=n), taps[::-1], mode="valid") / np.linalg.norm(taps)
        se = scale.copy()
        out, out_se = smooth_by_precision(e * scale, se, np.zeros(se.size), h,
                                          weight_autocorrelation(taps, 2 * h))
        draws.append(out)
        ses.append(out_se)
    ratio = np.median(ses, axis=0) / np.std(draws, axis=0)
    assert 0.9 <= np.median(ratio) <= 1.1
    assert np.all((ratio > 0.75) & (ratio < 1.3))
    # ignoring the correlation (independent errors) would understate it
    _, naive = smooth_by_precision(np.zeros(scale.size), scale, np.zeros(scale.size), h,
                                   np.r_[1.0, np.zeros(2 * h)])
    assert np.median(naive / np.std(draws, axis=0)) < 0.8


def _bump(n: int) -> curves.CurveTruth:
    """bench_uncertainty's held-out 'bump' family (min-jerk, zero speed at the ends)."""
    return curves.frenet_serret_curve(
        lambda s: (0.5 + 0.8 * np.exp(-(((s - 6) / 2) ** 2)), -0.4 * (s - 6) * np.exp(-(((s - 6) / 2) ** 2))),
        lambda s: (0.5 * np.tanh((s - 6) / 3), (0.5 / 3) / np.cosh((s - 6) / 3) ** 2), 12.0, n=n,
        duration=3.0, beta=1.0)


def _median_tau_error(c: curves.CurveTruth, noise: float, seeds: int) -> float:
    k = max(np.abs(c.kappa).max(), np.abs(c.tau).max())
    sigma = noise * extent(c.xyz)
    meds = []
    for seed in range(seeds):
        noise_draw = np.random.default_rng(1000 + seed).normal(0.0, sigma, c.xyz.shape)
        s = describe(Trajectory(c.t, c.xyz + noise_draw))
        meds.append(np.nanmedian(np.abs(s.tau - c.tau)[5:-5]) / k)
    return float(np.median(meds))


def test_smoothing_brings_noisy_bump_torsion_inside_the_target(monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 13's noisy τ figure (≤ 3e-2 × K, median interior error, noise 5e-4 × extent) on the
    held-out bump family at N = 99: 2.88e-2 with the smoothing (bench_uncertainty's 8 draws),
    4.20e-2 without; these 4 draws 2.97e-2 and 3.71e-2."""
    c = _bump(99)
    assert _median_tau_error(c, 5e-4, 4) <= 3e-2
    monkeypatch.setattr(tau_smoothing, "smoothing_half_width", lambda m: 0)
    assert _median_tau_error(c, 5e-4, 4) > 3.5e-2


def test_noise_free_torsion_keeps_its_accuracy() -> None:
    """The smoothing's own bias is of third order: noise-free τ stays ≤ 1e-3 × K (measured
    ≤ 5e-5 on bench_uncertainty's families) on a curve whose τ changes fast."""
    c = _bump(99)
    k = max(np.abs(c.kappa).max(), np.abs(c.tau).max())
    s = describe(Trajectory(c.t, c.xyz))
    assert s.params["tau_smoothing_half_width"] > 0
    assert np.nanmedian(np.abs(s.tau - c.tau)[5:-5]) / k <= 1e-4
