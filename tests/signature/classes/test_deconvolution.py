"""Class models with the rows' standard errors: extreme-deconvolution EM, noisy densities, and
the se_weighting option of fit_class_model (fit, score, NPZ round trip)."""

from __future__ import annotations

import json
import re

import numpy as np
from sklearn.mixture import GaussianMixture
from trajsig.signature.classes import fit_class_models, gmm_log_density, load_models, save_models
from trajsig.signature.classes.deconvolution import deconvolve, noisy_log_density

from tests.signature.classes.test_class_model import profile_sig


def _heteroscedastic(n: int = 3000, seed: int = 0):
    """z ~ N(μ, Σ) in 2-D observed with per-row errors: 2/3 of the rows almost exact
    (s = 0.1), 1/3 very noisy (s = 3, variance 4.5× Σ's largest)."""
    rng = np.random.default_rng(seed)
    mu, cov = np.array([1.0, -2.0]), np.array([[1.0, 0.5], [0.5, 2.0]])
    z = rng.multivariate_normal(mu, cov, n)
    s = np.where(np.arange(n)[:, None] % 3 == 0, 3.0, 0.1) * np.ones((n, 2))
    return z + rng.normal(size=z.shape) * s, s**2, mu, cov


def test_deconvolution_recovers_the_error_free_covariance() -> None:
    """The ordinary fit's covariance is inflated by the noisy third of the rows (≈ Σ + 3 I);
    extreme deconvolution recovers Σ to within 10 % per entry and μ to within 0.05."""
    x, s2, mu, cov = _heteroscedastic()
    gm = GaussianMixture(1, covariance_type="full", reg_covar=1e-6, random_state=0).fit(x)
    assert gm.covariances_[0][0, 0] > 2.5 * cov[0, 0]  # the problem being solved
    w, m, c = deconvolve(gm.weights_, gm.means_, gm.covariances_, x, s2, reg_covar=1e-6,
                         iterations=60)
    np.testing.assert_allclose(m[0], mu, atol=0.05)
    np.testing.assert_allclose(c[0], cov, rtol=0.1, atol=0.05)
    assert w.sum() == np.float64(1.0) or abs(w.sum() - 1) < 1e-12


def test_noisy_density_reduces_to_the_plain_one_without_errors() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 3))
    w, mu = np.array([0.3, 0.7]), rng.normal(size=(2, 3))
    cov = np.stack([np.eye(3) * 0.5, np.diag([1.0, 2.0, 0.3])])
    np.testing.assert_allclose(noisy_log_density(w, mu, cov, x, np.zeros_like(x)),
                               gmm_log_density(w, mu, cov, x), rtol=1e-12, atol=1e-12)
    # a row with a huge error has a nearly flat density: log p → −½ log det(S) + const
    s2 = np.zeros_like(x)
    s2[0] = 1e6
    assert noisy_log_density(w, mu, cov, x, s2)[0] < gmm_log_density(w, mu, cov, x)[0] - 15


def _instances(tau0: float, seeds: range, end_se: float) -> list:
    """Signatures of one class (κ = 2 + 0.3 sin 3u, τ = τ0 + 0.1 sin 2u, 60 samples): τ measured
    with standard error ``end_se`` at the first and last 8 samples (where a hand starts and
    stops) and 0.02 elsewhere, the errors drawn with exactly those standard deviations."""
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        s = profile_sig(lambda u: 2.0 + 0.3 * np.sin(3 * u), lambda u, t0=tau0: t0 + 0.1 * np.sin(2 * u))
        n = len(s)
        se = np.full(n, 0.02)
        se[:8] = se[-8:] = end_se
        small = np.full(n, 0.01)
        out.append(s.replace(tau=s.tau + rng.normal(size=n) * se, kappa_se=small, kappa_s_se=small,
                             tau_se=se, tau_s_se=small, speed_se=np.full(n, 1e-3)))
    return out


def _margins(ms, queries, labels, others) -> np.ndarray:
    return np.array([ms.model(lab).log_likelihood(q) - ms.model(o).log_likelihood(q)
                     for q, lab, o in zip(queries, labels, others, strict=True)])


def test_se_weighting_classifies_through_uncertain_rows(tmp_path) -> None:
    """Two classes differing in τ (0.5 vs 0.8), learnt from well-measured instances; the queries'
    τ is off by up to ±10 at 16 of 60 samples, with standard errors (3) that say so. The ordinary
    model lets those rows decide (measured: 4 of 12 queries wrong, margins −55 … 147); scored with
    the errors every query's own class wins (margins 15.7 … 17.1). The flag survives the NPZ
    round trip; a file written before the flag existed loads as ordinary models."""
    train = _instances(0.5, range(8), 0.02) + _instances(0.8, range(8, 16), 0.02)
    labels = ["a"] * 8 + ["b"] * 8
    queries = _instances(0.5, range(20, 26), 3.0) + _instances(0.8, range(26, 32), 3.0)
    own, other = ["a"] * 6 + ["b"] * 6, ["b"] * 6 + ["a"] * 6
    plain = fit_class_models(train, labels, components=(1, 2), keep_templates=False)
    ms = fit_class_models(train, labels, components=(1, 2), se_weighting=True, keep_templates=False)
    assert all(m.se_weighting for m in ms.models.values())
    assert np.sum(_margins(plain, queries, own, other) <= 0) >= 3  # the problem being solved
    assert np.all(_margins(ms, queries, own, other) > 0.5)
    path = tmp_path / "m.npz"
    save_models(ms, path)
    back = load_models(path)
    assert all(back.model(k).se_weighting for k in ("a", "b"))
    assert back.model("a").log_likelihood(queries[0]) == ms.model("a").log_likelihood(queries[0])
    assert not load_models(_without_flag(ms, tmp_path)).model("a").se_weighting


def _without_flag(ms, tmp_path):
    """``ms`` saved as an older version wrote it: the per-model JSON without ``se_weighting``."""
    path = tmp_path / "new.npz"
    save_models(ms, path)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for k in [k for k in arrays if re.fullmatch(r"m\d+_json", k)]:
        d = json.loads(str(arrays[k]))
        d.pop("se_weighting")
        arrays[k] = np.array(json.dumps(d, sort_keys=True))
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    return old
