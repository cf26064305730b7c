"""Speed: the channel, step lengths, Eq. 8 as printed, IRLS recovery, and its errors."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.reproduce.reproduce import reproduce, reproduce_full
from trajsig.reproduce.speed import paper_speed, recover_speed, resolve_speed, step_lengths, time_derivative
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.errors import InputError


def test_time_derivative_exact_for_quartics():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0, 3, 40))
    y = 1 + t - 2 * t**2 + 0.5 * t**3 - 0.1 * t**4
    dy = 1 - 4 * t + 1.5 * t**2 - 0.4 * t**3
    assert np.abs(time_derivative(t, y) - dy).max() < 1e-9


def test_step_lengths_exact_for_cubic_speed():
    t = np.sort(np.random.default_rng(1).uniform(0, 2, 30))
    v = 2 + t - 0.3 * t**2 + 0.2 * t**3
    s = 2 * t + t**2 / 2 - 0.1 * t**3 + 0.05 * t**4
    assert np.abs(step_lengths(t, v, 4) - np.diff(s)).max() < 1e-12
    assert np.abs(step_lengths(t, v, 2) - np.diff(s)).max() > 1e-5


def test_speed_channel_used_when_present():
    c = curves.brief_curve(n=100)
    v, src = resolve_speed(c.signature())
    assert src == "channel"
    assert np.array_equal(v, c.speed)


def test_paper_eq8_on_linear_kappa():
    """κ = α + βs: κ_s = β, so Eq. 8 is v = κ̇/β; with a central difference it is accurate."""
    c = curves.linear_kappa_curve(n=150)
    v = paper_speed(c.signature().replace(speed=None))
    assert np.median(np.abs(v / c.speed - 1)) < 2e-3
    rep = reproduce(c.signature().replace(speed=None), Variant(speed_from="paper", integrator="euler"))
    assert np.abs(rep.xyz - c.xyz).max() / c.length < 0.05


def test_paper_eq8_is_singular_on_helix():
    c = curves.helix(n=80)
    with pytest.raises(InputError, match=r"Eq\. 8"):
        paper_speed(c.signature())


def test_recovered_speed_accuracy():
    c = curves.brief_curve(n=150)
    est = recover_speed(c.signature().replace(speed=None))
    rel = np.abs(est.speed / c.speed - 1)
    assert np.median(rel) < 1e-3
    assert rel.max() < 0.05
    rep = reproduce(c.signature().replace(speed=None))
    assert np.abs(rep.xyz - c.xyz).max() / c.length < 5e-3


def test_recovered_speed_with_length_matches_length():
    c = curves.conical_helix(n=150)
    sig = c.signature().replace(speed=None)
    rep = reproduce_full(sig, Variant(length=c.length))
    assert rep.speed_source == "recovered"
    assert abs(rep.s[-1] / c.length - 1) < 1e-9
    assert np.abs(rep.trajectory.xyz - c.xyz).max() / c.length < 5e-3


def test_helix_without_speed_is_an_error():
    c = curves.helix(n=100, beta=0.0)
    sig = c.signature().replace(speed=None)
    with pytest.raises(InputError, match="no usable speed information"):
        reproduce(sig)
    with pytest.raises(InputError, match="no speed channel"):
        reproduce(sig, Variant(speed_from="channel"))


def test_helix_without_speed_but_with_length():
    """Constant speed and a given length: the prior v̄ = L/T is exact and the helix is exact."""
    c = curves.helix(n=120, beta=0.0)
    rep = reproduce(c.signature().replace(speed=None), Variant(length=c.length))
    assert np.abs(rep.xyz - c.xyz).max() / c.length < 1e-9


def test_recovery_with_noise_is_robust():
    c = curves.brief_curve(n=200)
    rng = np.random.default_rng(5)
    sig = c.signature().replace(
        speed=None,
        kappa=c.kappa + 1e-4 * rng.standard_normal(c.kappa.size),
        kappa_s=c.kappa_s + 1e-3 * rng.standard_normal(c.kappa.size),
        tau_s=c.tau_s + 1e-2 * rng.standard_normal(c.kappa.size),  # τ_s is the noisiest channel
    )
    est = recover_speed(sig)
    rel = np.abs(est.speed / c.speed - 1)
    assert np.median(rel) < 0.05
    assert est.weights[0] > est.weights[1]  # IRLS down-weights the noisy torsion channel


def test_length_rescales_speed_channel():
    c = curves.brief_curve(n=100)
    v, _ = resolve_speed(c.signature(), length=2 * c.length)
    assert np.allclose(v, 2 * c.speed, rtol=1e-6)


def test_bad_speed_source():
    c = curves.brief_curve(n=50)
    with pytest.raises(InputError, match="speed source"):
        reproduce(c.signature(), Variant(speed_from="magic"))
    with pytest.raises(InputError, match="length"):
        recover_speed(c.signature(), length=-1.0)


@pytest.mark.parametrize("make", [lambda: curves.conical_helix(n=150),
                                  lambda: curves.linear_kappa_curve(n=150),
                                  lambda: curves.viviani(n=150)])
def test_recovery_on_more_curves(make):
    """Exact signatures without speed: recovered to < 1e-3 median and 5 % worst."""
    c = make()
    est = recover_speed(c.signature().replace(speed=None))
    rel = np.abs(est.speed / c.speed - 1)
    assert np.median(rel) < 1e-3
    assert rel.max() < 0.05
