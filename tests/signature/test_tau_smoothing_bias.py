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
    at, j, inside, _, _ = tsb._layout(n, 1, (h + 3,), edge)
    np.testing.assert_array_equal(at, np.arange(n))
    use, w, wv, wn = tsb._windows(values, se, np.zeros(n), j, inside)
    got = [z[0] for z in tsb.differences(w, wv, wn, use, [h, h + 3], _corr(h + 3))]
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
    use, w, wv, wn = tsb._windows(0.1 + 1e-3 * i, se, np.zeros(n), *tsb._layout(n, 1, (h,), 0)[1:3])
    _, _, nv = tsb.differences(w, wv, wn, use, [h], _corr(h))
    nv = nv[0]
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


def test_evaluation_samples_are_bounded_runs_on_long_inputs() -> None:
    """Above EVAL_SAMPLES grid samples the rule and B² read EVAL_RUNS contiguous runs of the grid
    spread over the whole curve (the first and the last grid sample among them); below, the grid."""
    np.testing.assert_array_equal(tsb.eval_samples(100, 7), np.r_[np.arange(0, 100, 7), 99])
    at = np.r_[np.arange(0, 200_000, 10), 199_999]
    ra = tsb.eval_samples(200_000, 10)
    assert ra.size == tsb.EVAL_SAMPLES and ra[0] == 0 and ra[-1] == 199_999
    assert np.all(np.isin(ra, at))
    assert np.count_nonzero(np.diff(np.searchsorted(at, ra)) > 1) == tsb.EVAL_RUNS - 1
