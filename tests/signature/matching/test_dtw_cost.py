"""DTW features of signatures: units, similarity invariance, robust scaling, NaN handling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature import curves
from trajsig.signature.errors import InputError
from trajsig.signature.matching.compare import compare_signatures
from trajsig.signature.matching.dtw_cost import (
    DEFAULT_SCALING,
    FeatureScaling,
    arc_length,
    fit_channel_scaling,
    resample_arc_length,
    signature_features,
)


def scaled(sig, d):
    """The exact signature of the trajectory scaled by d."""
    return sig.replace(kappa=sig.kappa / d, kappa_s=sig.kappa_s / d**2, tau=sig.tau / d,
                       tau_s=sig.tau_s / d**2, speed=sig.speed * d, start=None, frame=None)


def test_arc_length_matches_truth():
    c = curves.helix(n=200, beta=0.7)
    assert arc_length(c.signature()) == pytest.approx(c.length, rel=1e-4)


def test_helix_features_closed_form():
    a, b, turns = 2.0, 0.5, 1.5
    c = curves.helix(a=a, b=b, turns=turns, n=120, beta=0.0)
    ell = c.length
    f = signature_features(c.signature())
    np.testing.assert_allclose(f[:, 0], a / (a * a + b * b) * ell, rtol=1e-4)
    np.testing.assert_allclose(f[:, 2], b / (a * a + b * b) * ell, rtol=1e-4)
    np.testing.assert_allclose(f[:, [1, 3]], 0.0, atol=1e-4)
    raw = signature_features(c.signature(), FeatureScaling(length="none", derivative="linear"))
    np.testing.assert_allclose(raw, c.signature().values)


@settings(max_examples=15, deadline=None)
@given(st.floats(0.05, 50.0))
def test_arc_normalised_features_are_scale_invariant(d):
    sig = curves.conical_helix(n=80, beta=0.5).signature()
    for deriv in ("signed_sqrt", "linear"):
        sc = FeatureScaling(derivative=deriv)
        np.testing.assert_allclose(signature_features(scaled(sig, d), sc), signature_features(sig, sc),
                                   rtol=1e-9, atol=1e-12)
    # ... but not with a fixed length: then absolute size matters
    fixed = FeatureScaling(length=1.0)
    if abs(d - 1) > 0.01:
        assert not np.allclose(signature_features(scaled(sig, d), fixed), signature_features(sig, fixed))


def test_similar_shapes_of_different_size_match():
    sig = curves.viviani(n=140, beta=0.2).signature()
    other = curves.viviani(n=100, beta=0.8).signature()
    assert compare_signatures(sig, scaled(other, 4.0)).ubar == pytest.approx(
        compare_signatures(sig, other).ubar, rel=1e-9)
    no_norm = FeatureScaling(length="none")
    assert compare_signatures(sig, scaled(other, 4.0), scaling=no_norm).ubar > \
        5 * compare_signatures(sig, other, scaling=no_norm).ubar


def test_nan_tau_survives_and_speedless_signature():
    sig = curves.helix(n=50).signature()
    tau = sig.tau.copy()
    tau[10:20] = np.nan
    s2 = sig.replace(tau=tau, speed=None)
    f = signature_features(s2)  # auto → no length normalisation without speed
    assert np.isnan(f[10:20, 2]).all() and np.isfinite(f[:, 0]).all()
    with pytest.raises(InputError, match="speed"):
        signature_features(s2, FeatureScaling(length="arc"))
    np.testing.assert_allclose(signature_features(s2, length=2.0)[:, 0], 2.0 * sig.kappa)
    # a pair where one lacks speed is compared without normalisation for both
    res = compare_signatures(sig, s2)
    assert res.length_a is None and res.length_b is None and res.scaling["length"] == "none"


def test_fit_channel_scaling_is_robust_and_round_trips():
    sigs = [curves.conical_helix(n=90, beta=b).signature() for b in (0.0, 0.5, 0.9)]
    sigs.append(curves.trefoil(n=90).signature())
    sc = fit_channel_scaling(sigs)
    pooled = np.concatenate([signature_features(s, sc) for s in sigs])
    for c in range(4):
        v = pooled[:, c][np.isfinite(pooled[:, c])]
        assert 1.4826 * np.median(np.abs(v - np.median(v))) == pytest.approx(1.0, rel=1e-9)
    assert FeatureScaling.from_dict(sc.to_dict()) == sc
    with pytest.raises(InputError, match="unknown"):
        FeatureScaling.from_dict({"lenght": "arc"})


def test_bound_caps_spikes():
    sig = curves.helix(n=40).signature()
    ks = sig.kappa_s.copy()
    ks[5] = 1e6
    f = signature_features(sig.replace(kappa_s=ks), DEFAULT_SCALING.with_(bound=3.0))
    assert np.abs(f).max() <= 3.0 * np.pi / 2
    small = signature_features(sig, DEFAULT_SCALING.with_(bound=1e6))
    np.testing.assert_allclose(small, signature_features(sig), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("kw", [{"length": "gyration"}, {"length": -1.0}, {"derivative": "log"},
                                {"scale": (1, 0, 1, 1)}, {"weights": (0, 0, 0, 0)}, {"bound": 0.0}])
def test_bad_scaling(kw):
    with pytest.raises(InputError):
        FeatureScaling(**kw)


def test_arc_length_resampling_removes_timing():
    uniform = curves.conical_helix(n=150, beta=0.0).signature()   # constant speed: uniform in s
    graded = curves.conical_helix(n=150, beta=0.9).signature()    # same curve, other timing
    res = resample_arc_length(graded)
    assert len(res) == 150 and res.t[0] == graded.t[0] and res.t[-1] == graded.t[-1]
    assert np.all(np.diff(res.t) > 0)
    # same geometric points as the uniform sampling → same values up to interpolation error
    np.testing.assert_allclose(res.kappa, uniform.kappa, rtol=2e-3)
    np.testing.assert_allclose(res.tau, uniform.tau, rtol=2e-3)
    c = curves.conical_helix(n=150, beta=0.9)
    s_at = np.interp(res.t, c.t, c.s - c.s[0])  # the true arc length at the resampled times
    np.testing.assert_allclose(s_at, np.linspace(0, c.length, 150), atol=2e-3 * c.length)
    plain = compare_signatures(uniform, graded)
    resampled = compare_signatures(uniform, graded, arc_resample=True)
    assert resampled.ubar < 0.2 * plain.ubar
    assert np.abs(resampled.path[:, 0] - resampled.path[:, 1]).max() <= 1  # diagonal
    with pytest.raises(InputError, match="speed"):
        resample_arc_length(graded.replace(speed=None))


def test_arc_resampling_keeps_nan():
    sig = curves.helix(n=60, beta=0.5).signature()
    tau = sig.tau.copy()
    tau[20:30] = np.nan
    res = resample_arc_length(sig.replace(tau=tau), n=120)
    assert len(res) == 120
    bad = np.isnan(res.tau)
    assert bad.any() and not bad[:30].all() and np.isfinite(res.kappa).all()
    assert np.isfinite(res.tau[res.t < sig.t[19]]).all() and np.isfinite(res.tau[res.t > sig.t[30]]).all()
