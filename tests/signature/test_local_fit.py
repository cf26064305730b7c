"""The non-uniform local fits (signature/estimation/local_fit.py: batched Cholesky) against the
np.linalg.solve references, and against exact polynomials."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature.estimation.linear_weights import fit_weights_at, fit_weights_at_reference
from trajsig.signature.estimation.polyfit import fit_at, fit_at_reference


def _times(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.arange(n) * 0.01 + rng.uniform(-0.3, 0.3, n) * 0.01


@pytest.mark.parametrize(("m", "p"), [(4, 6), (7, 8), (12, 5)])
def test_fits_match_numpy_reference(m: int, p: int) -> None:
    n = 400
    t = _times(n, m)
    x = np.column_stack([np.sin(3 * t), np.cos(2 * t), t**2])
    x = x + np.random.default_rng(1).normal(0, 1e-3, (n, 3))
    centres = np.clip(np.arange(n), m, n - 1 - m)
    at = np.arange(n)
    got, ref = fit_at(t, x, centres, at, m, p), fit_at_reference(t, x, centres, at, m, p)
    scale = np.abs(ref).max(axis=(0, 2), keepdims=True)
    assert np.max(np.abs(got - ref) / scale) < 1e-10
    for j in (1, 2, 4):
        w, wr = fit_weights_at(t, centres, at, m, p, j), fit_weights_at_reference(t, centres, at, m, p, j)
        assert np.max(np.abs(w - wr)) <= 1e-10 * np.abs(wr).max()


def test_exact_on_a_polynomial() -> None:
    """A degree-5 polynomial in t is fitted exactly by degree 6: every derivative at every sample
    (edges included, where the window is shifted) equals the analytic one."""
    n, m, p = 60, 5, 6
    t = _times(n, 3)
    c = np.array([0.3, -1.0, 2.0, 0.5, -0.7, 1.1])
    x = np.column_stack([np.polynomial.polynomial.polyval(t, c * s) for s in (1.0, -2.0, 0.5)])
    centres = np.clip(np.arange(n), m, n - 1 - m)
    got = fit_at(t, x, centres, np.arange(n), m, p)
    for j in range(5):
        dj = np.polynomial.polynomial.polyder(c, j)
        truth = np.column_stack([np.polynomial.polynomial.polyval(t, dj * s) for s in (1.0, -2.0, 0.5)])
        assert np.allclose(got[:, j], truth, rtol=1e-7, atol=1e-7 * np.abs(truth).max())
