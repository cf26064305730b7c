"""The τ smoothing's own bias term and its half-width rule (signature.estimation.tau_smoothing_bias):
the reference differences against explicit solves, the squared bias against Monte Carlo, the rule."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature.estimation import tau_smoothing_bias as tsb
from trajsig.signature.estimation.polyfit import uniform_weights
from trajsig.signature.estimation.tau_smoothing import smooth_by_precision, weight_autocorrelation

M, P = 12, 7  # τ's r‴ fit whose weights set the noise correlation
TAPS = uniform_weights(M, P, 4)[M][3]


def _corr(h: int) -> np.ndarray:
    rho = weight_autocorrelation(TAPS, 2 * h)
    x = np.arange(-h, h + 1)
    return rho[np.abs(x[:, None] - x[None, :])]


def _regression_weights(x: np.ndarray, wk: np.ndarray, deg: int) -> np.ndarray:
    basis = np.vander(x, deg + 1, increasing=True)
    return wk * (basis @ np.linalg.solve(basis.T @ (wk[:, None] * basis), np.eye(deg + 1)[0]))


def _explicit(values, se, h, edge):
    """Per sample by explicit solves: d (quadratic − quartic), v_d and the quadratic's noise variance."""
    n = values.size
    use = np.isfinite(values) & (se > 0) & np.isfinite(se)
    use[:edge] = use[n - edge:] = False
    x = np.arange(-h, h + 1.0)
    corr = _corr(h)
    d, vd, nv = (np.full(n, np.nan) for _ in range(3))
    for i in np.flatnonzero(use):
        j = i + x.astype(int)
        inside = (j >= 0) & (j < n)
        jj = j.clip(0, n - 1)
        ok = inside & use[jj]
        wk = np.where(ok, 1.0 / np.where(ok, se[jj], 1.0) ** 2, 0.0) * (1.0 - (x / (h + 1)) ** 2)
        a2, a4 = _regression_weights(x, wk, 2), _regression_weights(x, wk, 4)
        v = np.where(ok, values[jj], 0.0)
        s = np.where(ok, se[jj], 0.0)
        d[i] = (a2 - a4) @ v
        vd[i] = ((a2 - a4) * s) @ corr @ ((a2 - a4) * s)
        nv[i] = (a2 * s) @ corr @ (a2 * s)
    return d, vd, nv


def test_differences_match_explicit_solves() -> None:
    """d, v_d and the quadratic's noise variance evaluated at every sample, with NaN values, a zero
    se and edge samples, against per-sample least-squares solves: 1e-9."""
    rng = np.random.default_rng(4)
    n, h, edge = 250, 6, 8  # n ≤ EVAL_SAMPLES: every sample evaluated
    se = 0.01 * 10 ** np.sin(np.arange(n) / 23.0)
    values = np.sin(np.arange(n) / 15.0) + se * rng.normal(size=n)
    values[100:104] = np.nan
    se[150] = 0.0
    at = tsb._layout(n, 1, (h + 3,))[0]
    np.testing.assert_array_equal(at, np.arange(n))
    _, *got = tsb.grid_differences(values, se, np.zeros(n), at, [h, h + 3], _corr(h + 3), edge)
    got = [z[0] for z in got]
    want = _explicit(values, se, h, edge)
    for g, r in zip(got, want, strict=True):
        np.testing.assert_array_equal(np.isnan(g), np.isnan(r))
        np.testing.assert_allclose(g, r, rtol=1e-9, atol=1e-9 * np.nanmax(np.abs(r)))
    assert np.isfinite(got[0]).sum() > 0.9 * (n - 2 * edge - 5)


def _draws(truth: np.ndarray, se: np.ndarray, h: int, k: int, seed: int):
    """k noisy copies of ``truth`` (noise through TAPS, so correlated like τ, × se) → B², the
    smoothed values and the exact squared bias of the smoothing (its weights applied to the truth)."""
    rng = np.random.default_rng(seed)
    n = truth.size
    b2s, smoothed = [], []
    for _ in range(k):
        e = np.convolve(rng.normal(size=n + TAPS.size - 1), TAPS[::-1], mode="valid") / np.linalg.norm(TAPS)
        v = truth + se * e
        b2s.append(tsb.smoothing_bias2(v, se, np.zeros(n), h, _corr(h), 0))
        smoothed.append(smooth_by_precision(v, se, np.zeros(n), h, weight_autocorrelation(TAPS, 2 * h))[0])
    x = np.arange(-h, h + 1.0)
    exact = np.full(n, np.nan)
    for i in range(h, n - h):  # the weights do not depend on the draw (se is given)
        wk = (1.0 - (x / (h + 1)) ** 2) / se[i - h:i + h + 1] ** 2
        exact[i] = _regression_weights(x, wk, 2) @ truth[i - h:i + h + 1] - truth[i]
    return np.array(b2s), np.array(smoothed), exact**2


def test_smoothing_bias_against_monte_carlo() -> None:
    """A τ sequence that bends faster than a quadratic over ± h follows (a sine of period 5h,
    se varying 10× along it), 200 draws of correlated noise: the draws' mean B² against the exact
    squared bias of the smoothing (its weights applied to the truth) where that bias is at least
    the noise. Measured: median √(mean B²) / |exact bias| 0.84 (10th-90th percentile 0.64-1.98:
    the ± 2h average flattens the peaks of the bias² and spreads it into its zeros). On a straight
    τ (no smoothing bias) what is left is the scatter of the clipped estimate: mean B² 0.50 of the
    smoothed value's mean noise variance (0.23 with 1.5 v_d subtracted, 0.09 with 2 v_d; with
    2 v_d the rule picks wider smoothings and the held-out curve's τ 2-se share of
    test_uncertainty falls to 0.84-0.86)."""
    n, h = 240, 8
    i = np.arange(n, dtype=float)
    se = 0.002 * 10 ** (0.5 * np.sin(i / 40.0))
    truth = 0.5 * np.sin(2 * np.pi * i / (5 * h))
    b2s, _, exact2 = _draws(truth, se, h, 200, 1)
    inner = slice(3 * h, n - 3 * h)
    big = np.sqrt(exact2[inner]) >= se[inner]
    assert big.sum() > 50
    ratio = np.sqrt(b2s.mean(axis=0)[inner][big] / exact2[inner][big])
    assert 0.7 <= np.median(ratio) <= 1.3, np.median(ratio)
    assert np.quantile(ratio, 0.1) >= 0.5
    # a straight τ: what is left is the scatter of the clipped estimate, small against the noise
    b2s, _, _ = _draws(0.1 + 1e-3 * i, se, h, 60, 2)
    nv = tsb.grid_differences(0.1 + 1e-3 * i, se, np.zeros(n), np.arange(n), [h], _corr(h), 0)[3][0]
    assert np.mean(b2s[:, inner]) <= 0.7 * np.mean(nv[inner])


def test_the_rule_picks_the_half_width_by_the_estimated_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """With several candidates (describe uses one, ``FRACTIONS`` = (0.5,)): a slowly changing τ
    under heavy noise gets the widest, a fast-bending one under little noise the narrowest; the
    B² returned is the chosen h's."""
    monkeypatch.setattr(tsb, "FRACTIONS", (0.35, 0.5, 0.7))
    n, m = 400, 20
    i = np.arange(n, dtype=float)
    rng = np.random.default_rng(7)
    corr_of = _corr
    hs = sorted({round(f * m) for f in tsb.FRACTIONS})
    se = np.full(n, 0.05)
    slow = 0.3 + 0.1 * np.sin(i / 200.0) + se * rng.normal(size=n)
    h, b2 = tsb.choose_half_width(slow, se, np.zeros(n), m, corr_of, 5)
    assert h == hs[-1]
    np.testing.assert_allclose(b2, tsb.smoothing_bias2(slow, se, np.zeros(n), h, corr_of(h), 5, step=hs[0]),
                               rtol=1e-9, atol=1e-12 * b2.max())
    se = np.full(n, 1e-4)
    fast = np.sin(2 * np.pi * i / 30.0) + se * rng.normal(size=n)
    h, _ = tsb.choose_half_width(fast, se, np.zeros(n), m, corr_of, 5)
    assert h == hs[0]


def test_evaluation_samples_are_the_whole_grid() -> None:
    """B² and the rule read every step-th sample and the last one, however long the input (issue
    13: above 256 grid samples only 16 runs of it were read)."""
    np.testing.assert_array_equal(tsb.eval_samples(100, 7), np.r_[np.arange(0, 100, 7), 99])
    np.testing.assert_array_equal(tsb.eval_samples(200_000, 10), np.r_[np.arange(0, 200_000, 10), 199_999])
    np.testing.assert_array_equal(tsb.eval_samples(200_001, 10), np.arange(0, 200_001, 10))


def test_bias_between_the_old_runs_is_seen_on_long_inputs() -> None:
    """Issue 13 F1: 2·10⁴ samples (2001 grid samples at h = 10, over 256 · h), se 0.02, one
    narrow τ bump placed midway between two of the 16 runs of 16 grid samples that were the only
    ones evaluated before (B² interpolated across the gaps, √B² at the bump 0–0.010 on these
    draws). On the whole grid √B² at the bump is 0.049 against the rms 0.044 of the exact bias
    of the smoothing over ± 2h (its weights applied to the truth), 4 correlated-noise draws."""
    n, h = 20_000, 10
    grid = n // h + 1
    starts = np.linspace(0, grid - 16, 16).astype(np.int64) * h  # the old runs' first samples
    c = int(starts[7] + 16 * h + starts[8]) // 2  # 10 000: ≥ 500 samples from either run
    assert c - (starts[7] + 16 * h) > 500 and starts[8] - c > 500
    i = np.arange(n, dtype=float)
    se = np.full(n, 0.02)
    truth = 0.1 + 2.0 * np.exp(-(((i - c) / 8.0) ** 2))
    x = np.arange(-h, h + 1.0)
    a2 = _regression_weights(x, 1.0 - (x / (h + 1)) ** 2, 2)
    near = slice(c - 2 * h, c + 2 * h + 1)
    rms = float(np.sqrt(np.mean((np.convolve(truth, a2[::-1], mode="same") - truth)[near] ** 2)))
    assert rms > 2 * 0.02  # the bias is twice the noise se there
    b2s, _, _ = _draws(truth, se, h, 4, 3)
    ratio = np.sqrt(b2s[:, c]) / rms
    assert np.all((ratio > 0.7) & (ratio < 1.5)), ratio
    far = np.sqrt(b2s[:, 5000:6000])  # no feature there: the clipped estimate's scatter only
    assert np.all(far.max(axis=1) < 0.5 * rms)
    # describe's path (m_τ = 20 → h = 10): the same B² on a noise-free copy
    h_used, b2 = tsb.choose_half_width(truth, se, np.zeros(n), 2 * h, _corr, 0)
    assert h_used == h
    np.testing.assert_allclose(b2, tsb.smoothing_bias2(truth, se, np.zeros(n), h, _corr(h), 0), rtol=1e-12)
    assert 0.7 * rms < np.sqrt(b2[c]) < 1.5 * rms


def test_chunks_give_the_values_of_one_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    """B² with the grid cut into chunks of 37 evaluation samples (the windows of the widest of
    two candidates, NaN values and a zero se in one chunk, se varying 10×) against one chunk:
    the same values to 1e-12 (one weight scale for all chunks)."""
    rng = np.random.default_rng(9)
    n, h = 3000, 6
    i = np.arange(n, dtype=float)
    se = 0.01 * 10 ** np.sin(i / 300.0)
    values = np.sin(i / 9.0) + se * rng.normal(size=n)
    values[1000:1010] = np.nan
    se[2000] = 0.0
    at, lo, hi = tsb._layout(n, h, (h, h + 3))
    one = tsb.grid_differences(values, se, np.zeros(n), at, [h, h + 3], _corr(h + 3), 8)
    monkeypatch.setattr(tsb, "CHUNK", 37 * (2 * (h + 3) + 1))
    cut = tsb.grid_differences(values, se, np.zeros(n), at, [h, h + 3], _corr(h + 3), 8)
    np.testing.assert_array_equal(one[0], cut[0])
    for a, b in zip(one[1:], cut[1:], strict=True):
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
    assert np.isfinite(one[1]).mean() > 0.9
    b1 = tsb.bias2_at(one[1], one[2], lo, hi)
    np.testing.assert_allclose(b1, tsb.bias2_at(cut[1], cut[2], lo, hi), rtol=1e-10, atol=1e-16)
