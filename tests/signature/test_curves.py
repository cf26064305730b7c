"""The analytic test curves agree with their closed forms and with each other."""

from __future__ import annotations

import numpy as np
from trajsig.signature import curves


def test_helix_closed_form():
    c = curves.helix(a=2.0, b=0.5, n=120)
    np.testing.assert_allclose(c.kappa, 2 / 4.25, rtol=1e-12)
    np.testing.assert_allclose(c.tau, 0.5 / 4.25, rtol=1e-12)
    np.testing.assert_allclose(c.kappa_s, 0, atol=1e-12)
    # arc length between samples matches the chord integral of the speed
    seg = np.linalg.norm(np.diff(c.xyz, axis=0), axis=1)
    assert np.all(seg <= np.diff(c.s) + 1e-12)
    np.testing.assert_allclose(c.length, 3 * np.pi * np.sqrt(4.25), rtol=1e-10)


def test_conical_and_viviani_closed_forms():
    c = curves.conical_helix(n=100)
    # recover p from z = p
    p = c.xyz[:, 2]
    k = np.sqrt(p**4 + 5 * p**2 + 8) / (p**2 + 2) ** 1.5
    tau = (p**2 + 6) / (p**4 + 5 * p**2 + 8)
    np.testing.assert_allclose(c.kappa, k, rtol=1e-10)
    np.testing.assert_allclose(c.tau, tau, rtol=1e-10)
    np.testing.assert_allclose(c.speed[1:-1] > 0, True)
    v = curves.viviani(a=1.0, n=100)
    ct = np.cos(np.arctan2(v.xyz[:, 1], v.xyz[:, 0] - 1))
    np.testing.assert_allclose(v.kappa, np.sqrt(13 + 3 * ct) / (3 + ct) ** 1.5, rtol=1e-9)


def test_frenet_serret_curve_is_consistent():
    c = curves.brief_curve(n=200)
    fr = c.frames()
    err = np.abs(np.einsum("nji,njk->nik", fr, fr) - np.eye(3)).max()
    assert err < 1e-10
    # finite-difference speed agrees with the exact speed channel
    ds = np.linalg.norm(np.diff(c.xyz, axis=0), axis=1) / np.diff(c.t)
    mid = 0.5 * (c.speed[1:] + c.speed[:-1])
    np.testing.assert_allclose(ds, mid, rtol=5e-3)


def test_signature_of_truth_has_pose():
    c = curves.trefoil(n=80)
    s = c.signature()
    np.testing.assert_array_equal(s.start, c.xyz[0])
    assert s.speed is not None and len(s) == 80


def test_derivative_channels_match_finite_differences_of_the_closed_forms():
    """κ_s, τ_s of the parametric curves (the reference for the estimator tests) against an
    independent check: centred differences of κ(s), τ(s) along the exact arc length."""
    for c in (curves.conical_helix(n=2001, beta=0.0), curves.viviani(n=2001, beta=0.0),
              curves.trefoil(n=2001, beta=0.0)):
        inner = slice(5, -5)
        scale = np.abs(c.kappa).max() + np.abs(c.tau).max()
        for val, der in ((c.kappa, c.kappa_s), (c.tau, c.tau_s)):
            fd = np.gradient(val, c.s)
            np.testing.assert_allclose(fd[inner], der[inner], rtol=0, atol=2e-4 * scale**2)
