"""Kabsch / Umeyama alignment: recovery of known transforms, NaN rows, reflections, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature.errors import InputError, TooShortError
from trajsig.signature.matching.alignment import align, aligned_errors, kabsch


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 60), st.booleans())
def test_recovers_known_transform(seed, n, with_scale):
    rng = np.random.default_rng(seed)
    b = rng.normal(size=(n, 3)) * [1.0, 0.7, 0.4]
    rot = random_rotation(rng)
    t = rng.normal(size=3) * 5
    s = float(rng.uniform(0.3, 3.0)) if with_scale else 1.0
    a = s * b @ rot.T + t
    r_hat, t_hat, s_hat = kabsch(a, b, scale=with_scale)
    np.testing.assert_allclose(r_hat, rot, atol=1e-8)
    np.testing.assert_allclose(t_hat, t, atol=1e-7)
    assert s_hat == pytest.approx(s, rel=1e-9)
    assert np.linalg.det(r_hat) == pytest.approx(1.0, abs=1e-12)
    rms, mx = aligned_errors(a, b, scale=with_scale)
    assert rms < 1e-8 and mx < 1e-8


def test_nan_rows_are_skipped():
    rng = np.random.default_rng(2)
    b = rng.normal(size=(40, 3))
    rot = random_rotation(rng)
    a = b @ rot.T + [1.0, 2.0, 3.0]
    a[5] = np.nan
    b[17] = np.nan
    res = align(a, b)
    assert res.n_pairs == 38
    assert res.rms < 1e-10
    assert np.isnan(res.residuals[5]) and np.isnan(res.residuals[17])


def test_noise_level_is_reported():
    rng = np.random.default_rng(4)
    b = rng.uniform(-1, 1, size=(4000, 3))
    noise = rng.normal(scale=0.01, size=b.shape)
    a = b @ random_rotation(rng).T + noise
    rms, mx = aligned_errors(a, b)
    # residual ≈ the noise (3 dof per point, 7 fitted parameters over 4000 points)
    assert rms == pytest.approx(0.01 * np.sqrt(3), rel=0.03)
    assert mx > rms


def test_mirror_image_is_not_matched_by_a_rotation():
    rng = np.random.default_rng(8)
    b = rng.normal(size=(30, 3)) * [3.0, 2.0, 1.0]
    a = b * [1.0, 1.0, -1.0]  # reflection: no proper rotation maps b onto a
    r, _, _ = kabsch(a, b)
    assert np.linalg.det(r) == pytest.approx(1.0)
    rms, _ = aligned_errors(a, b)
    assert rms > 0.3


def test_errors():
    with pytest.raises(TooShortError, match="at least 3"):
        kabsch(np.zeros((2, 3)), np.zeros((2, 3)))
    a = np.ones((5, 3))
    b = np.ones((5, 3))
    a[:3] = np.nan
    with pytest.raises(TooShortError):
        kabsch(a, b)
    with pytest.raises(InputError, match="shape"):
        kabsch(np.zeros((5, 3)), np.zeros((4, 3)))
    with pytest.raises(InputError, match="infinite"):
        kabsch(np.full((5, 3), np.inf), np.zeros((5, 3)))
    with pytest.raises(InputError, match="coincide"):
        kabsch(np.random.default_rng(0).normal(size=(5, 3)), np.ones((5, 3)), scale=True)
