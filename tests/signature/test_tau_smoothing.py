"""The precision-weighted τ smoothing (signature.estimation.tau_smoothing): exactness, weighting,
standard errors against analytic cases and Monte Carlo, and its effect on describe's τ."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature import curves
from trajsig.signature.estimation import tau_smoothing, tau_smoothing_kernel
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


def _case(n: int, seed: int, h: int = 5) -> tuple[np.ndarray, ...]:
    """τ-like values (a smooth curve plus noise) with se varying 100× along the samples, NaN
    runs (undefined τ), a zero and an infinite se, and a bias part; ρ of an r‴ fit."""
    rng = np.random.default_rng(seed)
    i = np.arange(n, dtype=float)
    se = 1e-2 * 10.0 ** (1.0 + np.sin(i / 37.0) + 0.2 * rng.uniform(-1, 1, n))
    values = np.sin(i / 50.0) + se * rng.normal(size=n)
    values[n // 3:n // 3 + 4] = np.nan
    se[n // 2], se[n // 2 + 7] = 0.0, np.inf
    bias = se * rng.uniform(0.0, 0.6, n)
    bias[::11] = np.nan
    rho = weight_autocorrelation(uniform_weights(3 * h, 5, 4)[3 * h][3], 2 * h)
    return values, se, bias, rho


def _dense_reference(values: np.ndarray, se: np.ndarray, bias: np.ndarray, h: int, rho: np.ndarray,
                     edge: int, bias2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """smooth_by_precision's contract sample by sample: the weighted quadratic (linear,
    constant) fit by an explicit solve, its noise variance aᵀRa (plus the smoothing's squared
    bias ``bias2``) and the keep rule."""
    n = values.size
    use = np.isfinite(values) & np.isfinite(se) & (se > 0)
    use[:edge] = False
    use[n - edge:] = False
    b = np.where(use, np.minimum(np.nan_to_num(bias), se), 0.0)
    noise = np.where(use, np.sqrt(np.maximum(se**2 - b**2, 0.0)), 0.0)
    x = np.arange(-h, h + 1.0)
    out, out_se = values.copy(), se.copy()
    for i in range(n):
        j = i + x.astype(int)
        inside = (j >= 0) & (j < n)
        wk = np.zeros(x.size)
        with np.errstate(divide="ignore"):
            wk[inside] = np.where(use[j[inside]], 1.0 / se[j[inside]] ** 2, 0.0)
        wk *= 1.0 - (x / (h + 1)) ** 2
        if not use[i] or wk.sum() == 0:
            continue
        for deg in (2, 1, 0):
            basis = np.vander(x, deg + 1, increasing=True)
            m = basis.T @ (wk[:, None] * basis)
            if deg == 0 or np.linalg.det(m) > 1e-9 * np.prod(np.diag(m)):
                break
        a = wk * (basis @ np.linalg.solve(m, np.eye(deg + 1)[0]))  # the regression weights
        vals = np.where(wk > 0, values[j.clip(0, n - 1)], 0.0)
        sm = a @ vals
        f = a * np.where(inside, noise[j.clip(0, n - 1)], 0.0)
        extra = 0.0 if bias2 is None else bias2[i]
        corr = rho[np.abs(x[:, None] - x[None, :]).astype(int)]
        sm_se = np.sqrt(max(f @ corr @ f, 0.0) + b[i] ** 2 + extra)
        if sm_se < se[i] and abs(sm - values[i]) <= 2 * noise[i]:
            out[i], out_se[i] = sm, sm_se
    return out, out_se


@pytest.mark.parametrize("with_bias2", [False, True])
@pytest.mark.parametrize("compiled", [False, True])
def test_smoothing_matches_a_dense_reference(monkeypatch: pytest.MonkeyPatch, compiled: bool,
                                             with_bias2: bool) -> None:
    """Both implementations (numpy windows; the compiled kernel) against an explicit per-sample
    solve below GRID_MIN (the noise variance at every sample), with and without the smoothing's
    own squared bias in the se (and so in the keep rule): values and se to 1e-12."""
    monkeypatch.setattr(tau_smoothing_kernel, "MIN_WORK", 0 if compiled else 10**18)
    values, se, bias, rho = _case(400, 1)
    b2 = (0.3 * se * np.random.default_rng(5).uniform(0, 1, se.size)) ** 2 if with_bias2 else None
    if b2 is not None:
        b2[~np.isfinite(b2)] = 0.0
    out, out_se = smooth_by_precision(values, se, bias, 5, rho, edge=6, smoothing_bias2=b2)
    ref, ref_se = _dense_reference(values, se, bias, 5, rho, 6, b2)
    assert 0.5 * values.size < np.sum(out != values) < values.size  # most samples smoothed, not all
    np.testing.assert_array_equal(np.isnan(out), np.isnan(values))
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out_se, ref_se, rtol=1e-12, atol=0)


@pytest.mark.parametrize("n", [5000, 30_011])
def test_compiled_and_numpy_paths_agree_on_the_grid(monkeypatch: pytest.MonkeyPatch, n: int) -> None:
    """From GRID_MIN on (noise variance on the grid, interpolated; several blocks of either
    path, the last one partial) the compiled kernel, the numpy path, in place or into copies,
    and any block size give the same values and se to 1e-12 (relative)."""
    values, se, bias, rho = _case(n, 2, h=7)
    b2 = np.where(np.isfinite(se) & (np.arange(n) % 3 == 0), (0.2 * se) ** 2, 0.0)  # the smoothing bias²
    results = []
    for min_work, block in ((10**18, 8192), (0, 8192), (10**18, 700), (0, 700)):
        monkeypatch.setattr(tau_smoothing_kernel, "MIN_WORK", min_work)
        monkeypatch.setattr(tau_smoothing, "BLOCK", block)
        monkeypatch.setattr(tau_smoothing, "COMPILED_BLOCK", block // 2)
        results.append(smooth_by_precision(values, se, bias, 7, rho, edge=20, smoothing_bias2=b2))
    v, s = values.copy(), se.copy()
    smooth_by_precision(v, s, bias, 7, rho, edge=20, in_place=True, smoothing_bias2=b2)
    results.append((v, s))
    ref, ref_se = results[0]
    assert np.sum(ref != values) > 0.5 * n
    for out, out_se in results[1:]:
        np.testing.assert_array_equal(np.isnan(out), np.isnan(ref))
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out_se, ref_se, rtol=1e-12)


def test_describe_of_a_short_curve_does_not_import_numba() -> None:
    """The smoothing of a 200-sample describe runs on numpy (start-up: numba's import ~0.5 s)."""
    import subprocess
    import sys

    code = ("import sys, numpy as np; from trajsig.signature import curves; "
            "from trajsig.signature.estimation.describe import describe; "
            "from trajsig.signature.trajectory import Trajectory; c = curves.helix(n=200); "
            "s = describe(Trajectory(c.t, c.xyz + np.random.default_rng(0).normal(0, 1e-3, c.xyz.shape))); "
            "print(s.params['tau_smoothing_half_width'] > 0, 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "False"]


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


@functools.lru_cache(maxsize=1)
def _bump_99_error() -> float:
    """The median τ error of describe on bump N = 99 at noise 5e-4 over bench_uncertainty's 128
    draws (seeds 1000 …; ~1 s)."""
    return _median_tau_error(_bump(99), 5e-4, 128)


def test_smoothing_keeps_noisy_bump_torsion_at_its_measured_level(monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 13's noisy τ figure (median interior error / K, noise 5e-4 × extent) on the held-out
    bump family at N = 99 over bench_uncertainty's 128 draws: 3.07e-2 with the smoothing (h =
    0.5 m_τ with B²; bootstrap scatter of the median 0.10e-2; 3.15e-2 at h = 0.35 m_τ before);
    the guard fails if it gets worse by more than about that scatter. Without the smoothing
    3.71e-2 on the first 4 draws (4.20e-2 over 8). (Over the first 4 draws alone the smoothing
    gives 2.62e-2, 16: 2.91e-2, 64: 3.05e-2: few draws looked inside the 3e-2 target.)"""
    assert 2.5e-2 <= _bump_99_error() <= 3.15e-2
    monkeypatch.setattr(tau_smoothing, "smoothing_half_width", lambda m, fraction=0.35: 0)
    assert _median_tau_error(_bump(99), 5e-4, 4) > 3.5e-2


@pytest.mark.xfail(strict=True, reason="issue 13's τ ≤ 3e-2 × K target on bump N = 99 is not met: "
                   "3.07e-2 over 128 draws (bench/results/uncertainty.md)")
def test_noisy_bump_99_torsion_meets_the_target() -> None:
    """The target itself: median τ error ≤ 3e-2 × K on bump N = 99, noise 5e-4, 128 draws."""
    assert _bump_99_error() <= 3e-2


def test_half_width_rule_brings_bump_180_inside_the_target() -> None:
    """The same figure at N = 180: over bench_uncertainty's 128 draws 2.76e-2 ± 0.06e-2 (the
    scatter of the median over the draws) with h = 0.5 m_τ and the smoothing's bias term
    (tau_smoothing_bias), 2.94e-2 ± 0.10e-2 with h = 0.35 m_τ before (3.01e-2 over its first 8
    draws), 3.81e-2 without smoothing (8 draws). Over these 16 draws: 2.74e-2."""
    assert _median_tau_error(_bump(180), 5e-4, 16) <= 3e-2


def test_noise_free_torsion_keeps_its_accuracy() -> None:
    """The smoothing's own bias is of third order: noise-free τ stays ≤ 1e-3 × K (measured
    ≤ 5e-5 on bench_uncertainty's families) on a curve whose τ changes fast."""
    c = _bump(99)
    k = max(np.abs(c.kappa).max(), np.abs(c.tau).max())
    s = describe(Trajectory(c.t, c.xyz))
    assert s.params["tau_smoothing_half_width"] > 0
    assert np.nanmedian(np.abs(s.tau - c.tau)[5:-5]) / k <= 1e-4


STORED = {  # (n, seed, h): digest of the compiled path's outputs, smoothed samples, Σ τ (numpy path)
    (5000, 5, 7): ("8d536296dd84ac5d", 3943, 8.48142839325736),
    (700, 3, 5): ("013d3a62938b7ea5", 568, 50.65086966456409),
}
"""Outputs of main b428451 (before session 10's speed-ups of the kernel and of the numpy path's
work arrays), edge 10: the first 16 hex digits of sha256(smoothed bytes + se bytes) of the
compiled path, the number of samples either path changes, and Σ of the numpy path's smoothed
values (rounding of numpy's SIMD reductions may depend on the CPU, so that path is held to 1e-13)."""


@pytest.mark.parametrize("key", sorted(STORED))
def test_outputs_are_the_stored_ones(monkeypatch: pytest.MonkeyPatch, key: tuple[int, int, int]) -> None:
    """The speed work keeps the bits: the compiled path's outputs hash to main b428451's, the numpy
    path changes the same samples and agrees to 1e-13 (the grid from 4096 samples: n = 5000)."""
    import hashlib

    n, seed, h = key
    digest, changed, total = STORED[key]
    values, se, bias, rho = _case(n, seed, h)
    for min_work in (10**18, 0):  # numpy, compiled
        monkeypatch.setattr(tau_smoothing_kernel, "MIN_WORK", min_work)
        out, out_se = smooth_by_precision(values, se, bias, h, rho, edge=10)
        assert int(np.sum(out != values)) == changed
        if min_work == 0:
            assert hashlib.sha256(out.tobytes() + out_se.tobytes()).hexdigest()[:16] == digest
        else:
            assert float(np.nansum(out)) == pytest.approx(total, rel=1e-13, abs=0)


@pytest.mark.parametrize("n", [1, 7, 8, 9, 203, 2001, 2003])
def test_window_sums_are_the_sliding_window_product(n: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The blocked Toeplitz product gives the windows' sums Σ_x k[f, x] src[i + x] (to rounding:
    another order of the same additions), including the L mod 8 outputs after the last row."""
    from numpy.lib.stride_tricks import sliding_window_view

    monkeypatch.setattr(tau_smoothing_kernel, "TOEPLITZ_MIN", 1)  # the blocked product at every n
    kx, _ = tau_smoothing._kernel_rows(14, np.ones(29))
    src = np.random.default_rng(n).uniform(-1.0, 1.0, n + 28)
    want = sliding_window_view(src, 29) @ kx.T
    got = tau_smoothing_kernel.window_sums(src, kx, np.empty((n, 5)))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14 * np.abs(want).max())
    explicit = np.array([[np.dot(kx[f], src[i:i + 29]) for f in range(5)] for i in range(n)])
    np.testing.assert_allclose(got, explicit, rtol=0, atol=1e-14 * np.abs(want).max())


@pytest.mark.parametrize("shape", [(2008,), (2076, 1), (0,)])
def test_window_sums_refuse_a_short_or_2d_input(shape: tuple[int, ...]) -> None:
    """An input shorter than outputs + window − 1 (the strided view would read past it: 2048
    outputs, 29 taps, 2008 samples gave sums of 20, 19, 18 instead of an error) or not 1-D
    raises instead of returning wrong sums."""
    kx, _ = tau_smoothing._kernel_rows(14, np.ones(29))
    with pytest.raises(ValueError, match="window_sums needs a 1-D input of at least 2076 samples"):
        tau_smoothing_kernel.window_sums(np.ones(shape), kx, np.empty((2048, 5)))

