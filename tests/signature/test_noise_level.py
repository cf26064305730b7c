"""The non-uniform noise stencils (signature/estimation/noise_level.py): divided differences in
time, their bits against the gathered form they replaced, and σ̂ against the true noise level."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature.estimation import noise_level
from trajsig.signature.estimation.noise_level import _difference_stencils, noise_sigma


def _gathered(t: np.ndarray, xyz: np.ndarray, k: int) -> np.ndarray:
    """The (s, k+1, 3) gathered form of the divided differences (main until nonuni19)."""
    n = xyz.shape[0]
    if n - k > noise_level.MAX_NOISE_WINDOWS:
        starts = np.linspace(0, n - k - 1, noise_level.MAX_NOISE_WINDOWS).round().astype(np.int64)
    else:
        starts = np.arange(n - k)
    idx = starts[:, None] + np.arange(k + 1)[None, :]
    xw = xyz[idx]
    tw = t[idx.T]
    u = (tw - tw[0]) / np.maximum(tw[-1] - tw[0], 1e-300)
    c = np.ones_like(u)
    for j in range(k + 1):
        for ell in range(k + 1):
            if ell != j:
                c[j] *= u[j] - u[ell]
    c = 1.0 / c
    c /= np.sqrt(np.einsum("js,js->s", c, c))
    return np.einsum("js,sjd->sd", c, xw)


def _jittered(n: int, seed: int, jitter: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01 + rng.uniform(-jitter, jitter, n) * 0.01
    xyz = np.column_stack([np.sin(3 * t), np.cos(2 * t), t**2]) * 5.0 + rng.normal(0, 1e-3, (n, 3))
    return t, xyz


@pytest.mark.parametrize("n", [12, 300, 10_009, 23_456])
def test_divided_differences_keep_the_bits_of_the_gathered_form(n: int) -> None:
    """Every order 2..10, all stencils (n − k ≤ MAX_NOISE_WINDOWS) and the spread subset above."""
    t, xyz = _jittered(n, n)
    for k in range(2, 11):
        got = _difference_stencils(t, xyz, k)
        assert got.flags.c_contiguous
        assert np.array_equal(got, _gathered(t, xyz, k))


@settings(max_examples=25, deadline=None)
@given(st.integers(min_value=2, max_value=10), st.integers(min_value=0, max_value=2**31 - 1),
       st.floats(min_value=0.0, max_value=0.45))
def test_divided_differences_annihilate_polynomials_below_the_order(k: int, seed: int, jitter: float) -> None:
    """A polynomial of degree k − 1 in the real times has zero k-th divided differences (to
    rounding), on any jitter, and the weights have unit norm (white noise of σ per coordinate keeps
    σ)."""
    t, _ = _jittered(200, seed, jitter)
    u = (t - t[0]) / (t[-1] - t[0])
    low = np.column_stack([u ** (k - 1), 2.0 - u ** (k - 1), np.ones_like(u)])
    e = _difference_stencils(t, low, k)
    assert np.max(np.abs(e)) < 1e-9
    w = np.array([_difference_stencils(t[:k + 1], np.eye(k + 1)[j][:, None] * np.ones(3), k)[0, 0]
                  for j in range(k + 1)])  # one stencil: the weights c_j from unit impulses
    assert abs(np.sum(w**2) - 1.0) < 1e-12


def test_noise_sigma_on_jittered_times_recovers_the_noise_level(monkeypatch: pytest.MonkeyPatch) -> None:
    """σ̂ of a smooth curve on ±30 % jittered times with noise σ = 1e-3: within 5 % (2·10⁴ samples,
    10 000 stencils per order), and the same bits as from the gathered stencils."""
    t, xyz = _jittered(20_000, 7)
    sigma = noise_sigma(xyz, t=t)
    assert abs(sigma / 1e-3 - 1.0) < 0.05
    monkeypatch.setattr(noise_level, "_difference_stencils", _gathered)
    assert noise_sigma(xyz, t=t) == sigma
