"""Standard errors downstream: feature standard errors, masking of uncertain values in matching."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.noise import extent
from trajsig.signature.matching.compare import compare_signatures
from trajsig.signature.matching.dtw_cost import (
    arc_length,
    feature_se,
    inverse_variance_weights,
    mask_uncertain,
    signature_features,
)
from trajsig.signature.trajectory import Trajectory


def _curve(k0: float) -> curves.CurveTruth:
    """Frenet–ODE curve, pure minimum-jerk timing (stops at both ends)."""
    return curves.frenet_serret_curve(
        lambda s: (k0 + 0.4 * np.sin(0.6 * s), 0.24 * np.cos(0.6 * s)),
        lambda s: (0.25 * np.sin(0.9 * s), 0.225 * np.cos(0.9 * s)), 11.0, n=99, duration=3.0, beta=1.0)


def _noisy(c: curves.CurveTruth, rng: np.random.Generator, noise: float = 5e-4):
    return describe(Trajectory(c.t, c.xyz + rng.normal(0.0, noise * extent(c.xyz), c.xyz.shape)))


def test_feature_se_propagates_the_channel_se() -> None:
    """κ, τ features are ℓ·κ, ℓ·τ, so their se is ℓ·se exactly; the signed-sqrt derivatives
    follow the delta method where |x| ≫ se; no se → None."""
    sig = _noisy(_curve(0.9), np.random.default_rng(3))
    se = feature_se(sig)
    ell = arc_length(sig)
    np.testing.assert_allclose(se[:, 0], ell * sig.kappa_se, rtol=1e-12)
    np.testing.assert_allclose(se[:, 2], ell * sig.tau_se, rtol=1e-12)
    x, s = sig.kappa_s, sig.kappa_s_se
    np.testing.assert_allclose(se[:, 1], ell * s / (2 * np.sqrt(np.abs(x)) + np.sqrt(s)), rtol=1e-12)
    far = feature_se(sig.replace(kappa_s=400.0 * s))  # |x| ≫ se: the plain delta method (5 %)
    np.testing.assert_allclose(far[:, 1], ell * s / (2 * np.sqrt(400.0 * s)), rtol=0.05)
    assert feature_se(sig.replace(kappa_se=None)) is None


def test_mask_uncertain_rule() -> None:
    """NaN where se > ratio × the channel's MAD spread; a masked κ masks its whole sample."""
    rng = np.random.default_rng(0)
    f = rng.normal(0.0, 1.0, (200, 4))
    se = np.full((200, 4), 0.1)
    se[5, 2] = 10.0   # τ only
    se[7, 0] = 10.0   # κ: the whole sample
    out = mask_uncertain(f, se, 1.0)
    assert np.isnan(out[5, 2]) and np.all(np.isfinite(out[5, [0, 1, 3]]))
    assert np.all(np.isnan(out[7]))
    assert np.count_nonzero(np.isnan(out)) == 5
    np.testing.assert_array_equal(mask_uncertain(f, None, 1.0), f)


def test_inverse_variance_weights_keep_the_sum() -> None:
    se_a = np.column_stack([np.full(10, 1.0), np.full(10, 2.0), np.full(10, 1.0), np.full(10, np.nan)])
    w = inverse_variance_weights(se_a, se_a, (1.0, 1.0, 1.0, 1.0))
    assert w.sum() == pytest.approx(4.0)
    assert w[0] == pytest.approx(4 * w[1]) and w[0] == pytest.approx(w[2])
    assert np.isfinite(w[3]) and w[3] > 0  # no se: a weight like the others' mean


def test_masking_uncertain_values_recovers_matching_near_stops() -> None:
    """Two classes differing in κ by 0.2/L (pure minimum-jerk timing, noise 5e-4 × extent): next
    to the stops κ is off by up to 10² × its value, and that dominates the default DTW distance
    (bench/results/se_weighting.md: 1-NN 0.21 over 6 classes, chance 0.17); masking values whose
    se exceeds 0.5 × the channel's spread classifies every query (1.00 there)."""
    rng = np.random.default_rng(5)
    cs = [_curve(0.7), _curve(0.9)]
    templates = [(k, _noisy(c, rng)) for k, c in enumerate(cs) for _ in range(2)]
    queries = [(k, _noisy(c, rng)) for k, c in enumerate(cs) for _ in range(3)]
    margins = {}
    for mask in (None, 0.5):
        m = []
        for k, q in queries:
            d = np.array([compare_signatures(q, t, return_path=False, se_mask=mask).normalized
                          for _, t in templates])
            lab = np.array([kk for kk, _ in templates])
            m.append(d[lab != k].min() / d[lab == k].min())
        margins[mask] = np.array(m)
    assert np.all(margins[0.5] > 1.0)           # every query right
    assert np.median(margins[0.5]) > np.median(margins[None])
    f = signature_features(queries[0][1])
    assert np.nanmax(np.abs(f[:, 0])) > 10 * np.nanmedian(np.abs(f[:, 0]))  # the κ spikes are there

