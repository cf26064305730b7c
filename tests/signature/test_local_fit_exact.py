"""The non-uniform local fits against exact arithmetic: the compiled lane pass (and the numpy
path) on jittered times against rational least squares (Fractions), its kept moments against
the normal-equation weights, and exactly-polynomial curves on random timestamps, whose fits of
a degree at least the curve's are the curve's own derivatives."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature.estimation import local_fit, local_fit_kernels
from trajsig.signature.estimation.linear_weights import fit_weights_at_reference
from trajsig.signature.estimation.polyfit import fit_columns
from trajsig.signature.estimation.weight_store import shared_weights


def _exact_derivatives(t: np.ndarray, x: np.ndarray, c: int, i: int, m: int, p: int) -> list[float]:
    """Orders 0..4 (L/s^j) at t[i] of the degree-p least-squares polynomial over the samples
    c − m … c + m of x (N,), in rational arithmetic (normal equations on u = (t − t_c)/h, solved
    exactly), each rounded once to float."""
    tc = Fraction(t[c])
    h = max(Fraction(t[c + m]) - tc, tc - Fraction(t[c - m]))
    us = [(Fraction(t[k]) - tc) / h for k in range(c - m, c + m + 1)]
    xs = [Fraction(x[k]) for k in range(c - m, c + m + 1)]
    powers = [[u**r for r in range(2 * p + 1)] for u in us]
    moments = [sum(pw[r] for pw in powers) for r in range(2 * p + 1)]
    a = [[moments[r + s] for s in range(p + 1)] for r in range(p + 1)]
    b = [sum(pw[r] * v for pw, v in zip(powers, xs, strict=True)) for r in range(p + 1)]
    for col in range(p + 1):  # Gauss-Jordan, exact (the normal matrix is positive definite)
        for r in range(p + 1):
            if r != col and a[r][col]:
                f = a[r][col] / a[col][col]
                a[r] = [v - f * w for v, w in zip(a[r], a[col], strict=True)]
                b[r] -= f * b[col]
    coef = [b[k] / a[k][k] for k in range(p + 1)]
    u0 = (Fraction(t[i]) - tc) / h
    out = []
    for j in range(5):
        val = Fraction(0)
        for k in range(j, p + 1):
            fall = 1
            for q in range(j):
                fall *= k - q
            val += coef[k] * fall * u0 ** (k - j)
        out.append(float(val / h**j))
    return out


def _jittered_helix(n: int, seed: int, jitter: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = 0.01 * (np.arange(n) + rng.uniform(-jitter, jitter, n))
    x = np.column_stack([np.cos(3 * t), np.sin(3 * t), 0.4 * t]) + rng.normal(0, 1e-3, (n, 3))
    return t, x + np.array([2.0, -1.0, 0.5])  # away from the origin (the fits are relative)


@pytest.mark.parametrize("kernels", [False, True])
@pytest.mark.parametrize(("m", "p"), [(4, 6), (20, 6)])
def test_fits_equal_exact_least_squares(m: int, p: int, kernels: bool,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Every order 0..4 of the degree-p fit on 2m+1 jittered samples (windows 9 and 41, ±20 %
    jitter), at edge samples (off-centre windows) and interior ones, through fit_columns (the
    compiled lane pass or the numpy path), equals the rational least-squares solution to ~1e-12
    of each order's scale (window 41, degree 6: the orthonormal basis keeps it conditioned)."""
    monkeypatch.setattr(local_fit_kernels, "ENABLED", kernels)
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    n = 2 * m + 90
    t, x = _jittered_helix(n, 11 + m)
    got = fit_columns(t, x, [(m, p, j) for j in range(5)])
    scale = np.abs(got).max(axis=(0, 2))
    for i in (0, m // 2, n // 2, n - 2):
        c = min(max(i, m), n - 1 - m)
        for d in range(3):
            exact = _exact_derivatives(t, x[:, d], c, i, m, p)
            for j in range(5):
                assert abs(got[i, j, d] - exact[j]) <= 2e-12 * scale[j], (i, j, d)


def test_kept_moments_equal_the_normal_equation_weights(monkeypatch: pytest.MonkeyPatch) -> None:
    """In a describe scope the compiled pass's Gram matrices ⟨W_a, W_b⟩ of every pair of its
    columns (orders 1..4, degrees 6 and 5) and the bias reference's increments of r″ and r‴
    (degree p + 2 on the same windows) equal those of the normal-equation weights at every
    sample."""
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 0)
    n, m = 140, 6
    t, x = _jittered_helix(n, 3)
    at = np.arange(n)
    centres = np.clip(at, m, n - 1 - m)
    cols = [(6, 1), (6, 2), (6, 3), (5, 3), (6, 4)]
    w = {c: fit_weights_at_reference(t, centres, at, m, *c) for c in cols}
    w8 = {j: fit_weights_at_reference(t, centres, at, m, 8, j) for j in (2, 3)}
    xw = (x - x[0])[centres[:, None] + np.arange(-m, m + 1)[None, :]]  # (N, 2m+1, 3)
    with shared_weights(t) as store:
        fit_columns(t, x, [(m, deg, j) for deg, j in cols])
        kept = store.existing_moments(m)
        assert kept is not None and kept.p == 8 and kept.have.all()
        pairs = [(a, b) for a in cols for b in cols]
        gram = local_fit.gram_of(t, at, m, pairs, 6)
        for (a, b), g in zip(pairs, gram, strict=True):
            ref = np.einsum("bk,bk->b", w[a], w[b])
            scale = np.sqrt(np.einsum("bk,bk->b", w[a], w[a]) * np.einsum("bk,bk->b", w[b], w[b]))
            assert np.max(np.abs(g - ref) / scale) < 1e-10, (a, b)
        monkeypatch.setattr(local_fit_kernels, "increment_kernel", None)  # read back, not computed
        diff, gain2 = local_fit.reference_increment(t, x - x[0], at, m, 6, 2, local_fit.INCREMENT_ORDERS)
    for k, j in enumerate(local_fit.INCREMENT_ORDERS):
        wd = w8[j] - w[(6, j)]
        ref_g = np.einsum("bk,bk->b", wd, wd)
        ref_d = np.einsum("bk,bkd->bd", wd, xw)
        assert np.max(np.abs(gain2[k] - ref_g)) <= 1e-9 * ref_g.max()
        assert np.max(np.abs(diff[k] - ref_d)) <= 1e-8 * np.abs(ref_d).max()


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 12), p=st.integers(4, 7),
       deg=st.integers(0, 7), kernels=st.booleans())
def test_polynomial_curve_on_random_times_gives_exact_derivatives(seed: int, m: int, p: int,
                                                                  deg: int, kernels: bool) -> None:
    """A curve whose coordinates are polynomials of degree ≤ p in t, sampled at random
    strictly increasing times (spacings 0.3–1.7 × the mean), is reproduced by every local fit of
    degree p: each order 0..4 at every sample (edges included) equals the polynomial's own
    derivative, through the compiled lane pass and the numpy path alike."""
    p, deg = min(p, 2 * m), min(deg, p)
    rng = np.random.default_rng(seed)
    n = 2 * m + 1 + int(rng.integers(0, 40))
    t = 0.02 * np.cumsum(rng.uniform(0.3, 1.7, n)) + float(rng.uniform(-5, 5))
    coef = rng.normal(0, 1, (3, deg + 1))
    tc = t - t.mean()  # the polynomials in t − t̄ (well scaled over the curve)
    polys = [np.polynomial.Polynomial(c) for c in coef]
    x = np.column_stack([q(tc) for q in polys])
    before = local_fit_kernels.MIN_WORK, local_fit_kernels.ENABLED
    local_fit_kernels.MIN_WORK, local_fit_kernels.ENABLED = 0, kernels
    try:
        got = fit_columns(t, x, [(m, p, j) for j in range(5)])
    finally:
        local_fit_kernels.MIN_WORK, local_fit_kernels.ENABLED = before
    h = 0.02 * 0.3 * m  # the shortest a window's half-width (s) can be
    for j in range(5):
        truth = np.column_stack([q.deriv(j)(tc) for q in polys])
        # rounding of the positions (~1e-16 |x|) amplified by the j-th derivative weights (~h^-j)
        tol = 1e-10 * (np.abs(x).max() / h**j + np.abs(truth).max())
        assert np.max(np.abs(got[:, j] - truth)) <= tol, j
