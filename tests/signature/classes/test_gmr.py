"""Gaussian mixture regression: against closed forms and the ``gmr`` package; sampling; class
reproduction through the Section-3.1 integrator."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.reproduce.gmr import (
    class_signature,
    gmr,
    predict_class,
    reproduce_class,
    sample_gmr,
)
from trajsig.reproduce.variant import Variant
from trajsig.signature import curves
from trajsig.signature.classes import fit_class_model
from trajsig.signature.errors import InputError


def random_mixture(rng: np.random.Generator, k: int = 3, d: int = 4):
    w = rng.dirichlet(np.ones(k))
    mu = rng.normal(0, 1, (k, d))
    a = rng.normal(0, 1, (k, d, d))
    cov = a @ a.transpose(0, 2, 1) + 0.3 * np.eye(d)
    return w, mu, cov


def test_single_gaussian_closed_form() -> None:
    rng = np.random.default_rng(0)
    _, mu, cov = random_mixture(rng, k=1, d=3)
    x = np.linspace(-2, 2, 7)
    p = gmr(np.ones(1), mu, cov, x, in_dims=(0,))
    a = cov[0, 1:, :1] / cov[0, 0, 0]
    np.testing.assert_allclose(p.mean, mu[0, 1:] + (x[:, None] - mu[0, 0]) * a[:, 0], rtol=1e-12)
    schur = cov[0, 1:, 1:] - np.outer(cov[0, 1:, 0], cov[0, 0, 1:]) / cov[0, 0, 0]
    np.testing.assert_allclose(p.covariance, np.broadcast_to(schur, (7, 2, 2)), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(p.responsibilities, 1.0)


def test_against_gmr_package_on_random_mixtures() -> None:
    import gmr as gmr_pkg

    rng = np.random.default_rng(1)
    for in_dims in ((0,), (1, 3)):
        w, mu, cov = random_mixture(rng, k=4, d=5)
        x = rng.normal(0, 1.5, (40, len(in_dims)))
        ours = gmr(w, mu, cov, x, in_dims=in_dims)
        ref = gmr_pkg.GMM(n_components=4, priors=w, means=mu, covariances=cov)
        np.testing.assert_allclose(ours.mean, ref.predict(np.array(in_dims), x), rtol=0, atol=1e-8)
        for i in (0, 17, 39):
            cond = ref.condition(np.array(in_dims), x[i])
            np.testing.assert_allclose(ours.responsibilities[i], cond.priors, atol=1e-10)
            mvn = cond.to_mvn()
            np.testing.assert_allclose(ours.covariance[i], mvn.covariance, rtol=1e-8, atol=1e-10)


def helix_class(n_inst: int = 5, seed: int = 0):
    """Helices of radius ~2, pitch ~0.5 (1 % jitter), 1.5 turns, minimum-jerk-ish timing."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_inst):
        c = curves.helix(a=2.0 * (1 + 0.01 * rng.normal()), b=0.5 * (1 + 0.01 * rng.normal()),
                         turns=1.5, n=int(rng.integers(70, 90)), duration=rng.uniform(2.5, 3.5), beta=0.5)
        out.append(c)
    return out


@pytest.fixture(scope="module")
def helix_model():
    cs = helix_class()
    return cs, fit_class_model([c.signature() for c in cs], "helix", components=(1, 4))


def test_fitted_class_model_against_gmr_package(helix_model) -> None:
    """The issue's check: conditional means of a fitted class model agree with ``gmr`` to 1e-8."""
    import gmr as gmr_pkg

    _, m = helix_model
    pred = predict_class(m, 101)
    ref = gmr_pkg.GMM(n_components=m.n_components, priors=m.weights, means=m.means,
                      covariances=m.covariances)
    np.testing.assert_allclose(pred.mean, ref.predict(np.array([0]), np.linspace(0, 1, 101)[:, None]),
                               rtol=0, atol=1e-8)


def test_class_signature_restores_length_duration_and_helix(helix_model) -> None:
    _, m = helix_model
    sig = class_signature(m, n_points=80)
    assert sig.t[-1] == pytest.approx(m.duration_mean, rel=1e-12)
    assert np.trapezoid(sig.speed, sig.t) == pytest.approx(m.length_mean, rel=1e-9)
    # the true helix invariants: κ = a/(a²+b²) ≈ 0.4706, τ = b/(a²+b²) ≈ 0.1176
    mid = slice(10, 70)
    np.testing.assert_allclose(sig.kappa[mid], 2.0 / 4.25, rtol=0.02)
    np.testing.assert_allclose(sig.tau[mid], 0.5 / 4.25, rtol=0.03)
    assert m.start is not None
    np.testing.assert_array_equal(sig.start, m.start)


def test_reproduce_class_matches_the_helix(helix_model) -> None:
    from trajsig.signature.matching.alignment import aligned_errors

    _, m = helix_model
    rep = reproduce_class(m, n_points=120)
    traj = rep.trajectory
    assert traj.arc_length() == pytest.approx(m.length_mean, rel=0.01)
    # against the nominal helix resampled at the reproduction's arc lengths (rigid alignment)
    s = traj.columns["s"]
    h = curves.helix(a=2.0, b=0.5, turns=1.5, n=2000, duration=1.0, beta=0.0)
    ref = np.column_stack([np.interp(s, h.s - h.s[0], h.xyz[:, c]) for c in range(3)])
    rms, mx = aligned_errors(ref, traj.xyz)
    assert rms < 0.05 * m.length_mean / 15 and mx < 0.15   # length ≈ 19.5: < 0.3 % and 0.8 %


def test_sampling_moments_and_coherence(helix_model) -> None:
    _, m = helix_model
    pred = predict_class(m, 40)
    ys = sample_gmr(pred, 4000, correlation=0.1, rng=3)
    assert ys.shape == (4000, 40, 5)
    i = 20
    np.testing.assert_allclose(ys[:, i].mean(axis=0), pred.mean[i],
                               atol=4 * np.sqrt(np.diag(pred.covariance[i]) / 4000).max())
    emp = np.cov(ys[:, i].T)
    np.testing.assert_allclose(emp, pred.covariance[i], atol=0.1 * np.abs(pred.covariance[i]).max())
    # neighbouring times are strongly correlated (coherent variants), distant ones are not
    z = (ys[:, :, 0] - pred.mean[:, 0]) / np.sqrt(pred.covariance[:, 0, 0])
    near = np.corrcoef(z[:, 20], z[:, 21])[0, 1]
    far = np.corrcoef(z[:, 2], z[:, 38])[0, 1]
    assert near > 0.9 and abs(far) < 0.1
    const = sample_gmr(pred, 3, correlation=np.inf, rng=4)
    zc = (const[:, :, 1] - pred.mean[:, 1]) / np.sqrt(pred.covariance[:, 1, 1])
    assert np.ptp(zc, axis=1).max() < 0.35       # one offset (per channel mixing aside)
    with pytest.raises(InputError):
        sample_gmr(pred, 0)


def test_reproduce_class_samples_are_plausible(helix_model) -> None:
    _, m = helix_model
    rep = reproduce_class(m, samples=3, rng=5, variant=Variant(integrator="darboux"))
    assert len(rep.sample_trajectories) == 3
    for tr in rep.sample_trajectories:
        assert np.all(np.isfinite(tr.xyz))
        assert tr.arc_length() == pytest.approx(rep.trajectory.arc_length(), rel=0.2)
    assert not np.allclose(rep.sample_trajectories[0].xyz, rep.trajectory.xyz)


def test_variants_pass_through(helix_model) -> None:
    _, m = helix_model
    base = reproduce_class(m).trajectory
    big = reproduce_class(m, variant=Variant(scale=2.0, start=[1.0, 2.0, 3.0])).trajectory
    np.testing.assert_allclose(big.xyz[0], [1.0, 2.0, 3.0])
    assert big.arc_length() == pytest.approx(2 * base.arc_length(), rel=1e-9)


def test_gmr_bad_input() -> None:
    w, mu, cov = random_mixture(np.random.default_rng(2))
    with pytest.raises(InputError):
        gmr(w, mu, cov, np.zeros((3, 2)), in_dims=(0,))
    with pytest.raises(InputError):
        gmr(w, mu, cov, np.zeros(3), in_dims=(0,), out_dims=(0, 1))
    with pytest.raises(InputError):
        gmr(w[:2], mu, cov, np.zeros(3))
